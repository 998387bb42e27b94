"""Where a Python vector-env step goes: per batch step of 16 stand-up arenas, on 1 and 2
threads, the time of `LimbsVectorEnv.step` (the Python wrapper), of the native
`Batch.step` alone, and of drawing the random actions (see vector_env.py).

    python python/benchmarks/step_breakdown.py
"""

import os
import sys
import time

import numpy as np

import limbs

sys.path.insert(0, os.path.dirname(__file__))
from vector_env import random_actions  # noqa: E402

STEPS = 1250

for threads in (1, 2):
    env = limbs.LimbsVectorEnv(num_envs=16, threads=threads, autoreset_mode="same_step")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [random_actions(rng, (16, 6, 5)) for _ in range(STEPS + 50)]
    for a in acts[:50]:
        env.step(a)
    t0 = time.perf_counter()
    for a in acts[50:]:
        env.step(a)
    t1 = time.perf_counter()
    for a in acts[50:]:
        env._batch.step(a)
    t2 = time.perf_counter()
    for _ in range(STEPS):
        random_actions(rng, (16, 6, 5))
    t3 = time.perf_counter()
    us = lambda dt: dt / STEPS * 1e6
    print(f"threads {threads}: env.step {us(t1 - t0):.0f} us, raw Batch.step {us(t2 - t1):.0f} us, "
          f"random_actions {us(t3 - t2):.0f} us")
