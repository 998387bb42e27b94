"""``LimbsEnv``: one arena as a ``gymnasium.Env``."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _limbs
from ._actions import as_actions


def make_arena(scenario: str, overrides: Sequence[str], config_json: Optional[str]) -> "_limbs.Arena":
    """The native arena of ``scenario`` with ``overrides``, or of a resolved config given as
    JSON (``limbs.Model.test_config``'s output; ``scenario`` then only labels it)."""
    if config_json is not None:
        return _limbs.Arena.from_json(config_json, 0, scenario)
    return _limbs.Arena(scenario, list(overrides), 0)


def observation_space(num_limbs: int) -> spaces.Dict:
    """The observation space of an arena of ``num_limbs`` limbs.

    ``limbs``: ``(N, 104)`` float32, each limb's sensors in its own frame (see
    docs/environment.md); ``parents``: ``(N,)`` int64, the limb whose parent end holds this
    limb's child end, -1 for none (the assembly forest).
    """
    n = num_limbs
    return spaces.Dict(
        {
            "limbs": spaces.Box(-np.inf, np.inf, (n, _limbs.OBS_DIM), np.float32),
            "parents": spaces.Box(-1, n - 1, (n,), np.int64),
        }
    )


def action_space(num_limbs: int) -> spaces.Box:
    """``(N, 5)`` float32 in [-1, 1]: torque x, y, z (limb frame), link, unlink (on when > 0)."""
    return spaces.Box(-1.0, 1.0, (num_limbs, _limbs.ACTION_DIM), np.float32)


class LimbsEnv(gym.Env):
    """One arena of N limbs (``limbs_sim::Env``).

    ``reward`` is the step's mean limb reward, so an episode's return is the score the
    command line reports; ``info["rewards"]`` holds the per-limb rewards, ``info["unstable"]``
    whether the guard rails fired (which terminates the episode). Episodes are truncated by
    the scenario's own time limit (``truncated``); there is no failure state.

    ``reset(seed=S)`` starts the episode ``limbs record --seed S`` records; ``reset()``
    without a seed continues the arena's random stream (the first one starts from seed 0).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        scenario: str = "standup",
        overrides: Sequence[str] = (),
        render_mode: Optional[str] = None,
        config_json: Optional[str] = None,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"render_mode {render_mode!r} is not supported; expected None or 'rgb_array' "
                "(3D replays: `limbs record --html`)"
            )
        self._arena = make_arena(scenario, overrides, config_json)
        self.scenario = scenario
        self.num_limbs = self._arena.num_limbs
        self.observation_space = observation_space(self.num_limbs)
        self.action_space = action_space(self.num_limbs)
        self.render_mode = render_mode
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / self._arena.dt)}
        self._shape = (self.num_limbs, _limbs.ACTION_DIM)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        obs, parents = self._arena.reset(None if seed is None else int(seed))
        return {"limbs": obs, "parents": parents}, {"parents": parents}

    def step(self, action):
        a = as_actions(action, self._shape)
        obs, parents, rewards, reward, terminated, truncated, unstable = self._arena.step(a)
        info: dict[str, Any] = {"rewards": rewards, "unstable": unstable, "parents": parents}
        if terminated or truncated:
            info["episode_stats"] = self._arena.episode_stats()
        return {"limbs": obs, "parents": parents}, reward, terminated, truncated, info

    def render(self):
        """With ``render_mode="rgb_array"``: the arena as ``(360, 480, 3)`` uint8 RGB, drawn by
        the software renderer of ``limbs render`` (a camera following the limbs)."""
        if self.render_mode == "rgb_array":
            return self._arena.render(480, 360)
        return None

    def episode_stats(self) -> dict:
        """Totals of the current episode (score, normalized score, length, assembly sizes)."""
        return self._arena.episode_stats()

    @property
    def max_steps(self) -> int:
        """Steps before the arena truncates an episode."""
        return self._arena.max_steps

    @property
    def dt(self) -> float:
        """Control step, seconds."""
        return self._arena.dt

    def config_json(self) -> str:
        """The resolved arena config, as JSON."""
        return self._arena.config_json()

    def close(self):
        self._arena.close()
        super().close()
