"""Shapes of the assemblies a stand-up model builds (issue 13, docs/calibration.md experiment 9).

    python docs/calibration/morphology.py LIMBS_BIN MODEL_DIR [MODEL_DIR ...] [--episodes 5] [-- --set KEY=VALUE ...]

Records `--episodes` sampled episodes of 1200 steps (`limbs record --model
DIR --seed 1000+k`, the model's own training scenario) and prints, per model, the mean over
episodes at the last frame of: the largest assembly's size, its longest chain (limbs from its
deepest limb to its root), the most children any of its limbs holds, and the top height (limb
lengths); and the episode's normalised score.
"""

import argparse
import collections
import gzip
import json
import os
import subprocess
import sys
import tempfile


def tree_shapes(frame):
    par = [l["parent"] for l in frame["limbs"]]
    kids = collections.Counter(p for p in par if p is not None)

    def root(i):
        while par[i] is not None:
            i = par[i]
        return i

    def depth(i):
        d = 1
        while par[i] is not None:
            i, d = par[i], d + 1
        return d

    trees = collections.defaultdict(list)
    for i in range(len(par)):
        trees[root(i)].append(i)
    return sorted(((len(m), max(depth(i) for i in m), max(kids.get(i, 0) for i in m))
                   for m in trees.values()), reverse=True)


def main():
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[:argv.index("--")] if "--" in argv else argv
    p = argparse.ArgumentParser()
    p.add_argument("limbs_bin")
    p.add_argument("models", nargs="+")
    p.add_argument("--episodes", type=int, default=5)
    a = p.parse_args(argv)
    print("model\tsize\tchain\tmax_children\ttop\tscore")
    with tempfile.TemporaryDirectory() as tmp:
        for m in a.models:
            rows = []
            for k in range(a.episodes):
                out = os.path.join(tmp, f"ep{k}.json.gz")
                subprocess.run([a.limbs_bin, "record", "--model", m, "--seed", str(1000 + k),
                                "--out", out, *extra], check=True, capture_output=True)
                d = json.load(gzip.open(out))
                last = d["frames"][-1]
                size, chain, maxkids = tree_shapes(last)[0]
                top = max(max(l["parent_end"][2], l["child_end"][2]) for l in last["limbs"])
                rows.append((size, chain, maxkids, top / d["limb"]["length"],
                             d["summary"]["normalized_score"]))
            mean = [sum(r[i] for r in rows) / len(rows) for i in range(5)]
            print(m + "\t" + "\t".join(f"{v:.2f}" for v in mean), flush=True)


if __name__ == "__main__":
    main()
