"""The vector environment: Gymnasium's vector conventions, auto-reset, seeding parity."""

import gymnasium as gym
import numpy as np
import pytest

import limbs


def random_actions(rng, shape):
    return rng.uniform(-1, 1, shape).astype(np.float32)


def test_spaces_metadata_and_make_vec():
    v = gym.make_vec("limbs/Standup-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert v.num_envs == 3
    assert v.single_action_space.shape == (6, 5)
    assert v.action_space.shape == (3, 6, 5)
    assert v.observation_space["limbs"].shape == (3, 6, limbs.OBS_DIM)
    mode = v.metadata["autoreset_mode"]
    assert getattr(mode, "value", mode) in ("NextStep", "next_step")
    obs, info = v.reset(seed=0)
    assert v.observation_space.contains(obs)
    obs, r, term, trunc, info = v.step(v.action_space.sample())
    assert v.observation_space.contains(obs)
    assert r.shape == (3,) and r.dtype == np.float64
    assert term.dtype == np.bool_ and trunc.shape == (3,)
    assert info["rewards"].shape == (3, 6) and info["_rewards"].all()
    v.close()


def test_gymnasium_vector_wrappers_accept_it():
    v = limbs.LimbsVectorEnv(num_envs=2, overrides=["episode.max_steps=4"])
    w = gym.wrappers.vector.RecordEpisodeStatistics(v)
    w.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(9):
        obs, r, term, trunc, info = w.step(random_actions(rng, (2, 6, 5)))
    assert "episode" in info
    w.close()


def test_next_step_autoreset():
    v = limbs.LimbsVectorEnv(num_envs=2, overrides=["episode.max_steps=3"])
    single = limbs.LimbsEnv("standup", overrides=["episode.max_steps=3"])
    obs, _ = v.reset(seed=4)
    rng = np.random.default_rng(1)
    acts = [random_actions(rng, (2, 6, 5)) for _ in range(3)]
    for a in acts:
        obs, r, term, trunc, info = v.step(a)
    assert trunc.all() and not term.any()
    final = obs["limbs"].copy()
    fin_obs, _ = v._batch.final_observation()
    assert np.array_equal(final, fin_obs), "the ending step returns the final observation"
    obs, r, term, trunc, info = v.step(random_actions(rng, (2, 6, 5)))
    assert not trunc.any() and not term.any() and (r == 0).all()
    assert not np.array_equal(obs["limbs"], final)
    # The arena that reset continues its stream exactly as a single arena would.
    single.reset(seed=limbs.env_seed(4, 1))
    for a in acts:
        single.step(a[1])
    nxt, _ = single.reset()
    assert np.array_equal(nxt["limbs"], obs["limbs"][1])


def test_same_step_autoreset_reports_final_obs():
    v = limbs.LimbsVectorEnv(num_envs=2, overrides=["episode.max_steps=2"], autoreset_mode="same_step")
    v.reset(seed=0)
    z = np.zeros((2, 6, 5), np.float32)
    v.step(z)
    obs, r, term, trunc, info = v.step(z)
    assert trunc.all() and info["_final_obs"].all()
    assert info["final_obs"][0]["limbs"].shape == (6, limbs.OBS_DIM)
    assert not np.array_equal(info["final_obs"][0]["limbs"], obs["limbs"][0])


def test_reset_mask_and_seed_lists():
    v = limbs.LimbsVectorEnv(num_envs=3)
    a, _ = v.reset(seed=7)
    z = np.zeros((3, 6, 5), np.float32)
    for _ in range(5):
        moved, *_ = v.step(z)
    b, _ = v.reset(seed=7, options={"reset_mask": np.array([True, False, True])})
    assert np.array_equal(b["limbs"][0], a["limbs"][0])
    assert np.array_equal(b["limbs"][2], a["limbs"][2])
    assert np.array_equal(b["limbs"][1], moved["limbs"][1])
    c, _ = v.reset(seed=[5, None, 9])
    single = limbs.LimbsEnv("standup")
    s5, _ = single.reset(seed=5)
    s9, _ = single.reset(seed=9)
    assert np.array_equal(c["limbs"][0], s5["limbs"])
    assert np.array_equal(c["limbs"][2], s9["limbs"])
    with pytest.raises(ValueError, match="one seed"):
        v.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": np.array([1, 0, 1])})


@pytest.mark.parametrize("threads,linger", [(1, 0.002), (2, 0.002), (2, 0.0)])
def test_slot_k_equals_a_single_arena_seeded_as_the_trainer_seeds_it(threads, linger):
    seed, e, steps = 123, 4, 40
    v = limbs.LimbsVectorEnv(num_envs=e, threads=threads, linger=linger)
    obs, _ = v.reset(seed=seed)
    rng = np.random.default_rng(9)
    acts = [random_actions(rng, (e, 6, 5)) for _ in range(steps)]
    batch = [obs["limbs"].copy()]
    rewards = []
    for a in acts:
        obs, r, term, trunc, info = v.step(a)
        batch.append(obs["limbs"].copy())
        rewards.append(info["rewards"].copy())
    for k in range(e):
        single = limbs.LimbsEnv("standup")
        o, _ = single.reset(seed=limbs.env_seed(seed, k))
        assert np.array_equal(o["limbs"], batch[0][k])
        for t, a in enumerate(acts):
            o, r, term, trunc, info = single.step(a[k])
            assert np.array_equal(o["limbs"], batch[t + 1][k]), f"slot {k}, step {t}"
            assert np.array_equal(info["rewards"], rewards[t][k])


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_matches_gymnasiums_own_sync_vector_env_over_single_arenas(mode):
    """Gymnasium's reference vector env (SyncVectorEnv over LimbsEnv) and ours, stepped with
    the same actions through several autoresets, give the same observations, rewards and
    flags: our batch follows Gymnasium's autoreset semantics exactly."""
    from gymnasium.utils.env_checker import data_equivalence
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    over = ["episode.max_steps=4"]
    e, seed = 3, 21
    ours = limbs.LimbsVectorEnv(num_envs=e, overrides=over, threads=2, autoreset_mode=mode)
    ref = SyncVectorEnv([lambda: limbs.LimbsEnv("standup", overrides=over)] * e,
                        autoreset_mode=AutoresetMode.NEXT_STEP if mode == "next_step" else AutoresetMode.SAME_STEP)
    assert ours.single_observation_space == ref.single_observation_space
    assert ours.single_action_space == ref.single_action_space
    a, _ = ours.reset(seed=seed)
    b, _ = ref.reset(seed=[limbs.env_seed(seed, k) for k in range(e)])
    assert data_equivalence(a, b)
    rng = np.random.default_rng(5)
    for t in range(13):
        act = random_actions(rng, (e, 6, 5))
        oa, ra, ta, tra, ia = ours.step(act)
        ob, rb, tb, trb, ib = ref.step(act)
        assert data_equivalence(oa, ob), f"observations differ at step {t}"
        assert np.array_equal(ra, rb) and np.array_equal(ta, tb) and np.array_equal(tra, trb), t
        if mode == "same_step" and tra.any():
            for k in np.flatnonzero(tra):
                assert data_equivalence(ia["final_obs"][k], ib["final_obs"][k])
    # Gymnasium's vector observation wrappers accept only the modes they support, by metadata.
    if mode == "next_step":
        gym.wrappers.vector.TransformObservation(ours, lambda o: o, ours.observation_space)
    else:
        with pytest.raises(ValueError, match="autoreset_mode"):
            gym.wrappers.vector.TransformObservation(ours, lambda o: o, ours.observation_space)
