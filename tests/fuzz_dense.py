"""Arm fuzzing with the dense oracle (issue 22): random Panda cells, every final path proven by
:class:`manip_planner.testing.dense.DenseOracle` (coal distances and a Lipschitz bound between samples).

Run directly (one process; ``--max-seconds`` bounds the run, the JSON says how many queries ran)::

    python tests/fuzz_dense.py --arm 100000 --max-seconds 3600 --json results/round4/fuzz_dense.json

Cells (a new one every 25 queries, kinds in turn): ``random``, ``thin-plate`` and ``tight`` (the obstacle sets of
``fuzz_report.py``), ``held`` (a box in the hand, sometimes a second one on the forearm), ``grasp`` (a box at the
hand's place in a random valid configuration, which the gripper may touch within 0.3 rad of it; the query goes
there), ``mjcf`` (an MJCF file: a plane drawn small and tilted a little, boxes, a capsule and a mesh). Padding per
cell: 0, the robot's 3 mm or 1 cm. Endpoints: random valid ones, or random anywhere (they may collide).

Per query: no exception (crash); wall time within the limit plus :data:`SLACK_S` (an overrun, also timed in CPU);
a solved path starts and ends at the query's endpoints and passes the dense oracle at the cell's padding, its
departures at their own floor ``max(0, d - 1 mm)`` (an invalid path). Target: 0 crashes, 0 invalid paths.
(The run in ``results/soundness/fuzz_dense.json`` checked departures at zero padding: the floor came after it.)
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import planning_support as ps  # noqa: E402
from fuzz_report import random_arm_scene  # noqa: E402

from manip_planner import Budget, solve  # noqa: E402

#: Seconds a query may exceed its time limit before it counts as an overrun.
SLACK_S = 0.1
#: Queries per cell.
REDRAW = 25
KINDS = ("random", "thin-plate", "tight", "held", "grasp", "mjcf")
PADDINGS = (0.0, 0.003, 0.01)


def _mjcf_cell(rng: np.random.Generator, folder: Path, i: int) -> Path:
    """An MJCF file of static geoms: a small tilted plane below the arm, boxes, a capsule, a mesh."""
    z = rng.uniform(-0.3, -0.02)
    tilt = rng.uniform(-0.15, 0.15)
    geoms = [f'<geom name="floor" type="plane" size="0.2 0.2 0.1" pos="0 0 {z:.4f}" euler="{tilt:.4f} 0 0"/>']
    for k in range(int(rng.integers(1, 6))):
        r, th = rng.uniform(0.35, 0.85), rng.uniform(-math.pi, math.pi)
        pos = f"{r * math.cos(th):.4f} {r * math.sin(th):.4f} {rng.uniform(0.0, 0.9):.4f}"
        size = " ".join(f"{s:.4f}" for s in rng.uniform(0.02, 0.12, 3))
        geoms.append(f'<geom name="box{k}" type="box" size="{size}" pos="{pos}" euler="0 0 {th:.3f}"/>')
    r, th = rng.uniform(0.4, 0.8), rng.uniform(-math.pi, math.pi)
    geoms.append(f'<geom name="bar" type="capsule" size="0.03" fromto="{r * math.cos(th):.3f} {r * math.sin(th):.3f} '
                 f'0.2 {r * math.cos(th):.3f} {r * math.sin(th):.3f} 0.7"/>')
    verts = " ".join(f"{v:.4f}" for v in rng.uniform(-0.06, 0.06, (8, 3)).ravel())
    r, th = rng.uniform(0.4, 0.8), rng.uniform(-math.pi, math.pi)
    text = (f'<mujoco model="fuzz{i}"><asset><mesh name="rock" vertex="{verts}"/></asset><worldbody>'
            + "".join(geoms)
            + f'<geom name="rock" type="mesh" mesh="rock" pos="{r * math.cos(th):.3f} {r * math.sin(th):.3f} 0.4"/>'
            + "</worldbody></mujoco>")
    path = folder / f"cell{i}.xml"
    path.write_text(text)
    return path


class Cells:
    """Random cells and queries, all from one generator."""

    def __init__(self, seed: int, folder: Path) -> None:
        from manip_planner.robot.loader import load_robot

        self.rng = np.random.default_rng(seed)
        self.robot = load_robot("panda")
        self.folder = folder
        self.space = self.oracle = None
        self.kind = KINDS[0]

    def _cell(self, n: int):
        import warnings

        from manip_planner.scene.cell import HeldObject
        from manip_planner.scene.obstacle import Obstacle
        from manip_planner.scene.scene import Scene, load_scene
        from manip_planner.spaces.arm import ArmSpace
        from manip_planner.testing.dense import DenseOracle

        rng = self.rng
        self.kind = KINDS[n % len(KINDS)]
        padding = float(PADDINGS[int(rng.integers(len(PADDINGS)))])
        self.goal = None
        if self.kind in ("random", "thin-plate", "tight"):
            scene = random_arm_scene(self.kind, rng)
        elif self.kind == "held":
            scene = random_arm_scene("random", rng)
            half = tuple(rng.uniform([0.01, 0.01, 0.02], [0.04, 0.04, 0.06]))
            held = [HeldObject(Obstacle.box((0.0, 0.0, 0.15), half), "panda_hand", name="parcel")]
            if rng.uniform() < 0.5:
                held.append(HeldObject(Obstacle.box((0.0, 0.0, 0.0), (0.15, 0.03, 0.03)), "panda_link5", name="bar"))
            scene = dataclasses.replace(scene, held=tuple(held))
        elif self.kind == "grasp":
            base = random_arm_scene("random", rng)
            bare = ArmSpace(self.robot, base, padding=padding)
            for _ in range(200):
                q = bare.sample(rng)
                if bare.is_valid(q):
                    break
            hand, R = self.robot.link_poses(q)["panda_hand"]
            target = Obstacle.box(tuple(hand + R @ np.array([0.0, 0.0, 0.1])), (0.02, 0.02, 0.02), name="target")
            scene = Scene.from_primitives(list(base.obstacles) + [target], name="fuzz-grasp",
                                          configurations={"panda": {"grip": tuple(q)}})
            scene = scene.allow("gripper", "target", near="grip", within=0.3)
            self.goal = q
        else:
            scene = load_scene(_mjcf_cell(rng, self.folder, n))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # static contacts of the base with a plane are reported, not errors
            self.space = ArmSpace(self.robot, scene, padding=padding)
        self.oracle = DenseOracle(self.space)

    def query(self, i: int):
        if i % REDRAW == 0 or self.space is None:
            self._cell(i // REDRAW)
        space, rng = self.space, self.rng
        picks = []
        if rng.uniform() < 0.85:
            for _ in range(200):
                q = space.sample(rng)
                if space.with_padding(0.0).is_valid(q):
                    picks.append(q)
                    if len(picks) == 2:
                        break
        while len(picks) < 2:
            picks.append(space.sample(rng))
        start, goal = picks
        if self.goal is not None and rng.uniform() < 0.7:
            goal = self.goal
        return space, start, goal, float(rng.choice([0.05, 0.2]))


def run(arm: int, seed: int = 0, max_seconds: float | None = None, progress: bool = False) -> dict:
    from manip_planner.testing.dense import departure_paddings

    folder = Path(tempfile.mkdtemp(prefix="fuzz_dense_"))
    cells = Cells(seed, folder)
    planners = list(ps.PLANNERS)
    statuses: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    crashes, invalid, overruns, cpu_overruns, fallbacks = [], [], [], [], []
    checked = oracle_states = 0
    t_start = time.perf_counter()
    stopped = False
    i = 0
    while i < arm:
        if max_seconds is not None and time.perf_counter() - t_start > max_seconds:
            stopped = True
            break
        try:
            space, start, goal, limit = cells.query(i)
        except Exception as exc:  # noqa: BLE001 - building a cell must not crash either
            crashes.append(f"{i} building a {cells.kind} cell: {type(exc).__name__}: {exc}")
            cells.space = None
            i += 1
            continue
        label = f"{i} {cells.kind} pad={space.padding:g}"
        pid = planners[i % len(planners)]
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            r = solve(space, start, goal, ps.planner(pid), seed=int(cells.rng.integers(2**31)),
                      budget=Budget(time_limit=limit))
        except Exception as exc:  # noqa: BLE001 - counted, never expected
            crashes.append(f"{label} {pid}: {type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
            statuses[cells.kind]["crash"] += 1
            i += 1
            continue
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        statuses[cells.kind][r.status.value] += 1
        if wall > limit + SLACK_S:
            overruns.append((f"{label} {pid} {r.status.value}", limit, round(wall, 4), round(cpu, 4)))
            if cpu > limit + SLACK_S:
                cpu_overruns.append(overruns[-1])
        if r.verification_fallbacks:
            fallbacks.append(f"{label} {pid}: {r.verification_fallbacks}")
        if r.solved:
            path = r.path
            if path is None or not (np.array_equal(path[0], start) and np.array_equal(path[-1], goal)):
                invalid.append(f"{label} {pid}: endpoints")
            else:
                before = cells.oracle.states
                rep = cells.oracle.check(path, segment_padding=departure_paddings(space, cells.oracle, path))
                oracle_states += cells.oracle.states - before
                checked += 1
                if not rep.ok:
                    invalid.append(f"{label} {pid}: {rep.violation}; path {np.round(path, 9).tolist()}")
        i += 1
        if progress and i % 250 == 0:
            print(f"{i} queries, {checked} paths proven, {len(invalid)} invalid, {len(crashes)} crashes, "
                  f"{time.perf_counter() - t_start:.0f} s", file=sys.stderr, flush=True)
    return {
        "queries_asked": arm,
        "queries_run": i,
        "stopped_by_time_limit": stopped,
        "max_seconds": max_seconds,
        "seed": seed,
        "wall_time_s": round(time.perf_counter() - t_start, 1),
        "statuses": {k: dict(v) for k, v in statuses.items()},
        "final_paths_checked_by_dense_oracle": checked,
        "oracle_states": oracle_states,
        "crashes": len(crashes),
        "crash_details": crashes[:10],
        "invalid_final_paths": len(invalid),
        "invalid_details": invalid[:20],
        "verification_fallbacks": len(fallbacks),
        "fallback_details": fallbacks[:20],
        "budget_overruns": len(overruns),
        "budget_overruns_in_cpu_time": len(cpu_overruns),
        "overrun_details": overruns[:20],
        "slack_s": SLACK_S,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-seconds", type=float, default=None)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    summary = run(args.arm, args.seed, args.max_seconds, progress=True)
    text = json.dumps(summary, indent=2)
    print(text)
    if args.json:
        from manip_planner.atomic import write_text

        write_text(args.json, text + "\n")
    return 0 if summary["crashes"] == 0 and summary["invalid_final_paths"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
