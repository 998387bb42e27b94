"""The package alone, as a user with only the wheel has it: the ``limbs`` command (every
subcommand of the Rust command line), the shipped models and configs by name from any
directory, and the cluster module finding the package's own command."""

from __future__ import annotations

import os
import pathlib
import re
import subprocess
import sys

import pytest

import limbs
from limbs import cluster

# The subcommands of the Rust command line (crates/limbs-cli/src/lib.rs, `enum Command`).
SUBCOMMANDS = ["scenarios", "record", "train", "eval", "replay", "plot", "suite", "render", "bench"]


def package_command() -> str:
    """The console script the wheel installed beside this Python."""
    return str(pathlib.Path(sys.executable).parent / "limbs")


def only_the_package(tmp_path: pathlib.Path) -> dict:
    """An environment with this venv's bin/ and the system's on PATH, no cargo, no LIMBS_BIN."""
    env = {k: v for k, v in os.environ.items() if k != "LIMBS_BIN"}
    env["PATH"] = os.pathsep.join([str(pathlib.Path(sys.executable).parent), "/usr/bin", "/bin"])
    env["HOME"] = str(tmp_path)
    return env


def run(args, cwd, env, check=True):
    done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    if check:
        assert done.returncode == 0, (args, done.stdout, done.stderr)
    return done


def test_the_command_lists_every_subcommand_and_its_version(tmp_path):
    env = only_the_package(tmp_path)
    help_ = run([package_command(), "--help"], tmp_path, env).stdout
    listed = re.findall(r"^  (\w+) ", help_.split("Commands:")[1], re.M)
    assert listed[: len(SUBCOMMANDS)] == SUBCOMMANDS, help_
    version = run([sys.executable, "-m", "limbs", "--version"], tmp_path, env).stdout
    assert version.strip() == f"limbs {limbs.__version__}"


def test_the_command_fails_as_the_binary_does(tmp_path):
    env = only_the_package(tmp_path)
    usage = run([package_command(), "nosuch"], tmp_path, env, check=False)
    assert usage.returncode == 2 and "unrecognized subcommand" in usage.stderr
    failed = run([package_command(), "eval", "--model", "no/such/model"], tmp_path, env, check=False)
    assert failed.returncode == 1 and failed.stderr.startswith("error: ") and "no/such/model" in failed.stderr


def test_the_command_trains_and_evaluates_a_shipped_model_by_name(tmp_path):
    env = only_the_package(tmp_path)
    tiny = ["--set", "total_steps=2048", "--set", "env.num_envs=4", "--set", "ppo.steps_per_update=1024",
            "--set", "eval.episodes=2", "--set", "eval.steps=50"]
    out = run([package_command(), "train", *tiny, "--name", "t", "--quiet"], tmp_path, env).stdout
    assert "done: 2048 env steps" in out
    assert (tmp_path / "runs" / "t" / "final.safetensors").is_file()
    assert (tmp_path / "runs" / "t" / "curves.png").is_file()
    command = (tmp_path / "runs" / "t" / "command.txt").read_text()
    assert command.startswith("limbs train --set total_steps=2048")
    shown = run([package_command(), "eval", "--model", "standup/dgn/seed0", "--episodes", "2",
                 "--steps", "30", "--deterministic"], tmp_path, env).stdout
    assert shown.startswith("dgn (") and "(2 episodes x 30 steps)" in shown
    config = run([package_command(), "train", "--config", "standup/dgn", *tiny, "--name", "c", "--quiet"],
                 tmp_path, env).stdout
    assert "training dgn on standup" in config


def test_shipped_models_load_by_name_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    names = limbs.models()
    for task in ("standup", "standup-wind", "locomotion"):
        for method in ("dgn", "dgn-nomsg", "dgn-static", "monolithic-dynamic", "monolithic-fixed"):
            assert f"{task}/{method}/seed0" in names
    model = limbs.load_model("standup/dgn/seed0")
    assert model.method == "dgn" and model.training_scenario == "standup"
    assert "standup/dgn" in limbs.configs() and "demo" in limbs.configs()
    with pytest.raises(FileNotFoundError, match="limbs.models"):
        limbs.load_model("standup/dgn/seed99")


def test_the_shipped_models_are_the_repositorys(root):
    """Each packaged model's weights are the bytes of the repository's run folder's."""
    if not (root / "models").is_dir():
        pytest.skip("no repository checkout beside the tests")
    for name in limbs.models():
        shipped = limbs.shipped.models_dir() / name / "final.safetensors"
        assert shipped.read_bytes() == (root / "models" / name / "final.safetensors").read_bytes(), name


def test_the_cluster_runs_the_packages_own_command(monkeypatch):
    monkeypatch.delenv("LIMBS_BIN", raising=False)
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    assert cluster.limbs_binary() == package_command()
    sweep = cluster.Sweep.load("demo")
    assert sweep.name == "demo" and len(sweep.trials) == 4
