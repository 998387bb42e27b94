#!/usr/bin/env bash
# The Python vector environment against `limbs bench`'s batch figure, interleaved: ROUNDS
# times, `limbs bench` (16 standup arenas, 2 threads, its random controller) then
# python/benchmarks/vector_env.py (the same batch through `limbs.LimbsVectorEnv`, actions
# drawn as that controller draws them), each best of 3. PY is a Python whose `limbs` was
# built with `maturin develop --release` (or a release wheel).
#
#   scripts/bench-python.sh LIMBS PY [rounds]
set -euo pipefail
LIMBS=$(realpath "$1")
PY=$2
ROUNDS=${3:-3}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
echo "limbs = $LIMBS; python = $PY ($("$PY" -c 'import sys; print(sys.version.split()[0])'))"
echo "$(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo
echo "| round | limbs bench env steps/s | Python LimbsVectorEnv env steps/s | Python / Rust |"
echo "|---|---|---|---|"
for r in $(seq "$ROUNDS"); do
  py=$("$PY" "$ROOT/python/benchmarks/vector_env.py" --envs 16 --threads 2 --steps 20000 --repeats 3 \
    | awk '/^best:/ {print $2}')
  rust=$("$LIMBS" bench --scenarios standup --steps 20000 --repeats 3 --no-peer --envs 16 --threads 2 \
    | awk -F'|' '/^\| 2 \|/ {gsub(/ /, "", $3); print $3}')
  python3 -c "import sys; r, p = float(sys.argv[2]), float(sys.argv[3]); print(f'| {sys.argv[1]} | {r:.0f} | {p:.0f} | {p / r:.2f} |')" "$r" "$rust" "$py"
done
