"""Trained models from Python: a run folder, a checkpoint or a shipped model by name, acting
through the Rust agent, evaluated and recorded as ``limbs eval`` and ``limbs record`` do."""

from __future__ import annotations

from typing import Optional, Sequence

from . import _limbs
from .env import LimbsEnv
from .shipped import model_path


def load_model(path: str, deterministic: bool = True, seed: int = 0) -> "_limbs.Model":
    """Loads a run folder (its ``final.safetensors``, else its latest checkpoint), a
    checkpoint file, or a shipped model by name (``"standup/dgn/seed0"``; ``limbs.models()``
    lists them, from any directory) as a :class:`limbs.Model`, acting through the Rust agent
    as ``limbs eval`` does: ``model.act(obs["limbs"], obs["parents"])`` gives ``(N, 5)``
    actions (or ``(E, N, 5)`` for a batch). ``deterministic`` acts on the distribution's
    mode (the suite's setting); else it samples from a stream started by ``seed``.
    ``model.evaluate(...)`` and ``model.record(...)`` run ``limbs eval`` and ``limbs record``
    on it.
    A batch acts as each arena alone, bit for bit where ``limbs._limbs.matmul_kernel()`` is
    ``"avx512"`` or ``"avx2"``; with the ``"gemm"`` kernel (CPUs without AVX2) the batch's
    float32 sums are blocked by its row count and may differ in the last bits.
    """
    return _limbs.Model(str(model_path(str(path))), deterministic, seed)


def make_test_env(
    model: "_limbs.Model", scenario: Optional[str] = None, overrides: Sequence[str] = ()
) -> LimbsEnv:
    """The ``LimbsEnv`` a model is tested on for ``scenario`` (default: the one it was
    trained on), with its body and training overrides first, then its evaluations' overrides
    (``model.eval_overrides``: e.g. the shipped stand-up models start apart at test, not from
    their training curriculum), then ``overrides``, as ``limbs eval --model M --scenario S
    --set ...`` builds it."""
    name = scenario or model.training_scenario
    return LimbsEnv(scenario=name, config_json=model.test_config(name, list(overrides)))
