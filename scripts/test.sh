#!/usr/bin/env bash
# The tests (the README's test command; what .ci/run runs on a fresh clone): the Rust
# workspace, then the Python package built into a fresh venv and tested with pytest
# (scripts/test-python.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --locked
scripts/test-python.sh
