"""Per-query costs of apf-rrt-connect on the MotionBenchMaker Panda dev split (issue 20's targets).

Usage (from the repository's top folder)::

    python benchmarks/query_costs.py --out results/query_costs/NAME [--fields compiled,python] [--seeds 1]
        [--planners 'apf-rrt-connect,apf-rrt-connect(loop=python)']

One process. For every dev problem whose start and goal are valid (at the robot's 3 mm padding), runs
``solve`` (apf-rrt-connect, 1 s budget, verification on, seed = problem id + 1000 * repetition) once per
field variant, the variants interleaved per query so that the machine's load falls on them alike. Reports per
variant: the median RRT iteration cost (plan-stage time over planner iterations, us), the median and p95 of
the full query (plan, shorten, smooth, verify; ms), the success rate, the median path length (rad) and the
median plan-stage time. ``--fields``: the space's APF implementations to compare (``ArmSpace(field=...)``);
``default`` uses whatever the space does by default (for code without the option). ``--planners``: planner
specs to compare (default ``apf-rrt-connect``); the variants are every field with every planner. Writes
``query_costs.json`` (one row per query and variant) and ``query_costs.md`` atomically. With
``--max-iterations N`` the budget is N planner iterations and no time limit, so that the variants' outcomes
(success, length) can be compared without the clock deciding them.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from manip_planner.atomic import write_text

MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"


def _space(problem, field: str):
    from manip_planner.spaces.arm import ArmSpace

    if field == "default":
        return ArmSpace(problem.robot, problem.scene)
    return ArmSpace(problem.robot, problem.scene, field=field)


def _length(path: np.ndarray | None) -> float | None:
    if path is None:
        return None
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def run(fields: list[str], seeds: int, limit: int | None, max_iterations: int | None = None,
        only: set[str] | None = None, planners: tuple[str, ...] = ("apf-rrt-connect",)) -> list[dict]:
    """One row per (problem, seed, field)."""
    import manip_planner as mp
    from manip_planner.planners.spec import parse_planner
    from manip_planner.query.budget import Budget
    from manip_planner.scene.scene import load_mbm_problems

    rows: list[dict] = []
    problems = [p for f in sorted(MBM.glob("*.json")) for p in load_mbm_problems(f) if p.split == "dev"
                and (only is None or f"{p.family}/{p.id}" in only)]
    n_valid = 0
    budget = (Budget(time_limit=1.0) if max_iterations is None
              else Budget(time_limit=None, max_iterations=max_iterations))
    for p in problems:
        spaces = {f: _space(p, f) for f in fields}
        first = spaces[fields[0]]
        if not (first.is_valid(np.array(p.start)) and first.is_valid(np.array(p.goal))):
            continue
        n_valid += 1
        if limit is not None and n_valid > limit:
            break
        for rep in range(seeds):
            for f, planner in ((f, pl) for f in fields for pl in planners):
                t0 = time.perf_counter()
                r = mp.solve(spaces[f], p.start, p.goal, parse_planner(planner).build(spaces[f]),
                             seed=p.id + 1000 * rep, budget=budget)
                wall = time.perf_counter() - t0
                plan = float(r.stage_times.get("plan", 0.0))
                rows.append({
                    "problem": f"{p.family}/{p.id}", "seed": p.id + 1000 * rep,
                    "field": f if len(planners) == 1 else f"{f}/{planner}",
                    "status": r.status.value, "iterations": int(r.iterations), "plan_s": plan,
                    "total_s": float(r.total_time) if hasattr(r, "total_time") else wall, "wall_s": wall,
                    "length": _length(r.path),
                })
    return rows


def summarise(rows: list[dict], fields: list[str]) -> dict[str, dict]:
    out = {}
    for f in fields:
        rs = [r for r in rows if r["field"] == f]
        it = [r["plan_s"] / r["iterations"] * 1e6 for r in rs if r["iterations"] > 0]
        wall = np.array([r["wall_s"] for r in rs]) * 1e3
        lengths = [r["length"] for r in rs if r["length"] is not None]
        out[f] = {
            "queries": len(rs),
            "solved": sum(r["status"] == "solved" for r in rs),
            "iteration_us_median": float(np.median(it)) if it else None,
            "query_ms_median": float(np.median(wall)) if len(wall) else None,
            "query_ms_p95": float(np.percentile(wall, 95)) if len(wall) else None,
            "plan_ms_median": float(np.median([r["plan_s"] for r in rs]) * 1e3) if rs else None,
            "iterations_median": float(np.median([r["iterations"] for r in rs])) if rs else None,
            "length_median": float(np.median(lengths)) if lengths else None,
        }
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/query_costs/latest")
    ap.add_argument("--fields", default="compiled,python", help="comma-separated ArmSpace field= values, or default")
    ap.add_argument("--seeds", type=int, default=1, help="repetitions per problem (seed = id + 1000 * rep)")
    ap.add_argument("--limit", type=int, default=None, help="at most this many valid problems (for a quick look)")
    ap.add_argument("--only", default=None, help="comma-separated problems (scene/id) instead of the whole split")
    ap.add_argument("--planners", default="apf-rrt-connect", help="planner specs, split at top-level commas")
    ap.add_argument("--max-iterations", type=int, default=None,
                    help="an iteration cap and no time limit instead of the 1 s budget (outcomes then do not "
                         "depend on the machine's load)")
    args = ap.parse_args()
    fields = [f.strip() for f in args.fields.split(",") if f.strip()]
    t0 = time.perf_counter()
    only = set(args.only.split(",")) if args.only else None
    from manip_planner.planners.spec import split_top

    planners = tuple(split_top(args.planners))
    rows = run(fields, args.seeds, args.limit, args.max_iterations, only, planners)
    variants = fields if len(planners) == 1 else [f"{f}/{pl}" for f in fields for pl in planners]
    summary = summarise(rows, variants)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"command": f"python benchmarks/query_costs.py --out {args.out} --fields {args.fields} --seeds {args.seeds}"
                       + (f" --limit {args.limit}" if args.limit else "")
                       + (f" --max-iterations {args.max_iterations}" if args.max_iterations else "")
                       + (f" --only {args.only}" if args.only else "")
                       + (f" --planners '{args.planners}'" if len(planners) > 1 else ""),
            "machine": platform.processor() or platform.machine(), "seconds": time.perf_counter() - t0}
    write_text(out / "query_costs.json", json.dumps({"meta": meta, "summary": summary, "rows": rows}, indent=1))
    what = "1 s budget" if args.max_iterations is None else f"at most {args.max_iterations} iterations, no time limit"
    lines = [f"# Query costs, apf-rrt-connect, MBM Panda dev split, 3 mm padding, {what}", "",
             f"`{meta['command']}` ({meta['seconds']:.0f} s, one process, variants interleaved per query).", "",
             "| field | queries | solved | RRT iteration median (us) | query median (ms) | query p95 (ms) "
             "| plan median (ms) | iterations median | length median (rad) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for f, s in summary.items():
        def fmt(x, spec=".1f"):
            return "-" if x is None else format(x, spec)
        lines.append(f"| {f} | {s['queries']} | {s['solved']} | {fmt(s['iteration_us_median'])} | "
                     f"{fmt(s['query_ms_median'])} | {fmt(s['query_ms_p95'])} | {fmt(s['plan_ms_median'])} | "
                     f"{fmt(s['iterations_median'], '.0f')} | {fmt(s['length_median'], '.2f')} |")
    if len(variants) == 2:
        a, b = (summary[f] for f in variants)
        for key in ("iteration_us_median", "query_ms_median", "query_ms_p95", "plan_ms_median"):
            if a[key] and b[key]:
                lines.append(f"\n{key}: {variants[0]} / {variants[1]} = {a[key] / b[key]:.2f}")
    write_text(out / "query_costs.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
