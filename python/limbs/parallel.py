"""``LimbsParallelEnv``: one arena as a PettingZoo ``ParallelEnv``, one agent per limb.

Needs the optional ``pettingzoo`` extra (``pip install ./python[pettingzoo]``).
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _limbs
from ._actions import as_actions
from .env import make_arena


class LimbsParallelEnv(ParallelEnv):
    """Agents ``limb_0`` ... ``limb_{N-1}``, acting simultaneously.

    Each agent observes its own ``(104,)`` float32 sensor row and acts with ``(5,)``
    float32 (torque x, y, z in [-1, 1], link, unlink) and receives its own limb reward. The
    assembly graph is in every agent's ``infos`` (``parent``: its parent limb's agent name or
    ``None``; ``parents``: the whole ``(N,)`` array) and in ``state()``: every limb's
    observation, then the parents, as one float32 vector. An episode ends for all agents
    at once (the arena's time limit, or the guard rails); ``agents`` is then empty.
    """

    metadata = {"name": "limbs_v0", "render_modes": []}

    def __init__(
        self,
        scenario: str = "standup",
        overrides: Sequence[str] = (),
        render_mode: Optional[str] = None,
        config_json: Optional[str] = None,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported")
        self._arena = make_arena(scenario, overrides, config_json)
        self.render_mode = None
        n = self._arena.num_limbs
        self.num_limbs = n
        self.possible_agents = [f"limb_{i}" for i in range(n)]
        self.agents = []
        self._obs_space = spaces.Box(-np.inf, np.inf, (_limbs.OBS_DIM,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (_limbs.ACTION_DIM,), np.float32)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        self.state_space = spaces.Box(
            -np.inf, np.inf, (n * _limbs.OBS_DIM + n,), np.float32
        )
        self._obs = np.zeros((n, _limbs.OBS_DIM), np.float32)
        self._parents = np.full(n, -1, np.int64)

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return self._act_space

    def _infos(self):
        infos = {}
        for i, a in enumerate(self.possible_agents):
            p = int(self._parents[i])
            info = {"parent": None if p < 0 else self.possible_agents[p], "parents": self._parents}
            infos[a] = info
        return infos

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        self._obs, self._parents = self._arena.reset(None if seed is None else int(seed))
        self.agents = self.possible_agents[:]
        obs = {a: self._obs[i] for i, a in enumerate(self.agents)}
        return obs, self._infos()

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step after the episode ended: call reset() first")
        missing = [a for a in self.agents if a not in actions]
        unknown = [a for a in actions if a not in self.possible_agents]
        if missing or unknown:
            raise ValueError(
                f"actions must name every live agent once: missing {missing}, unknown {unknown}"
            )
        rows = np.stack(
            [as_actions(actions[a], (_limbs.ACTION_DIM,), f"action of {a}") for a in self.agents]
        )
        self._obs, self._parents, rewards, _, terminated, truncated, unstable = self._arena.step(
            rows
        )
        agents = self.agents
        obs = {a: self._obs[i] for i, a in enumerate(agents)}
        rew = {a: float(rewards[i]) for i, a in enumerate(agents)}
        term = {a: bool(terminated) for a in agents}
        trunc = {a: bool(truncated) for a in agents}
        infos = self._infos()
        for a in agents:
            infos[a]["unstable"] = bool(unstable)
        if terminated or truncated:
            self.agents = []
        return obs, rew, term, trunc, infos

    def state(self) -> np.ndarray:
        return np.concatenate([self._obs.ravel(), self._parents.astype(np.float32)])

    def close(self):
        self._arena.close()


def parallel_env(**kwargs) -> LimbsParallelEnv:
    """PettingZoo's constructor convention: ``limbs.parallel.parallel_env(scenario=...)``."""
    return LimbsParallelEnv(**kwargs)
