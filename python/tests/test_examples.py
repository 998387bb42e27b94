"""The examples against the installed package, each on a few thousand env steps: the PyTorch
DGN trainer (``examples/ppo_dgn_torch.py``) and the Stable-Baselines3 baseline
(``examples/sb3_ppo.py``). Each is skipped where its framework is not installed (both are
optional; PyTorch alone is gigabytes): ``pip install torch stable-baselines3`` runs them."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def run_example(name, args, cwd):
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-2000:])
    return done.stdout


def test_the_pytorch_dgn_example_trains_and_evaluates(tmp_path):
    pytest.importorskip("torch")
    out = run_example("ppo_dgn_torch.py", ["--total-timesteps", "1024", "--num-envs", "2", "--num-steps", "256",
                                           "--num-minibatches", "4", "--eval-episodes", "1", "--out", str(tmp_path / "run")],
                      tmp_path)
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 3, rows  # the header and two updates
    assert "normalised" in out or "score" in out


def test_the_sb3_example_trains_and_plays_an_episode(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = run_example("sb3_ppo.py", ["--timesteps", "512", "--n-envs", "2"], tmp_path)
    assert "deterministic episode: return" in out
