"""The constrained benchmark: the Panda's hand kept level (z within 0.1 rad of straight down) in the shelf and table.

    nice -n 10 python benchmarks/constrained.py --queries 100 --out results/constrained

Queries: pairs of configurations drawn from a seeded generator, each uniform in the joint limits then projected
onto the constraint (:meth:`ConstrainedArmSpace.project`), collision-free at the padding, with the hand above
the floor, and whose straight joint motion is not valid (constraint or collision), alternating between the
``shelf`` and ``table`` scenes. Each query is planned twice with the same seed and time limit (default 5 s):
``constrained`` (:class:`ConstrainedArmSpace`) and ``free`` (the plain space, the same endpoints). The
constrained path is checked independently at every 0.01 rad (the angle of the hand's z to straight down,
Pinocchio), and the free path is measured the same way to show what the constraint changes.

Writes ``runs.jsonl`` and ``report.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from manip_planner.api import build_space, plan
from manip_planner.atomic import write_text
from manip_planner.constraints import OrientationConstraint, constrain
from manip_planner.paths import densify
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import load_scene

LEVEL = OrientationConstraint(axis=(0.0, 0.0, 1.0), direction=(0.0, 0.0, -1.0), tolerance=0.1, name="hand level")


def tilt(robot, q: np.ndarray) -> float:
    """Angle (rad) of the end effector's z axis to straight down (Pinocchio, independent of the space)."""
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    z = d.oMf[robot.ee_frame_id].rotation[:, 2]
    return float(np.arccos(np.clip(-z[2], -1.0, 1.0)))


def queries(count: int, seed: int) -> list[dict]:
    robot = load_robot("panda")
    rng = np.random.default_rng(seed)
    out = []
    spaces = {}
    for s in ("shelf", "table"):
        spaces[s] = constrain(build_space(robot, load_scene(s)), LEVEL)
    i = 0
    while len(out) < count:
        scene = ("shelf", "table")[len(out) % 2]
        cs = spaces[scene]
        pair = []
        while len(pair) < 2:
            i += 1
            q = cs.project(rng.uniform(cs.lower, cs.upper))
            if q is None or not cs.is_valid(q):
                continue
            d = robot.model.createData()
            pin.framesForwardKinematics(robot.model, d, q)
            if d.oMf[robot.ee_frame_id].translation[2] < 0.15:
                continue
            pair.append(q)
        if cs.is_motion_valid(pair[0], pair[1]):
            continue
        out.append({"id": len(out), "scene": scene, "start": pair[0].tolist(), "goal": pair[1].tolist()})
    return out


def run(qs: list[dict], time_limit: float) -> list[dict]:
    robot = load_robot("panda")
    base = {s: build_space(robot, load_scene(s)) for s in ("shelf", "table")}
    cons = {s: constrain(sp, LEVEL) for s, sp in base.items()}
    records = []
    for k, q in enumerate(qs):
        for variant, space in (("constrained", cons[q["scene"]]), ("free", base[q["scene"]])):
            t0 = time.perf_counter()
            r = plan(
                space=space,
                start=np.asarray(q["start"]),
                goal=np.asarray(q["goal"]),
                seed=q["id"],
                time_limit=time_limit,
                playback=None,
                time_parameterization=None,
            )
            dt = time.perf_counter() - t0
            rec = {
                "id": q["id"],
                "scene": q["scene"],
                "variant": variant,
                "status": r.status.value,
                "time_s": dt,
                "planning_s": float(sum(r.result.stage_times.values())),
            }
            if r.path is not None:
                dense = densify(r.path, 0.01)
                fine = densify(r.path, 0.001)
                rec.update(
                    max_tilt=max(tilt(robot, x) for x in dense),
                    max_tilt_fine=max(tilt(robot, x) for x in fine),
                    length=float(np.sum(np.linalg.norm(np.diff(r.path, axis=0), axis=1))),
                    states_checked=len(dense),
                )
            records.append(rec)
        if (k + 1) % 10 == 0:
            print(f"{k + 1}/{len(qs)} queries", file=sys.stderr, flush=True)
    return records


def report(records: list[dict], meta: dict) -> str:
    lines = [
        "# Constrained benchmark: the Panda's hand kept level (tilt <= 0.1 rad)",
        "",
        f"{meta['queries']} queries (seed {meta['seed']}), shelf and table alternating, {meta['time_limit']} s per "
        f"query, one process; load before/after {meta['load_before']} / {meta['load_after']}. Command: "
        f"`python benchmarks/constrained.py --queries {meta['queries']} --seed {meta['seed']}`.",
        "",
        "| variant | solved | median time (solved) | p90 time | median length (rad) | largest tilt on the final "
        "path, every 0.01 rad |",
        "|---|---|---|---|---|---|",
    ]
    for v in ("constrained", "free"):
        rs = [r for r in records if r["variant"] == v]
        ok = [r for r in rs if r["status"] == "solved"]
        t = [r["time_s"] for r in ok] or [float("nan")]
        lines.append(
            f"| {v} | {len(ok)}/{len(rs)} ({100 * len(ok) / max(1, len(rs)):.1f}%) | "
            f"{1000 * statistics.median(t):.0f} ms | {1000 * float(np.percentile(t, 90)):.0f} ms | "
            f"{statistics.median([r['length'] for r in ok] or [float('nan')]):.2f} | "
            f"{max([r['max_tilt'] for r in ok] or [float('nan')]):.4f} rad |"
        )
    for scene in ("shelf", "table"):
        rs = [r for r in records if r["variant"] == "constrained" and r["scene"] == scene]
        lines.append("")
        lines.append(f"- constrained, {scene}: {sum(r['status'] == 'solved' for r in rs)}/{len(rs)} solved")
    bad = [r for r in records if r["variant"] == "constrained" and r.get("max_tilt", 0.0) > 0.1]
    fine = [r.get("max_tilt_fine", 0.0) for r in records if r["variant"] == "constrained"]
    lines += [
        "",
        f"Constrained paths tilting beyond 0.1 rad at a 0.01 rad check: {len(bad)}; the largest tilt at a "
        f"0.001 rad check (between the 0.01 rad states): {max(fine or [float('nan')]):.4f} rad.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--queries", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    load_before = " ".join(f"{x:.2f}" for x in os.getloadavg())
    qs = queries(args.queries, args.seed)
    write_text(args.out / "queries.json", json.dumps(qs) + "\n")
    records = run(qs, args.time_limit)
    meta = {
        "queries": len(qs),
        "seed": args.seed,
        "time_limit": args.time_limit,
        "load_before": load_before,
        "load_after": " ".join(f"{x:.2f}" for x in os.getloadavg()),
    }
    write_text(args.out / "runs.jsonl", "".join(json.dumps(r) + "\n" for r in records))
    text = report(records, meta)
    write_text(args.out / "report.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
