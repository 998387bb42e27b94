#!/usr/bin/env bash
# The Python vector environment against `limbs bench`'s batch figure, interleaved: ROUNDS
# times, `limbs bench` (16 standup arenas, 2 threads, its random controller; STEPS env steps)
# then python/benchmarks/vector_env.py (the same batch through `limbs.LimbsVectorEnv`, actions
# drawn as that controller draws them, in Python, each step), one repetition each, so that
# the two alternate every second or two and see the same machine (this VM's speed drifts by
# a third within minutes). Prints each round and the median of the per-round ratios. PY is
# a Python whose `limbs` is a release build (`pip install ./python`, or `maturin build
# --release` and the wheel).
#
#   scripts/bench-python.sh LIMBS PY [rounds] [steps]
set -euo pipefail
LIMBS=$(realpath "$1")
PY=$2
ROUNDS=${3:-10}
STEPS=${4:-16000}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
echo "limbs = $LIMBS; python = $PY ($("$PY" -c 'import sys; print(sys.version.split()[0])'))"
echo "$(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo
echo "| round | limbs bench env steps/s | Python LimbsVectorEnv env steps/s | Python / Rust |"
echo "|---|---|---|---|"
ratios=()
for r in $(seq "$ROUNDS"); do
  rust=$("$LIMBS" bench --scenarios standup --steps "$STEPS" --repeats 1 --no-peer --envs 16 --threads 2 \
    | awk -F'|' '/^\| 2 \|/ {gsub(/ /, "", $3); print $3}')
  py=$("$PY" "$ROOT/python/benchmarks/vector_env.py" --envs 16 --threads 2 --steps "$STEPS" --repeats 1 \
    | awk '/^best:/ {print $2}')
  ratio=$(python3 -c "import sys; print(f'{float(sys.argv[2]) / float(sys.argv[1]):.3f}')" "$rust" "$py")
  ratios+=("$ratio")
  echo "| $r | $rust | $py | $ratio |"
done
python3 -c "import statistics, sys; v = [float(x) for x in sys.argv[1:]]; print(f'\nmedian Python / Rust over {len(v)} rounds: {statistics.median(v):.2f} (min {min(v):.2f}, max {max(v):.2f})')" "${ratios[@]}"
