"""Seeded queries give the same paths idle and beside two CPU-bound processes (issue 20, item 6).

Budgets are iteration caps with no time limit, so the clock cannot decide a result; the field is the
default (compiled) one. Each query is planned once before the load starts and once while two busy-loop
processes compete for the cores; the final paths' SHA-256 must be equal.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
from planning_support import SHARED

import manip_planner as mp
from manip_planner.scene.scene import load_mbm_problems
from manip_planner.spaces.arm import ArmSpace

MBM = SHARED / "mbm" / "panda"
QUERIES = (("bookshelf_small", 1), ("box", 2), ("cage", 3), ("table_pick", 3), ("table_under_pick", 1))
BUSY = "while True:\n    pass\n"


def _hashes() -> list[tuple[str, str | None]]:
    out = []
    for scene, pid in QUERIES:
        p = next(p for p in load_mbm_problems(MBM / f"{scene}.json") if p.id == pid)
        space = ArmSpace(p.robot, p.scene)
        r = mp.solve(space, p.start, p.goal, "apf-rrt-connect", seed=pid,
                     budget=mp.Budget(time_limit=None, max_iterations=5000))
        digest = None if r.path is None else hashlib.sha256(np.ascontiguousarray(r.path).tobytes()).hexdigest()
        out.append((f"{scene}#{pid}:{r.status.value}", digest))
    return out


def test_the_same_seeds_give_the_same_paths_under_load():
    idle = _hashes()
    assert all(h is not None for _, h in idle), idle  # every query is solved within its cap
    busy = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(2)]
    try:
        loaded = _hashes()
    finally:
        for proc in busy:
            proc.kill()
        for proc in busy:
            proc.wait()
    assert loaded == idle
