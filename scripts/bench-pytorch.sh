#!/usr/bin/env bash
# The learning side against PyTorch, interleaved in one run: `limbs bench --learning` (which
# also writes its 2048-step rollout), then the PyTorch reference of the same DGN and full PPO
# update on that rollout (bench/pytorch/dgn_update.py), then both again. BENCHMARKS.md's
# "Learning side" ratios come from this script.
#
#   scripts/bench-pytorch.sh [path/to/limbs] [python with torch]
#   e.g. scripts/bench-pytorch.sh target/release/limbs /work/venv-torch/bin/python
# PyTorch is optional: `python -m venv venv && venv/bin/pip install numpy torch`.
set -euo pipefail
LIMBS=$(realpath "${1:-target/release/limbs}")
PY=${2:-python3}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
echo "$(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
for round in 1 2; do
  echo
  echo "## round $round: limbs"
  "$LIMBS" bench --scenarios standup --steps 1000 --repeats 3 --no-peer --envs 16 \
    --learning --threads 1,2 --dump-rollout "$W/rollout" | sed -n '/^Learning side/,$p'
  echo
  echo "## round $round: PyTorch"
  "$PY" "$ROOT/bench/pytorch/dgn_update.py" "$W/rollout" --threads 1 2 --repeats 3
done
