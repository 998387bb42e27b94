"""limbs: self-assembling limbs in a physics arena, from Python.

A Rust core (``limbs._limbs``) with the environments researchers' tools expect:

- :class:`LimbsEnv` — one arena as a ``gymnasium.Env``; registered as ``limbs/<Scenario>-v0``
  for every shipped scenario (``gymnasium.make("limbs/Standup-v0")``).
- :class:`LimbsVectorEnv` — a threaded batch of arenas as a ``gymnasium.vector.VectorEnv``
  (``gymnasium.make_vec("limbs/Standup-v0", num_envs=16, vectorization_mode="vector_entry_point")``).
- ``limbs.parallel.LimbsParallelEnv`` — a PettingZoo ``ParallelEnv``, one agent per limb
  (needs the ``pettingzoo`` extra).
- :func:`load_model` — a trained run folder or a shipped model by name (:func:`models`)
  acting through the Rust agent; ``model.evaluate(...)`` and ``model.record(...)`` as
  ``limbs eval`` and ``limbs record``; ``limbs.reference.ReferencePolicy`` — the same
  network in NumPy.
- :func:`train` and :class:`Training` — the Rust trainer (``limbs train``'s code), its updates
  streamed to a callback or an iterator.
- :class:`Recording` — a recorded episode: the 3D replay page inline in Jupyter, renders.
- The ``limbs`` command itself (every subcommand of the Rust command line) is installed with
  the package; ``python -m limbs`` runs it too.
"""

from __future__ import annotations

import gymnasium as _gym

from ._limbs import ACTION_DIM, OBS_DIM, Arena, Batch, ClosedError, Model, __version__, env_seed, scenario_config, scenario_names
from .env import LimbsEnv
from .model import load_model, make_test_env
from .recording import Recording
from .shipped import configs, models
from .training import Training, train
from .vector import LimbsVectorEnv

__all__ = [
    "ACTION_DIM",
    "OBS_DIM",
    "Arena",
    "Batch",
    "ClosedError",
    "LimbsEnv",
    "LimbsVectorEnv",
    "Model",
    "Recording",
    "Training",
    "configs",
    "env_seed",
    "env_id",
    "load_model",
    "make_test_env",
    "models",
    "scenario_config",
    "scenario_names",
    "train",
]


def env_id(scenario: str) -> str:
    """The registered Gymnasium id of a shipped scenario: ``standup-wind`` -> ``limbs/StandupWind-v0``."""
    return "limbs/" + "".join(p.capitalize() for p in scenario.replace("_", "-").split("-")) + "-v0"


def _register() -> None:
    for name in scenario_names():
        id_ = env_id(name)
        if id_ in _gym.registry:
            continue
        _gym.register(
            id=id_,
            entry_point="limbs.env:LimbsEnv",
            vector_entry_point="limbs.vector:LimbsVectorEnv",
            kwargs={"scenario": name},
            # The arena truncates its own episodes (the scenario's `episode.max_steps`).
            max_episode_steps=None,
            disable_env_checker=False,
        )


_register()
