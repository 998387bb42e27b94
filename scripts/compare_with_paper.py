#!/usr/bin/env python3
"""Prints the side-by-side tables of RESULTS.md: `limbs suite`'s results/results.json
beside the paper's Tables 1 and 2, both normalised by limb length.

Usage: python3 scripts/compare_with_paper.py [results/results.json]

The paper's numbers are copied from its LaTeX source (Tables 1 and 2, "tab:resultsGenA" and
"tab:resultsGenB"). Its stand-up scores are sums over 1200 steps of the top height in Unity
units and its locomotion scores distances in Unity units; its limb was about 3 units long
(magnet range 4.0 units = 1.33 limb lengths). So stand-up is divided by 1200 x 3 and
locomotion by 3. Ours are the suite's normalised scores: mean over seeds of each seed's
mean over 50 episodes, ± the std over seeds (over episodes when there is one seed).
"""

import json
import statistics
import sys

UNIT = 3.0  # the paper's limb length, Unity units
STEPS = 1200

# scenario -> (DGN, monolithic dynamic, monolithic fixed): the paper's raw scores (None: n/a)
PAPER = {
    "standup": (17518, 4104, 5351),
    "standup-more": (19796, None, None),
    "standup-fewer": (10839, None, None),
    "standup-water-more": (16871, None, None),
    "standup-winds": (16803, 3923, 4531),
    "standup-strong-winds": (15853, 3937, 4961),
    "standup-wind": (18423, 4176, 4500),
    "standup-wind-more": (15351, None, None),
    "standup-wind-strong": (17384, 4010, 4507),
    "standup-wind-water-more-strong": (17068, None, None),
    "locomotion": (8.71, 0.96, 2.96),
    "locomotion-more": (5.47, None, None),
    "locomotion-fewer": (6.64, None, None),
    "locomotion-water-more": (6.57, None, None),
    "locomotion-hurdles": (6.39, -0.77, -3.12),
    "locomotion-gaps": (3.25, -0.32, 2.09),
    "locomotion-bimodal": (6.62, -0.56, -0.44),
    "locomotion-stairs": (6.6, -8.8, -3.65),
    "locomotion-valley": (5.29, 0.47, -1.35),
}

SECTIONS = [
    ("standup", "standup", ["standup-more", "standup-fewer", "standup-water-more",
                            "standup-winds", "standup-strong-winds"]),
    ("standup-wind", "standup-wind", ["standup-wind-more", "standup-wind-strong",
                                      "standup-wind-water-more-strong"]),
    ("locomotion", "locomotion", ["locomotion-more", "locomotion-fewer",
                                  "locomotion-water-more", "locomotion-hurdles",
                                  "locomotion-gaps", "locomotion-bimodal",
                                  "locomotion-stairs", "locomotion-valley"]),
]
METHODS = ["dgn", "monolithic-dynamic", "monolithic-fixed"]
# Methods of the paper's Figure 4 and appendix that its tables leave out: ours only.
EXTRA = ["dgn-nomsg", "dgn-static"]


def paper_norm(task, raw):
    if raw is None:
        return None
    return raw / (STEPS * UNIT) if task.startswith("standup") else raw / UNIT


def ours(cells, task, method, scenario):
    """(mean, spread, seeds) over seeds, or None."""
    here = [c for c in cells if c["task"] == task and c["method"] == method
            and c["scenario"] == scenario and c.get("limbs") is None
            and c["normalized"] is not None]
    if not here:
        return None
    means = [c["normalized"]["mean"] for c in here]
    m = statistics.fmean(means)
    s = statistics.pstdev(means) if len(means) > 1 else here[0]["normalized"]["std"]
    return m, s, len(means)


def pct(x, base):
    return f" ({100 * x / base:.0f}%)" if base is not None and base > 1e-9 else ""


def cell(o, base, is_training):
    """One of our table cells: mean ± spread (seeds), % of the training score retained."""
    if o is None:
        return " n/a |" if base is not None else " - |"
    seeds = f", {o[2]} seeds" if o[2] > 1 else ""
    b = base[0] if base is not None and not is_training else None
    return f" {o[0]:.3f} ± {o[1]:.3f}{seeds}{pct(o[0], b)} |"


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else "results/results.json"
    cells = json.load(open(path))["cells"]
    for task, training, zero in SECTIONS:
        print(f"\n### {task}\n")
        head = "| environment |"
        for m in METHODS:
            head += f" {m} here | paper |"
        extra = [m for m in EXTRA if ours(cells, task, m, training) is not None]
        for m in extra:
            head += f" {m} here |"
        print(head)
        print("|---|" + "---|---|" * len(METHODS) + "---|" * len(extra))
        bases = {m: ours(cells, task, m, training) for m in METHODS + extra}
        pbases = {m: paper_norm(task, PAPER[training][i]) for i, m in enumerate(METHODS)}
        for scen in [training] + zero:
            row = f"| `{scen}` |"
            for i, m in enumerate(METHODS):
                row += cell(ours(cells, task, m, scen), bases[m], scen == training)
                p = paper_norm(task, PAPER[scen][i])
                pb = pbases[m] if scen != training else None
                row += " n/a |" if p is None else f" {p:.2f}{pct(p, pb)} |"
            for m in extra:
                row += cell(ours(cells, task, m, scen), bases[m], scen == training)
            print(row)


if __name__ == "__main__":
    main()
