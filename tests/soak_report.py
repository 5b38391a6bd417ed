"""Soak run (issue 6 item 7): many consecutive queries in one process on mixed worlds.

Run directly for the figures in RELIABILITY.md::

    /work/venv/bin/python tests/soak_report.py --queries 2000 --json soak.json

or through pytest: ``pytest -m soak tests/test_soak.py -s``.

Every query's outcome is accounted for; every returned path (each stage's and
the final one) is re-checked with the independent fine check of
``planning_support``; wall time is compared with the query's budget; RSS is
sampled before the run, after a warm-up and at the end.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import resource
import sys
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import planning_support as ps  # noqa: E402

from manip_planner import Budget, Circle, Maze2D, Rectangle, solve  # noqa: E402

#: Seconds a query may exceed its time limit before it counts as an overrun.
SLACK = {"maze": 0.05, "arm": 0.1}
#: RSS is compared from this query on (after caches and first-use allocations settle).
WARMUP = 200
#: MBM dev problems the arm part draws from (family, id).
ARM_POOL = (("box", 1), ("box", 2), ("bookshelf_small", 1), ("table_pick", 3), ("bookshelf_tall", 2))


def rss_mb() -> float:
    """Current resident set size, MB."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:  # pragma: no cover - non-Linux
        return float("nan")


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def random_maze(rng: np.random.Generator) -> Maze2D:
    w, h = rng.uniform(10, 60), rng.uniform(10, 40)
    circles = [Circle(rng.uniform(0, w), rng.uniform(0, h), rng.uniform(0.2, 4.0)) for _ in range(rng.integers(0, 15))]
    rects = []
    for _ in range(rng.integers(0, 8)):
        x, y = rng.uniform(0, w), rng.uniform(0, h)
        rects.append(Rectangle(x, y, x + rng.uniform(0.1, w / 4), y + rng.uniform(0.1, h / 4)))
    return Maze2D(w, h, circles=circles, rectangles=rects, step_size=rng.uniform(0.3, 2.0))


class Soak:
    def __init__(self, seed: int, arm: bool) -> None:
        self.rng = np.random.default_rng(seed)
        self.study = ps.build_world(ps.MAZE_RECIPE)
        self.enclosed = ps.enclosed_goal_maze()
        self.maze_random = random_maze(self.rng)
        self.arm = arm and ps.arm_available()
        self.arm_checks = {}
        if self.arm:
            for fam, pid in ARM_POOL:
                recipe = ("mbm", fam, pid)
                self.arm_checks[recipe] = ps.ArmIndependentCheck(ps.build_world(recipe))

    def next_query(self, i: int):
        """(kind, world label, space, start, goal, checker, time limit)."""
        rng = self.rng
        u = rng.uniform()
        if self.arm and u < 0.2:
            recipe = ("mbm", *ARM_POOL[rng.integers(len(ARM_POOL))])
            space = ps.build_world(recipe)
            check = self.arm_checks[recipe]
            if rng.uniform() < 0.5:
                start, goal = ps.mbm_endpoints(recipe[1], recipe[2])
            else:  # random valid endpoints in that scene
                picks = []
                while len(picks) < 2:
                    q = space.sample(rng)
                    if check.state_ok(q):
                        picks.append(q)
                start, goal = picks
            return "arm", f"mbm/{recipe[1]}-{recipe[2]}", space, start, goal, check.first_bad_segment, 0.5
        if u < 0.25:
            m, s, g = self.enclosed
            check = lambda p, m=m: ps.maze_first_bad_segment(m, p)  # noqa: E731
            return "maze", "enclosed", m, s, g, check, float(rng.choice([0.01, 0.03]))
        if u < 0.55:
            if i % 50 == 0:
                self.maze_random = random_maze(rng)
            m = self.maze_random
            s, g = (rng.uniform([0, 0], [m.width, m.height]) for _ in range(2))  # may be in collision
            return "maze", "random-maze", m, s, g, (lambda p, m=m: ps.maze_first_bad_segment(m, p)), 0.1
        m = self.study
        if u < 0.65:
            n = int(rng.choice([1, 3]))
            s, g = m.configurations[f"case{n}_start"], m.configurations[f"case{n}_goal"]
        else:
            s, g = ps.random_free_points(m, rng, 2)
        return "maze", "study-maze", m, s, g, (lambda p, m=m: ps.maze_first_bad_segment(m, p)), 0.25


def run_soak(n: int = 2000, seed: int = 0, arm: bool = True, progress: bool = False) -> dict:
    soak = Soak(seed, arm)
    planners = list(ps.PLANNERS)
    statuses = collections.Counter()
    per_world = collections.defaultdict(collections.Counter)
    crashes: list[str] = []
    invalid_final: list[str] = []
    invalid_stage: list[str] = []
    overruns: list[tuple[str, float, float]] = []
    worst_over = {"maze": 0.0, "arm": 0.0}
    rss0, peak0 = rss_mb(), peak_rss_mb()
    rss_warm = None
    t_start = time.perf_counter()
    for i in range(n):
        if i == WARMUP:
            rss_warm = rss_mb()
        kind, label, space, start, goal, check, limit = soak.next_query(i)
        pid = planners[i % len(planners)]
        t0 = time.perf_counter()
        try:
            r = solve(space, start, goal, ps.planner(pid), seed=int(soak.rng.integers(2**31)),
                      budget=Budget(time_limit=limit))
        except Exception as exc:  # noqa: BLE001 - counted, never expected
            crashes.append(f"{i} {label} {pid}: {type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
            statuses["crash"] += 1
            continue
        elapsed = time.perf_counter() - t0
        statuses[r.status.value] += 1
        per_world[label][r.status.value] += 1
        worst_over[kind] = max(worst_over[kind], elapsed - limit)
        if elapsed > limit + SLACK[kind]:
            overruns.append(
                (
                    f"{i} {label} {pid} {r.status.value} {dict((k, round(v, 3)) for k, v in r.stage_times.items())}",
                    limit,
                    round(elapsed, 4),
                )
            )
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
        if progress and (i + 1) % 100 == 0:
            print(f"{i + 1}/{n} queries, {time.perf_counter() - t_start:.0f} s, RSS {rss_mb():.1f} MB", file=sys.stderr)
    rss_end, peak_end = rss_mb(), peak_rss_mb()
    return {
        "queries": n,
        "seed": seed,
        "arm_included": soak.arm,
        "wall_time_s": round(time.perf_counter() - t_start, 1),
        "statuses": dict(statuses),
        "accounted": sum(statuses.values()),
        "per_world": {k: dict(v) for k, v in per_world.items()},
        "crashes": len(crashes),
        "crash_details": crashes[:10],
        "invalid_final_paths": len(invalid_final),
        "invalid_final_details": invalid_final[:20],
        "invalid_stage_paths": len(invalid_stage),
        "invalid_stage_details": invalid_stage[:20],
        "budget_overruns": len(overruns),
        "overrun_details": overruns[:20],
        "slack_s": SLACK,
        "worst_overrun_s": {k: round(v, 4) for k, v in worst_over.items()},
        "rss_mb": {"start": round(rss0, 1), "after_warmup": round(rss_warm or rss0, 1), "end": round(rss_end, 1)},
        "peak_rss_mb": {"start": round(peak0, 1), "end": round(peak_end, 1)},
        "rss_growth_after_warmup_mb": round(rss_end - (rss_warm or rss0), 1),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-arm", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    summary = run_soak(args.queries, args.seed, arm=not args.no_arm, progress=True)
    text = json.dumps(summary, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    ok = summary["crashes"] == 0 and summary["invalid_final_paths"] == 0 and summary["accounted"] == summary["queries"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
