"""Shared helpers: the repository root, the `limbs` binary for parity tests."""

from __future__ import annotations

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def limbs_bin() -> str:
    """The `limbs` command-line binary: $LIMBS_BIN, else target/{debug,release}/limbs
    (built with `cargo build -p limbs-cli` when neither exists)."""
    env = os.environ.get("LIMBS_BIN")
    if env:
        return env
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "limbs"
        if p.exists():
            return str(p)
    subprocess.run(["cargo", "build", "--locked", "-p", "limbs-cli"], cwd=ROOT, check=True)
    return str(ROOT / "target" / "debug" / "limbs")


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT
