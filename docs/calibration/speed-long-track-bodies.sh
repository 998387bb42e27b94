#!/usr/bin/env bash
# Issue 13, part 1, section 28: bodies trained on the 100-tile track (to x = 95 m), so that speed
# pays all episode, 4M env steps, one thread each, all at once. BODIES (default: no-links
# triples): `no-links`, six loners sharing the DGN (docking off, as section 23); `triples`, the
# DGN on two fixed triples (`dgn-static`, episode.chain_length=3); `docking`, the DGN with
# docking (as speed-long-track.toml's long-docking variant). LIMB (optional) adds arena overrides to
# every body and TAG names them (section 29: LIMB="'limb.max_angular_speed=3'" TAG=cap3); STEPS
# (default 4000000) sets the budget.
#   docs/calibration/speed-long-track-bodies.sh target/release/limbs OUT_DIR [SEED [BODIES...]]
set -euo pipefail
LIMBS=$(realpath "$1"); OUT=$2; SEED=${3:-0}
shift $(( $# < 3 ? $# : 3 ))
BODIES=("${@:-no-links triples}")
[ ${#BODIES[@]} -eq 1 ] && read -r -a BODIES <<< "${BODIES[0]}"
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
EXTRA=${LIMB:+, $LIMB}; NAME=long${TAG:+-$TAG}
common=(--seed "$SEED" --set total_steps="${STEPS:-4000000}" --set env.threads=1 --set eval.every_updates=50
        --set checkpoint_every=100 --runs-dir "$OUT" --quiet)
for body in "${BODIES[@]}"; do
  case $body in
    no-links) config=dgn; overrides="['terrain.tiles_x=100', 'limb.magnet_range=0.001', 'limb.link_sensor_range=0.001'$EXTRA]" ;;
    triples) config=dgn-static; overrides="['terrain.tiles_x=100', 'episode.chain_length=3'$EXTRA]" ;;
    docking) config=dgn; overrides="['terrain.tiles_x=100'$EXTRA]" ;;
    *) echo "unknown body $body (no-links, triples, docking)" >&2; exit 2 ;;
  esac
  "$LIMBS" train --config "$ROOT/configs/locomotion/$config.toml" --name "$NAME-$body-seed$SEED" "${common[@]}" \
    --set "env.overrides=$overrides" > "$OUT.$NAME-$body-seed$SEED.log" 2>&1 &
done
wait
