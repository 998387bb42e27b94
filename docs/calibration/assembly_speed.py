"""How fast a locomotion policy's limbs move alone and in its own assemblies, and how long
its docks last, measured from recordings (issue 13, docs/calibration.md experiment 20).

    python docs/calibration/assembly_speed.py LIMBS_BIN MODEL_DIR [--episodes 3] [--steps 1200]

Records `--episodes` sampled episodes (`limbs record --model DIR --seed 1000+k`). For every
limb and frame k >= 1: the size of its assembly at frame k-1 (the tree of parent links it
belongs to) and its reward in step k (metres of +X progress of its assembly's centre of mass,
the locomotion reward), turned into a speed in limb lengths per second. Prints, per assembly
size, the share of limb-steps and the mean speed; and the lifetime of every dock (frames from
a limb gaining a parent to losing it; docks still held at the end are counted at their length
so far and marked).
"""

from collections import defaultdict

import numpy as np

from recordings import model_episode_args, recorded_episodes


def sizes(parents):
    """Assembly size of each limb from its parent array (None: a root)."""
    n = len(parents)
    root = list(range(n))
    for i in range(n):
        j, seen = i, 0
        while parents[j] is not None and seen <= n:
            j, seen = parents[j], seen + 1
        root[i] = j
    count = defaultdict(int)
    for r in root:
        count[r] += 1
    return [count[r] for r in root]


def main():
    a = model_episode_args()
    speed_by_size = defaultdict(list)
    lifetimes, open_at_end = [], 0
    for k, d in recorded_episodes(a.limbs_bin, ["--model", a.model], a.episodes, a.steps):
        fr, dt, L = d["frames"], d["dt"], d["limb"]["length"]
        par = [[l["parent"] for l in f["limbs"]] for f in fr]
        n = len(par[0])
        for t in range(1, len(fr)):
            s = sizes(par[t - 1])
            for i in range(n):
                speed_by_size[s[i]].append(fr[t]["limbs"][i]["reward"] / dt / L)
        start = [None] * n
        for t in range(1, len(fr)):
            for i in range(n):
                if par[t - 1][i] is None and par[t][i] is not None:
                    start[i] = t
                elif par[t - 1][i] is not None and par[t][i] is None and start[i] is not None:
                    lifetimes.append(t - start[i])
                    start[i] = None
        for i in range(n):
            if start[i] is not None:
                lifetimes.append(len(fr) - start[i])
                open_at_end += 1
        print(f"episode {k}: normalised score {d['summary']['normalized_score']:.2f}")
    total = sum(len(v) for v in speed_by_size.values())
    print("| assembly size | share of limb-steps | mean speed (limb lengths/s) |")
    print("|---|---|---|")
    for s in sorted(speed_by_size):
        v = speed_by_size[s]
        print(f"| {s} | {len(v) / total:.1%} | {np.mean(v):.3f} |")
    lt = np.array(lifetimes)
    print(f"docks: {len(lt)} ({open_at_end} still held at the end); lifetime in frames "
          f"(0.02 s), p50 / p90 / p99 / max: {np.percentile(lt, 50):.0f} / {np.percentile(lt, 90):.0f} / "
          f"{np.percentile(lt, 99):.0f} / {lt.max()}; share of docks lasting <= 5 frames: "
          f"{np.mean(lt <= 5):.1%}")


if __name__ == "__main__":
    main()
