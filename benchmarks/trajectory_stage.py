"""The trajectory stage on the MotionBenchMaker Panda problems (issue 21's targets), in one process.

For every problem of the split, :func:`manip_planner.plan` (apf-rrt-connect, its defaults, playback off) is
run once, and ``solve`` alone once more on the same seed. Per solved query: the timing's time
(``time_parameterize``), the proof's time (``trajectory_check``: blends and straight parts), the
trajectory's duration and s/rad, whether it was proven free, the corners blended, and two ratios of
``plan()`` to solving: within the same ``plan()`` call (its stages) and of the two separate calls (wall
clock), and the stage once more in CPU time (``time.process_time``: the machine is shared, and wall times
carry the other processes' load). With ``--bench DIR`` the same figures are also read from a ``manip-planner bench`` run's records
(every planner's final path gets the same trajectory stage there, OMPL's simplified paths included).

    python benchmarks/trajectory_stage.py --split dev --out results/trajectory/dev.json
    python benchmarks/trajectory_stage.py --bench bench_runs/traj-dev --out results/trajectory/dev-bench.json

Tune on ``dev`` only; the lead measures ``eval`` with the frozen defaults.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from manip_planner import plan, solve
from manip_planner.atomic import write_text
from manip_planner.bench.problems import problem_seed, select_problems
from manip_planner.bench.records import load_runs
from manip_planner.errors import InvalidStateError
from manip_planner.execution.blend_certify import certify_path
from manip_planner.execution.trajectory import TimeParameterization, time_parameterize
from manip_planner.planners import make_planner
from manip_planner.query.budget import Budget

SOLVE_STAGES = ("depart", "plan", "shortened", "smoothed", "verify")
TRAJECTORY_STAGES = ("trajectory_check", "time_parameterize")


def _stats(xs: list[float], scale: float = 1.0) -> dict[str, float | int | None]:
    a = np.asarray([x for x in xs if x is not None], dtype=float) * scale
    if not len(a):
        return {"n": 0, "median": None, "p95": None, "max": None}
    return {"n": int(len(a)), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def run_split(split: str, time_limit: float) -> dict[str, object]:
    rows = []
    settings = TimeParameterization()
    for prob in select_problems("mbm", split):
        space = prob.world()
        seed = problem_seed(prob, 0)
        start, goal = np.array(prob.start), np.array(prob.goal)
        try:
            t0 = time.perf_counter()
            solo = solve(space, start, goal, make_planner("apf-rrt-connect"), None, seed=seed,
                         budget=Budget(time_limit=time_limit))
            solo_wall = time.perf_counter() - t0
        except InvalidStateError:  # an endpoint outside the joint limits: refused before any work
            continue
        t0 = time.perf_counter()
        out = plan(space.robot, space.scene, start, goal, seed=seed, time_limit=time_limit, space=space, playback=None)
        plan_wall = time.perf_counter() - t0
        row = {"problem": prob.name, "status": out.status.value, "solve_status": solo.status.value}
        if out.trajectory is not None:
            t = out.timings
            solve_s = sum(t.get(k, 0.0) for k in SOLVE_STAGES)
            traj_s = sum(t.get(k, 0.0) for k in TRAJECTORY_STAGES)
            length = float(np.linalg.norm(np.diff(out.path, axis=0), axis=1).sum())
            row.update(
                time_param_s=t["time_parameterize"], trajectory_check_s=t["trajectory_check"],
                duration_s=out.trajectory.duration, s_per_rad=out.trajectory.duration / length, length_rad=length,
                proven=out.trajectory_valid, corners=out.trajectory.corners,
                corners_blended=out.trajectory.corners_blended, method=out.trajectory.method,
                clearance_bound_m=out.certificate.clearance_bound, message=out.message,
                stage_ratio=(solve_s + traj_s) / solve_s,
                wall_ratio=plan_wall / solo_wall if solo.solved else None,
            )
            # the same stage again, in CPU time (the machine is shared: wall times carry other processes' load)
            c0 = time.process_time()
            proof = certify_path(space, out.path, settings)
            c1 = time.process_time()
            time_parameterize(out.path, space.robot.velocity_limits, space.robot.acceleration_limits, settings,
                              proof.blends)
            c2 = time.process_time()
            row.update(time_param_cpu_s=c2 - c1, trajectory_check_cpu_s=c1 - c0)
        rows.append(row)
        print(f"{prob.name}: {row['status']}" + (f", timing {1e3 * row['time_param_s']:.2f} ms, proof "
              f"{1e3 * row['trajectory_check_s']:.1f} ms, {row['s_per_rad']:.3f} s/rad, x{row['stage_ratio']:.2f}"
              if "s_per_rad" in row else ""), flush=True)
    timed = [r for r in rows if "s_per_rad" in r]
    return {
        "split": split, "time_limit_s": time_limit, "problems": len(rows), "timed": len(timed),
        "time_param_ms": _stats([r["time_param_s"] for r in timed], 1e3),
        "trajectory_check_ms": _stats([r["trajectory_check_s"] for r in timed], 1e3),
        "time_param_cpu_ms": _stats([r["time_param_cpu_s"] for r in timed], 1e3),
        "trajectory_check_cpu_ms": _stats([r["trajectory_check_cpu_s"] for r in timed], 1e3),
        "s_per_rad": _stats([r["s_per_rad"] for r in timed]),
        "duration_s": _stats([r["duration_s"] for r in timed]),
        "above_1_s_per_rad": sum(r["s_per_rad"] > 1.0 for r in timed),
        "unproven": sum(r["proven"] is not True for r in timed),
        "corners": sum(r["corners"] for r in timed), "corners_blended": sum(r["corners_blended"] for r in timed),
        "plan_over_solve_stages": _stats([r["stage_ratio"] for r in timed]),
        "plan_over_solve_wall": _stats([r["wall_ratio"] for r in timed]),
        "runs": rows,
    }


def from_bench(folder: Path) -> dict[str, object]:
    """The trajectory columns of a ``manip-planner bench`` run, per planner (solved runs only)."""
    out: dict[str, object] = {"bench": str(folder)}
    by: dict[str, list[dict]] = {}
    for r in load_runs(folder):
        if r.get("solved") and r.get("trajectory_s_per_rad") is not None:
            by.setdefault(r["planner"], []).append(r)
    for planner, rs in sorted(by.items()):
        out[planner] = {
            "timed": len(rs),
            "time_param_ms": _stats([r["time_param_s"] for r in rs], 1e3),
            "trajectory_check_ms": _stats([r.get("trajectory_check_s") for r in rs], 1e3),
            "s_per_rad": _stats([r["trajectory_s_per_rad"] for r in rs]),
            "above_1_s_per_rad": sum(r["trajectory_s_per_rad"] > 1.0 for r in rs),
            "unproven": sum(r.get("trajectory_proven") is not True for r in rs),
            "clearance_bound_min_mm": 1e3 * min((r["trajectory_clearance_bound_m"] for r in rs
                                                 if r.get("trajectory_proven") is True), default=float("nan")),
            "clearance_1khz_min_mm": 1e3 * min(r["trajectory_clearance_1khz"] for r in rs
                                               if r.get("trajectory_clearance_1khz") is not None),
            "playbacks_touching": sum((r.get("playback_contact_steps") or 0) > 0 for r in rs),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="dev", choices=("dev", "eval"))
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--bench", type=Path, help="summarise this manip-planner bench run instead")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    result = from_bench(args.bench) if args.bench else run_split(args.split, args.time_limit)
    write_text(args.out, json.dumps(result, indent=1) + "\n")
    summary = {k: v for k, v in result.items() if k != "runs"}
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
