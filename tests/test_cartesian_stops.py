"""Why a Cartesian move stops: every stop of the dev Cartesian moves, judged by its definition (``StopReason``).

The moves are the committed dev list (``results/cartesian/moves-dev.json``, ``benchmarks/cartesian_moves.py
generate``). Each stop is checked by the benchmark's ``stop_check``: the next 1 mm from our last waypoint under
follow's own contract, with other solvers (the oracle's LM, scipy's least squares with and without the joint
limits), Pinocchio for the line and MuJoCo for collision. A ``COLLISION`` stop is checked on its own claim: the
configuration follow judged (``blocked``) reaches the pose, stays within the limits and continuous, and the
certified validator refuses its motion (a conservative certificate may refuse a motion a grid finds free; that
is not a wrong reason, and the test states it as such).
"""

from __future__ import annotations

import importlib.util
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from manip_planner.bench.problems import mbm_world
from manip_planner.cartesian import CartesianPath, CartesianSettings, StopReason, follow
from manip_planner.cartesian.plan import frame_pose

ROOT = Path(__file__).resolve().parents[1]
MOVES = ROOT / "results" / "cartesian" / "moves-dev.json"


def _benchmark():
    spec = importlib.util.spec_from_file_location("cartesian_moves", ROOT / "benchmarks" / "cartesian_moves.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def stops():
    """Every dev move that stops: (move id, result, space at the move's padding, path, stop check's verdict)."""
    bench = _benchmark()
    moves = json.loads(MOVES.read_text())["moves"]
    out, world, key = [], None, None
    for m in moves:
        if (m["mbm_file"], m["problem_id"]) != key:
            key = (m["mbm_file"], m["problem_id"])
            world = mbm_world(*key)
        robot = world.robot
        q0 = np.asarray(m["q"])
        p0, R0 = frame_pose(robot, q0)
        path = CartesianPath.line(p0, R0, m["translation"])
        res = follow(world, q0, path)
        if res.completed:
            continue
        check = world.with_padding(res.padding) if res.padding != world.padding else world
        verdict = bench.stop_check(check, robot, res.path[-1], path, float(res.s[-1]), blocked=res.blocked)
        out.append((m["id"], res, check, path, verdict))
    return out


def test_the_dev_moves_stop_often_enough_to_judge(stops):
    kinds = Counter(r.reason for _, r, *_ in stops)
    assert len(stops) >= 100
    assert kinds[StopReason.COLLISION] >= 30 and kinds[StopReason.JOINT_LIMIT] >= 10 and kinds[StopReason.JUMP] >= 5


def test_every_stop_other_than_collision_is_the_one_its_definition_gives(stops):
    wrong = [(mid, r.reason.value, v, r.message) for mid, r, _, _, v in stops
             if r.reason is not StopReason.COLLISION and v != r.reason.value]
    assert wrong == []


def test_every_collision_stop_holds_a_continuous_configuration_whose_motion_is_refused(stops):
    st = CartesianSettings()
    for mid, res, check, path, verdict in stops:
        if res.reason is not StopReason.COLLISION or res.stats.get("start_invalid"):
            continue
        robot = check.robot
        q, b = res.path[-1], res.blocked
        assert b is not None, mid
        p, R = path.pose_at(min(path.length, float(res.s[-1]) + st.min_step))
        model, data = robot.model, robot.model.createData()
        pin.framesForwardKinematics(model, data, b)
        M = data.oMf[model.getFrameId(robot.ee_frame)]
        assert np.linalg.norm(M.translation - p) <= st.ik_position_tolerance, mid
        assert np.linalg.norm(pin.log3(M.rotation @ R.T)) <= st.ik_orientation_tolerance, mid
        assert np.all(b >= np.asarray(robot.lower)) and np.all(b <= np.asarray(robot.upper)), mid
        assert float(np.max(np.abs(b - q))) <= st.max_joint_step, mid
        assert not check.is_motion_valid(q, b), mid
        if verdict != "collision":  # the check found the step free: a grid sees the refused motion free, or
            # its solvers found another configuration (the arm is redundant) that is free
            assert verdict == "free", mid


def test_a_joint_limit_stop_names_the_joints_its_blocked_configuration_passes(stops):
    for mid, res, check, _, _ in stops:
        if res.reason is StopReason.JOINT_LIMIT:
            robot = check.robot
            b = res.blocked
            past = [robot.joint_names[i] for i in np.flatnonzero((b < robot.lower) | (b > robot.upper))]
            assert past and all(name in res.message for name in past), mid


def test_self_motion_seeds_keep_the_hand_to_first_order_and_exist_only_for_a_redundant_arm():
    from manip_planner.cartesian.follow import SELF_MOTION_STEPS, _self_motion_seeds
    from manip_planner.robot.loader import load_robot

    panda, ur5 = load_robot("panda"), load_robot("ur5")
    q = np.asarray(panda.configurations["home"], dtype=float)
    seeds = _self_motion_seeds(panda, q)
    assert len(seeds) == len(SELF_MOTION_STEPS)
    p0, R0 = frame_pose(panda, q)
    for t, seed in zip(SELF_MOTION_STEPS, seeds, strict=True):
        p, R = frame_pose(panda, seed)
        # along the Jacobian's null space the hand moves only to second order in the step (|t| <= 0.2 rad)
        assert np.linalg.norm(p - p0) < 0.5 * t * t and np.linalg.norm(pin.log3(R0.T @ R)) < 2.0 * t * t
        assert abs(float(np.max(np.abs(seed - q)))) > 0.3 * abs(t)  # and the joints do move
    assert _self_motion_seeds(ur5, np.asarray(ur5.configurations["home"], dtype=float)) == []
