"""PyTorch reference of limbs' DGN and its full PPO update, for BENCHMARKS.md's ratios.

The same network as limbs' `dgn` (one shared MLP, obs_dim + message_dim -> hidden x
(layers - 1) -> 6 + message_dim, ReLU between layers, bottom-up messages summed into the
parent, level by level across every tree of the batch), the same loss (clipped surrogate,
clipped value loss, entropy bonus; per-limb advantages), RMSProp (alpha, eps, momentum 0)
with each parameter tensor's gradient norm clipped on its own, and the same data: the
rollout `limbs bench --learning --dump-rollout DIR` wrote, with its assembly trees.

    python bench/pytorch/dgn_update.py DIR [--threads 1 2] [--repeats 3]

Needs numpy and torch; never a dependency of the build or the tests.
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

HALF_LN_2PI = 0.5 * math.log(2 * math.pi)


def load(d: Path):
    meta = json.loads((d / "meta.json").read_text())
    f = lambda n: np.fromfile(d / n, dtype="<f4")
    data = {
        k: f(k + ".f32")
        for k in ["obs", "torque", "link", "unlink", "log_prob", "value", "advantages", "returns"]
    }
    data["parents"] = np.fromfile(d / "parents.i32", dtype="<i4")
    data["obs"] = data["obs"].reshape(-1, meta["obs_dim"])
    data["torque"] = data["torque"].reshape(-1, 3)
    return meta, data


class Dgn(nn.Module):
    def __init__(self, obs_dim, hidden, layers, m):
        super().__init__()
        dims = [obs_dim + m] + [hidden] * (layers - 1) + [6 + m]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.log_std = nn.Parameter(torch.full((3,), -0.5))
        self.m = m

    def mlp(self, x):
        for k, l in enumerate(self.layers):
            x = l(x)
            if k < len(self.layers) - 1:
                x = torch.relu(x)
        return x

    def forward(self, obs, plan):
        levels, parent_pos, inverse = plan
        outs = [None] * len(levels)
        incoming = None
        for d in reversed(range(len(levels))):
            x = obs[levels[d]]
            msg = incoming if incoming is not None else x.new_zeros(len(levels[d]), self.m)
            y = self.mlp(torch.cat([x, msg], 1))
            if d > 0:
                incoming = x.new_zeros(len(levels[d - 1]), self.m).index_add_(
                    0, parent_pos[d], y[:, 6:]
                )
            outs[d] = y[:, :6]
        return torch.cat(outs)[inverse]


def level_plan(parents: np.ndarray):
    """Rows by depth (roots first), each row's parent position in the level above, and the
    permutation back to row order: limbs_policy::LevelPlan, in numpy."""
    n = len(parents)
    depth = np.zeros(n, dtype=np.int64)
    has = parents >= 0
    for _ in range(n):
        new = np.where(has, depth[np.maximum(parents, 0)] + 1, 0)
        if np.array_equal(new, depth):
            break
        depth = new
    levels, pos = [], np.zeros(n, dtype=np.int64)
    for d in range(depth.max() + 1 if n else 0):
        rows = np.nonzero(depth == d)[0]
        pos[rows] = np.arange(len(rows))
        levels.append(rows)
    parent_pos = [None] + [torch.from_numpy(pos[parents[l]]) for l in levels[1:]]
    order = np.concatenate(levels)
    inverse = np.empty(n, dtype=np.int64)
    inverse[order] = np.arange(n)
    return [torch.from_numpy(l) for l in levels], parent_pos, torch.from_numpy(inverse)


def ppo_loss(out, log_std, mb, meta):
    mean, link_l, unlink_l, v = out[:, :3], out[:, 3:4], out[:, 4:5], out[:, 5:6]
    z = (mb["torque"] - mean) / log_std.exp()
    bern = lambda l, a: a * l - nn.functional.softplus(l)
    lp = (-0.5 * z**2 - log_std - HALF_LN_2PI).sum(1, keepdim=True)
    lp = lp + bern(link_l, mb["link"]) + bern(unlink_l, mb["unlink"])
    ratio = (lp - mb["log_prob"]).exp()
    a = mb["advantages"]
    c = meta["clip"]
    policy = -torch.min(ratio * a, ratio.clamp(1 - c, 1 + c) * a).mean()
    old, ret = mb["value"], mb["returns"]
    v_clip = old + (v - old).clamp(-c, c)
    value = 0.5 * torch.max((v - ret) ** 2, (v_clip - ret) ** 2).mean()
    ent_b = lambda l: nn.functional.softplus(l) - torch.sigmoid(l) * l
    ent = (log_std + 0.5 + HALF_LN_2PI).sum() + (ent_b(link_l) + ent_b(unlink_l)).mean()
    return policy + meta["vf_coef"] * value - meta["ent_coef"] * ent


def full_update(net, opt, meta, data, rng):
    n, obs_dim = meta["limbs"], meta["obs_dim"]
    steps = meta["steps"] * meta["envs"]
    adv = data["advantages"]
    if meta["normalize_advantages"]:
        adv = ((adv - adv.mean()) / (adv.std() + 1e-8)).astype(np.float32)
    mb_steps = max(steps // meta["minibatches"], 1)
    for _ in range(meta["epochs"]):
        order = rng.permutation(steps)
        for k in range(0, steps, mb_steps):
            chunk = order[k : k + mb_steps]
            rows = (chunk[:, None] * n + np.arange(n)).reshape(-1)
            par = data["parents"][rows].reshape(-1, n)
            base = (np.arange(len(chunk)) * n)[:, None]
            par = np.where(par >= 0, par + base, -1).reshape(-1)
            plan = level_plan(par)
            col = lambda key, v=None: torch.from_numpy((data[key] if v is None else v)[rows]).reshape(-1, 1)
            mb = {
                "torque": torch.from_numpy(data["torque"][rows]),
                "link": col("link"),
                "unlink": col("unlink"),
                "log_prob": col("log_prob"),
                "value": col("value"),
                "advantages": col(None, adv),
                "returns": col("returns"),
            }
            out = net(torch.from_numpy(data["obs"][rows]), plan)
            loss = ppo_loss(out, net.log_std, mb, meta)
            opt.zero_grad(set_to_none=False)
            loss.backward()
            for p in net.parameters():
                nn.utils.clip_grad_norm_([p], meta["max_grad_norm"])
            opt.step()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    meta, data = load(args.dir)
    torch.manual_seed(0)
    print(f"PyTorch {torch.__version__}, rollout of {meta['steps'] * meta['envs']} env steps x {meta['limbs']} limbs")
    print()
    print("| measurement | threads | ms (best) | ms (median) |")
    print("|---|---|---|---|")
    for t in args.threads:
        torch.set_num_threads(t)
        net = Dgn(meta["obs_dim"], meta["hidden"], meta["layers"], meta["message_dim"])
        # Inference of 16 arenas x 6 limbs (the first step's rows), graph built included.
        rows = np.arange(meta["envs"] * meta["limbs"])
        obs = torch.from_numpy(data["obs"][rows])
        par = data["parents"][rows].reshape(-1, meta["limbs"])
        base = (np.arange(meta["envs"]) * meta["limbs"])[:, None]
        par = np.where(par >= 0, par + base, -1).reshape(-1)
        times = []
        with torch.no_grad():
            for _ in range(args.repeats * 20):
                t0 = time.perf_counter()
                net(obs, level_plan(par)).numpy()
                times.append((time.perf_counter() - t0) * 1e3)
        times.sort()
        print(f"| DGN inference, {meta['envs']} arenas x {meta['limbs']} limbs | {t} | {times[0]:.3f} | {times[len(times) // 2]:.3f} |")
        times = []
        for r in range(args.repeats):
            net = Dgn(meta["obs_dim"], meta["hidden"], meta["layers"], meta["message_dim"])
            opt = torch.optim.RMSprop(
                net.parameters(), lr=meta["lr"], alpha=meta["rmsprop_alpha"], eps=meta["rmsprop_eps"]
            )
            t0 = time.perf_counter()
            full_update(net, opt, meta, data, np.random.default_rng(r))
            times.append((time.perf_counter() - t0) * 1e3)
        times.sort()
        print(f"| full PPO update ({meta['epochs']} epochs x {meta['minibatches']} minibatches) | {t} | {times[0]:.1f} | {times[len(times) // 2]:.1f} |")


if __name__ == "__main__":
    main()
