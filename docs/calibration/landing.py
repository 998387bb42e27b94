"""How deep limbs sink into the ground, and whether a landing throws them back up, measured
from recordings (issue 13, docs/calibration.md experiment 17).

    python docs/calibration/landing.py LIMBS_BIN (--model DIR | --policy random) [--episodes 3] [--steps 1200]
        [--scenario S] [--set KEY=VALUE ...]

A passive drop is the control: `--policy random --scenario locomotion --set limb.max_torque=0
--set episode.num_limbs=1 --set episode.spawn_clearance=1.3` (one unpowered limb falling 1.3 m,
about 5 m/s at impact).

Records `--episodes` episodes (`limbs record ... --seed 1000+k`, sampled actions) and, for
every limb in every frame, the depth of its capsule below the top face of the ground under it:
the capsule's segment (its tips moved in by the radius) is sampled at 9 points, each point's
tile found from the recorded terrain (a hole: the pit floor), and the depth is
`radius - (z - top)` at the lowest of them when positive. Side faces of tiles are not
checked (a capsule pressed into a step's side is not counted). A *landing* is a frame t whose
limb touches (depth > 0) after a frame t-1 in which it did not, its lowest sampled point
having come down at >= 3 m/s between t-1 and t; for each, the depth at t and the deepest in
t..t+3, the centre of mass's downward speed before (t-1 to t) and its fastest upward speed
after (t to t+1 .. t+2 to t+3). With restitution 0 an upward speed after a landing comes from
the motors, the limb's rotation or the solver's penetration correction; the ratio of the two
speeds is the rebound. Prints the distributions (m, m/s).
"""

import argparse

import numpy as np

from recordings import capsule_segment, recorded_episodes


def ground_top(terrain, x, y):
    """Z of the ground's top face under (x, y): its tile's top, or the pit floor."""
    ts = terrain["tile_size"]
    ix = int(np.floor((x - terrain["x_min"]) / ts))
    iy = int(np.floor((y - terrain["y_min"]) / ts))
    if 0 <= ix < terrain["tiles_x"] and 0 <= iy < terrain["tiles_y"]:
        h = terrain["heights"][iy * terrain["tiles_x"] + ix]
        if h is not None:
            return h
    return terrain["pit_floor"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("limbs_bin")
    who = ap.add_mutually_exclusive_group(required=True)
    who.add_argument("--model")
    who.add_argument("--policy")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--set", action="append", default=[], help="limbs record --set overrides")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--steps", type=int, default=1200)
    a = ap.parse_args()
    depths, landings = [], []
    source = ["--model", a.model] if a.model else ["--policy", a.policy]
    extra = (["--scenario", a.scenario] if a.scenario else []) + [x for o in a.set for x in ("--set", o)]
    for k, d in recorded_episodes(a.limbs_bin, source, a.episodes, a.steps, extra):
        r, dt, fr, terr = d["limb"]["radius"], d["dt"], d["frames"], d["terrain"]
        n = len(fr[0]["limbs"])
        # depth[t][i] and the height of the lowest sampled point above its ground.
        depth = np.zeros((len(fr), n))
        low_z = np.zeros((len(fr), n))
        for t, f in enumerate(fr):
            for i, l in enumerate(f["limbs"]):
                a0, b0 = capsule_segment(l, r)
                gaps = [p[2] - ground_top(terr, p[0], p[1])
                        for p in (a0 + (b0 - a0) * s for s in np.linspace(0, 1, 9))]
                gap = min(gaps)
                low_z[t, i] = gap
                depth[t, i] = max(0.0, r - gap)
        com_z = np.array([[l["position"][2] for l in f["limbs"]] for f in fr])
        touching = depth > 0
        depths.extend(depth[touching].tolist())
        for t in range(1, len(fr) - 3):
            for i in range(n):
                fall = (low_z[t - 1, i] - low_z[t, i]) / dt
                if touching[t, i] and not touching[t - 1, i] and fall >= 3.0:
                    down = (com_z[t - 1, i] - com_z[t, i]) / dt
                    up = max((com_z[u + 1, i] - com_z[u, i]) / dt for u in range(t, t + 3))
                    landings.append((fall, depth[t, i], depth[t:t + 4, i].max(), down, up))
        print(f"episode {k}: {touching.sum()} touching limb-frames of {touching.size}; "
              f"normalised score {d['summary']['normalized_score']:.2f}")
    q = lambda v: " / ".join(f"{x:.3f}" for x in np.percentile(v, [50, 90, 99])) + f" / max {np.max(v):.3f}"
    print(f"radius {r} m; depth below the top face of touching limb-frames ({len(depths)}), "
          f"p50 / p90 / p99: {q(depths)}")
    if not landings:
        print("no landings at >= 3 m/s")
        return
    L = np.array(landings)
    print(f"landings at >= 3 m/s: {len(L)}")
    print(f"  lowest point's speed coming down (m/s), p50 / p90 / p99: {q(L[:, 0])}")
    print(f"  depth at the landing frame (m): {q(L[:, 1])}")
    print(f"  deepest in the landing frame and the 3 after (m): {q(L[:, 2])}")
    print(f"  centre of mass coming down, frame before (m/s): {q(L[:, 3])}")
    print(f"  centre of mass's fastest rise in the 3 frames after (m/s): {q(L[:, 4])}")
    print(f"  rebound (rise / fall of the centre of mass, landings falling >= 1 m/s): "
          f"{q(L[L[:, 3] >= 1.0, 4] / L[L[:, 3] >= 1.0, 3])}")


if __name__ == "__main__":
    main()
