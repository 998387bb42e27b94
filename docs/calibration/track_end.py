"""Issue 13, part 1, section 24: when do a locomotion model's limbs reach the end of the
track (x = 35 m), and where do they end up? Records sampled episodes (seed 1000 + k) and
prints, per episode, each limb's furthest and final x (m), its final height (m), and the
first frame at which any limb is past x = 35 m.

    python docs/calibration/track_end.py target/release/limbs models/locomotion/dgn/seed0 [--episodes 3] [--steps 1200] [--set ...]
"""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from recordings import model_episode_args, recorded_episodes  # noqa: E402

TRACK_END_X = 35.0


def centres(frame, axis):
    return [(l["parent_end"][axis] + l["child_end"][axis]) / 2 for l in frame["limbs"]]


def main():
    a = model_episode_args(record_args=True)
    for k, rec in recorded_episodes(a.limbs_bin, ["--model", a.model], a.episodes, a.steps, a.record):
        xs = np.array([centres(f, 0) for f in rec["frames"]])
        zs = np.array([centres(f, 2) for f in rec["frames"]])
        past = (xs > TRACK_END_X).any(axis=1)
        first = int(np.argmax(past)) if past.any() else None
        print(f"episode {k}: {len(xs)} frames; mean x at frame 0 {xs[0].mean():.2f} m; "
              f"furthest x per limb {np.round(xs.max(0), 1).tolist()}; "
              f"final z per limb {np.round(zs[-1], 1).tolist()}; first frame past x = 35 m: {first}")


if __name__ == "__main__":
    main()
