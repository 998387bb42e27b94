"""MuJoCo reference of limbs' arena step, for BENCHMARKS.md's physics ratios.

Builds a MuJoCo model of a scene that `limbs bench --dump-scenes DIR` wrote (the same ground
boxes, capsules of the same length, radius and mass at the same spawn poses, the same time
step and gravity) and steps it the way `limbs bench` steps the arena: every step each limb
gets a random torque (uniform in +-max_torque about its two axes across the limb, in the
limb frame, as the bare-Rapier peer), and with p = 0.1 links: the nearest free child end
within the magnet range is connected to its parent end by a `connect` equality constraint
(pre-declared for every ordered pair, switched on through `eq_active`; no cycles, one parent
per child), and with p = 0.02 unlinks its child. The angular speed is capped after each
step as limbs caps it. No sensors, observations or rewards: MuJoCo does the physics only.

Solver settings: one `mj_step` per env step (dt = the scene's), integrator implicitfast,
Newton solver with MuJoCo's defaults (100 iterations, tolerance 1e-8), pyramidal friction
cones (MuJoCo's default). Limbs collide with the ground but not with each other: MuJoCo
cannot switch a pair's contacts off at run time, and a docked pair's capsule tips overlap by
construction, so limb-limb contacts are off for every pair. limbs keeps them on for
undocked pairs, so MuJoCo does less work here than limbs does: its figure is an upper bound.

    python bench/mujoco/arena.py DIR/standup.json [--steps 20000] [--repeats 3]

Needs `pip install mujoco numpy`; never a dependency of the build or the tests.
"""

import argparse
import json
import time
from pathlib import Path

import mujoco
import numpy as np


def model_xml(scene):
    l = scene["limb"]
    half = 0.5 * l["length"] - l["radius"]
    n = len(scene["limbs"])
    g = scene["gravity"]
    parts = [
        f'<mujoco model="{scene["scenario"]}">',
        f'<option timestep="{scene["dt"]}" gravity="0 0 {-g}" integrator="implicitfast" solver="Newton"/>',
        "<worldbody>",
    ]
    for k, b in enumerate(scene["boxes"]):
        lo, hi = np.array(b["min"]), np.array(b["max"])
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        parts.append(
            f'<geom name="ground{k}" type="box" pos="{c[0]} {c[1]} {c[2]}" size="{h[0]} {h[1]} {h[2]}" '
            f'friction="{b["friction"]} 0.005 0.0001" condim="3" contype="1" conaffinity="2"/>'
        )
    for i, s in enumerate(scene["limbs"]):
        p = s["position"]
        x, y, z, w = s["orientation_xyzw"]
        perp = l["mass"] * (3 * l["radius"] ** 2 + l["length"] ** 2) / 12
        axial = 0.5 * l["mass"] * l["radius"] ** 2
        parts.append(
            f'<body name="limb{i}" pos="{p[0]} {p[1]} {p[2]}" quat="{w} {x} {y} {z}">'
            f'<freejoint/><inertial pos="0 0 0" mass="{l["mass"]}" diaginertia="{perp} {perp} {axial}"/>'
            f'<geom type="capsule" fromto="0 0 {-half} 0 0 {half}" size="{l["radius"]}" '
            f'friction="{scene["friction"]} 0.005 0.0001" contype="2" conaffinity="1" mass="0"/>'
            f'<site name="parent{i}" pos="0 0 {0.5 * l["length"]}"/><site name="child{i}" pos="0 0 {-0.5 * l["length"]}"/>'
            f'<site name="frame{i}"/>'
            "</body>"
        )
    parts.append("</worldbody><equality>")
    for i in range(n):
        for j in range(n):
            if i != j:  # limb i's parent end holds limb j's child end
                parts.append(
                    f'<connect name="dock{i}_{j}" site1="parent{i}" site2="child{j}" active="false"/>'
                )
    parts.append("</equality><actuator>")
    for i in range(n):
        for axis, gear in (("x", "0 0 0 1 0 0"), ("y", "0 0 0 0 1 0")):
            parts.append(f'<motor name="m{i}{axis}" site="frame{i}" gear="{gear}" ctrlrange="-1 1"/>')
    parts.append("</actuator></mujoco>")
    return "\n".join(parts)


class Arena:
    def __init__(self, scene, seed):
        self.scene = scene
        self.model = mujoco.MjModel.from_xml_string(model_xml(scene))
        self.model.actuator_gear[:, 3:] *= scene["limb"]["max_torque"]
        self.data = mujoco.MjData(self.model)
        self.n = len(scene["limbs"])
        self.rng = np.random.default_rng(seed)
        self.parent_of = [-1] * self.n  # parent limb of each limb's child end
        self.child_of = [-1] * self.n  # the limb docked on each parent end
        self.eq = {}
        for i in range(self.n):
            for j in range(self.n):
                if i != j:
                    self.eq[(i, j)] = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, f"dock{i}_{j}")
        self.parent_site = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, f"parent{i}") for i in range(self.n)]
        self.child_site = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, f"child{i}") for i in range(self.n)]
        self.cap = scene["limb"]["max_angular_speed"]
        self.reach = scene["limb"]["magnet_range"]
        self.t = 0
        # Scenes written before `max_steps` was dumped: the arena's default episode length.
        self.max_steps = scene.get("max_steps", 5000)
        mujoco.mj_forward(self.model, self.data)

    def root(self, k):
        while self.parent_of[k] >= 0:
            k = self.parent_of[k]
        return k

    def morphology(self):
        d = self.data
        for i in range(self.n):
            r = self.rng.random()
            if r < 0.02 and self.child_of[i] >= 0:  # unlink
                j = self.child_of[i]
                d.eq_active[self.eq[(i, j)]] = 0
                self.child_of[i], self.parent_of[j] = -1, -1
            elif r < 0.1 and self.child_of[i] < 0:  # link the nearest free child end
                p = d.site_xpos[self.parent_site[i]]
                best, best_d = -1, self.reach
                for j in range(self.n):
                    if j == i or self.parent_of[j] >= 0 or self.root(i) == j:
                        continue
                    dist = np.linalg.norm(d.site_xpos[self.child_site[j]] - p)
                    if dist < best_d:
                        best, best_d = j, dist
                if best >= 0:
                    d.eq_active[self.eq[(i, best)]] = 1
                    self.child_of[i], self.parent_of[best] = best, i

    def reset(self):
        mujoco.mj_resetData(self.model, self.data)
        self.parent_of = [-1] * self.n
        self.child_of = [-1] * self.n
        mujoco.mj_forward(self.model, self.data)

    def step(self):
        """One env step; returns the seconds spent inside mj_step."""
        self.t += 1
        if self.t % self.max_steps == 0:
            self.reset()
        self.morphology()
        self.data.ctrl[:] = self.rng.uniform(-1.0, 1.0, size=self.model.nu)
        t0 = time.perf_counter()
        mujoco.mj_step(self.model, self.data)
        spent = time.perf_counter() - t0
        w = self.data.qvel.reshape(self.n, 6)[:, 3:]
        speed = np.linalg.norm(w, axis=1, keepdims=True)
        w *= np.minimum(1.0, self.cap / np.maximum(speed, 1e-12))
        return spent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", type=Path, nargs="+")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"MuJoCo {mujoco.__version__}, {args.steps} steps after 500 warm-up, best of {args.repeats}")
    print()
    print("| scenario | limbs | MuJoCo mj_step steps/s (best) | (median) | Python loop steps/s (best) | contacts per step | docks held |")
    print("|---|---|---|---|---|---|---|")
    for path in args.scenes:
        scene = json.loads(path.read_text())
        inside, loop, contacts, docks = [], [], 0, 0
        for r in range(args.repeats):
            a = Arena(scene, r)
            for _ in range(500):
                a.step()
            spent = 0.0
            t0 = time.perf_counter()
            for _ in range(args.steps):
                spent += a.step()
                if r == 0:
                    contacts += a.data.ncon
                    docks += int(a.data.eq_active.sum())
            loop.append(args.steps / (time.perf_counter() - t0))
            inside.append(args.steps / spent)
        inside.sort()
        loop.sort()
        print(
            f"| {scene['scenario']} | {len(scene['limbs'])} | {inside[-1]:.0f} | {inside[len(inside) // 2]:.0f} "
            f"| {loop[-1]:.0f} | {contacts / args.steps:.1f} | {docks / args.steps:.1f} |"
        )


if __name__ == "__main__":
    main()
