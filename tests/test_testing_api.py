"""The testing API for users' pytest suites (manip_planner.testing): assertions that say which waypoint,
segment, joint or time failed and why, and the session-scoped cell fixture."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from manip_planner import load_maze
from manip_planner.errors import InvalidParameterError, ManipPlannerError
from manip_planner.execution.playback import ContactEvent
from manip_planner.suite import assert_query_passes, load_suite
from manip_planner.testing import (
    Cell,
    CheckFailedError,
    assert_min_clearance,
    assert_path_valid,
    assert_playback_ok,
    assert_trajectory_within_limits,
    find_limit_violations,
    make_cell_fixture,
    path_clearance,
    segment_states,
)
from manip_planner.execution.trajectory import stop_and_go
from test_suite import EXAMPLES

panda_table = make_cell_fixture("panda", "table")  # the fixture under test: named after this attribute


@pytest.fixture(scope="module")
def planned(panda_table):
    plan = panda_table.plan("home", "between_left", seed=0, time_limit=2.0)
    assert plan.solved, plan.message
    return plan


def test_cell_fixture_is_loaded_once_per_session(panda_table, request):
    assert isinstance(panda_table, Cell)
    assert panda_table.robot.name == "panda" and panda_table.scene.name == "table"
    assert request.getfixturevalue("panda_table") is panda_table
    assert panda_table.space is panda_table.space
    np.testing.assert_array_equal(panda_table.configuration("home"), panda_table.robot.configurations["home"])


def test_cell_plans_are_reproducible(panda_table, planned):
    again = panda_table.plan("home", "between_left", seed=0, time_limit=2.0)
    np.testing.assert_array_equal(again.path, planned.path)


# ------------------------------------------------------------------------------------------- paths
def test_planned_path_passes(panda_table, planned):
    assert_path_valid(panda_table.space, planned.path)  # the planner's own verification grid: always passes


def test_colliding_segment_is_named(panda_table):
    q = panda_table.space.named_configurations()
    path = np.stack([q["between_right"], q["home"], q["between_left"]])  # home -> between_left hits the crate
    with pytest.raises(CheckFailedError) as info:
        assert_path_valid(panda_table.space, path, resolution=0.01)
    err = info.value
    assert isinstance(err, AssertionError) and isinstance(err, ManipPlannerError)
    assert "segment 1 (waypoints 1 -> 2)" in str(err) and "% along is in collision" in str(err)
    assert "crate" in str(err) and "panda_" in str(err) and "0.01 rad" in str(err)
    assert err.violations[0].index == 1


def test_bad_waypoints_are_named(panda_table):
    space = panda_table.space
    home = space.configuration("home")
    out = home.copy()
    out[3] = 0.5  # panda_joint4 must be negative
    with pytest.raises(CheckFailedError, match=r"waypoint 1 \(the goal\) is outside the bounds: panda_joint4 = 0.5"):
        assert_path_valid(space, np.stack([home, out]))
    with pytest.raises(CheckFailedError, match="holds NaN"):
        assert_path_valid(space, np.stack([home, np.full(7, np.nan)]))
    with pytest.raises(CheckFailedError, match=r"must be an \(N, 7\) array"):
        assert_path_valid(space, np.zeros((3, 6)))
    hit = home.copy()
    hit[1], hit[3] = 0.8, -1.2  # reach forward and down into the table
    assert not space.is_valid(hit)
    with pytest.raises(CheckFailedError, match=r"waypoint 0 \(the start\) is in collision: .*table"):
        assert_path_valid(space, np.stack([hit, home]))
    with pytest.raises(InvalidParameterError):
        assert_path_valid(space, np.stack([home, home]), resolution=0.0)


def test_path_check_works_in_the_maze():
    maze = load_maze()
    lo, hi = maze.lower, maze.upper
    across = np.stack([lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo)])  # corner to corner through the walls
    if not (maze.is_valid(across[0]) and maze.is_valid(across[1])):
        pytest.skip("maze corners are not free")
    with pytest.raises(CheckFailedError, match=r"segment 0 \(waypoints 0 -> 1\)"):
        assert_path_valid(maze, across, resolution=0.05)


def test_segment_states_spacing():
    states, t = segment_states(np.zeros(2), np.array([3.0, 4.0]), 1.0)
    assert len(states) == 5 and t[-1] == 1.0
    np.testing.assert_array_equal(states[-1], [3.0, 4.0])
    assert np.all(np.linalg.norm(np.diff(np.vstack([np.zeros(2), states]), axis=0), axis=1) <= 1.0 + 1e-12)


# --------------------------------------------------------------------------------------- clearance
def test_min_clearance(panda_table, planned):
    rep = path_clearance(panda_table.space, planned.path, 0.2)
    assert 0.0 < rep.distance < 0.2 and rep.pair and rep.where
    assert_min_clearance(panda_table.space, planned.path, 0.0)
    assert_min_clearance(panda_table.space, planned.path, 0.5 * rep.distance)
    with pytest.raises(CheckFailedError) as info:
        assert_min_clearance(panda_table.space, planned.path, 2.0 * rep.distance)
    msg = str(info.value)
    assert msg.startswith("clearance ") and " mm < " in msg and " between panda_" in msg and "obstacle " in msg
    assert ("waypoint" in msg) or ("segment" in msg)


# -------------------------------------------------------------------------------------- trajectories
def test_trajectory_within_limits(panda_table, planned):
    robot = panda_table.robot
    assert_trajectory_within_limits(robot, planned.trajectory)  # no tolerance: the limits hold by construction
    exact = stop_and_go(planned.path, robot.velocity_limits, robot.acceleration_limits)  # at the limits exactly
    assert_trajectory_within_limits(robot, exact)


def test_trajectory_over_the_limits_names_joint_time_and_value(panda_table, planned):
    robot = panda_table.robot
    slow = SimpleNamespace(velocity_limits=robot.velocity_limits / 2, acceleration_limits=robot.acceleration_limits / 2,
                           joint_names=robot.joint_names)
    with pytest.raises(CheckFailedError) as info:
        assert_trajectory_within_limits(slow, planned.trajectory)
    kinds = [v.check for v in info.value.violations]
    assert kinds == ["velocity_limits", "acceleration_limits"]
    v = info.value.violations[0]
    assert v.message.startswith("velocity of panda_joint") and "rad/s at t = " in v.message
    assert "% over its limit" in v.message and v.time is not None and v.time > 0
    assert np.isclose(planned.trajectory.times[v.index], v.time)
    # a tolerance large enough accepts it
    assert find_limit_violations(slow, planned.trajectory, tolerance=1.5) == []


def test_trajectory_outside_position_limits(panda_table, planned):
    robot = panda_table.robot
    narrow = SimpleNamespace(velocity_limits=robot.velocity_limits, acceleration_limits=robot.acceleration_limits,
                             joint_names=robot.joint_names, lower=robot.lower, upper=robot.upper.copy())
    narrow.upper[1] = -0.5  # panda_joint2 starts at -0.785 and must rise above -0.5 to reach between_left
    with pytest.raises(CheckFailedError, match=r"position of panda_joint2 is .* rad at t = .* outside its limits"):
        assert_trajectory_within_limits(narrow, planned.trajectory)


# ------------------------------------------------------------------------------------------ playback
def test_playback(panda_table, planned):
    names = panda_table.robot.joint_names
    assert_playback_ok(planned.playback, max_tracking_error=0.05, joint_names=names)
    with pytest.raises(CheckFailedError, match=r"tracking error .* rad > 1e-06 rad \(panda_joint\d at t = "):
        assert_playback_ok(planned.playback, max_tracking_error=1e-6, joint_names=names)
    touched = SimpleNamespace(**{**planned.playback.__dict__,
                                 "contacts": (ContactEvent(0.5, "panda_hand", "obstacle 1 (crate)", -0.002, True),),
                                 "obstacle_contacts": 3})
    with pytest.raises(CheckFailedError, match=r"obstacle contact between panda_hand and obstacle 1 \(crate\) "
                                               r"at t = 0.500 s \(2.0 mm deep\); 3 steps with obstacle contact"):
        assert_playback_ok(touched)
    assert_playback_ok(touched, allow_contacts=True)


# -------------------------------------------------------------------------------------------- suites
def test_assert_query_passes():
    suite = load_suite(EXAMPLES["ur5_table"])
    outcome = assert_query_passes(suite, "beside_ball_to_home_values")
    e = suite.queries[2].expect
    assert outcome.passed and abs(outcome.length - e.golden_length) <= e.golden_tolerance * e.golden_length
