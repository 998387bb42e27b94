"""Bad input is a Python exception naming the problem, never a crash."""

import numpy as np
import pytest

import limbs


@pytest.fixture
def env():
    e = limbs.LimbsEnv("standup")
    e.reset(seed=0)
    yield e
    e.close()


def test_wrong_action_shape(env):
    with pytest.raises(ValueError, match=r"shape \(6, 4\); expected \(6, 5\)"):
        env.step(np.zeros((6, 4), np.float32))


def test_wrong_action_dtype(env):
    with pytest.raises(TypeError, match="dtype int64"):
        env.step(np.zeros((6, 5), np.int64))
    with pytest.raises(TypeError, match="dtype"):
        env.step(np.array([["a"] * 5] * 6))


def test_nan_action_names_the_place(env):
    a = np.zeros((6, 5), np.float32)
    a[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"nan at index \(2, 1\)"):
        env.step(a)
    # The native layer checks too, naming limb and column.
    with pytest.raises(ValueError, match="limb 2, torque y"):
        env._arena.step(a)


def test_float64_actions_are_accepted(env):
    env.step(np.zeros((6, 5), np.float64))


def test_stepping_a_closed_env(env):
    env.close()
    with pytest.raises(limbs.ClosedError, match="closed"):
        env.step(np.zeros((6, 5), np.float32))
    with pytest.raises(limbs.ClosedError):
        env.reset()
    env.close()  # closing twice is fine


def test_unknown_scenario_and_bad_override():
    with pytest.raises(ValueError, match="unknown scenario.*standup"):
        limbs.LimbsEnv("no-such-scenario")
    with pytest.raises(ValueError, match="limb.radius"):
        limbs.LimbsEnv("standup", overrides=["limb.radius=-1"])
    with pytest.raises(OSError):
        limbs.LimbsEnv("missing-file.toml")


def test_vector_env_bad_input():
    v = limbs.LimbsVectorEnv(num_envs=2)
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected \(2, 6, 5\)"):
        v.step(np.zeros((3, 6, 5), np.float32))
    a = np.zeros((2, 6, 5), np.float32)
    a[1, 4, 3] = np.inf
    with pytest.raises(ValueError, match="inf"):
        v.step(a)
    with pytest.raises(ValueError, match="arena 1, limb 4, link"):
        v._batch.step(a)
    with pytest.raises(ValueError, match="threads"):
        limbs.LimbsVectorEnv(num_envs=2, threads=0)
    with pytest.raises(ValueError, match="threads.*1..=256"):
        limbs.LimbsVectorEnv(num_envs=2, threads=2000)
    with pytest.raises(ValueError, match="num_envs.*1..=10000"):
        limbs.LimbsVectorEnv(num_envs=10**9)
    with pytest.raises(ValueError, match="linger"):
        limbs.LimbsVectorEnv(num_envs=2, threads=2, linger=-1.0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        limbs.LimbsVectorEnv(num_envs=2, autoreset_mode="sometimes")
    v.close()
    with pytest.raises(limbs.ClosedError):
        v.step(np.zeros((2, 6, 5), np.float32))


def test_model_bad_input(root):
    with pytest.raises(OSError):
        limbs.load_model(str(root / "no-such-run"))
    m = limbs.load_model(str(root / "models/standup/dgn/seed0"))
    with pytest.raises(ValueError, match="obs has shape"):
        m.act(np.zeros((6, 3), np.float32), np.full(6, -1))
    with pytest.raises(ValueError, match="parents has shape"):
        m.act(np.zeros((6, limbs.OBS_DIM), np.float32), np.full(5, -1))
    with pytest.raises(ValueError, match="cycle"):
        m.act(np.zeros((3, limbs.OBS_DIM), np.float32), np.array([1, 0, -1]))
    with pytest.raises(ValueError, match="limb index"):
        m.act(np.zeros((3, limbs.OBS_DIM), np.float32), np.array([7, -1, -1]))
