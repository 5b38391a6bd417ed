"""The compiled kinematics of Cartesian moves (manip_planner.cartesian.ik_kernel) against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manip_planner.cartesian.follow import CartesianSettings, _Tracker
from manip_planner.cartesian.ik_kernel import _jacobian, rotation_log
from manip_planner.robot.loader import load_robot


@pytest.fixture(params=["panda", "ur5"], scope="module")
def robot(request):
    return load_robot(request.param)


def _random_q(robot, rng, n):
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    return rng.uniform(lo, hi, (n, len(lo)))


def test_pose_and_jacobian_agree_with_pinocchio(robot):
    tr = _Tracker(robot, robot.ee_frame, CartesianSettings())
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(robot.ee_frame)
    rng = np.random.default_rng(0)
    for q in _random_q(robot, rng, 200):
        P, R = tr.pose(q)
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        assert np.abs(P - M.translation).max() < 1e-12
        assert np.abs(R - M.rotation).max() < 1e-12
        Jac = np.empty((6, model.nv))
        _jacobian(tr.chain[1], tr.chain[2], tr.chain[5], tr.ancestor, tr._oR, tr._op, P, Jac)
        J_pin = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.abs(Jac - J_pin).max() < 1e-12


def test_a_frame_on_an_inner_link_has_no_jacobian_columns_beyond_it():
    robot = load_robot("panda")
    frame = "panda_link4"
    tr = _Tracker(robot, frame, CartesianSettings())
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(frame)
    q = _random_q(robot, np.random.default_rng(1), 1)[0]
    P, _ = tr.pose(q)
    Jac = np.empty((6, model.nv))
    _jacobian(tr.chain[1], tr.chain[2], tr.chain[5], tr.ancestor, tr._oR, tr._op, P, Jac)
    J_pin = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    assert np.abs(Jac - J_pin).max() < 1e-12
    assert not Jac[:, 4:].any()


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 0.3, 2.0, np.pi - 1e-2, np.pi - 1e-4, np.pi - 1e-7, np.pi])
def test_rotation_log_agrees_with_pinocchio(angle):
    rng = np.random.default_rng(2)
    for _ in range(50):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = pin.exp3(angle * axis)
        out = np.empty(3)
        rotation_log(R, out)
        ref = pin.log3(R)
        if angle > np.pi - 1e-6:  # at pi, axis and -axis are the same rotation
            assert min(np.abs(out - ref).max(), np.abs(out + ref).max()) < 1e-6
            assert np.allclose(pin.exp3(out), R, atol=1e-9)
        else:
            assert np.abs(out - ref).max() < 1e-7


def test_ik_reaches_poses_of_random_configurations_within_its_tolerances(robot):
    st = CartesianSettings()
    tr = _Tracker(robot, robot.ee_frame, st)
    rng = np.random.default_rng(3)
    qs = _random_q(robot, rng, 100)
    solved = 0
    for q in qs:
        p, R = tr.pose(q)
        guess = np.clip(q + rng.normal(scale=0.05, size=len(q)), tr.lo, tr.hi)
        q1, ok = tr.solve(guess, p, R)
        assert np.all(q1 >= tr.lo) and np.all(q1 <= tr.hi)
        if ok:
            solved += 1
            p1, R1 = tr.pose(q1)
            assert np.linalg.norm(p1 - p) <= st.ik_position_tolerance
            assert np.linalg.norm(pin.log3(R @ R1.T)) <= st.ik_orientation_tolerance
    assert solved >= 95  # a nearby seed converges; a failure is a seed that starts at a limit's wrong side


def test_ik_holds_a_joint_at_its_limit_and_solves_with_the_others():
    """Joint 1 at its upper limit; the target is the pose joint 1 would reach 0.02 rad past it. The step pushes
    joint 1 out, so the solver fixes it there and reaches the pose with the other joints."""
    robot = load_robot("panda")
    st = CartesianSettings()
    tr = _Tracker(robot, robot.ee_frame, st)
    q = np.asarray(robot.configurations["home"], float).copy()
    q[0] = tr.hi[0]
    beyond = q.copy()
    beyond[0] += 0.02
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, beyond)
    M = data.oMf[robot.model.getFrameId(robot.ee_frame)]
    q1, ok = tr.solve(q, M.translation, M.rotation)
    assert ok
    assert q1[0] == tr.hi[0]
    assert np.abs(q1[1:] - q[1:]).max() > 5e-3  # the others moved to make up for it
    p1, R1 = tr.pose(q1)
    assert np.linalg.norm(p1 - M.translation) <= st.ik_position_tolerance
    assert np.linalg.norm(pin.log3(M.rotation @ R1.T)) <= st.ik_orientation_tolerance
