"""Every final path of a MotionBenchMaker split checked by the dense oracle (coal, and a Lipschitz bound between
samples): not a grid, every state of the path keeps the padding, departures their own floor.

For each problem with valid endpoints, apf-rrt-connect and rrt-connect plan with their defaults (the bench's
seed per problem; at most ``--max-iterations`` and no time limit, so that the machine's load decides nothing),
and each solved final path goes to :class:`manip_planner.testing.dense.DenseOracle` with its departures at
``max(0, d - 1 mm)`` (as ``tests/test_padding.py`` checks the dev split). Reported: paths checked, paths the
oracle cannot prove (target 0), the smallest proven lower bound of an obstacle distance on paths without
departures, and the states placed. The oracle is independent of the planner's checker (coal on the collision
meshes' hulls, placed by Pinocchio; MuJoCo is not used).

    python benchmarks/dense_eval.py --split eval --out results/round5/dense-eval.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from manip_planner import solve
from manip_planner.atomic import write_text
from manip_planner.bench.problems import problem_seed, select_problems
from manip_planner.errors import InvalidStateError
from manip_planner.planners import make_planner
from manip_planner.query.budget import Budget
from manip_planner.query.departure import DEPARTURE_SLACK
from manip_planner.testing.dense import DenseOracle, departure_paddings

PLANNERS = ("apf-rrt-connect", "rrt-connect")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="eval", choices=("dev", "eval"))
    ap.add_argument("--max-iterations", type=int, default=20000)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    t_start = time.time()
    rows = []
    for prob in select_problems("mbm", args.split):
        space = prob.world()
        oracle = None
        for name in PLANNERS:
            try:
                budget = Budget(time_limit=None, max_iterations=args.max_iterations)
                r = solve(space, np.array(prob.start), np.array(prob.goal), make_planner(name), None,
                          seed=problem_seed(prob, 0), budget=budget)
            except InvalidStateError:
                break
            row = {"problem": prob.name, "planner": name, "solved": bool(r.solved)}
            if r.solved:
                oracle = oracle or DenseOracle(space)
                floors = departure_paddings(space, oracle, r.path, DEPARTURE_SLACK)
                before = oracle.states
                rep = oracle.check(r.path, segment_padding=floors)
                row.update(ok=rep.ok, violation=rep.violation, states=oracle.states - before, departures=len(floors),
                           lower_bound_m=rep.lower_bound if not floors else None)
            rows.append(row)
        if rows and rows[-1]["problem"] == prob.name:
            print(prob.name, [(x["planner"], x.get("ok")) for x in rows if x["problem"] == prob.name], flush=True)
    summary: dict[str, object] = {"split": args.split, "max_iterations": args.max_iterations,
                                  "wall_time_s": time.time() - t_start}
    for name in PLANNERS:
        mine = [x for x in rows if x["planner"] == name]
        checked = [x for x in mine if x["solved"]]
        bounds = [x["lower_bound_m"] for x in checked if x.get("lower_bound_m") is not None]
        summary[name] = {
            "queries": len(mine), "final_paths_checked": len(checked),
            "not_proven": sum(not x["ok"] for x in checked),
            "with_departures": sum(x["departures"] > 0 for x in checked),
            "smallest_lower_bound_without_departures_m": min(bounds) if bounds else None,
            "states": sum(x["states"] for x in checked),
            "violations": [(x["problem"], x["violation"]) for x in checked if not x["ok"]],
        }
    write_text(args.out, json.dumps({**summary, "runs": rows}, indent=1) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
