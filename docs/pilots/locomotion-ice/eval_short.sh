#!/bin/bash
# Evaluates a short-track pilot run on every locomotion scenario of Tables 1 and 2 at the
# shipped length (--set terrain.tiles_x=40 after the run's training overrides).
run=$1; out=$2; mkdir -p $out
for s in locomotion locomotion-more locomotion-fewer locomotion-water-more locomotion-hurdles locomotion-gaps locomotion-bimodal locomotion-stairs locomotion-valley; do
  limbs eval --model $run --scenario $s --set terrain.tiles_x=40 --deterministic --episodes 50 --seed 1000 --out $out/$s.json 2>/dev/null | tail -1
done
limbs eval --model $run --scenario locomotion --deterministic --episodes 50 --seed 1000 --out $out/locomotion-short.json 2>/dev/null | tail -1
