"""The single environment against Gymnasium's own checker and conventions."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import limbs


@pytest.mark.parametrize("scenario", ["standup", "locomotion", "standup-fewer", "standup-more"])
def test_gymnasium_check_env_passes(scenario):
    # Made through the registry (so that the checker also tries the other render modes).
    env = gym.make(limbs.env_id(scenario), render_mode="rgb_array").unwrapped
    check_env(env)
    env.close()


def test_rgb_array_rendering():
    env = limbs.LimbsEnv("standup", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 5, "a picture, not a blank"
    env.step(np.ones((6, 5), np.float32))
    assert np.array_equal(env.render(), env.render()), "the same state, the same pixels"
    assert limbs.LimbsEnv("standup").render() is None
    with pytest.raises(ValueError, match="render_mode"):
        limbs.LimbsEnv("standup", render_mode="human")


def test_every_shipped_scenario_is_registered_and_makes():
    names = limbs.scenario_names()
    assert "standup" in names and "locomotion" in names
    for name in names:
        assert limbs.env_id(name) in gym.registry
    env = gym.make("limbs/Standup-v0")
    obs, info = env.reset(seed=3)
    assert obs["limbs"].shape == (6, limbs.OBS_DIM) and obs["limbs"].dtype == np.float32
    assert obs["parents"].shape == (6,) and obs["parents"].dtype == np.int64
    assert env.action_space.shape == (6, 5)
    env.close()


def test_the_same_seed_gives_the_same_episode_and_no_seed_continues():
    env = limbs.LimbsEnv("standup")
    rng = np.random.default_rng(0)
    acts = [rng.uniform(-1, 1, (6, 5)).astype(np.float32) for _ in range(30)]

    def run(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs["limbs"].copy()]
        for a in acts:
            obs, r, term, trunc, info = env.step(a)
            out.append(obs["limbs"].copy())
        return np.stack(out)

    a, b = run(11), run(11)
    assert np.array_equal(a, b)
    c = run(12)
    assert not np.array_equal(a, c)
    first, _ = env.reset(seed=5)
    second, _ = env.reset()
    assert not np.array_equal(first["limbs"], second["limbs"]), "reset() continues the stream"


def test_rewards_terminated_truncated_and_info():
    env = limbs.LimbsEnv("standup", overrides=["episode.max_steps=7"])
    env.reset(seed=1)
    zero = np.zeros((6, 5), np.float32)
    total = 0.0
    for k in range(7):
        obs, r, term, trunc, info = env.step(zero)
        assert isinstance(r, float)
        assert info["rewards"].shape == (6,)
        assert r == pytest.approx(float(np.mean(info["rewards"].astype(np.float64))), rel=1e-12)
        assert info["unstable"] is False and term is False
        total += r
        assert trunc == (k == 6)
    assert info["episode_stats"]["length"] == 7
    assert info["episode_stats"]["score"] == total, "the return is the CLI's score, bit for bit"
    with pytest.raises(RuntimeError, match="reset"):
        env.step(zero)


def test_a_scenario_file_and_overrides(root, tmp_path):
    text = (root / "scenarios" / "standup.toml").read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text)
    env = limbs.LimbsEnv(str(path), overrides=["episode.num_limbs=4"])
    obs, _ = env.reset(seed=0)
    assert obs["limbs"].shape == (4, limbs.OBS_DIM) and env.action_space.shape == (4, 5)
    same = limbs.LimbsEnv("standup", overrides=["episode.num_limbs=4"])
    assert np.array_equal(same.reset(seed=0)[0]["limbs"], obs["limbs"])
