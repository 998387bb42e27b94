#!/usr/bin/env bash
# End-to-end training speed, A/B interleaved: default DGN stand-up training
# (configs/standup/dgn.toml, no periodic evaluation) with binary A and binary B, at each
# thread count, alternating A and B `ROUNDS` times so that both see the same machine.
# Prints env steps/s per run (from the run's own metrics: steps over wall time of the
# training loop, the final evaluation excluded) and the median of each, and B / A.
#
#   scripts/ab-training.sh A B [total_steps] [rounds] [threads...]
#   e.g. scripts/ab-training.sh /tmp/limbs-3d7b15a target/release/limbs 163840 3 1 2
# CONFIG (default configs/standup/dgn.toml) names the training config; binaries from before
# `method` existed (3d7b15a) need the config of their own revision, which newer binaries read
# too (`[policy] kind = "dgn"`): `git show 3d7b15a:configs/standup/dgn.toml > /tmp/dgn-3d7b15a.toml`.
# C (optional) names a third binary run after B in every round (e.g. the tree before a change),
# reported as one more row per thread count against the same A runs.
set -euo pipefail
A=$(realpath "$1")
B=$(realpath "$2")
STEPS=${3:-163840}
ROUNDS=${4:-3}
shift $(( $# < 4 ? $# : 4 ))
THREADS=("${@:-1 2}")
[ ${#THREADS[@]} -eq 1 ] && read -r -a THREADS <<< "${THREADS[0]}"
ROOT=$(cd "$(dirname "$0")/.." && pwd)
CONFIG=$(realpath "${CONFIG:-$ROOT/configs/standup/dgn.toml}")
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
sps() { # binary threads tag -> env steps/s of the last logged update
  "$1" train --config "$CONFIG" --set total_steps="$STEPS" \
    --set eval.every_updates=0 --set eval.episodes=1 --set eval.steps=1 --set env.threads="$2" \
    --runs-dir "$W/$3" --name run --quiet >/dev/null 2>"$W/$3.log"
  python3 -c 'import json,sys; print(round(json.loads(open(sys.argv[1]).read().splitlines()[-1])["sps"]))' "$W/$3/run/metrics.jsonl"
}
echo "A = $A"
echo "B = $B"
C=${C:+$(realpath "$C")}
[ -n "$C" ] && echo "C = $C"
echo "config = $CONFIG"
echo "total_steps = $STEPS, rounds = $ROUNDS, threads = ${THREADS[*]}; $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo
echo "| threads | A env steps/s (runs) | B (or C) env steps/s (runs) | A median | B (C) median | B (C) / A |"
echo "|---|---|---|---|---|---|"
for t in "${THREADS[@]}"; do
  a=(); b=(); c=()
  for r in $(seq "$ROUNDS"); do
    a+=("$(sps "$A" "$t" "a$t-$r")")
    b+=("$(sps "$B" "$t" "b$t-$r")")
    [ -n "$C" ] && c+=("$(sps "$C" "$t" "c$t-$r")")
  done
  for x in B C; do
    [ "$x" = C ] && [ -z "$C" ] && continue
    if [ "$x" = B ]; then runs="${b[*]}"; else runs="${c[*]}"; fi
    python3 - "$t" "${a[*]}" "$runs" "$x" <<'PY'
import statistics, sys
t, a, b, x = sys.argv[1], [int(v) for v in sys.argv[2].split()], [int(v) for v in sys.argv[3].split()], sys.argv[4]
ma, mb = statistics.median(a), statistics.median(b)
print(f"| {t} | {', '.join(map(str, a))} | {x}: {', '.join(map(str, b))} | {ma:.0f} | {mb:.0f} | {mb / ma:.2f}x |")
PY
  done
done
