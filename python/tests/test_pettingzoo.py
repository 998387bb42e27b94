"""The PettingZoo parallel environment against PettingZoo's own tests."""

import numpy as np
import pytest

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

from limbs.parallel import LimbsParallelEnv, parallel_env  # noqa: E402


@pytest.mark.parametrize("scenario", ["standup", "locomotion"])
def test_parallel_api_test_passes(scenario):
    parallel_api_test(LimbsParallelEnv(scenario, overrides=["episode.max_steps=60"]), num_cycles=100)


def test_parallel_seed_test_passes():
    parallel_seed_test(lambda: parallel_env(scenario="standup", overrides=["episode.max_steps=50"]))


def test_agents_rewards_state_and_graph():
    env = LimbsParallelEnv("standup", overrides=["episode.max_steps=3"])
    obs, infos = env.reset(seed=2)
    assert env.agents == [f"limb_{i}" for i in range(6)]
    assert obs["limb_0"].shape == (104,)
    assert infos["limb_3"]["parents"].shape == (6,)
    s = env.state()
    assert s.shape == env.state_space.shape and s.dtype == np.float32
    for k in range(3):
        acts = {a: env.action_space(a).sample() for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
    assert all(trunc.values()) and env.agents == []
    assert set(rew) == {f"limb_{i}" for i in range(6)}
    with pytest.raises(RuntimeError, match="reset"):
        env.step(acts)
    env.reset()
    with pytest.raises(ValueError, match="missing"):
        env.step({"limb_0": np.zeros(5, np.float32)})
