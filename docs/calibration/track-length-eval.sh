#!/usr/bin/env bash
# Issue 13, part 1, section 24: does the end of the locomotion track (40 tiles of 1 m, from
# x = -5 m to 35 m) cap the distances the pilots report? Evaluates each run folder as the
# study does (20 deterministic episodes of 1200 steps, seed 1000) on the shipped track and on
# the same track 200 tiles long (to x = 195 m), and prints one CSV row per run: the distance
# (limb lengths) mean and std on each, and the mean assembly size on each.
#   docs/calibration/track-length-eval.sh target/release/limbs RUN_DIR...
set -euo pipefail
source "$(dirname "$0")/eval-line.sh"
LIMBS=$1; shift
echo "run,track40_mean,track40_std,track200_mean,track200_std,size40,size200"
for d in "$@"; do
  a=$("$LIMBS" eval --model "$d" --scenario locomotion --deterministic --episodes 20 --steps 1200 --seed 1000 2>/dev/null | tail -1)
  b=$("$LIMBS" eval --model "$d" --scenario locomotion --deterministic --episodes 20 --steps 1200 --seed 1000 --set terrain.tiles_x=200 2>/dev/null | tail -1)
  echo "$d,$(eval_distance "$a"),$(eval_distance "$b"),$(eval_assembly_size "$a"),$(eval_assembly_size "$b")"
done
