#!/usr/bin/env bash
# The arena against MuJoCo, interleaved in one run: `limbs bench` on the stand-up and
# locomotion scenes with 6 and 12 limbs (its bare-Rapier peer and Rapier's share of our
# step included; it also writes each scene), then the MuJoCo reference of the same scenes
# (bench/mujoco/arena.py), then both again. BENCHMARKS.md's MuJoCo ratios come from here.
#
#   scripts/bench-mujoco.sh [path/to/limbs] [python with mujoco] [steps]
#   e.g. scripts/bench-mujoco.sh target/release/limbs /work/venv-torch/bin/python 20000
# MuJoCo is optional: `python -m venv venv && venv/bin/pip install numpy mujoco`.
set -euo pipefail
LIMBS=$(realpath "${1:-target/release/limbs}")
PY=${2:-python3}
STEPS=${3:-20000}
SCENES=standup,standup-more,locomotion,locomotion-more
ROOT=$(cd "$(dirname "$0")/.." && pwd)
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
echo "$(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
for round in 1 2; do
  echo
  echo "## round $round: limbs"
  "$LIMBS" bench --scenarios "$SCENES" --steps "$STEPS" --repeats 3 --envs 2 --threads 1 \
    --dump-scenes "$W/scenes" | sed '/^Batch scaling/,$d'
  echo "## round $round: MuJoCo"
  "$PY" "$ROOT/bench/mujoco/arena.py" "$W"/scenes/{standup,standup-more,locomotion,locomotion-more}.json \
    --steps "$STEPS" --repeats 3
done
