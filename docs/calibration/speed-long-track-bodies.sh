#!/usr/bin/env bash
# Issue 13, part 1, section 28: the bodies of section 27 trained on the 100-tile track (to
# x = 95 m), so that speed pays all episode: six loners sharing the DGN (docking off, as
# section 23) and the DGN on two fixed triples (`dgn-static`, episode.chain_length=3); one
# seed, 4M env steps, one thread each, both at once.
#   docs/calibration/speed-long-track-bodies.sh target/release/limbs OUT_DIR
set -euo pipefail
LIMBS=$(realpath "$1"); OUT=$2
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
common=(--seed 0 --set total_steps=4000000 --set env.threads=1 --set eval.every_updates=50
        --set checkpoint_every=100 --runs-dir "$OUT" --quiet)
"$LIMBS" train --config "$ROOT/configs/locomotion/dgn.toml" --name long-no-links-seed0 "${common[@]}" \
  --set "env.overrides=['terrain.tiles_x=100', 'limb.magnet_range=0.001', 'limb.link_sensor_range=0.001']" \
  > "$OUT.no-links.log" 2>&1 &
"$LIMBS" train --config "$ROOT/configs/locomotion/dgn-static.toml" --name long-triples-seed0 "${common[@]}" \
  --set "env.overrides=['terrain.tiles_x=100', 'episode.chain_length=3']" \
  > "$OUT.triples.log" 2>&1 &
wait
