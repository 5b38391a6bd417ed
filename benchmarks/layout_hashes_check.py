"""Not a test (kept out of the suite): its hashes matched in some processes and not in others on a clean
clone (round four), which needs finding out before it can guard anything. Run: pytest benchmarks/layout_hashes_check.py

Round five, at e8c46a3 (the reference field takes the Python loop, so the compiled loop changes nothing here): all 35
matched in fresh processes with PYTHONHASHSEED 1 and 777, and in a clean clone with a cold numba cache beside
two CPU-bound processes. Not yet tried: the check run inside the full suite, after the tests before it (the
failing round-four run had it there), which would point at state left by an earlier test.

The round-four layout moves changed no behaviour: 35 seeded MotionBenchMaker dev queries (5 per scene),
iteration-capped so that the clock cannot change them, give the final paths whose SHA-256 was recorded on the
code before the moves (``tests/data/layout_path_hashes.json``, made by the same loop at commit 4006fd0).
The spaces use the reference (``field="python"``) potential field, the only one at that commit; the compiled
field's determinism is tests/test_determinism_load.py's."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import manip_planner as mp
from manip_planner.scene.scene import load_mbm_problems
from manip_planner.spaces.arm import ArmSpace

MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"
RECORDED = json.loads((Path(__file__).resolve().parents[1] / "tests" / "data" / "layout_path_hashes.json").read_text())


def _path_hash(path: np.ndarray | None) -> str | None:
    if path is None:
        return None
    return hashlib.sha256(np.ascontiguousarray(path, dtype=np.float64).tobytes()).hexdigest()


@pytest.mark.parametrize("scene", sorted({key.split("#")[0] for key in RECORDED}))
def test_seeded_paths_are_the_recorded_ones(scene):
    problems = {p.id: p for p in load_mbm_problems(MBM / f"{scene}.json")}
    for pid in range(1, 6):
        key = f"{scene}#{pid}"
        space = ArmSpace(problems[pid].robot, problems[pid].scene, field="python")
        plan = mp.plan_mbm(MBM / f"{scene}.json", pid, "apf-rrt-connect", seed=pid, space=space,
                           budget=mp.Budget(time_limit=None, max_iterations=5000),
                           time_parameterization=None, playback=None)
        assert plan.status.name == RECORDED[key]["status"], key
        assert _path_hash(plan.result.path) == RECORDED[key]["sha256"], key
