#!/usr/bin/env bash
# The Python vector environment against `limbs bench`'s batch figure, interleaved: ROUNDS
# times, `limbs bench` (16 standup arenas, 2 threads, its random controller; STEPS env steps)
# then python/benchmarks/vector_env.py (the same batch through `limbs.LimbsVectorEnv`, actions
# drawn as that controller draws them, in Python, each step) with its default `linger` (one
# thread kept awake between steps) and with `linger=0`, one repetition each, so that the three
# alternate every second or two and see the same machine (a VM's speed can drift by a third
# within minutes). Prints each round and the medians of the per-round ratios. PY is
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
echo "| round | limbs bench env steps/s | Python LimbsVectorEnv env steps/s | Python / Rust | Python, linger 0 | linger 0 / Rust |"
echo "|---|---|---|---|---|---|"
ratio() { python3 -c "import sys; print(f'{float(sys.argv[2]) / float(sys.argv[1]):.3f}')" "$1" "$2"; }
ratios=()
ratios0=()
for r in $(seq "$ROUNDS"); do
  rust=$("$LIMBS" bench --scenarios standup --steps "$STEPS" --repeats 1 --no-peer --envs 16 --threads 2 \
    | awk -F'|' '/^\| 2 \|/ {gsub(/ /, "", $3); print $3}')
  py=$("$PY" "$ROOT/python/benchmarks/vector_env.py" --envs 16 --threads 2 --steps "$STEPS" --repeats 1 \
    | awk '/^best:/ {print $2}')
  py0=$("$PY" "$ROOT/python/benchmarks/vector_env.py" --envs 16 --threads 2 --steps "$STEPS" --repeats 1 --linger 0 \
    | awk '/^best:/ {print $2}')
  ratio=$(ratio "$rust" "$py")
  ratio0=$(ratio "$rust" "$py0")
  ratios+=("$ratio")
  ratios0+=("$ratio0")
  echo "| $r | $rust | $py | $ratio | $py0 | $ratio0 |"
done
median='import statistics, sys; v = [float(x) for x in sys.argv[2:]]; print(f"median {sys.argv[1]} / Rust over {len(v)} rounds: {statistics.median(v):.2f} (min {min(v):.2f}, max {max(v):.2f})")'
echo
python3 -c "$median" "Python (default linger)" "${ratios[@]}"
python3 -c "$median" "Python (linger 0)" "${ratios0[@]}"
