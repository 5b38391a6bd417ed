"""Choose the default clearance padding from the MotionBenchMaker DEV split (never eval).

For each dev problem and each candidate padding (interleaved per problem, so machine load hits every
candidate alike): plan with ``manip_planner.plan`` (apf-rrt-connect, 1 s budget, the benchmark's seed of
the problem), time-parameterise, play back with PD control, and measure

* success (solved and verified) and the query's time over all planning stages (s);
* the final path's exact clearance (``testing.path_clearance``: ``mj_geomDistance`` of every moving-link /
  obstacle pair, waypoints and states 0.01 rad apart);
* the playback's obstacle-contact steps (MuJoCo at zero margin, every 2 ms step) and its exact clearance
  (``path_clearance`` over the executed positions, every 4th step joined by states 0.01 rad apart);
* the largest tracking error (rad);
* the largest *playback approach*: how much nearer to an obstacle the executed motion came than the planned
  path's clearance (path clearance less playback clearance, over the runs), i.e. what tracking costs.

Usage::

    PYTHONPATH=. python benchmarks/padding_choice.py --out results/padding [--paddings 0,0.002,0.005,0.01]

Writes ``OUT/padding_choice.json`` (every run) and ``OUT/padding_choice.md`` (the table).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from manip_planner.api import plan
from manip_planner.atomic import write_text
from manip_planner.bench.problems import problem_seed, select_problems
from manip_planner.errors import InvalidStateError
from manip_planner.testing import path_clearance

RADIUS = 0.05  #: clearance search radius, m (farther counts as this far)


def run(paddings: list[float], time_limit: float, count: int | None) -> list[dict]:
    problems = select_problems("mbm", "dev", count=count)
    rows = []
    for k, prob in enumerate(problems):
        base = prob.world()
        seed = problem_seed(prob, 0)
        order = paddings[k % len(paddings):] + paddings[: k % len(paddings)]  # rotate which candidate goes first
        for p in order:
            space = base.with_padding(p)
            t0 = time.perf_counter()
            try:
                out = plan(space.robot, space.scene, np.array(prob.start), np.array(prob.goal), "apf-rrt-connect",
                           seed=seed, time_limit=time_limit, space=space)
            except InvalidStateError as exc:  # an endpoint outside the joint limits: not a plannable problem
                rows.append({"problem": prob.name, "padding": p, "status": "INVALID_PROBLEM", "solved": False,
                             "time": 0.0, "wall": 0.0, "message": str(exc), "departed": False})
                continue
            wall = time.perf_counter() - t0
            r = out.result
            row = {"problem": prob.name, "padding": p, "status": r.status.name, "solved": bool(r.solved and r.verified),
                   "time": float(sum(v for s, v in r.stage_times.items())), "wall": wall, "message": r.message,
                   "departed": "leaves the padding" in r.message}
            if r.path is not None and r.solved:
                c = path_clearance(base, r.path, RADIUS, 0.01)
                row["path_clearance"] = min(c.distance, RADIUS)
                lo = 1 if "start " in r.message and "leaves the padding" in r.message.split("start ", 1)[1] else 0
                hi = len(r.path) - (
                    1 if "goal " in r.message and "leaves the padding" in r.message.split("goal ", 1)[1] else 0
                )
                c = path_clearance(base, r.path[lo:hi], RADIUS, 0.01)
                row["inner_clearance"] = min(c.distance, RADIUS)  # without the departures
            if out.playback is not None:
                pb = out.playback
                row["playback_contact_steps"] = int(pb.obstacle_contacts)
                row["tracking_error"] = float(pb.max_tracking_error)
                c = path_clearance(base, pb.positions[::4], RADIUS, 0.01)
                row["playback_clearance"] = min(c.distance, RADIUS)
                row["playback_nearest_pair"] = list(c.pair)
            rows.append(row)
            print(f"{prob.name} p={1000 * p:g} mm {row['status']} "
                  f"path {1000 * row.get('path_clearance', math.nan):.2f} mm "
                  f"playback {1000 * row.get('playback_clearance', math.nan):.2f} mm "
                  f"contacts {row.get('playback_contact_steps')}", flush=True)
    return rows


def table(rows: list[dict], paddings: list[float]) -> str:
    problems = sorted({r["problem"] for r in rows})
    lines = [
        "| padding | problems | success | median time | p95 time | departures | median path clearance | "
        "paths below the padding outside departures | playback runs touching | contact steps "
        "| median playback clearance | "
        "min playback clearance | playback < 1 mm | largest playback approach | median tracking error |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in paddings:
        rs = [r for r in rows if r["padding"] == p and r["status"] != "INVALID_PROBLEM"]
        ok = [r for r in rs if r["solved"]]
        times = np.array([r["time"] for r in rs])
        pc = np.array([r["path_clearance"] for r in ok if "path_clearance" in r])
        pb = [r for r in ok if "playback_clearance" in r]
        pbc = np.array([r["playback_clearance"] for r in pb])
        touching = sum(1 for r in pb if r["playback_contact_steps"] > 0)
        steps = sum(r["playback_contact_steps"] for r in pb)
        inner = np.array([r["inner_clearance"] for r in ok if "inner_clearance" in r])
        below = int(np.sum(inner < p - 1e-6)) if p > 0 else 0
        dep = sum(1 for r in ok if r["departed"])
        lines.append(
            f"| {1000 * p:g} mm | {len(rs)} | {len(ok)}/{len(rs)} ({100 * len(ok) / len(rs):.1f}%) | "
            f"{1000 * np.median(times):.1f} ms | {1000 * np.percentile(times, 95):.1f} ms | {dep} | "
            f"{1000 * np.median(pc):.2f} mm | {below} | {touching}/{len(pb)} | {steps} | "
            f"{1000 * np.median(pbc):.2f} mm | {1000 * pbc.min():.2f} mm | {int(np.sum(pbc < 0.001))} | "
            f"{1000 * max(r['path_clearance'] - r['playback_clearance'] for r in pb):.2f} mm | "
            f"{1000 * np.median([r['tracking_error'] for r in pb]):.2f} mrad |"
        )
    bad = sorted({r["problem"] for r in rows if r["status"] == "INVALID_PROBLEM"})
    return "\n".join(lines) + (f"\n\n{len(problems)} MBM dev problems (ids 1-10 of each scene); "
                               f"left out, an endpoint outside the joint limits: {', '.join(bad) or 'none'}.\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument(
        "--paddings", default="0,0.001,0.002,0.003,0.005,0.01", help="candidate paddings, m, comma-separated"
    )
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--count", type=int, default=None, help="at most this many dev problems per scene")
    ap.add_argument("--table-only", action="store_true", help="rebuild the table from OUT/padding_choice.json")
    a = ap.parse_args()
    paddings = [float(x) for x in a.paddings.split(",")]
    out = Path(a.out)
    if a.table_only:
        data = json.loads((out / "padding_choice.json").read_text())
        md = "# Padding on the MBM dev split\n\n" + table(data["runs"], data["meta"]["paddings"])
        write_text(out / "padding_choice.md", md)
        print(md)
        return
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    rows = run(paddings, a.time_limit, a.count)
    meta = {"paddings": paddings, "time_limit": a.time_limit, "split": "dev", "planner": "apf-rrt-connect",
            "wall_s": time.time() - t0, "machine": platform.node(), "python": platform.python_version()}
    write_text(out / "padding_choice.json", json.dumps({"meta": meta, "runs": rows}, indent=1))
    md = "# Padding on the MBM dev split\n\n" + table(rows, paddings)
    write_text(out / "padding_choice.md", md)
    print(md)


if __name__ == "__main__":
    main()
