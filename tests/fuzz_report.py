"""Fuzz run (issue 14): many fuzzed arm and maze queries in one process, with independent oracles.

Run directly for the figures in RELIABILITY.md (counts are parameters; ``--max-seconds`` bounds the
run, and the JSON says how many queries actually ran)::

    python tests/fuzz_report.py --arm 100000 --maze 100000 --max-seconds 600 --json fuzz.json

or through pytest (marker ``soak``): ``FUZZ_ARM=100000 FUZZ_MAZE=100000 pytest -m soak tests/test_fuzz.py``.

Worlds
    maze: random maps (0-25 circles, 0-12 rectangles, random step size) redrawn every 25 queries,
    endpoints anywhere (possibly in collision or outside obstacles' gaps).
    arm (Panda): a new scene every 25 queries, in turn *random* (2-12 boxes and spheres around the
    arm), *thin-plate* (a 4 mm plate across the workspace plus a few boxes) and *tight* (20-40
    small boxes near the arm); endpoints random valid ones or random anywhere (may collide).

Oracles (they never use the space's own checks)
    maze: exact. Each segment of a returned path is tested against every circle (distance from
    the centre to the segment, in closed form) and every rectangle (Liang-Barsky clipping),
    and every waypoint against the map's bounds, written here from the geometry alone.
    arm: ``planning_support.ArmIndependentCheck``: a separate zero-margin MuJoCo model, states
    every resolution / 8 along each segment, joint limits (50 µm depth tolerance).

Per query: no exception (a crash), a solved path that passes the oracle with exact endpoints,
every stage's path too, and wall time within the time limit plus the slack. An overrun is also
timed in CPU time, so that one caused by other processes taking the CPU (wall time over, CPU
time within the slack) can be told from one of the planner's own. RSS is sampled every 500
queries.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import planning_support as ps  # noqa: E402
from soak_report import peak_rss_mb, rss_mb  # noqa: E402
from manip_planner import Budget, Circle, Maze2D, Rectangle, solve  # noqa: E402

#: Seconds a query may exceed its time limit before it counts as an overrun.
SLACK = {"maze": 0.05, "arm": 0.1}
#: Queries between two redraws of a world.
REDRAW = 25
#: Queries before RSS is taken as the baseline of "flat memory".
WARMUP = 500


# ----------------------------------------------------------------------------- exact maze oracle
def _segment_hits_circle(a: np.ndarray, b: np.ndarray, c: Circle) -> bool:
    """True when the closed segment ``ab`` has a point strictly inside the circle."""
    d = b - a
    dd = float(d @ d)
    p = np.array([c.x, c.y])
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((p - a) @ d) / dd))
    q = a + t * d
    return float((q - p) @ (q - p)) < c.radius * c.radius


def _segment_hits_rectangle(a: np.ndarray, b: np.ndarray, r: Rectangle) -> bool:
    """True when the segment ``ab`` meets the open rectangle (Liang-Barsky clipping)."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for p, q in ((-d[0], a[0] - r.x_min), (d[0], r.x_max - a[0]), (-d[1], a[1] - r.y_min), (d[1], r.y_max - a[1])):
        if p == 0.0:
            if q <= 0.0:
                return False
            continue
        t = q / p
        if p < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 >= t1:
            return False
    return True


def maze_exact_bad_segment(maze: Maze2D, path: np.ndarray) -> int | None:
    """Index of the first segment (``-1`` for a waypoint outside the map) that meets an obstacle."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or not np.all(np.isfinite(path)):
        return -1
    if np.any(path < 0.0) or np.any(path[:, 0] > maze.width) or np.any(path[:, 1] > maze.height):
        return -1
    for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
        if any(_segment_hits_circle(a, b, c) for c in maze.circles):
            return i
        if any(_segment_hits_rectangle(a, b, r) for r in maze.rectangles):
            return i
    return None


def random_maze(rng: np.random.Generator) -> Maze2D:
    w, h = rng.uniform(10, 80), rng.uniform(10, 50)
    circles = [Circle(rng.uniform(0, w), rng.uniform(0, h), rng.uniform(0.1, 5.0)) for _ in range(rng.integers(0, 26))]
    rects = []
    for _ in range(rng.integers(0, 13)):
        x, y = rng.uniform(0, w), rng.uniform(0, h)
        rects.append(Rectangle(x, y, min(w, x + rng.uniform(0.05, w / 3)), min(h, y + rng.uniform(0.05, h / 3))))
    return Maze2D(w, h, circles=circles, rectangles=rects, step_size=rng.uniform(0.2, 3.0))


# ----------------------------------------------------------------------------- arm scenes
ARM_KINDS = ("random", "thin-plate", "tight")


def random_arm_scene(kind: str, rng: np.random.Generator):
    from manip_planner.scene.scene import Obstacle, Scene

    obstacles = []

    def ring_point(r_lo: float, r_hi: float, z_lo: float, z_hi: float) -> tuple[float, float, float]:
        r, th = rng.uniform(r_lo, r_hi), rng.uniform(-math.pi, math.pi)
        return (r * math.cos(th), r * math.sin(th), rng.uniform(z_lo, z_hi))

    if kind == "random":
        for _ in range(rng.integers(2, 13)):
            if rng.uniform() < 0.7:
                obstacles.append(Obstacle.box(ring_point(0.35, 0.9, 0.0, 1.0), tuple(rng.uniform(0.02, 0.15, 3))))
            else:
                obstacles.append(Obstacle.sphere(ring_point(0.35, 0.9, 0.0, 1.0), float(rng.uniform(0.03, 0.15))))
    elif kind == "thin-plate":
        th = rng.uniform(-math.pi, math.pi)
        centre = (0.55 * math.cos(th), 0.55 * math.sin(th), rng.uniform(0.2, 0.7))
        quat = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
        obstacles.append(Obstacle.box(centre, (0.002, 0.3, 0.3), quat))  # 4 mm thick
        for _ in range(rng.integers(0, 4)):
            obstacles.append(Obstacle.box(ring_point(0.4, 0.9, 0.0, 1.0), tuple(rng.uniform(0.02, 0.1, 3))))
    else:  # tight
        for _ in range(rng.integers(20, 41)):
            obstacles.append(Obstacle.box(ring_point(0.3, 0.75, 0.05, 0.9), tuple(rng.uniform(0.01, 0.04, 3))))
    return Scene.from_primitives(obstacles, name=f"fuzz-{kind}")


class Fuzz:
    def __init__(self, seed: int, arm: bool) -> None:
        self.rng = np.random.default_rng(seed)
        self.maze = random_maze(self.rng)
        self.arm = arm and ps.arm_available()
        self.arm_space = self.arm_check = None
        self.arm_kind = ARM_KINDS[0]
        self.arm_count = 0

    def maze_query(self, i: int):
        if i % REDRAW == 0:
            self.maze = random_maze(self.rng)
        m = self.maze
        s, g = (self.rng.uniform([0, 0], [m.width, m.height]) for _ in range(2))
        limit = float(self.rng.choice([0.01, 0.05, 0.1]))
        return "maze", "random-maze", m, s, g, (lambda p, m=m: maze_exact_bad_segment(m, p)), limit

    def arm_query(self, i: int):
        from manip_planner.robot.loader import load_robot
        from manip_planner.spaces.arm import ArmSpace

        rng = self.rng
        if i % REDRAW == 0 or self.arm_space is None:
            self.arm_kind = ARM_KINDS[(i // REDRAW) % len(ARM_KINDS)]
            scene = random_arm_scene(self.arm_kind, rng)
            self.arm_space = ArmSpace(load_robot("panda"), scene)
            self.arm_check = ps.ArmIndependentCheck(self.arm_space)
        space, check = self.arm_space, self.arm_check
        if rng.uniform() < 0.8:
            picks = []
            for _ in range(200):
                q = space.sample(rng)
                if check.state_ok(q):
                    picks.append(q)
                    if len(picks) == 2:
                        break
            while len(picks) < 2:
                picks.append(space.sample(rng))
            start, goal = picks
        else:
            start, goal = space.sample(rng), space.sample(rng)  # may collide
        limit = float(rng.choice([0.05, 0.2, 0.5]))
        return "arm", f"arm-{self.arm_kind}", space, start, goal, check.first_bad_segment, limit


def run_fuzz(arm_queries: int, maze_queries: int, seed: int = 0, max_seconds: float | None = None,
             progress: bool = False) -> dict:
    """Interleave the queries (maze and arm in proportion to their counts) until both counts are
    reached or ``max_seconds`` have passed; returns the figures."""
    fuzz = Fuzz(seed, arm=arm_queries > 0)
    if not fuzz.arm:
        arm_queries = 0
    planners = list(ps.PLANNERS)
    done = {"maze": 0, "arm": 0}
    statuses = collections.defaultdict(collections.Counter)
    crashes: list[str] = []
    invalid_final: list[str] = []
    invalid_stage: list[str] = []
    overruns: list[tuple[str, float, float, float]] = []  # (query, limit, wall s, CPU s)
    cpu_overruns: list[tuple[str, float, float, float]] = []  # also beyond the slack in CPU time
    worst_over = {"maze": -math.inf, "arm": -math.inf}
    rss = [(0, round(rss_mb(), 1))]
    peak0 = peak_rss_mb()
    t_start = time.perf_counter()
    stopped_by_time = False
    i = 0
    while done["maze"] < maze_queries or done["arm"] < arm_queries:
        if max_seconds is not None and time.perf_counter() - t_start > max_seconds:
            stopped_by_time = True
            break
        # pick the kind whose share is furthest behind
        want_arm = arm_queries > 0 and (done["arm"] / arm_queries <= done["maze"] / max(maze_queries, 1)
                                        or done["maze"] >= maze_queries)
        kind = "arm" if want_arm and done["arm"] < arm_queries else "maze"
        try:
            kind, label, space, start, goal, check, limit = (fuzz.arm_query if kind == "arm" else fuzz.maze_query)(done[kind])
        except Exception as exc:  # noqa: BLE001 - building a world must not crash either
            crashes.append(f"{i} building a {kind} world: {type(exc).__name__}: {exc}")
            done[kind] += 1
            i += 1
            continue
        pid = planners[i % len(planners)]
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            r = solve(space, start, goal, ps.planner(pid), seed=int(fuzz.rng.integers(2**31)),
                      budget=Budget(time_limit=limit))
        except Exception as exc:  # noqa: BLE001 - counted, never expected
            crashes.append(f"{i} {label} {pid}: {type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
            statuses[kind]["crash"] += 1
            done[kind] += 1
            i += 1
            continue
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        statuses[kind][r.status.value] += 1
        worst_over[kind] = max(worst_over[kind], elapsed - limit)
        if elapsed > limit + SLACK[kind]:
            overruns.append((f"{i} {label} {pid} {r.status.value}", limit, round(elapsed, 4), round(cpu, 4)))
            if cpu > limit + SLACK[kind]:
                cpu_overruns.append(overruns[-1])
        if r.solved:
            if r.path is None or check(r.path) is not None or not (
                np.array_equal(r.path[0], r.start) and np.array_equal(r.path[-1], r.goal)
            ):
                invalid_final.append(f"{i} {label} {pid}")
            for stage, p in r.paths.items():
                if check(p) is not None:
                    invalid_stage.append(f"{i} {label} {pid} {stage}")
        elif r.path is not None:
            invalid_final.append(f"{i} {label} {pid}: a path with status {r.status.value}")
        done[kind] += 1
        i += 1
        if i % 500 == 0:
            rss.append((i, round(rss_mb(), 1)))
            if progress:
                print(f"{i} queries ({done['maze']} maze, {done['arm']} arm), {time.perf_counter() - t_start:.0f} s, "
                      f"RSS {rss[-1][1]} MB", file=sys.stderr)
    rss.append((i, round(rss_mb(), 1)))
    after_warmup = next((v for n, v in rss if n >= WARMUP), rss[-1][1])
    return {
        "queries_asked": {"maze": maze_queries, "arm": arm_queries},
        "queries_run": dict(done),
        "stopped_by_time_limit": stopped_by_time,
        "max_seconds": max_seconds,
        "seed": seed,
        "wall_time_s": round(time.perf_counter() - t_start, 1),
        "statuses": {k: dict(v) for k, v in statuses.items()},
        "crashes": len(crashes),
        "crash_details": crashes[:10],
        "invalid_final_paths": len(invalid_final),
        "invalid_final_details": invalid_final[:20],
        "invalid_stage_paths": len(invalid_stage),
        "invalid_stage_details": invalid_stage[:20],
        "budget_overruns": len(overruns),
        "budget_overruns_in_cpu_time": len(cpu_overruns),
        "overrun_details": overruns[:20],
        "slack_s": SLACK,
        "worst_overrun_s": {k: (round(v, 4) if v > -math.inf else None) for k, v in worst_over.items()},
        "rss_mb_samples": rss,
        "rss_growth_after_warmup_mb": round(rss[-1][1] - after_warmup, 1),
        "peak_rss_mb": {"start": round(peak0, 1), "end": round(peak_rss_mb(), 1)},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", type=int, default=100_000, help="arm queries (default 10^5)")
    ap.add_argument("--maze", type=int, default=100_000, help="maze queries (default 10^5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-seconds", type=float, default=None, help="stop after this long (the JSON says how many ran)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    summary = run_fuzz(args.arm, args.maze, args.seed, args.max_seconds, progress=True)
    text = json.dumps(summary, indent=2)
    print(text)
    if args.json:
        from manip_planner.atomic import write_text

        write_text(args.json, text + "\n")
    ok = summary["crashes"] == 0 and summary["invalid_final_paths"] == 0 and summary["invalid_stage_paths"] == 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
