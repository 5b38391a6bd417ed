"""The cases of ``../shared/regressions/``: states and paths that came back wrong, with the verdict each must get.

States: the validity checker must call them invalid (MuJoCo at margin 0 and coal both find a penetration).
Paths: the certified motion validator must reject the colliding path that came back, and a new plan from
the same query must be collision-free at 0.002 rad under zero-margin geometry (or not be a solution at all),
checked by a plain zero-margin MuJoCo checker and by coal on the exact meshes.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from arm_support import SHARED, CoalCheck
from manip_planner.collision.mujoco import CollisionChecker
from manip_planner.query.solve import solve
from manip_planner.query.budget import Budget
from manip_planner.scene.scene import Obstacle, Scene
from manip_planner.spaces.arm import ArmSpace

REGRESSIONS = SHARED / "regressions"
STATES = ["state_flip_1mm.json", "state_flip_worst.json"]
PATHS = [
    "arm_invalid_A_rrt_cyl_link4.json",
    "arm_invalid_B_rrt_cyl_link7.json",
    "arm_invalid_C_rrt_self_finger_link1.json",
    "arm_invalid_fine002_D_apf_plate_finger.json",
]


def _scene(case: dict) -> Scene:
    obs = []
    for o in case["obstacles"]:
        size, quat = o["size"], tuple(o["quat"])
        if o["type"] == "box":
            obs.append(Obstacle.box(o["pos"], size, quat, name=o["name"]))
        elif o["type"] == "cylinder":
            obs.append(Obstacle.cylinder(o["pos"], size[0], 2.0 * size[1], quat, name=o["name"]))
        else:
            obs.append(Obstacle.sphere(o["pos"], size[0], name=o["name"]))
    return Scene.from_primitives(obs, name="regression")


def _load(name: str) -> dict:
    return json.loads((REGRESSIONS / name).read_text())


@pytest.mark.parametrize("name", STATES)
def test_penetrating_states_are_invalid(name):
    case = _load(name)
    space = ArmSpace("panda", _scene(case))
    q = np.array(case["q"])
    assert not space.is_valid(q)
    assert space.checker.clearance(q) < 0.0
    assert not CollisionChecker(space.robot, space.scene).is_free(q)


def _free_at(checker: CollisionChecker, path: np.ndarray, spacing: float) -> bool:
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        for t in np.arange(n + 1) / n:
            if not checker.is_free(a + t * (b - a)):
                return False
    return True


@pytest.mark.parametrize("name", PATHS)
def test_the_colliding_path_is_rejected_and_a_new_plan_is_free(name):
    case = _load(name)
    space = ArmSpace("panda", _scene(case))
    old = np.array(case["path"], dtype=float)
    plain = CollisionChecker(space.robot, space.scene)
    assert not _free_at(plain, old, 0.002)  # the case is real: the old path does touch
    assert not space.is_path_valid(old)  # and the certified validator says so
    result = solve(space, case["start"], case["goal"], case["planner"], seed=int(case["seed"]) % 2**32,
                   budget=Budget(time_limit=2.0))
    if result.solved:
        for stage_path in [result.path, *result.paths.values()]:
            assert _free_at(plain, stage_path, 0.002)
        coal = CoalCheck(space.robot, space.scene)
        assert coal.first_bad_state(result.path, 0.002) is None


def test_mbm_box_41_no_longer_grazes_the_can():
    """MBM eval box/41 with run seed 225855682 once returned a path whose segment 26 put the right finger
    0.043 mm into Can1 (accepted by the old near-obstacle certification). Every path that comes back now is
    free under zero-margin MuJoCo at 0.002 rad and under coal on the exact meshes at 0.005 rad."""
    from arm_support import MBM
    from manip_planner.scene.scene import load_mbm_problem

    p = load_mbm_problem(MBM / "box.json", 41)
    space = ArmSpace(p.robot, p.scene)
    plain = CollisionChecker(space.robot, space.scene)
    coal = CoalCheck(space.robot, space.scene)
    solved = 0
    for planner in ("apf-rrt-connect", "rrt-connect"):
        result = solve(space, p.start, p.goal, planner, seed=225855682, budget=Budget(time_limit=2.0))
        if result.solved:
            solved += 1
            assert _free_at(plain, result.path, 0.002)
            assert coal.first_bad_state(result.path, 0.005) is None
    assert solved >= 1  # the problem is solvable: the test must look at a path
