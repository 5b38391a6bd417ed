"""Dev-split sweep of ``ArmValidityChecker.certify``'s ``max_exact`` (see results/tuning/certify_max_exact.md).

Usage: ``python benchmarks/tune_max_exact.py 48 160 256 400`` (one line per value; dev split only).
"""

from __future__ import annotations

import collections
import sys
import time
from pathlib import Path

import numpy as np

import manip_planner as mp
from manip_planner.scene.scene import load_mbm_problems
from manip_planner.spaces import arm_checker
from manip_planner.spaces.arm import ArmSpace

MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"


def sweep(max_exact: int) -> str:
    original = arm_checker.ArmValidityChecker.certify

    def limited(self, q0, q1, v, min_reach, max_states, max_exact_=max_exact):
        return original(self, q0, q1, v, min_reach, max_states, max_exact_)

    arm_checker.ArmValidityChecker.certify = limited
    try:
        rows = []
        for fam in ("cage", "bookshelf_small"):
            for p in load_mbm_problems(MBM / f"{fam}.json"):
                if p.split != "dev":
                    continue
                space = ArmSpace(p.robot, p.scene)
                if not (space.is_valid(np.array(p.start)) and space.is_valid(np.array(p.goal))):
                    continue
                for seed in range(3):
                    t = time.thread_time()
                    r = mp.solve(space, p.start, p.goal, "apf-rrt-connect", seed=seed)
                    rows.append((fam, r.status.name, time.thread_time() - t))
    finally:
        arm_checker.ArmValidityChecker.certify = original
    counts = collections.Counter((f, s) for f, s, _ in rows)
    return f"{max_exact}: {dict(counts)}; median CPU {1000 * np.median([r[2] for r in rows]):.1f} ms"


if __name__ == "__main__":
    for value in sys.argv[1:] or ["48", "160", "256", "400"]:
        print(sweep(int(value)), flush=True)
