"""Contacts after an unlink, measured from recordings (issue 13, docs/calibration.md experiment 12).

    python docs/calibration/contacts.py LIMBS_BIN MODEL_DIR [--episodes 3] [--steps 1200]

Records `--episodes` sampled episodes (`limbs record --model DIR --seed 1000+k`) and, for
every unlink (limb i's parent p at frame k-1, none at frame k), follows the released limb for
the next 10 frames: the deepest overlap of its capsule with p's and with p's other children
(2 r minus the distance between the capsules' segments; contacts between them were off while
docked and are back on after the unlink), and the speed of its centre of mass (finite
differences of the recorded positions, m/s) in the frame before and the fastest of the 5 frames
after; as a control, the same speed gain over windows (every 7th frame) in which the limb
neither links nor unlinks. Prints per-episode counts of links and unlinks and the distributions over events.
"""


import numpy as np

from recordings import capsule_segment, model_episode_args, recorded_episodes


def seg_dist(p1, q1, p2, q2):
    """Distance between segments p1-q1 and p2-q2 (closest points, clamped)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0, 1) if denom > 1e-12 else 0.0
    t = (b * s + f) / e
    if t < 0:
        t, s = 0.0, np.clip(-c / a, 0, 1)
    elif t > 1:
        t, s = 1.0, np.clip((b - c) / a, 0, 1)
    return float(np.linalg.norm((p1 + d1 * s) - (p2 + d2 * t)))


def main():
    a = model_episode_args()
    overlaps, before, after, frames_inside = [], [], [], []
    control = []  # the same speed gain for limbs with no link or unlink from t-2 to t+5
    for k, d in recorded_episodes(a.limbs_bin, ["--model", a.model], a.episodes, a.steps):
        r, dt, fr = d["limb"]["radius"], d["dt"], d["frames"]
        L = d["limb"]["length"]

        def seg(f, i):
            return capsule_segment(f["limbs"][i], r)

        pos = np.array([[l["position"] for l in f["limbs"]] for f in fr])
        par = [[l["parent"] for l in f["limbs"]] for f in fr]
        links = unlinks = 0
        for t in range(1, len(fr)):
            for i in range(len(par[t])):
                if par[t - 1][i] is None and par[t][i] is not None:
                    links += 1
                if par[t - 1][i] is not None and par[t][i] is None:
                    unlinks += 1
                    p = par[t - 1][i]
                    others = [p] + [j for j, q in enumerate(par[t - 1]) if q == p and j != i]
                    end = min(t + 10, len(fr) - 1)
                    deepest, inside = 0.0, 0
                    for u in range(t, end + 1):
                        a1, b1 = seg(fr[u], i)
                        pen = max(2 * r - seg_dist(a1, b1, *seg(fr[u], j)) for j in others)
                        deepest = max(deepest, pen)
                        inside += pen > 0.01
                    overlaps.append(deepest)
                    frames_inside.append(inside)
                    if t >= 2 and t + 5 < len(fr):
                        before.append(np.linalg.norm(pos[t - 1, i] - pos[t - 2, i]) / dt)
                        after.append(max(np.linalg.norm(pos[u, i] - pos[u - 1, i]) / dt
                                         for u in range(t + 1, t + 6)))
        changed = np.array([[par[t][i] != par[t - 1][i] for i in range(len(par[t]))]
                            for t in range(1, len(fr))])  # row t-1: frame t changed
        for t in range(3, len(fr) - 6, 7):
            for i in range(len(par[t])):
                if not changed[t - 3:t + 5, i].any():
                    v0 = np.linalg.norm(pos[t - 1, i] - pos[t - 2, i]) / dt
                    v1 = max(np.linalg.norm(pos[u, i] - pos[u - 1, i]) / dt for u in range(t + 1, t + 6))
                    control.append(v1 - v0)
        print(f"episode {k}: {links} links, {unlinks} unlinks in {len(fr) - 1} steps; "
              f"normalised score {d['summary']['normalized_score']:.2f}; limb length {L} m")
    q = lambda v: " / ".join(f"{x:.3f}" for x in np.percentile(v, [50, 90, 99])) + f" / max {np.max(v):.3f}"
    print(f"unlinks: {len(overlaps)}")
    print(f"deepest overlap with the former parent or siblings in the 10 frames after (m), p50 / p90 / p99: {q(overlaps)}")
    print(f"frames with an overlap > 1 cm among those 10, p50 / p90 / p99: {q(frames_inside)}")
    print(f"released limb's speed the frame before (m/s), p50 / p90 / p99: {q(before)}")
    print(f"released limb's top speed in the 5 frames after (m/s), p50 / p90 / p99: {q(after)}")
    print(f"speed gained (after - before, m/s), p50 / p90 / p99: {q(np.array(after) - np.array(before))}")
    print(f"control: the same gain over windows with no link or unlink ({len(control)}), p50 / p90 / p99: {q(control)}")


if __name__ == "__main__":
    main()
