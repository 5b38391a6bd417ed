"""Path constraints: their errors and projections, planning that keeps them through shortening and smoothing
(checked independently every 0.01 rad), and typed errors for a start or goal that breaks them."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manip_planner.api import build_space, plan
from manip_planner.constraints import OrientationConstraint, PositionConstraint, constrain
from manip_planner.errors import ConstraintViolationError, InvalidParameterError, UnknownNameError
from manip_planner.paths import densify
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import load_scene

LEVEL = OrientationConstraint((0, 0, 1), (0, 0, -1), 0.1, name="hand level")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _ee(panda, q):
    d = panda.model.createData()
    pin.framesForwardKinematics(panda.model, d, np.asarray(q, float))
    M = d.oMf[panda.ee_frame_id]
    return M.translation.copy(), M.rotation.copy()


def _tilt(panda, q) -> float:
    _, R = _ee(panda, q)
    return float(np.arccos(np.clip(-R[2, 2], -1, 1)))


def test_constraint_errors_and_corrections():
    R = pin.exp3(np.array([0.3, 0.0, 0.0])) @ np.diag([1.0, -1.0, -1.0])  # pointing down, tilted 0.3 rad
    assert LEVEL.error(np.zeros(3), R) == pytest.approx(0.3)
    w = LEVEL.correction(np.zeros(3), R, margin=0.02)
    assert np.linalg.norm(w) == pytest.approx(0.3 - 0.08)
    assert LEVEL.error(np.zeros(3), pin.exp3(w) @ R) == pytest.approx(0.08)
    assert LEVEL.correction(np.zeros(3), np.diag([1.0, -1.0, -1.0]), 0.02) is None
    box = PositionConstraint((0, 0, 0), (1, 1, 1))
    assert box.error(np.array([1.5, 0.5, 0.5]), np.eye(3)) == pytest.approx(0.5)
    assert box.correction(np.array([0.5, 0.5, 0.5]), np.eye(3), 0.01) is None
    assert np.allclose(box.correction(np.array([1.5, 0.5, 0.5]), np.eye(3), 0.01), [-0.51, 0, 0])
    for bad in (
        lambda: OrientationConstraint(axis=(0, 0, 0)),
        lambda: OrientationConstraint(tolerance=4.0),
        lambda: PositionConstraint((0, 0, 0), (1, -1, 1)),
    ):
        with pytest.raises(InvalidParameterError):
            bad()


def test_projection_lands_on_the_constraint(panda):
    cs = constrain(
        build_space(panda, load_scene("empty")), LEVEL, PositionConstraint((0.3, -0.3, 0.3), (0.6, 0.3, 0.7))
    )
    rng = np.random.default_rng(0)
    landed = 0
    for _ in range(40):
        q = cs.project(rng.uniform(cs.lower, cs.upper))
        if q is None:
            continue
        landed += 1
        p, _ = _ee(panda, q)
        assert _tilt(panda, q) <= 0.1 + 1e-9 and np.all(p >= [0.3, -0.3, 0.3]) and np.all(p <= [0.6, 0.3, 0.7])
        assert np.all(q >= cs.lower) and np.all(q <= cs.upper)
    assert landed >= 10  # from uniform samples, both constraints at once (18 of 40 with this seed)
    with pytest.raises(UnknownNameError, match="frame"):
        constrain(build_space(panda, load_scene("empty")), OrientationConstraint(frame="nope"))


def _query(cs, rng):
    """A start and goal on the constraint, collision-free, whose straight motion is not valid."""
    while True:
        pair = []
        while len(pair) < 2:
            q = cs.project(rng.uniform(cs.lower, cs.upper))
            if q is not None and cs.is_valid(q) and _ee(cs.robot, q)[0][2] > 0.15:
                pair.append(q)
        if not cs.is_motion_valid(*pair):
            return pair


def test_planning_keeps_the_hand_level_through_every_stage(panda):
    cs = constrain(build_space(panda, load_scene("table")), LEVEL)
    start, goal = _query(cs, np.random.default_rng(3))
    r = plan(space=cs, start=start, goal=goal, seed=0, time_limit=20.0, playback=None)
    assert r.result.solved
    assert set(r.result.paths) >= {"raw", "shortened", "smoothed"}
    for stage, path in r.result.paths.items():  # shortening and smoothing keep it too
        dense = densify(path, 0.01)
        assert max(_tilt(panda, q) for q in dense) <= 0.1 + 1e-9, stage
    final = densify(r.path, 0.01)
    assert max(_tilt(panda, q) for q in final) <= 0.1 + 1e-9
    assert build_space(panda, load_scene("table")).states_valid(
        final
    )  # and collision-free without the constraint's help
    free = plan(
        space=build_space(panda, load_scene("table")),
        start=start,
        goal=goal,
        seed=0,
        playback=None,
        time_parameterization=None,
    )
    assert free.solved and max(_tilt(panda, q) for q in densify(free.path, 0.01)) > 0.1  # the constraint mattered


def test_a_start_or_goal_off_the_constraint_is_a_typed_error(panda):
    cs = constrain(build_space(panda, load_scene("empty")), LEVEL)
    tilted = cs.configuration("home").copy()
    tilted[5] += 0.5
    with pytest.raises(ConstraintViolationError, match="start.*hand level.*0.5000 rad off"):
        plan(space=cs, start=tilted, goal="home", playback=None)
    with pytest.raises(ConstraintViolationError, match="goal.*hand level"):
        plan(space=cs, start="home", goal=tilted, playback=None)


def test_position_box_is_kept(panda):
    box = PositionConstraint((0.25, -0.4, 0.3), (0.6, 0.4, 0.6), name="box")
    cs = constrain(build_space(panda, load_scene("empty")), box)
    rng = np.random.default_rng(1)
    start, goal = _query(cs, rng)
    r = plan(space=cs, start=start, goal=goal, seed=0, time_limit=20.0, playback=None, time_parameterization=None)
    assert r.solved
    for q in densify(r.path, 0.01):
        p, _ = _ee(panda, q)
        assert np.all(p >= np.array(box.lower) - 1e-9) and np.all(p <= np.array(box.upper) + 1e-9)
