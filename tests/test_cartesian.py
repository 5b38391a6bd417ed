"""Cartesian moves: the path, IK along it, stop reasons and fractions, the timed trajectory on the line, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from manip_planner.api import build_space
from manip_planner.cartesian import CartesianPath, CartesianSettings, StopReason, follow, parse_delta
from manip_planner.cartesian.plan import frame_pose, path_from, plan_cartesian
from manip_planner.cli import main as cli_main
from manip_planner.errors import InvalidParameterError, UnknownNameError
from manip_planner.robot.loader import load_robot
from manip_planner.scene.obstacle import Obstacle
from manip_planner.scene.scene import Scene, load_scene


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def table(panda):
    return build_space(panda, load_scene("table"))


def _line_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance of point p to the segment a-b (closed form; independent of CartesianPath.deviation)."""
    d = b - a
    u = min(max(float((p - a) @ d) / float(d @ d), 0.0), 1.0)
    return float(np.linalg.norm(p - (a + u * d)))


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(Ra.T @ Rb)))


# ---------------------------------------------------------------- the path
def test_parse_delta_reads_keys_and_refuses_bad_ones():
    dp, w = parse_delta("dz=-0.1, dx=0.02; rz=0.3")
    assert dp.tolist() == [0.02, 0.0, -0.1] and w.tolist() == [0.0, 0.0, 0.3]
    for bad, words in (
        ("dq=1", "dx, dy, dz"),
        ("dz=1,dz=2", "twice"),
        ("dz=abc", "number"),
        ("dz=0", "nothing"),
        ("", "key=value"),
        ("dz=nan", "finite"),
    ):
        with pytest.raises(InvalidParameterError, match=words):
            parse_delta(bad)


def test_line_hold_and_slerp():
    R0 = np.eye(3)
    line = CartesianPath.line((0, 0, 0), R0, (0.1, 0, 0))
    assert line.orientation == "hold" and line.length == pytest.approx(0.1)
    p, R = line.pose_at(0.05)
    assert np.allclose(p, [0.05, 0, 0]) and np.allclose(R, R0)
    turn = CartesianPath.line((0, 0, 0), R0, (0, 0, 0), (0, 0, 1.0))
    assert turn.orientation == "slerp" and turn.length == pytest.approx(0.1)  # 0.1 m per rad
    _, R = turn.pose_at(0.05)
    assert _angle(R0, R) == pytest.approx(0.5) and np.allclose(R, pin.exp3(np.array([0, 0, 0.5])))
    with pytest.raises(InvalidParameterError, match="hold"):
        CartesianPath.line((0, 0, 0), R0, (0.1, 0, 0), (0, 0, 1.0), orientation="hold")
    with pytest.raises(InvalidParameterError, match="must move"):
        CartesianPath.line((0, 0, 0), R0, (0, 0, 0))
    with pytest.raises(InvalidParameterError, match="rotation"):
        CartesianPath.line((0, 0, 0), np.ones((3, 3)), (0.1, 0, 0))


def test_path_through_poses_breaks_and_deviation():
    path = CartesianPath.through((0, 0, 0), np.eye(3), [((0.1, 0, 0), (1, 0, 0, 0)), ((0.1, 0.1, 0), (1, 0, 0, 0))])
    assert path.breaks.tolist() == pytest.approx([0.0, 0.1, 0.2])
    pe, oe = path.deviation(np.array([[0.05, 0.002, 0.0], [0.1, 0.05, 0.0]]), np.stack([np.eye(3)] * 2))
    assert pe == pytest.approx([0.002, 0.0], abs=1e-12) and oe == pytest.approx([0.0, 0.0], abs=1e-7)
    turn = CartesianPath.line((0, 0, 0), np.eye(3), (0, 0, 0), (0, 0, 1.0))
    pe, oe = turn.deviation(np.array([[0.0, 0.001, 0.0]]), pin.exp3(np.array([0.0, 0.0, 0.4]))[None])
    assert pe == pytest.approx([0.001]) and oe == pytest.approx([0.0], abs=1e-7)  # on the turn, 1 mm off its axis


# ---------------------------------------------------------------- following
def test_straight_move_down_stays_on_the_line(table, panda):
    q0 = table.configuration("home")
    path = path_from(panda, q0, move="dz=-0.1")
    settings = CartesianSettings()
    res = follow(table, q0, path, settings=settings)
    assert res.reason is StopReason.COMPLETED and res.fraction == 1.0 and res.completed
    a, b = path.positions
    R0 = path.rotations[0]
    steps = np.abs(np.diff(res.path, axis=0)).max(axis=1)
    assert steps.max() <= settings.max_joint_step  # no flip: bounded joint change between waypoints
    # dense, independent look between the waypoints: Pinocchio FK and MuJoCo collision on a 1 mm grid of joint motion
    dense = np.concatenate(
        [np.linspace(x, y, 40, endpoint=False) for x, y in zip(res.path[:-1], res.path[1:], strict=False)]
        + [res.path[-1:]]
    )
    for q in dense:
        p, R = frame_pose(panda, q)
        assert _line_distance(p, a, b) <= 1e-3 and _angle(R0, R) <= 0.01
    assert table.with_padding(0.0).states_valid(dense)
    p_end, _ = frame_pose(panda, res.path[-1])
    assert np.linalg.norm(p_end - b) <= 1e-4


def test_collision_stops_with_the_fraction_where_the_obstacle_is(table, panda):
    q0 = table.configuration("home")
    path = path_from(panda, q0, move="dx=0.6")
    res = follow(table, q0, path)
    assert res.reason is StopReason.COLLISION and 0.1 < res.fraction < 0.9
    assert "crate" in res.message
    # independently: just beyond the stop, continuing along the line by IK, the hand comes within the padding
    s_stop = res.s[-1]
    q, hit = res.path[-1], False
    from manip_planner.query.goals import PoseGoal
    from manip_planner.query.ik import IKSolver

    ik = IKSolver(panda)
    for ds in np.arange(2.5e-4, 3e-3, 2.5e-4):
        p, R = path.pose_at(s_stop + ds)
        att = ik.descend(PoseGoal.from_pose(p, R, position_tolerance=1e-4, orientation_tolerance=1e-3), q)
        assert att.converged
        q = att.q
        hit |= not table.is_valid(q)
    assert hit
    # and everything reached is free at the padding
    assert table.states_valid(res.path)


def _unlimited_ik(panda, q: np.ndarray, p: np.ndarray, R: np.ndarray) -> np.ndarray | None:
    """Plain damped least squares without joint limits (the oracle of the joint-limit stop)."""
    m = panda.model
    d = m.createData()
    fid = m.getFrameId(panda.ee_frame)
    for _ in range(200):
        J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)
        e = np.concatenate([p - d.oMf[fid].translation, pin.log3(R @ d.oMf[fid].rotation.T)])
        if np.linalg.norm(e) < 1e-6:
            return q
        q = q + np.linalg.solve(J.T @ J + 1e-6 * np.eye(m.nv), J.T @ e)
    return None


def test_joint_limit_unreachable_and_jump(panda):
    empty = build_space(panda, load_scene("empty"))
    q0 = empty.configuration("home")
    path = path_from(panda, q0, move="dx=-0.5")  # back towards the base: joint 4 runs into its limit
    res = follow(empty, q0, path)
    assert res.reason is StopReason.JOINT_LIMIT and 0.2 < res.fraction < 0.95 and "panda_joint" in res.message
    # the next pose is reachable without the joint limits from where the move stopped, but only outside them
    p, R = path.pose_at(res.s[-1] + CartesianSettings().min_step)
    q = _unlimited_ik(panda, res.path[-1].copy(), p, R)
    assert q is not None
    assert np.any(q < np.asarray(panda.lower)) or np.any(q > np.asarray(panda.upper))
    far = path_from(panda, q0, move="dx=1.5")  # 1.5 m out: past the arm's reach
    res = follow(empty, q0, far)
    assert res.reason is StopReason.UNREACHABLE and res.fraction < 0.5
    from manip_planner.query.ik import IKSolver

    origin, reach = IKSolver(panda).reach()
    assert np.linalg.norm(far.positions[1] - origin) > reach  # the end of the line is out of reach
    jump = follow(empty, q0, path_from(panda, q0, move="dz=-0.1"), settings=CartesianSettings(max_joint_step=1e-5))
    assert jump.reason is StopReason.JUMP and jump.fraction == 0.0 and len(jump.path) == 1
    with pytest.raises(InvalidParameterError, match="pi"):
        path_from(panda, q0, move="rz=3.2")


def test_allowed_contact_lets_the_gripper_into_the_obstacle(panda):
    q0 = panda.configurations["home"]
    p, _ = frame_pose(panda, q0)
    box = Obstacle.box((p[0], p[1], p[2] - 0.07), (0.06, 0.06, 0.02), name="part")  # top 5 cm below the tcp
    scene = Scene.from_primitives([box], name="part")
    blocked = follow(build_space(panda, scene), q0, path_from(panda, q0, move="dz=-0.08"))
    assert blocked.reason is StopReason.COLLISION
    allowed = follow(build_space(panda, scene.allow("gripper", "part")), q0, path_from(panda, q0, move="dz=-0.08"))
    assert allowed.reason is StopReason.COMPLETED


def test_bad_input_is_refused_before_work(table, panda):
    q0 = table.configuration("home")
    with pytest.raises(InvalidParameterError, match="begin"):
        follow(table, q0, CartesianPath.line((0, 0, 0), np.eye(3), (0.1, 0, 0)))
    with pytest.raises(UnknownNameError, match="frame"):
        path_from(panda, q0, move="dz=-0.1", frame="no_such_frame")
    with pytest.raises(InvalidParameterError, match="one of them"):
        path_from(panda, q0)
    with pytest.raises(InvalidParameterError):
        CartesianSettings(min_step=0.1, max_step=0.01)


# ---------------------------------------------------------------- the timed move
def test_plan_cartesian_trajectory_on_the_line_at_1khz(table, panda):
    move = plan_cartesian(space=table, start="home", move="dy=0.12,dz=-0.05")
    assert move.completed and move.trajectory is not None and move.trajectory_valid
    a, b = move.move.cartesian.positions
    R0 = move.move.cartesian.rotations[0]
    worst_p = worst_o = 0.0
    for q in move.trajectory.sample(1000.0).positions:  # an independent check of the 1 kHz pose errors
        p, R = frame_pose(panda, q)
        worst_p, worst_o = max(worst_p, _line_distance(p, a, b)), max(worst_o, _angle(R0, R))
    assert worst_p <= 1e-3 and worst_o <= 0.01
    assert move.max_position_error == pytest.approx(worst_p, abs=1e-4)
    assert move.playback is not None and move.playback.collision_free


def test_tool_axes_move_along_the_hand(table, panda):
    q0 = table.configuration("home")
    path = path_from(panda, q0, move="dz=0.05", in_frame=True)  # the hand points down: tool z is world -z
    _, R0 = frame_pose(panda, q0)
    assert np.allclose(path.positions[1] - path.positions[0], 0.05 * R0[:, 2])


def test_cli_cartesian(tmp_path, capsys):
    out = tmp_path / "move.json"
    assert (
        cli_main(["plan", "--scene", "table", "--cartesian", "dz=-0.1", "--playback", "kinematic", "--json", str(out)])
        == 0
    )
    data = json.loads(out.read_text())
    assert data["reason"] == "completed" and data["fraction"] == 1.0 and data["max_position_error_m"] <= 1e-3
    assert cli_main(["plan", "--scene", "table", "--cartesian", "dx=0.6", "--playback", "none"]) == 1
    text = capsys.readouterr().out
    assert "collision" in text and "%" in text
    assert cli_main(["plan", "--scene", "table", "--cartesian", "dw=1"]) == 2
    assert cli_main(["plan", "--scene", "table", "--cartesian", "dz=-0.1", "--goal", "home"]) == 2
    assert math.isfinite(data["length_m"])
