"""Shared by the calibration scripts that read recordings (contacts.py, landing.py,
assembly_speed.py): recording sampled episodes with `limbs record`, and a limb's capsule."""

import argparse
import gzip
import json
import os
import subprocess
import tempfile

import numpy as np


def model_episode_args(record_args=False):
    """Parses the command line shared by the scripts that read a model's recordings:
    `LIMBS_BIN MODEL [--episodes 3] [--steps 1200]`. With `record_args`, any further arguments
    (e.g. `--set KEY=VALUE`) are returned as `args.record` for `limbs record`; without, they
    are an error."""
    ap = argparse.ArgumentParser()
    ap.add_argument("limbs_bin")
    ap.add_argument("model")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--steps", type=int, default=1200)
    if not record_args:
        return ap.parse_args()
    args, args.record = ap.parse_known_args()
    return args


def recorded_episodes(limbs_bin, source, episodes, steps, extra=()):
    """Yields `(k, recording)` for k in 0..episodes: `limbs record SOURCE --seed 1000+k
    --steps STEPS EXTRA`, decoded (docs/recording-format.md). `source` is e.g.
    `["--model", DIR]` or `["--policy", "random"]`."""
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(episodes):
            out = os.path.join(tmp, f"ep{k}.json.gz")
            cmd = [limbs_bin, "record", *source, "--seed", str(1000 + k), "--steps", str(steps),
                   "--out", out, *extra]
            subprocess.run(cmd, check=True, capture_output=True)
            yield k, json.load(gzip.open(out))


def capsule_segment(limb, radius):
    """The inner segment of a recorded limb's capsule: its tips moved in by the radius."""
    pe, ce = np.array(limb["parent_end"]), np.array(limb["child_end"])
    u = (pe - ce) / np.linalg.norm(pe - ce)
    return ce + u * radius, pe - u * radius
