#!/usr/bin/env bash
# The tests (the README's test command; what .ci/run runs on a fresh clone): the Rust
# workspace, then the Python package built into a fresh venv and tested with pytest
# (scripts/test-python.sh). The native module (limbs-py, no Rust tests of its own) is built
# once, by the Python part: pyo3's build reads the interpreter maturin names.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --exclude limbs-py --locked
scripts/test-python.sh
