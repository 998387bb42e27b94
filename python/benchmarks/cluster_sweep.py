"""A sweep on the local Ray instance against the same runs back to back.

Each round runs every trial of the sweep file with ``limbs train`` one after another, then
the whole sweep through ``limbs.cluster.run_sweep`` on a local Ray instance of ``--cpus``
CPUs (started and stopped inside the round, its start-up timed apart), and checks that both
made the same runs (metrics without the steps-per-second column). Prints per round the two
wall-clocks and their ratio, and per trial the Ray overhead: its span in the store (from the
trial's first call to its folder written) less its ``limbs train`` process, and the bytes and
seconds its checkpoints and run folder took to travel.

    python python/benchmarks/cluster_sweep.py --limbs target/release/limbs [--sweep sweeps/demo.toml] [--rounds 2]
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import tempfile
import time

from limbs import cluster


def back_to_back(sweep: cluster.Sweep, limbs: str, runs: pathlib.Path) -> float:
    t0 = time.perf_counter()
    for t in sweep.trials:
        cfg = runs / f"{t.relpath.replace('/', '+')}.toml"
        cfg.parent.mkdir(parents=True, exist_ok=True)
        cfg.write_text(t.config_text)
        cmd = [limbs, "train", "--config", str(cfg), "--seed", str(t.seed)]
        cmd += [a for o in t.overrides for a in ("--set", o)]
        folder = runs / t.relpath
        cmd += ["--runs-dir", str(folder.parent), "--name", folder.name, "--quiet"]
        subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--limbs", required=True, help="the limbs binary (a release build)")
    p.add_argument("--sweep", default=str(pathlib.Path(__file__).resolve().parents[2] / "sweeps" / "demo.toml"))
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--cpus", type=int, default=2)
    args = p.parse_args()
    import ray

    sweep = cluster.Sweep.load(args.sweep)
    print(f"sweep {args.sweep}: {len(sweep.trials)} trials, CPUs per trial {[t.threads for t in sweep.trials]}")
    for r in range(args.rounds):
        with tempfile.TemporaryDirectory(prefix="limbs-bench-") as tmp:
            tmp = pathlib.Path(tmp)
            b2b = back_to_back(sweep, args.limbs, tmp / "b2b")
            t0 = time.perf_counter()
            cluster.connect(num_cpus=args.cpus)
            init_s = time.perf_counter() - t0
            res = cluster.run_sweep(sweep, str(tmp / "ray"), limbs_bin=args.limbs, verbose=0)
            t1 = time.perf_counter()
            ray.shutdown()
            shutdown_s = time.perf_counter() - t1
            same = all(cluster.run_metrics(tmp / "ray" / t.relpath) == cluster.run_metrics(tmp / "b2b" / t.relpath) for t in sweep.trials)
            print(
                f"round {r}: back to back {b2b:.1f} s; Ray sweep {res.wall_s:.1f} s "
                f"(+ {init_s:.1f} s to start the local instance, {shutdown_s:.1f} s to stop it); "
                f"back to back / sweep = {b2b / res.wall_s:.2f}, with start-up {b2b / (res.wall_s + init_s):.2f}; "
                f"same runs: {same}"
            )
            for rel, t in sorted(res.timings.items()):
                span = t["finished"] - t["started"]
                print(
                    f"  {rel}: limbs train {t['train_s']:.2f} s, span in the store {span:.2f} s, "
                    f"overhead {span - t['train_s']:.2f} s; checkpoints {t['transfer_bytes'] / 1e6:.2f} MB in "
                    f"{t['transfer_s']:.3f} s; run folder {t['final_bytes'] / 1e6:.2f} MB in {t['final_transfer_s']:.3f} s"
                )
            first = min(t["started"] for t in res.timings.values())
            last = max(t["finished"] for t in res.timings.values())
            print(f"  Tune's own time around the trials: {res.wall_s - (last - first):.2f} s of the sweep's {res.wall_s:.1f} s")


if __name__ == "__main__":
    main()
