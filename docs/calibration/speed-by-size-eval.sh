#!/usr/bin/env bash
# Evaluates every run of the speed-by-size sweep (docs/calibration/speed-by-size.toml):
# 20 deterministic episodes of 1200 steps (24 s) on the locomotion track with the run's own
# overrides, and prints one CSV row per run: variant, its value (t: torque limit in N·m, a:
# angular-speed cap in rad/s, f: world.friction x 10, r: limb.radius in cm), limb count, distance (limb lengths) mean and std,
# speed (limb lengths per second), mean assembly size.
#   docs/calibration/speed-by-size-eval.sh target/release/limbs <sweep out dir>
set -euo pipefail
source "$(dirname "$0")/eval-line.sh"
LIMBS=$1 OUT=$2
echo "variant,value,limbs,distance_mean,distance_std,speed_limb_lengths_per_s,mean_assembly_size"
for dir in "$OUT"/*/locomotion/monolithic-fixed/seed*; do
  variant=$(basename "$(dirname "$(dirname "$(dirname "$dir")")")")
  line=$("$LIMBS" eval --model "$dir" --scenario locomotion --deterministic --episodes 20 --steps 1200 --seed 1000 2>/dev/null | tail -1)
  IFS=, read -r mean std <<<"$(eval_distance "$line")"
  size=$(eval_assembly_size "$line")
  t=$(sed -E "s/^[tafr]([0-9]+)-k([0-9]+)$/\1/" <<<"$variant"); k=$(sed -E "s/^[tafr]([0-9]+)-k([0-9]+)$/\2/" <<<"$variant")
  speed=$(python3 -c "print(round($mean / 24.0, 3))")
  echo "$variant,$t,$k,$mean,$std,$speed,$size"
done
