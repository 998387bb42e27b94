#!/usr/bin/env bash
# Issue 13, part 1, section 26: is a DGN's loner fast because of its company or because of its
# training? Evaluates each locomotion run folder (20 deterministic episodes of 1200 steps, seed
# 1000, its training overrides) in its own six-limb arena and with one limb only
# (`episode.num_limbs=1`), both on a 200-tile track (to x = 195 m, so that the track's end cuts
# nothing short: section 24). One CSV row per run: distance (limb lengths) mean and std with six
# limbs and alone, and the mean assembly size with six.
#   docs/calibration/alone-eval.sh target/release/limbs RUN_DIR...
set -euo pipefail
source "$(dirname "$0")/eval-line.sh"
LIMBS=$1; shift
echo "run,six_mean,six_std,alone_mean,alone_std,size_six"
for d in "$@"; do
  ev() { "$LIMBS" eval --model "$d" --scenario locomotion --deterministic --episodes 20 --steps 1200 --seed 1000 --set terrain.tiles_x=200 "$@" 2>/dev/null | tail -1; }
  a=$(ev); b=$(ev --set episode.num_limbs=1)
  echo "$d,$(eval_distance "$a"),$(eval_distance "$b"),$(eval_assembly_size "$a")"
done
