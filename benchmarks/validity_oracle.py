"""Final paths against exact-distance oracles: coal on the exact meshes and zero-margin MuJoCo, every 0.005 rad.

Usage (from the repository's top folder)::

    python benchmarks/validity_oracle.py --out results/validity --fuzz 10000 [--max-seconds S]

Part 1, the MotionBenchMaker Panda eval split: every problem whose start and goal
are valid, planned once per planner (seed = problem id, 1 s). Part 2, fuzzed
queries: the fuzz run's random, thin-plate and tight Panda scenes
(``tests/fuzz_report.py``), a new scene every 25 queries, random valid endpoints.

Every solved query's final path is sampled every 0.005 rad (both ends of every
segment included) and each sample is tested by coal on the URDF's exact meshes
(``tests/arm_support.CoalCheck``: Pinocchio's geometry model, allowed pairs as the
planner's) and by a zero-margin MuJoCo model with no broad phase. A path with any
colliding sample is invalid. Writes ``validity.json`` and ``validity.md`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from manip_planner.atomic import write_text

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from arm_support import MBM, CoalCheck, dense  # noqa: E402
from fuzz_report import random_arm_scene  # noqa: E402
from manip_planner import Budget, solve  # noqa: E402
from manip_planner.collision.mujoco import CollisionChecker  # noqa: E402
from manip_planner.scene.scene import load_mbm_problems  # noqa: E402
from manip_planner.spaces.arm import ArmSpace  # noqa: E402

SPACING = 0.005
FAMILIES = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick")


def check(space: ArmSpace, path: np.ndarray) -> dict:
    coal = CoalCheck(space.robot, space.scene)
    mj = CollisionChecker(space.robot, space.scene)
    qs = dense(np.asarray(path, dtype=float), SPACING)
    coal_bad = sum(not coal.state_free(q) for q in qs)
    mj_bad = sum(not mj.is_free(q) for q in qs)
    return {"samples": int(len(qs)), "coal_bad": int(coal_bad), "mujoco_bad": int(mj_bad)}


def run_query(space, start, goal, planner, seed) -> dict:
    r = solve(space, start, goal, planner, seed=seed, budget=Budget(time_limit=1.0))
    rec = {"planner": planner, "status": r.status.value}
    if r.solved:
        rec.update(check(space, r.path))
    return rec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/validity")
    ap.add_argument("--fuzz", type=int, default=10000, help="fuzzed queries (part 2)")
    ap.add_argument("--planners", default="apf-rrt-connect,rrt-connect")
    ap.add_argument("--max-seconds", type=float, default=None, help="stop part 2 after this long (the count is reported)")
    ap.add_argument("--seed", type=int, default=20261215)
    ap.add_argument("--skip-eval", action="store_true", help="run part 2 only (e.g. more fuzzed queries, another seed)")
    args = ap.parse_args()
    planners = args.planners.split(",")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    t0 = time.time()
    for fam in () if args.skip_eval else FAMILIES:
        for p in load_mbm_problems(MBM / f"{fam}.json"):
            if p.split != "eval":
                continue
            space = ArmSpace(p.robot, p.scene)
            if not (space.is_valid(np.array(p.start)) and space.is_valid(np.array(p.goal))):
                continue
            for planner in planners:
                rows.append({"part": "mbm-eval", "problem": f"{fam}/{p.id}",
                             **run_query(space, p.start, p.goal, planner, p.id)})
        print(f"{fam}: {len(rows)} runs, {time.time() - t0:.0f} s", flush=True)
    rng = np.random.default_rng(args.seed)
    kinds = ("random", "thin-plate", "tight")
    t1 = time.time()
    done = 0
    space = None
    while done < args.fuzz:
        if args.max_seconds is not None and time.time() - t1 > args.max_seconds:
            break
        if done % 25 == 0:
            space = ArmSpace("panda", random_arm_scene(kinds[(done // 25) % 3], rng))
        q = [space.sample(rng) for _ in range(200)]
        q = [x for x in q if space.is_valid(x)]
        if len(q) < 2:
            done += 1
            continue
        planner = planners[done % len(planners)]
        rows.append({"part": "fuzz", "problem": f"fuzz/{done}", **run_query(space, q[0], q[1], planner, done)})
        done += 1
        if done % 500 == 0:
            print(f"fuzz: {done} queries, {time.time() - t1:.0f} s", flush=True)
    summary = {}
    for part in ("mbm-eval", "fuzz"):
        for planner in planners:
            rs = [r for r in rows if r["part"] == part and r["planner"] == planner]
            solved = [r for r in rs if r["status"] == "solved"]
            summary[f"{part}/{planner}"] = {
                "queries": len(rs), "solved": len(solved),
                "invalid_coal": sum(r["coal_bad"] > 0 for r in solved),
                "invalid_mujoco": sum(r["mujoco_bad"] > 0 for r in solved),
                "samples": sum(r["samples"] for r in solved),
            }
    lines = ["# Final paths against exact oracles (every 0.005 rad)", "",
             f"`python benchmarks/validity_oracle.py --out {args.out} --fuzz {args.fuzz} --seed {args.seed}"
             + (f" --max-seconds {args.max_seconds:g}" if args.max_seconds else "")
             + (" --skip-eval" if args.skip_eval else "") + "`", "",
             "| part / planner | queries | solved | samples checked | invalid (coal, exact meshes) | invalid (MuJoCo, zero margin) |",
             "|---|---|---|---|---|---|"]
    for k, v in summary.items():
        lines.append(f"| {k} | {v['queries']} | {v['solved']} | {v['samples']} | {v['invalid_coal']} | {v['invalid_mujoco']} |")
    lines.append("")
    lines.append(f"Fuzzed queries run: {done} of {args.fuzz} asked.")
    for name, text in (("validity.json", json.dumps({"summary": summary, "rows": rows}, indent=1)),
                       ("validity.md", "\n".join(lines) + "\n")):
        write_text(out / name, text)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
