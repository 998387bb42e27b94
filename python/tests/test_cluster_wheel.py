"""``python -m limbs.cluster sweep`` with the package alone: no ``LIMBS_BIN``, no cargo on the
PATH; its trials run the package's own ``limbs`` command on a local Ray instance. Skipped
where Ray is not installed (an optional extra; ``.ci/run`` installs it)."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest

pytest.importorskip("ray")

from limbs.shipped import configs_dir  # noqa: E402
from test_package import only_the_package  # noqa: E402


def test_a_sweep_runs_with_only_the_package(tmp_path):
    sweep = tmp_path / "tiny.toml"
    sweep.write_text(
        f'name = "tiny"\nconfigs = "{configs_dir()}"\ntasks = ["standup"]\nmethods = ["dgn"]\nseeds = [0]\n'
        'set = ["env.num_envs=4", "env.threads=1", "ppo.steps_per_update=512", "total_steps=1024", '
        '"eval.episodes=1", "eval.steps=20"]\n'
    )
    env = only_the_package(tmp_path)
    env.pop("RAY_ADDRESS", None)
    done = subprocess.run(
        [sys.executable, "-m", "limbs.cluster", "sweep", str(sweep), "--out", str(tmp_path / "out")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, (done.stdout, done.stderr)
    assert "1 run folder(s)" in done.stdout
    folder = tmp_path / "out" / "standup" / "dgn" / "seed0"
    assert (folder / "final.safetensors").is_file()
    command = (folder / "command.txt").read_text()
    assert command.startswith("limbs train --config"), command
