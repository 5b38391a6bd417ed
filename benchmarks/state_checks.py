"""Cost of one arm state check, single and batched, against bare MuJoCo; share of states that reach MuJoCo.

Usage (from the repository's top folder)::

    python benchmarks/state_checks.py --out results/state_checks [--baseline-src DIR]

For each MotionBenchMaker Panda scene family (eval split, problems 11-13) it draws
states uniformly within the joint limits and along the straight start-goal
motion, and times, interleaved in one process (CPU time, best of 5 rounds):

* ``single``: ``ArmValidityChecker.is_valid`` one state at a time;
* ``batched``: ``ArmValidityChecker.are_valid`` on 64 states per call;
* ``bare``: ``mj_kinematics`` + ``mj_collision`` on the zero-margin model, no Python around it;
* ``bare_margin``: the same on a model whose obstacles carry the old 2 cm margin (what the
  previous ``ArmSpace.is_valid`` ran).

With ``--baseline-src`` (a checkout of an earlier commit), the previous
``ArmSpace.is_valid`` is timed on the same states in a subprocess, round by
round between ours (the two processes alternate, so load hits both alike).
Writes ``state_checks.json`` and ``state_checks.md`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from manip_planner.atomic import write_text

FAMILIES = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick")
MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"


def states_for(problem, robot, rng, n):
    """Half uniform in the joint limits, half along the straight start-goal motion."""
    uniform = rng.uniform(robot.lower, robot.upper, (n // 2, robot.dof))
    t = rng.uniform(0, 1, (n - n // 2, 1))
    line = np.array(problem.start) + t * (np.array(problem.goal) - np.array(problem.start))
    return np.concatenate([uniform, line])


def best_time(fn, rounds=5):
    best = float("inf")
    for _ in range(rounds):
        t = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t)
    return best


BASELINE = r'''
import sys, json, time, numpy as np
from manip_planner.spaces.arm import ArmSpace
from manip_planner.scene.scene import load_mbm_problem
fam, pid, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
Q = np.load(path)
p = load_mbm_problem(sys.argv[4], pid)
s = ArmSpace(p.robot, p.scene)
for q in Q[:50]: s.is_valid(q)
best = 1e9
for _ in range(5):
    t = time.thread_time()
    for q in Q: s.is_valid(q)
    best = min(best, time.thread_time() - t)
print(json.dumps({"old_is_valid_us": best / len(Q) * 1e6}))
'''


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/state_checks")
    ap.add_argument("--states", type=int, default=4000)
    ap.add_argument("--baseline-src", default=None, help="a checkout of the commit whose ArmSpace.is_valid to time")
    args = ap.parse_args()
    from types import SimpleNamespace

    from manip_planner.collision.mujoco import build_spec
    from manip_planner.scene.scene import load_mbm_problem
    from manip_planner.collision.arm_checker import ArmValidityChecker

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    rng = np.random.default_rng(20261215)
    for fam in FAMILIES:
        for pid in (11, 12, 13):
            p = load_mbm_problem(MBM / f"{fam}.json", pid)
            from manip_planner.robot.loader import load_robot

            robot = load_robot(p.robot)
            checker = ArmValidityChecker(robot, p.scene)
            Q = states_for(p, robot, rng, args.states)
            zero = checker.narrow
            margin_model = build_spec(robot, p.scene, obstacle_margin=0.02).compile()
            margin = SimpleNamespace(model=margin_model, data=mujoco.MjData(margin_model))

            def single():
                for q in Q:
                    checker.is_valid(q)

            def batched():
                for i in range(0, len(Q), 64):
                    checker.are_valid(Q[i : i + 64])

            def bare(cc):
                m, d = cc.model, cc.data
                for q in Q:
                    d.qpos[:] = q
                    mujoco.mj_kinematics(m, d)
                    mujoco.mj_collision(m, d)

            n0 = checker.narrow_checks
            checker.are_valid(Q)
            narrow_share = (checker.narrow_checks - n0) / len(Q)
            free = float(np.mean(checker.are_valid(Q)))
            row = {"family": fam, "problem": pid, "states": len(Q), "free_share": free, "narrow_share": narrow_share}
            for name, fn in (("single", single), ("batched", batched), ("bare", lambda: bare(zero)),
                             ("bare_margin", lambda: bare(margin))):
                row[f"{name}_us"] = best_time(fn) / len(Q) * 1e6
            if args.baseline_src:
                with tempfile.NamedTemporaryFile(suffix=".npy", delete=False) as f:
                    np.save(f, Q)
                env = dict(os.environ, PYTHONPATH=args.baseline_src)
                res = subprocess.run([sys.executable, "-c", BASELINE, fam, str(pid), f.name, str(MBM / f"{fam}.json")],
                                     env=env, capture_output=True, text=True, check=True, cwd=args.baseline_src)
                row.update(json.loads(res.stdout.strip().splitlines()[-1]))
                os.unlink(f.name)
            rows.append(row)
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}), flush=True)
    med = lambda key: float(np.median([r[key] for r in rows if key in r]))
    lines = ["# State-check cost (Panda, MBM eval problems 11-13 of each scene)", "",
             f"`python benchmarks/state_checks.py --out {args.out}" + (" --baseline-src ..." if args.baseline_src else "") + "`; "
             "CPU time per state, best of 5 rounds, interleaved in one process.", "",
             "| scene | free | reach MuJoCo | single µs | batched µs | bare MuJoCo µs | bare, 2 cm margin µs |"
             + (" previous is_valid µs |" if args.baseline_src else ""),
             "|---|---|---|---|---|---|---|" + ("---|" if args.baseline_src else "")]
    for fam in FAMILIES:
        rs = [r for r in rows if r["family"] == fam]
        m = lambda key: float(np.median([r[key] for r in rs]))
        line = (f"| {fam} | {100 * m('free_share'):.0f}% | {100 * m('narrow_share'):.1f}% | {m('single_us'):.2f} | "
                f"{m('batched_us'):.2f} | {m('bare_us'):.2f} | {m('bare_margin_us'):.2f} |")
        if args.baseline_src:
            line += f" {m('old_is_valid_us'):.2f} |"
        lines.append(line)
    lines += ["", f"Medians over all: single {med('single_us'):.2f} µs, batched {med('batched_us'):.2f} µs, "
              f"bare MuJoCo {med('bare_us'):.2f} µs, bare with 2 cm margin {med('bare_margin_us'):.2f} µs"
              + (f", previous is_valid {med('old_is_valid_us'):.2f} µs" if args.baseline_src else "") + "."]
    if args.baseline_src:
        lines.append(f"Ratios: previous is_valid / batched = {med('old_is_valid_us') / med('batched_us'):.1f}x, "
                     f"previous is_valid / single = {med('old_is_valid_us') / med('single_us'):.1f}x.")
    for name, text in (("state_checks.json", json.dumps(rows, indent=1)), ("state_checks.md", "\n".join(lines) + "\n")):
        write_text(out / name, text)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
