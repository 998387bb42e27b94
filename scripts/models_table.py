#!/usr/bin/env python3
"""Prints the run tables of models/README.md from the run folders themselves.

Usage: python3 scripts/models_table.py [models]

For every `<task>/<method>/seed<k>/` (the paper's training tasks; methods in name order,
whatever folders exist) and every
`limb-count/<task>/limbs<k>/` folder that holds a `final.safetensors`, one row:
env steps (the last `global_step` of `metrics.csv`), wall-clock and peak RSS (from the
`/usr/bin/time -v` lines in `train.log`), the commit the binary was built from (the
"binary built from" part of `command.txt`'s revision line; for older runs the checkout's
revision) and the final periodic evaluation (`normalized_mean` of the last `eval.csv` row).
Nothing is typed by hand, so the table cannot drift from the runs.
"""

import csv
import os
import re
import sys

TASKS = ["standup", "standup-wind", "locomotion"]


def last_row(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows[-1] if rows else None


def time_field(log, name):
    with open(log, errors="replace") as f:
        for line in f:
            if name in line:
                return line.rsplit(": ", 1)[1].strip()
    return None


def revision(command_txt):
    with open(command_txt) as f:
        text = f.read()
    built = re.search(r"binary built from ([0-9a-f]+)", text)
    if built:
        return built.group(1)
    checkout = re.search(r"git revision: ([0-9a-f]+)", text)
    return checkout.group(1) if checkout else "?"


def row(label, run):
    steps = int(last_row(os.path.join(run, "metrics.csv"))["global_step"])
    log = os.path.join(run, "train.log")
    wall = rss = "?"
    if os.path.exists(log):
        wall = time_field(log, "Elapsed (wall clock)") or "?"
        wall = re.sub(r"\.\d+$", "", wall)
        kb = time_field(log, "Maximum resident set size")
        rss = f"{int(kb) // 1024} MB" if kb else "?"
    final = last_row(os.path.join(run, "eval.csv"))
    score = f"{float(final['normalized_mean']):.3f}" if final else "?"
    rev = revision(os.path.join(run, "command.txt"))
    return f"| {label} | {steps:,} | {wall} | {rss} | {rev} | {score} |"


def seeds(folder, prefix):
    if not os.path.isdir(folder):
        return []
    found = []
    for name in os.listdir(folder):
        m = re.fullmatch(prefix + r"(\d+)", name)
        if m and os.path.exists(os.path.join(folder, name, "final.safetensors")):
            found.append((int(m.group(1)), name))
    return [name for _, name in sorted(found)]


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "models"
    header = (
        "| {} | env steps | wall-clock | peak RSS | binary built from | final evaluation |\n"
        "|---|---|---|---|---|---|"
    )
    print(header.format("task / method / seed"))
    for task in TASKS:
        task_dir = os.path.join(root, task)
        methods = sorted(os.listdir(task_dir)) if os.path.isdir(task_dir) else []
        for method in methods:
            folder = os.path.join(task_dir, method)
            for seed in seeds(folder, "seed"):
                print(row(f"{task} / {method} / {seed}", os.path.join(folder, seed)))
    print()
    print(header.format("run"))
    for task in TASKS:
        folder = os.path.join(root, "limb-count", task)
        for run in seeds(folder, "limbs"):
            print(row(f"limb-count / {task} / {run}", os.path.join(folder, run)))


if __name__ == "__main__":
    main()
