"""Trained models from Python: the Rust agent against the NumPy reference network."""

import json
import subprocess

import numpy as np
import pytest

import limbs
from limbs.reference import ReferencePolicy


def stored_observations(run_dir, scenario="standup", steps=120, seed=3):
    """Observations and graphs of an episode the model acts in, sampling (so that even a
    fresh model links up)."""
    model = limbs.load_model(str(run_dir), deterministic=False, seed=seed)
    env = limbs.make_test_env(model, scenario)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        out.append((obs["limbs"].copy(), obs["parents"].copy()))
        obs, *_ = env.step(model.act(obs["limbs"], obs["parents"]))
    return out


def check_against_reference(run_dir, scenario="standup"):
    model = limbs.load_model(str(run_dir), deterministic=True)
    ref = ReferencePolicy(str(run_dir / "final.safetensors"))
    assert ref.method in (None, model.method)
    assert model.method.startswith(ref.kind.replace("-static", ""))
    data = stored_observations(run_dir, scenario)
    assert any((p >= 0).any() for _, p in data) or model.method.startswith("monolithic")
    worst = 0.0
    for obs, parents in data:
        ours = model.act(obs, parents)
        out, scale = ref.outputs_and_scale(obs, parents)
        # Within 1e-5 of the magnitude float32 rounds at (the sums of absolute terms): 1e-5
        # absolute for a network whose sums stay below 1, relative for a trained one whose
        # reach thousands.
        tol = 1e-5 * np.maximum(1.0, scale)[:, None]
        err = np.abs(ours[:, :3] - out[:, :3])
        bad = np.argwhere(err > tol)
        assert len(bad) == 0, [(tuple(b), err[tuple(b)], tol[b[0], 0]) for b in bad]
        worst = max(worst, float((err / tol).max()))
        # Link switches agree wherever the logit is clear of zero by more than that.
        clear = np.abs(out[:, 3:5]) > tol
        theirs = np.where(out[:, 3:5] > 0, 1.0, -1.0)
        assert np.array_equal(ours[:, 3:5][clear], theirs[clear])
    # A batch of arenas acts as each arena alone: bit for bit with the hand-written kernels
    # (AVX-512, AVX2); with the gemm crate's (CPUs without AVX2), whose blocking follows the row count, within
    # the same float32 tolerance, the link switches equal wherever they are clear of zero.
    obs = np.stack([d[0] for d in data[:4]])
    parents = np.stack([d[1] for d in data[:4]])
    batch = model.act(obs, parents)
    assert batch.shape == (4, 6, 5)
    for k in range(4):
        alone = model.act(obs[k], parents[k])
        if limbs._limbs.matmul_kernel() in ("avx512", "avx2"):
            assert np.array_equal(batch[k], alone)
            continue
        out, scale = ref.outputs_and_scale(obs[k], parents[k])
        tol = 1e-5 * np.maximum(1.0, scale)[:, None]
        assert (np.abs(batch[k][:, :3] - alone[:, :3]) <= tol).all()
        clear = np.abs(out[:, 3:5]) > tol
        assert np.array_equal(batch[k][:, 3:5][clear], alone[:, 3:5][clear])


@pytest.mark.parametrize("method", ["dgn", "dgn-nomsg", "dgn-static", "monolithic-dynamic"])
def test_shipped_models_match_the_numpy_reference(root, method):
    check_against_reference(root / "models/standup" / method / "seed0")


@pytest.mark.parametrize("method", ["dgn-topdown", "dgn-both", "attn", "attn-graph"])
def test_fresh_models_of_the_other_kinds_match_the_numpy_reference(limbs_bin, root, tmp_path, method):
    subprocess.run(
        [limbs_bin, "train", "--config", str(root / "configs/standup" / f"{method}.toml"),
         "--set", "total_steps=256", "--set", "ppo.steps_per_update=256", "--set",
         "ppo.minibatches=4", "--set", "env.num_envs=2", "--set", "eval.episodes=1",
         "--set", "eval.steps=1", "--runs-dir", str(tmp_path), "--name", "run", "--quiet"],
        check=True, capture_output=True,
    )
    check_against_reference(tmp_path / "run")


def test_model_properties_and_sampling(root):
    m = limbs.load_model(str(root / "models/standup/dgn/seed0"), deterministic=False, seed=4)
    assert m.method == "dgn" and m.num_limbs is None and not m.deterministic
    assert m.training_scenario == "standup"
    # Trained on a start curriculum, tested from apart (the calibrated stand-up protocol), as
    # `limbs eval` tests it.
    assert "episode.start_as_chain=0.5" in m.training_overrides
    assert m.eval_overrides == ["episode.start_as_chain=0"]
    tested = json.loads(m.test_config("standup-more", []))
    assert tested["episode"]["start_as_chain"] == 0.0 and tested["episode"]["num_limbs"] == 12
    assert tested["limb"]["sensor_frame"] == "limb"
    obs = np.zeros((6, limbs.OBS_DIM), np.float32)
    par = np.full(6, -1)
    a = m.act(obs, par)
    m.reset(4)
    assert np.array_equal(a, m.act(obs, par)), "the same seed, the same samples"
    assert not np.array_equal(a, m.act(obs, par))
    mono = limbs.load_model(str(root / "models/standup/monolithic-dynamic/seed0"))
    assert mono.num_limbs == 6
    with pytest.raises(ValueError, match="exactly 6 limbs"):
        mono.act(np.zeros((12, limbs.OBS_DIM), np.float32), np.full(12, -1))
