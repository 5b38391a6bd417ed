"""Time and size of a rerun recording of a large synthetic arm result.

The issue's target: a result of 5,000 tree nodes and a 10 s trajectory at
500 Hz records in under 1 s into a file under 50 MB. The result is synthetic
(random Panda configurations joined into two trees, a straight-line motion),
so that the figure measures recording alone, not planning.

    python benchmarks/bench_recording.py [--nodes 5000] [--seconds 10] [--rate 500] [--out DIR] [--repeat 3]

Prints one line per repetition and the best time. Also records a maze result
of the same tree size for comparison.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from manip_planner.query.result import PlanResult, Status, TreeData
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import Obstacle, Scene
from manip_planner.viz.arm import record_arm_result
from manip_planner.viz.maze import record_maze
from manip_planner.viz.targets import RecordingTarget
from manip_planner.spaces.maze2d import load_maze


def random_tree(rng: np.random.Generator, root: np.ndarray, n: int, lower: np.ndarray, upper: np.ndarray) -> TreeData:
    """``n`` random nodes within the bounds, each joined to a random earlier node; iterations increasing."""
    nodes = rng.uniform(lower, upper, size=(n, len(root)))
    nodes[0] = root
    parents = np.concatenate([[-1], (rng.random(n - 1) * np.arange(1, n)).astype(np.int64)])
    iterations = np.sort(rng.integers(0, n, size=n))
    iterations[0] = 0
    return TreeData(nodes, parents, iterations)


def synthetic_result(rng: np.random.Generator, start: np.ndarray, goal: np.ndarray, lower, upper, nodes: int) -> PlanResult:
    half = nodes // 2
    trees = (random_tree(rng, start, half, lower, upper), random_tree(rng, goal, nodes - half, lower, upper))
    raw = np.linspace(start, goal, 40)
    paths = {"raw": raw, "shortened": raw[[0, 20, 39]], "smoothed": np.linspace(start, goal, 200)}
    return PlanResult(Status.SOLVED, "synthetic", start, goal, paths=paths, path=paths["smoothed"],
                      stage_times={"plan": 0.1}, iterations=nodes, trees=trees, seed=0, verified=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=5000, help="tree nodes over both trees (default 5000)")
    ap.add_argument("--seconds", type=float, default=10.0, help="trajectory duration, s (default 10)")
    ap.add_argument("--rate", type=float, default=500.0, help="trajectory rate, Hz (default 500)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions (default 3)")
    ap.add_argument("--out", type=Path, default=None, help="folder for the .rrd files (default: a temporary one)")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    robot = load_robot("panda")
    scene = Scene.from_primitives([
        Obstacle.box((0.5, 0.0, 0.2), (0.2, 0.3, 0.02), name="table"),
        Obstacle.cylinder((0.4, 0.3, 0.4), 0.05, 0.4, name="post"),
        Obstacle.sphere((0.3, -0.3, 0.6), 0.08, name="ball"),
    ], name="bench")
    start = robot.configurations.get("home", (robot.lower + robot.upper) / 2)
    goal = np.clip(np.asarray(start) + 0.8, robot.lower, robot.upper)
    result = synthetic_result(rng, np.asarray(start, float), goal, robot.lower, robot.upper, args.nodes)
    steps = int(round(args.seconds * args.rate))
    times = np.arange(steps) / args.rate
    s = 0.5 - 0.5 * np.cos(np.pi * times / times[-1])
    positions = np.asarray(start)[None] + s[:, None] * (goal - np.asarray(start))[None]

    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        best = float("inf")
        for i in range(args.repeat):
            path = out / f"bench_arm_{i}.rrd"
            t0 = time.perf_counter()
            info = record_arm_result(result, robot, scene, target=RecordingTarget.file(path), times=times,
                                     positions=positions)
            dt = time.perf_counter() - t0
            best = min(best, dt)
            print(f"arm  run {i}: {dt:.3f} s, {info.size_bytes / 1e6:.2f} MB "
                  f"({args.nodes} tree nodes, {steps} trajectory steps, {len(info.entities)} entities)")
        print(f"arm  best: {best:.3f} s (target < 1 s), file {info.size_bytes / 1e6:.2f} MB (target < 50 MB)")

        maze = load_maze()
        lo, hi = np.zeros(2), np.array([maze.width, maze.height])
        mres = synthetic_result(rng, np.array([2.0, 2.0]), np.array([48.0, 24.0]), lo, hi, args.nodes)
        path = out / "bench_maze.rrd"
        t0 = time.perf_counter()
        info = record_maze(mres, maze, target=RecordingTarget.file(path))
        print(f"maze: {time.perf_counter() - t0:.3f} s, {info.size_bytes / 1e6:.2f} MB ({args.nodes} tree nodes)")


if __name__ == "__main__":
    main()
