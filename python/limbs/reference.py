"""A NumPy reference of the policies, read from the same safetensors checkpoint.

Independent of the Rust code: it reads the file with the standard library and NumPy and
evaluates each limb's network one limb at a time in plain Python, so that it serves as a
readable specification and as a check of the Rust agent (``tests/test_model.py`` holds the
two to 1e-5). Every kind is here: ``dgn`` (messages from the leaves to the root),
``dgn-nomsg``, ``dgn-topdown`` (from the root to the leaves), ``dgn-both``,
``monolithic``, and the transformers over each assembly's limbs, ``attn`` and ``attn-graph``
(:func:`_attention`).

Layers are ``x @ W + b`` with ``W`` of shape ``(fan_in, fan_out)``, ReLU between layers and
none after the last. A limb's output row is ``[torque mean x3, link logit, unlink logit,
value]`` followed, for the DGN kinds, by its outgoing message.
"""

from __future__ import annotations

import json
import struct
from typing import Dict, Tuple

import numpy as np

#: Output columns per limb: torque mean x3, link logit, unlink logit, value.
OUT_DIM = 6
#: Normalised observations are clipped to this magnitude (``limbs_policy::OBS_CLIP``).
OBS_CLIP = 10.0

_DTYPES = {"F32": np.float32, "F64": np.float64, "I64": np.int64, "U64": np.uint64, "U8": np.uint8}


def read_safetensors(path: str) -> Tuple[Dict[str, np.ndarray], dict]:
    """The tensors of a safetensors file (name -> array) and its ``__metadata__``."""
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    meta = header.pop("__metadata__", {}) or {}
    body = data[8 + n :]
    tensors = {}
    for name, t in header.items():
        if t["dtype"] not in _DTYPES:
            continue  # e.g. a raw optimiser record: not needed to act
        start, end = t["data_offsets"]
        a = np.frombuffer(body[start:end], dtype=np.dtype(_DTYPES[t["dtype"]]).newbyteorder("<"))
        tensors[name] = a.reshape(t["shape"])
    return tensors, meta


def _mlp(layers, x, scale=None):
    """``x`` through the layers in float64. With ``scale``, ``scale[0]`` becomes the largest
    sum of absolute terms ``|x| @ |W| + |b|`` of any pre-activation: the magnitude at which
    a float32 evaluation of the same sums rounds."""
    x = np.asarray(x, dtype=np.float64)
    for k, (w, b) in enumerate(layers):
        w, b = w.astype(np.float64), b.astype(np.float64)
        if scale is not None:
            scale[0] = max(scale[0], float((np.abs(x) @ np.abs(w) + np.abs(b)).max()))
        x = x @ w + b
        if k < len(layers) - 1:
            x = np.maximum(x, 0.0)
    return x


def _layers(tensors, prefix):
    out = []
    k = 0
    while f"{prefix}.layers.{k}.weight" in tensors:
        out.append((tensors[f"{prefix}.layers.{k}.weight"], tensors[f"{prefix}.layers.{k}.bias"]))
        k += 1
    return out


def _depths(parents):
    depth = np.zeros(len(parents), dtype=int)
    for i in range(len(parents)):
        k, d = i, 0
        while parents[k] >= 0:
            k = parents[k]
            d += 1
        depth[i] = d
    return depth


#: Relations of a pair of limbs for ``attn-graph``'s attention bias (``limbs_policy::RELATIONS``).
RELATIONS = 9


def _relation(i, j, parents, depth):
    """The relation of key ``j`` to query ``i`` in their assembly tree: 0 the same limb, 1
    ``j`` is ``i``'s parent, 2 ``j`` is ``i``'s child, ``1 + d`` for tree distance ``d`` up to
    7, ``RELATIONS - 1`` farther."""
    if i == j:
        return 0
    if parents[i] == j:
        return 1
    if parents[j] == i:
        return 2
    a, b, d = i, j, 0
    while depth[a] > depth[b]:
        a, d = parents[a], d + 1
    while depth[b] > depth[a]:
        b, d = parents[b], d + 1
    while a != b:
        a, b, d = parents[a], parents[b], d + 2
    return min(1 + d, RELATIONS - 1)


def _norm(x, gain, bias):
    mean = x.mean(axis=1, keepdims=True)
    var = ((x - mean) ** 2).mean(axis=1, keepdims=True)
    return (x - mean) / np.sqrt(var + 1e-5) * gain + bias


def _attention(t, x, parents, heads, scale):
    """The transformer of ``attn`` / ``attn-graph`` on one arena's limbs (float64): tokens
    ``relu(x @ We + be)``; per block ``x += attend(norm1(x)) @ Wo + bo`` (each limb attends
    to the limbs of its own assembly, ``heads`` heads, scaled dot products, plus
    ``relation_bias[h, relation]`` for ``attn-graph``) and ``x += relu(norm2(x) @ W1 + b1) @ W2
    + b2``; then the final norm. ``scale[0]`` grows to the largest sum of absolute terms of
    any product."""
    f = lambda name: t[name].astype(np.float64)  # noqa: E731

    def linear(name, inp):
        w, b = f(name + ".weight"), f(name + ".bias")
        scale[0] = max(scale[0], float((np.abs(inp) @ np.abs(w) + np.abs(b)).max()))
        return inp @ w + b

    n = len(parents)
    depth = _depths(parents)
    root = []
    for i in range(n):
        k = i
        while parents[k] >= 0:
            k = parents[k]
        root.append(k)
    h = np.maximum(linear("policy.attn.embed", np.asarray(x, dtype=np.float64)), 0.0)
    b = 0
    while f"policy.attn.blocks.{b}.query.weight" in t:
        pre = f"policy.attn.blocks.{b}."
        a = _norm(h, f(pre + "norm1.gain"), f(pre + "norm1.bias"))
        q, k, v = linear(pre + "query", a), linear(pre + "key", a), linear(pre + "value", a)
        dh = q.shape[1] // heads
        rel = t.get(pre + "relation_bias")
        o = np.zeros_like(q)
        for i in range(n):
            keys = [j for j in range(n) if root[j] == root[i]]
            for hh in range(heads):
                cols = slice(hh * dh, (hh + 1) * dh)
                s = np.array([q[i, cols] @ k[j, cols] for j in keys]) / np.sqrt(dh)
                if rel is not None:
                    s += np.array([float(rel[hh, _relation(i, j, parents, depth)]) for j in keys])
                p = np.exp(s - s.max())
                p /= p.sum()
                o[i, cols] = p @ v[keys, cols]
        h = h + linear(pre + "out", o)
        c = _norm(h, f(pre + "norm2.gain"), f(pre + "norm2.bias"))
        h = h + linear(pre + "ff2", np.maximum(linear(pre + "ff1", c), 0.0))
        b += 1
    return _norm(h, f("policy.attn.norm.gain"), f("policy.attn.norm.bias"))


class ReferencePolicy:
    """A checkpoint's policy and observation normaliser.

    ``path``: a ``.safetensors`` checkpoint (a run folder's ``final.safetensors``).
    """

    def __init__(self, path: str):
        tensors, meta = read_safetensors(path)
        config = json.loads(meta["limbs"])["config"]
        # Checkpoints written before methods existed name only the network kind.
        self.method = config.get("method")
        if self.method is not None:
            self.kind = {"dgn-static": "dgn", "monolithic-dynamic": "monolithic",
                         "monolithic-fixed": "monolithic"}.get(self.method, self.method)
        else:
            self.kind = config["policy"]["kind"]
        self.message_dim = config["policy"]["message_dim"]
        self.heads = config["policy"].get("heads", 2)
        self.tensors = tensors
        self.main = _layers(tensors, "policy.main")
        self.up = _layers(tensors, "policy.up")
        self.log_std = tensors["policy.log_std"]
        self.obs_mean = tensors["obs_rms.mean"]
        self.obs_var = tensors["obs_rms.var"]

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """``(x - mean) / sqrt(var + 1e-8)`` clipped to ``OBS_CLIP``, in float32 with the
        Rust agent's rounding (mean and reciprocal std rounded to float32 first)."""
        inv = (1.0 / np.sqrt(self.obs_var + 1e-8)).astype(np.float32)
        return np.clip((obs - self.obs_mean.astype(np.float32)) * inv, -OBS_CLIP, OBS_CLIP)

    def outputs(self, obs: np.ndarray, parents: np.ndarray) -> np.ndarray:
        """Output rows ``(N, 6)`` (float64) of one arena: raw observations ``(N, 104)``,
        parents ``(N,)``. See :meth:`outputs_and_scale`."""
        return self.outputs_and_scale(obs, parents)[0]

    def outputs_and_scale(self, obs: np.ndarray, parents: np.ndarray):
        """Output rows ``(N, 6)`` and, per limb, the largest sum of absolute terms among
        the pre-activations its outputs were computed from (its own network's and, through its
        messages, those it received): the size float32 arithmetic rounds at, so that a
        float32 implementation agrees with this one to a small multiple of ``6e-8 * scale``.

        The observations are normalised in float32 exactly as the Rust agent does; the
        networks run in float64.
        """
        x = self.normalize(np.asarray(obs, dtype=np.float32))
        parents = [int(p) for p in parents]
        n, m = len(parents), self.message_dim
        out = np.zeros((n, OUT_DIM), dtype=np.float64)
        scale = np.zeros(n)
        if self.kind in ("attn", "attn-graph"):
            s = [0.0]
            tokens = _attention(self.tensors, x, parents, self.heads, s)
            y = _mlp(self.main, tokens, s)
            return y, np.full(n, s[0])
        if self.kind == "monolithic":
            s = [0.0]
            y = _mlp(self.main, x.reshape(1, -1), s).reshape(n, OUT_DIM)
            return y, np.full(n, s[0])
        zeros = np.zeros(m, dtype=np.float64)

        def run(layers, i, inp, extra=0.0):
            s = [extra]
            y = _mlp(layers, inp, s)
            scale[i] = max(scale[i], s[0])
            return y

        if self.kind == "dgn-nomsg":
            for i in range(n):
                out[i] = run(self.main, i, np.concatenate([x[i], zeros]))[:OUT_DIM]
            return out, scale
        depth = _depths(parents)
        leaves_first = sorted(range(n), key=lambda i: -depth[i])
        roots_first = leaves_first[::-1]
        if self.kind == "dgn":
            incoming = np.zeros((n, m))
            for i in leaves_first:
                y = run(self.main, i, np.concatenate([x[i], incoming[i]]))
                out[i] = y[:OUT_DIM]
                if parents[i] >= 0:
                    incoming[parents[i]] += y[OUT_DIM:]
                    scale[parents[i]] = max(scale[parents[i]], scale[i])
            return out, scale
        if self.kind == "dgn-topdown":
            down = np.zeros((n, m))
            for i in roots_first:
                p = parents[i]
                msg_in = zeros if p < 0 else down[p]
                y = run(self.main, i, np.concatenate([x[i], msg_in]), 0.0 if p < 0 else scale[p])
                out[i] = y[:OUT_DIM]
                down[i] = y[OUT_DIM:]
            return out, scale
        if self.kind == "dgn-both":
            up = np.zeros((n, m))
            for i in leaves_first:
                if parents[i] >= 0:
                    up[parents[i]] += run(self.up, i, np.concatenate([x[i], up[i]]))
                    scale[parents[i]] = max(scale[parents[i]], scale[i])
            down = np.zeros((n, m))
            for i in roots_first:
                p = parents[i]
                msg_in = zeros if p < 0 else down[p]
                y = run(self.main, i, np.concatenate([x[i], up[i], msg_in]), 0.0 if p < 0 else scale[p])
                out[i] = y[:OUT_DIM]
                down[i] = y[OUT_DIM:]
            return out, scale
        raise ValueError(f"unknown policy kind {self.kind!r}")

    def act(self, obs: np.ndarray, parents: np.ndarray) -> np.ndarray:
        """Deterministic actions ``(N, 5)`` as ``limbs.Model.act`` returns them: the torque
        means, and link / unlink as 1 where the logit is positive, else -1."""
        out = self.outputs(obs, parents)
        switch = np.where(out[:, 3:5] > 0.0, 1.0, -1.0)
        return np.concatenate([out[:, :3], switch], axis=1).astype(np.float32)
