"""Do tighter covering spheres cut exact checks? The default sphere model against a tighter fit, in one process.

Usage (from the repository's top folder)::

    python benchmarks/sphere_tightness.py --out results/sphere_tightness [--max-spheres 32 --target 0.002]

The tight model is fitted with ``max_spheres_per_geom`` spheres at most, a target mean overshoot of
``--target`` m and no early stop (the fit's constants are set for this process only; its cache goes to a
temporary folder). On the MotionBenchMaker Panda dev problems (1-10 per family, 3 mm padding), both
checkers certify the same motions (a valid random state to one 0.3 rad away, and start -> goal), timed
interleaved, and check the same uniform states in batches of 64. Reports the mean overshoot, the share of
motions and of bounded states that need exact distances, the median certification cost and the batched
state cost. Writes ``sphere_tightness.json`` and ``.md`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from manip_planner.atomic import write_text
from manip_planner.collision.arm_checker import ArmValidityChecker
from manip_planner.collision.broadphase import sphere_fit
from manip_planner.collision.broadphase.spheres import overshoot, robot_spheres
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import load_mbm_problem

FAMILIES = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick")
MBM = Path.cwd().resolve().parent / "shared" / "mbm" / "panda"  # run from the repository's top folder


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/sphere_tightness")
    ap.add_argument("--max-spheres", type=int, default=32)
    ap.add_argument("--target", type=float, default=0.002)
    ap.add_argument("--problems", type=int, default=10)
    args = ap.parse_args()
    robot = load_robot("panda")
    default = robot_spheres(robot)
    sphere_fit.TARGET_MEAN_OVERSHOOT = args.target
    sphere_fit.MIN_RELATIVE_GAIN = 0.0
    sphere_fit.PATIENCE = 10**6
    t = time.perf_counter()
    tight = robot_spheres(robot, max_spheres_per_geom=args.max_spheres, cache_dir=Path(tempfile.mkdtemp()))
    fit_s = time.perf_counter() - t
    model = robot.mj_spec().compile()
    models = {"default": default, "tight": tight}
    stats = {k: {"spheres": len(s), "mean_overshoot_m": overshoot(s, model).mean, "certify_us": [], "exact": [],
                 "states": 0, "exact_states": 0, "batched_us": [], "outcomes": []} for k, s in models.items()}
    agree = 0
    motions_total = 0
    for fam in FAMILIES:
        for pid in range(1, args.problems + 1):
            p = load_mbm_problem(MBM / f"{fam}.json", pid)
            checkers = {k: ArmValidityChecker(robot, p.scene, spheres=s, padding=0.003) for k, s in models.items()}
            ch0 = checkers["default"]
            rng = np.random.default_rng(pid)
            motions = []
            while len(motions) < 40:
                a = rng.uniform(robot.lower, robot.upper)
                if not ch0.is_valid(a):
                    continue
                u = rng.normal(size=robot.dof)
                motions.append((a, np.clip(a + 0.3 * u / np.linalg.norm(u), robot.lower, robot.upper)))
            motions.append((np.array(p.start, dtype=float), np.array(p.goal, dtype=float)))
            for a, b in motions:
                verdicts = []
                for k, ch in checkers.items():
                    s0, e0 = ch.state_checks, ch.exact_checks
                    prof = ch.speed_profile(b - a)
                    t = time.perf_counter()
                    out = ch.certify(a, b, prof, 1e-7, 4096)
                    stats[k]["certify_us"].append((time.perf_counter() - t) * 1e6)
                    stats[k]["exact"].append(ch.exact_checks - e0)
                    stats[k]["states"] += ch.state_checks - s0
                    stats[k]["exact_states"] += ch.exact_checks - e0
                    stats[k]["outcomes"].append(int(out))
                    verdicts.append(out == 0)
                agree += verdicts[0] == verdicts[1]
                motions_total += 1
            Q = rng.uniform(robot.lower, robot.upper, (640, robot.dof))
            for k, ch in checkers.items():
                best = float("inf")
                for _ in range(3):
                    t = time.thread_time()
                    for i in range(0, len(Q), 64):
                        ch.are_valid(Q[i : i + 64])
                    best = min(best, time.thread_time() - t)
                stats[k]["batched_us"].append(best / len(Q) * 1e6)
    res = {}
    for k, s in stats.items():
        ex = np.array(s["exact"])
        res[k] = {"spheres": s["spheres"], "mean_overshoot_mm": 1000 * s["mean_overshoot_m"],
                  "share_of_motions_needing_exact": float(np.mean(ex > 0)),
                  "share_of_states_needing_exact": s["exact_states"] / max(1, s["states"]),
                  "certify_median_us": float(np.median(s["certify_us"])),
                  "certify_mean_us": float(np.mean(s["certify_us"])),
                  "proven_share": float(np.mean(np.array(s["outcomes"]) == 0)),
                  "batched_state_us_median": float(np.median(s["batched_us"]))}
    doc = {"command": f"python benchmarks/sphere_tightness.py --out {args.out} --max-spheres {args.max_spheres} "
                      f"--target {args.target} --problems {args.problems}",
           "tight_fit_seconds": fit_s, "motions": motions_total, "same_verdict_share": agree / motions_total, **res}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "sphere_tightness.json", json.dumps(doc, indent=1) + "\n")
    lines = ["# Default against tighter spheres (MBM Panda dev, 3 mm padding, compiled certification)", "",
             f"`{doc['command']}`", "", f"motions: {motions_total}; same verdict: {doc['same_verdict_share']:.4f}; "
             f"tight fit took {fit_s:.0f} s", "", "| measure | default | tight | tight / default |",
             "|---|---|---|---|"]
    for key in res["default"]:
        a, b = res["default"][key], res["tight"][key]
        lines.append(f"| {key} | {a:.4g} | {b:.4g} | {b / a if a else float('nan'):.3f} |")
    write_text(out / "sphere_tightness.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
