#!/usr/bin/env bash
# Issue 13, part 1, sections 33 and 35: a first zero-shot look. Each run folder on the training
# scenario and the seven locomotion zero-shot scenarios of Table 2, 10 deterministic episodes of
# 1200 steps, seed 1000; the run's training overrides (tiles_x=100 included) apply on top of each
# scenario. One line per (run, scenario): the run's folder name, the scenario and `limbs eval`'s
# summary line (none for a monolithic policy on a scenario with another limb count).
#   docs/calibration/zeroshot-eval.sh target/release/limbs RUN_DIR...
set -euo pipefail
LIMBS=$1; shift
for m in "$@"; do
  for sc in locomotion locomotion-{hurdles,gaps,stairs,bimodal,valley,water-more,more}; do
    echo "$(basename "$m") $sc $("$LIMBS" eval --model "$m" --scenario "$sc" --deterministic --episodes 10 --steps 1200 --seed 1000 2>/dev/null | tail -1)"
  done
done
