"""``LimbsVectorEnv``: a batch of arenas as a ``gymnasium.vector.VectorEnv``.

The arenas step together in Rust (``limbs_sim::VecEnv``) on ``threads`` threads with the
GIL released. Auto-reset is Gymnasium's ``NEXT_STEP`` mode by default: the step that ends an
episode returns its final observation, and the next step resets that arena instead of
stepping it (its actions are ignored, its reward is 0 and both flags are false).
``autoreset_mode="same_step"`` resets inside the ending step instead (the trainer's
convention), with the final observations in ``infos["final_obs"]``.

Seeding: ``reset(seed=S)`` starts arena ``k`` from ``limbs.env_seed(S, k)``, the stream a
training run seeded with ``S`` gives its arena ``k`` and that a single ``LimbsEnv`` reset
with that seed reproduces; a list of seeds seeds each arena with its own value as given.
"""

from __future__ import annotations

from typing import Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

from . import _limbs
from ._actions import as_actions
from .env import action_space, observation_space

try:  # Gymnasium >= 1.1
    from gymnasium.vector import AutoresetMode

    _MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}
except ImportError:  # Gymnasium 1.0 declares the mode as a string
    _MODES = {"next_step": "next_step", "same_step": "same_step"}


def _mode_name(mode) -> str:
    for name, value in _MODES.items():
        if mode == value or mode == name:
            return name
    raise ValueError(f"autoreset_mode is {mode!r}; expected one of {sorted(_MODES)}")


class LimbsVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` arenas of one scenario, stepped as one batch.

    Observations are ``{"limbs": (E, N, 104) float32, "parents": (E, N) int64}``, actions
    ``(E, N, 5)``, rewards ``(E,)`` (each arena's mean limb reward), with the per-limb
    rewards ``(E, N)`` in ``infos["rewards"]`` and the guard-rail flag in
    ``infos["unstable"]``.

    With ``threads > 1``, all but one of the stepping threads spin for up to ``linger``
    seconds after each step, waiting for the next one, instead of going to sleep while
    Python draws the next actions (waking them costs more than the gap on a virtual
    machine; BENCHMARKS.md, "Python"). ``linger=0`` turns it off; results never depend on it.
    """

    def __init__(
        self,
        num_envs: int = 16,
        scenario: str = "standup",
        overrides: Sequence[str] = (),
        threads: int = 1,
        autoreset_mode="next_step",
        render_mode: Optional[str] = None,
        linger: float = 0.002,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported")
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs is {num_envs!r}; expected an integer >= 1")
        mode = _mode_name(autoreset_mode)
        if not 0.0 <= float(linger) <= 1.0:
            raise ValueError(f"linger is {linger!r}; expected seconds in [0, 1]")
        self._batch = _limbs.Batch(
            scenario, int(num_envs), list(overrides), 0, int(threads), mode,
            int(round(float(linger) * 1e6)),
        )
        self.metadata = {"autoreset_mode": _MODES[mode], "render_modes": []}
        self.render_mode = None
        self.scenario = scenario
        self.num_envs = int(num_envs)
        self.num_limbs = self._batch.num_limbs
        self.single_observation_space = observation_space(self.num_limbs)
        self.single_action_space = action_space(self.num_limbs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._shape = (self.num_envs, self.num_limbs, _limbs.ACTION_DIM)
        self._same_step = mode == "same_step"
        # The infos' "every arena has it" mask, shared by every step: read-only.
        self._every_arena = np.ones(self.num_envs, dtype=bool)
        self._every_arena.flags.writeable = False

    def reset(
        self,
        *,
        seed: Union[int, Sequence[Optional[int]], None] = None,
        options: Optional[dict] = None,
    ):
        mask = None if options is None else options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(
                    f"options['reset_mask'] has dtype {mask.dtype} and shape {mask.shape}; "
                    f"expected bool of shape ({self.num_envs},)"
                )
        if seed is None or isinstance(seed, (int, np.integer)):
            super().reset(seed=None if seed is None else int(seed))
            obs, parents = self._batch.reset(None if seed is None else int(seed), mask)
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"seed is a list of {len(seeds)}; expected one seed (or None) per "
                    f"arena: {self.num_envs}"
                )
            for k, s in enumerate(seeds):
                if mask is not None and not mask[k]:
                    continue
                one = np.zeros(self.num_envs, dtype=bool)
                one[k] = True
                if s is None:
                    obs, parents = self._batch.reset(None, one)
                else:
                    obs, parents = self._batch.reset_exact(k, int(s))
            obs, parents = self._batch.observation()
        return {"limbs": obs, "parents": parents}, {}

    def step(self, actions):
        a = actions
        if not (type(a) is np.ndarray and a.dtype == np.float32 and a.shape == self._shape
                and a.flags.c_contiguous):
            a = as_actions(a, self._shape, "actions")
        # (An array already in shape skips the Python checks: the native step checks its
        # values and names the arena, limb and column of a non-finite one.)
        obs, parents, rewards, reward, terminated, truncated, unstable = self._batch.step(a)
        infos = {
            "rewards": rewards,
            "_rewards": self._every_arena,
            "unstable": unstable,
            "_unstable": self._every_arena,
        }
        if self._same_step and (terminated.any() or truncated.any()):
            ended = terminated | truncated
            fin_obs, fin_parents = self._batch.final_observation()
            final = np.empty(self.num_envs, dtype=object)
            for k in np.flatnonzero(ended):
                final[k] = {"limbs": fin_obs[k], "parents": fin_parents[k]}
            infos["final_obs"] = final
            infos["_final_obs"] = ended
        return {"limbs": obs, "parents": parents}, reward, terminated, truncated, infos

    def finished_episodes(self) -> list:
        """Episodes finished since the last call: dicts of ``env``, ``score``,
        ``normalized_score``, ``length``, assembly sizes and ``unstable``."""
        return self._batch.finished_episodes()

    @property
    def threads(self) -> int:
        """Threads the arenas step on."""
        return self._batch.threads

    def close_extras(self, **kwargs):
        self._batch.close()
