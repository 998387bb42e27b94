"""Parity with the Rust command line: `limbs record` episodes replayed through Python."""

import gzip
import json
import subprocess

import numpy as np
import pytest

import limbs


def record(limbs_bin, tmp_path, *args):
    out = tmp_path / "ep.json"
    subprocess.run([limbs_bin, "record", *args, "--out", str(out)], check=True, capture_output=True)
    opener = gzip.open if str(out).endswith(".gz") else open
    with opener(out, "rt") as f:
        return json.load(f)


def actions_of(frame):
    rows = []
    for limb in frame["limbs"]:
        a = limb["action"]
        rows.append([*a["torque"], 1.0 if a["link"] else -1.0, 1.0 if a["unlink"] else -1.0])
    return np.array(rows, dtype=np.float32)


def replay(env, rec):
    obs, _ = env.reset(seed=rec["seed"])
    assert [p if p is not None else -1 for p in (l["parent"] for l in rec["frames"][0]["limbs"])] == list(obs["parents"])
    total = 0.0
    for frame in rec["frames"][1:]:
        obs, r, term, trunc, info = env.step(actions_of(frame))
        total += r
        want = np.array([l["reward"] for l in frame["limbs"]], dtype=np.float32)
        assert np.array_equal(info["rewards"], want), f"rewards at step {frame['step']}"
        parents = [l["parent"] if l["parent"] is not None else -1 for l in frame["limbs"]]
        assert list(obs["parents"]) == parents, f"parents at step {frame['step']}"
    return total


@pytest.mark.parametrize("scenario,args", [
    ("standup", ["--policy", "random", "--seed", "7"]),
    ("locomotion", ["--policy", "random", "--seed", "3"]),
])
def test_replaying_a_recorded_random_episode_is_bit_identical(limbs_bin, tmp_path, scenario, args):
    rec = record(limbs_bin, tmp_path, "--scenario", scenario, "--steps", "300", *args)
    env = limbs.LimbsEnv(scenario)
    total = replay(env, rec)
    assert total == rec["summary"]["stats"]["score"]
    assert env.episode_stats()["score"] == rec["summary"]["stats"]["score"]


def test_replaying_a_trained_model_and_acting_through_it(limbs_bin, tmp_path, root):
    model_dir = str(root / "models/standup/dgn/seed0")
    rec = record(limbs_bin, tmp_path, "--model", model_dir, "--scenario", "standup",
                 "--seed", "5", "--steps", "200")
    # `limbs record` samples, its stream started by the episode seed.
    model = limbs.load_model(model_dir, deterministic=False, seed=rec["seed"])
    env = limbs.make_test_env(model, "standup")
    obs, _ = env.reset(seed=rec["seed"])
    total = 0.0
    for frame in rec["frames"][1:]:
        a = model.act(obs["limbs"], obs["parents"])
        assert np.array_equal(a, actions_of(frame)), f"the model's action at step {frame['step']}"
        obs, r, term, trunc, info = env.step(a)
        total += r
    assert total == rec["summary"]["stats"]["score"]
