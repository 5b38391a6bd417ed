"""The B-spline smoothing's control spacing against the executed trajectory's duration (dev split).

For each spacing (a multiple of the space's step size; today's default is 2x), every dev problem is solved by
apf-rrt-connect with Dijkstra shortening and B-spline smoothing at that spacing (at most 20,000 iterations and
no time limit, the bench's seed per problem: the raw and shortened paths are the same for every spacing), and
the final path is timed with certified blends as :func:`manip_planner.plan` does. Reported per spacing: solved,
median s/rad and duration, median length, smoothing time, verification fallbacks and unproven trajectories.

    python benchmarks/smoothing_spacing.py --out results/trajectory/smoothing-spacing-dev.json

Tune on ``dev`` only.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from manip_planner import solve
from manip_planner.atomic import write_text
from manip_planner.bench.problems import problem_seed, select_problems
from manip_planner.errors import InvalidStateError
from manip_planner.execution.blend_certify import certify_path
from manip_planner.execution.trajectory import TimeParameterization, time_parameterize
from manip_planner.planners import make_planner
from manip_planner.postprocess.bspline import BSplineSmoothing
from manip_planner.postprocess.pipeline import Pipeline
from manip_planner.postprocess.shortcut import DijkstraShortcut
from manip_planner.query.budget import Budget

MAX_ITERATIONS = 20000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--multiples", default="0.5,1,1.5,2,3,4,6")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    multiples = [float(x) for x in args.multiples.split(",")]
    settings = TimeParameterization()
    rows: dict[float, list[dict]] = {m: [] for m in multiples}
    for prob in select_problems("mbm", "dev"):
        space = prob.world()
        for m in multiples:
            pipe = Pipeline((DijkstraShortcut(), BSplineSmoothing(control_spacing=m * space.default_step_size)))
            try:
                r = solve(space, np.array(prob.start), np.array(prob.goal), make_planner("apf-rrt-connect"), pipe,
                          seed=problem_seed(prob, 0), budget=Budget(time_limit=None, max_iterations=MAX_ITERATIONS))
            except InvalidStateError:
                break
            if not r.solved:
                rows[m].append({"problem": prob.name, "solved": False})
                continue
            proof = certify_path(space, r.path, settings)
            traj = time_parameterize(r.path, space.robot.velocity_limits, space.robot.acceleration_limits, settings,
                                     proof.blends)
            length = float(np.linalg.norm(np.diff(r.path, axis=0), axis=1).sum())
            rows[m].append({"problem": prob.name, "solved": True, "duration_s": traj.duration, "length_rad": length,
                            "smooth_s": r.stage_times.get("smoothed", 0.0), "fallbacks": list(r.verification_fallbacks),
                            "proven": proof.proven})
    table = {}
    for m, rs in rows.items():
        ok = [x for x in rs if x["solved"]]
        d = np.array([x["duration_s"] for x in ok])
        L = np.array([x["length_rad"] for x in ok])
        table[str(m)] = {"solved": len(ok), "queries": len(rs), "median_s_per_rad": float(np.median(d / L)),
                         "median_duration_s": float(np.median(d)), "median_length_rad": float(np.median(L)),
                         "median_smooth_ms": 1e3 * float(np.median([x["smooth_s"] for x in ok])),
                         "fallbacks": sum(bool(x["fallbacks"]) for x in ok),
                         "unproven": sum(x["proven"] is not True for x in ok)}
        print(f"x{m}: {table[str(m)]}", flush=True)
    runs = {str(m): r for m, r in rows.items()}
    write_text(args.out, json.dumps({"split": "dev", "step_multiples": table, "runs": runs}, indent=1) + "\n")


if __name__ == "__main__":
    main()
