"""limbs.cluster on a two-node Ray cluster simulated on this machine
(``ray.cluster_utils.Cluster``, two one-CPU nodes): a sweep equals the same runs made by
``limbs train`` one after another, the sharded suite writes the bytes ``limbs suite`` writes,
and a trial whose worker is killed mid-run is retried and ends where an uninterrupted run
ends. Skipped where Ray is not installed (it is an optional extra; ``.ci/run`` installs it)."""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from limbs import cluster  # noqa: E402
from limbs.reference import read_safetensors  # noqa: E402

# Two PPO updates of a small rollout, a checkpoint after each, a one-episode final evaluation.
TINY = [
    "env.num_envs=4",
    "env.threads=1",
    "ppo.steps_per_update=512",
    "total_steps=1024",
    "checkpoint_every=1",
    "eval.episodes=1",
    "eval.steps=20",
]
# The killed trial: eight updates (about a second here), so that its worker dies mid-run.
LONGER = TINY + ["total_steps=4096"]


@pytest.fixture(scope="module")
def two_nodes():
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    c.add_node(num_cpus=1)
    c.wait_for_nodes()
    ray.init(address=c.address, namespace=cluster.NAMESPACE, log_to_driver=False)
    assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    yield c
    ray.shutdown()
    c.shutdown()


def sweep_of(root: pathlib.Path, methods, seeds, overrides=TINY, max_failures=2) -> cluster.Sweep:
    return cluster.Sweep.from_dict(
        {
            "name": "test",
            "configs": str(root / "configs"),
            "tasks": ["standup"],
            "methods": methods,
            "seeds": seeds,
            "set": overrides,
            "max_failures": max_failures,
        }
    )


def weights(folder: pathlib.Path):
    return read_safetensors(str(folder / "final.safetensors"))[0]


def assert_same_run(a: pathlib.Path, b: pathlib.Path):
    assert cluster.run_metrics(a) == cluster.run_metrics(b), f"{a} and {b}: metrics differ"
    wa, wb = weights(a), weights(b)
    assert sorted(wa) == sorted(wb)
    for name in wa:
        assert np.array_equal(wa[name], wb[name]), f"{a}: tensor {name} differs"


@pytest.fixture(scope="module")
def one_after_another(tmp_path_factory, limbs_bin, root):
    """The sweep's four runs made by `limbs train`, one after another, and the longer one."""
    runs = tmp_path_factory.mktemp("sequential")
    todo = [(m, s, TINY, m) for m in ("dgn", "monolithic-dynamic") for s in (0, 1)] + [("dgn", 1, LONGER, "longer")]
    for method, seed, overrides, folder in todo:
        cmd = [limbs_bin, "train", "--config", str(root / "configs" / "standup" / f"{method}.toml")]
        cmd += [a for o in overrides for a in ("--set", o)]
        cmd += ["--seed", str(seed), "--runs-dir", str(runs / folder), "--name", f"seed{seed}", "--quiet"]
        subprocess.run(cmd, check=True, capture_output=True)
    return runs


def test_sweep_on_two_nodes_equals_the_runs_made_one_after_another(two_nodes, one_after_another, tmp_path, limbs_bin, root):
    sweep = sweep_of(root, ["dgn", "monolithic-dynamic"], [0, 1])
    assert [t.threads for t in sweep.trials] == [1] * 4
    out = tmp_path / "models"
    r = cluster.run_sweep(sweep, str(out), limbs_bin=limbs_bin, verbose=0)
    assert sorted(r.written) == sorted(f"standup/{m}/seed{s}" for m in ("dgn", "monolithic-dynamic") for s in (0, 1))
    assert set(r.attempts.values()) == {1}
    assert len(set(r.nodes.values())) == 2, f"the trials ran on both nodes: {r.nodes}"
    for method in ("dgn", "monolithic-dynamic"):
        for seed in (0, 1):
            folder = out / "standup" / method / f"seed{seed}"
            assert len(cluster.run_metrics(folder)) == 2
            assert (folder / "curves.png").exists() and (folder / "config.toml").exists()
            assert_same_run(folder, one_after_another / method / f"seed{seed}")
    assert not (out / ".partial").exists(), "finished trials leave no partial checkpoint"
    # Run again: every trial is finished, nothing runs.
    again = cluster.run_sweep(sweep, str(out), limbs_bin=limbs_bin, verbose=0)
    assert again.written == [] and len(again.already_finished) == 4


def test_a_killed_trial_is_retried_and_ends_as_an_uninterrupted_run(two_nodes, one_after_another, tmp_path, limbs_bin, root):
    out = tmp_path / "models"
    sweep = sweep_of(root, ["dgn"], [1], overrides=LONGER)
    r = cluster.run_sweep(sweep, str(out), limbs_bin=limbs_bin, verbose=0, chaos_kill_after_checkpoints=1)
    assert r.attempts == {"standup/dgn/seed1": 2}, "killed once, retried once"
    folder = out / "standup" / "dgn" / "seed1"
    log = (folder / "train.out").read_text()
    assert "resuming" in log, log
    assert len(cluster.run_metrics(folder)) == 8
    assert_same_run(folder, one_after_another / "longer" / "seed1")


@pytest.mark.parametrize("overrides", [(), ("world.friction=0.05",)])
def test_the_sharded_suite_writes_the_bytes_limbs_suite_writes(two_nodes, tmp_path, limbs_bin, root, overrides):
    models = tmp_path / "models"
    for run in ("standup/dgn/seed0", "standup/monolithic-dynamic/seed0"):
        (models / run).mkdir(parents=True)
        for f in ("config.toml", "final.safetensors"):
            shutil.copy(root / "models" / run / f, models / run / f)
    out = tmp_path / "results"
    opts = ["--episodes", "2", "--steps", "20", "--limb-sweep", "2"] + [a for o in overrides for a in ("--set", o)]
    subprocess.run([limbs_bin, "suite", "--models", str(models), "--out", str(out)] + opts, check=True, capture_output=True)
    direct = {p.name: p.read_bytes() for p in out.iterdir()}
    shutil.rmtree(out)
    r = cluster.run_suite(str(models), str(out), episodes=2, steps=20, limb_sweep=2, limbs_bin=limbs_bin,
                          overrides=overrides)
    assert r.pairs == 14 and r.skipped == []
    sharded = {p.name: p.read_bytes() for p in out.iterdir()}
    assert sorted(sharded) == sorted(direct)
    for name in direct:
        assert sharded[name] == direct[name], f"{name} differs"
    assert (b"--set" in direct["table1.md"]) == bool(overrides)


def test_bad_sweep_files_name_the_field(tmp_path, root):
    def err(doc):
        with pytest.raises(cluster.SweepError) as e:
            cluster.Sweep.from_dict({"configs": str(root / "configs"), **doc})
        return str(e.value)

    assert "`tasks`" in err({"methods": ["dgn"]})
    assert "`seeds`" in err({"tasks": ["standup"], "methods": ["dgn"], "seeds": [-1]})
    assert "no config for task `standup`, method `nope`" in err({"tasks": ["standup"], "methods": ["nope"]})
    assert "unknown field" in err({"tasks": ["standup"], "methods": ["dgn"], "seeds": [0], "sed": 1})
    assert "env.threads" in err({"tasks": ["standup"], "methods": ["dgn"], "set": ["env.threads=x"]})
    # An endless sweep file stops at the config limit.
    with pytest.raises(cluster.SweepError, match="16 MiB"):
        cluster.Sweep.load("/dev/zero")
    # A grid: every combination a trial, in its own subtree.
    s = cluster.Sweep.from_dict(
        {"configs": str(root / "configs"), "tasks": ["standup"], "methods": ["dgn"], "seeds": [0, 1], "grid": {"ppo.lr": [1e-4, 3e-4]}}
    )
    assert [t.relpath for t in s.trials] == [
        "ppo.lr=0.0001/standup/dgn/seed0",
        "ppo.lr=0.0001/standup/dgn/seed1",
        "ppo.lr=0.0003/standup/dgn/seed0",
        "ppo.lr=0.0003/standup/dgn/seed1",
    ]
    assert s.trials[0].overrides == ["ppo.lr=0.0001"] and s.trials[0].threads == 2
    # Named variants, each with its own --set values and subtree, before the grid's.
    v = cluster.Sweep.from_dict(
        {
            "configs": str(root / "configs"),
            "tasks": ["locomotion"],
            "methods": ["monolithic-fixed"],
            "set": ["total_steps=1000"],
            "variant": [
                {"name": "k1", "set": ["env.overrides=['episode.num_limbs=1']", "env.threads=1"]},
                {"name": "k2", "set": ["env.overrides=['episode.num_limbs=2']"]},
            ],
        }
    )
    assert [(t.relpath, t.threads) for t in v.trials] == [
        ("k1/locomotion/monolithic-fixed/seed0", 1),
        ("k2/locomotion/monolithic-fixed/seed0", 2),
    ]
    assert v.trials[1].overrides == ["total_steps=1000", "env.overrides=['episode.num_limbs=2']"]
    assert "`variant`" in err({"tasks": ["standup"], "methods": ["dgn"], "variant": [{"name": "a/b"}]})
    with pytest.raises(FileNotFoundError, match="not an executable"):
        cluster.limbs_binary(str(tmp_path / "no-such-limbs"))
