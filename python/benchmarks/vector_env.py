"""Throughput of the Python vector environment: `limbs.LimbsVectorEnv` stepping a batch
of stand-up arenas with random actions drawn as `limbs bench`'s random controller draws
them (torques uniform in [-1, 1], link with p = 0.1, unlink with p = 0.02; drawn 64 steps
per NumPy call), so that both measure the same physics. Prints one line per repetition and the best, in env steps/s
summed over the batch (the figure `limbs bench` reports for its batch).

    python python/benchmarks/vector_env.py [--envs 16] [--threads 2] [--steps 20000] [--repeats 3]
"""

import argparse
import time

import numpy as np

import limbs


# 2p - 1 for the link (p = 0.1) and unlink (p = 0.02) columns: u < p exactly when 2u - 1 < 2p - 1.
_DECISION_EDGES = np.array([0.1, 0.02], dtype=np.float32) * 2 - 1


def random_actions(rng, shape):
    """Random actions of ``shape`` (..., 5) as float32, from one uniform draw: torques
    uniform in [-1, 1], link +1 with p = 0.1 and unlink +1 with p = 0.02 (else -1)."""
    a = rng.random(shape, dtype=np.float32)
    a *= 2
    a -= 1
    decisions = a[..., 3:]
    np.sign(_DECISION_EDGES - decisions, out=decisions)
    return a


def action_stream(rng, shape, block=64):
    """Random actions of ``shape``, one step at a time, drawn ``block`` steps per NumPy call
    (each a C-contiguous view into the block): on a 2-vCPU VM a NumPy call costs microseconds,
    so one draw per step (``random_actions`` on one step's shape: about 18 us) would cost
    more than the Rust controller's whole draw."""
    while True:
        yield from random_actions(rng, (block, *shape))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--steps", type=int, default=20000, help="env steps per repetition (summed over the batch)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--scenario", default="standup")
    p.add_argument("--linger", type=float, default=0.002,
                   help="seconds the stepping threads stay awake after a step (LimbsVectorEnv's linger)")
    args = p.parse_args()
    batch_steps = max(args.steps // args.envs, 50)
    best = 0.0
    for r in range(args.repeats):
        env = limbs.LimbsVectorEnv(num_envs=args.envs, scenario=args.scenario, threads=args.threads,
                                   autoreset_mode="same_step", linger=args.linger)
        rng = np.random.default_rng(r)
        env.reset(seed=r)
        actions = action_stream(rng, (args.envs, env.num_limbs, 5))
        for _ in range(50):
            env.step(next(actions))
        t0 = time.perf_counter()
        for _ in range(batch_steps):
            env.step(next(actions))
        sps = batch_steps * args.envs / (time.perf_counter() - t0)
        best = max(best, sps)
        print(f"repetition {r}: {sps:.0f} env steps/s")
        env.close()
    print(f"best: {best:.0f} env steps/s ({args.envs} x {args.scenario}, {args.threads} threads, "
          f"linger {args.linger} s)")


if __name__ == "__main__":
    main()
