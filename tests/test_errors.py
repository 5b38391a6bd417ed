"""Every error path of the public API: typed errors with messages that name the problem,
and statuses (not exceptions) for queries that are well-formed but unsolvable."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import manip_planner
import manip_planner.errors as errors_module
import planning_support as ps
from conftest import get_case
from manip_planner import (
    APFParams,
    APFSteering,
    BSplineSmoothing,
    Budget,
    DijkstraShortcut,
    InvalidParameterError,
    InvalidStateError,
    ManipPlannerError,
    NonFiniteStateError,
    OutOfBoundsError,
    PlanningFailedError,
    RRTConnect,
    StateDimensionError,
    Status,
    StraightSteering,
    UnknownNameError,
    make_planner,
    solve,
)
from manip_planner.planners import PLANNERS

START, GOAL = (2.0, 2.0), (48.0, 24.0)


def _solve(maze, start=START, goal=GOAL, **kw):
    kw.setdefault("budget", Budget(time_limit=5.0))
    return solve(maze, start, goal, "rrt-connect", **kw)


# --------------------------------------------------------------------------- hierarchy
def test_every_error_class_derives_from_the_base():
    classes = [c for _, c in inspect.getmembers(errors_module, inspect.isclass) if issubclass(c, Exception)]
    assert len(classes) >= 8
    for c in classes:
        assert issubclass(c, ManipPlannerError), c
    for c in (InvalidStateError, InvalidParameterError, StateDimensionError, NonFiniteStateError, OutOfBoundsError):
        assert issubclass(c, ValueError), c  # usable with ``except ValueError`` too
    assert issubclass(UnknownNameError, KeyError)


def test_public_api_exports_the_errors():
    for name in ("ManipPlannerError", "InvalidStateError", "InvalidParameterError", "UnknownNameError",
                 "SceneFileError", "PlanningFailedError"):
        assert name in manip_planner.__all__


# --------------------------------------------------------------------------- states
@pytest.mark.parametrize("which", ["start", "goal"])
@pytest.mark.parametrize(
    "value,error,words",
    [
        ((-1.0, 5.0), OutOfBoundsError, ["outside", "x=-1"]),
        ((5.0, 30.5), OutOfBoundsError, ["outside", "y=30.5", "[0, 30]"]),
        ((float("nan"), 5.0), NonFiniteStateError, ["NaN"]),
        ((5.0, float("inf")), NonFiniteStateError, ["infinity"]),
        ((5.0, -float("inf")), NonFiniteStateError, ["infinity"]),
        ((1.0, 2.0, 3.0), StateDimensionError, ["2 coordinates", "(3,)"]),
        ((1.0,), StateDimensionError, ["2 coordinates"]),
        ([[1.0, 2.0]], StateDimensionError, ["2 coordinates"]),
        (5.0, StateDimensionError, ["2 coordinates"]),
        ("ab", StateDimensionError, ["2"]),
        (None, StateDimensionError, ["2"]),
        ({"x": 1}, StateDimensionError, ["2"]),
    ],
)
def test_malformed_states_raise_typed_errors(maze, which, value, error, words):
    kw = {which: value}
    c0 = maze.counts()
    with pytest.raises(error) as info:
        _solve(maze, **kw)
    msg = str(info.value)
    assert which in msg, msg
    for w in words:
        assert w in msg, msg
    assert isinstance(info.value, InvalidStateError) and isinstance(info.value, ManipPlannerError)
    assert maze.counts() == c0, "work was done before the input was rejected"


def test_arm_out_of_limits_names_the_joint():
    case = get_case("arm/box-1")
    space = case.space
    q = np.array(case.start, dtype=float)
    q[3] = space.upper[3] + 0.5
    with pytest.raises(OutOfBoundsError) as info:
        solve(space, q, case.goal, "rrt-connect", seed=0)
    msg = str(info.value)
    assert "start" in msg and space.coordinate_name(3) in msg
    with pytest.raises(StateDimensionError):
        solve(space, q[:6], case.goal, "rrt-connect", seed=0)
    q[3] = float("nan")
    with pytest.raises(NonFiniteStateError):
        solve(space, case.start, q, "rrt-connect", seed=0)


def test_states_on_the_bounds_are_accepted(maze):
    r = _solve(maze, start=(0.0, 0.0), goal=(50.0, 30.0), seed=0)
    assert r.status in (Status.SOLVED, Status.TIMEOUT)


# --------------------------------------------------------------------------- settings
@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), "x"])
def test_step_size_must_be_positive(bad):
    for name in PLANNERS:
        with pytest.raises(InvalidParameterError, match="step_size"):
            make_planner(name, step_size=bad)
    with pytest.raises(InvalidParameterError, match="step_size"):
        StraightSteering(step_size=bad)
    with pytest.raises(InvalidParameterError, match="step_size"):
        APFSteering(step_size=bad)


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"attraction_gain": 0.0}, "attraction_gain"),
        ({"attraction_gain": -3.0}, "attraction_gain"),
        ({"attraction_gain": float("nan")}, "attraction_gain"),
        ({"repulsion_gain": -1.0}, "repulsion_gain"),
        ({"repulsion_gain": float("inf")}, "repulsion_gain"),
        ({"influence_radius": 0.0}, "influence_radius"),
        ({"influence_radius": -2.0}, "influence_radius"),
    ],
)
def test_apf_gains_and_radius_are_checked(kwargs, field):
    with pytest.raises(InvalidParameterError) as info:
        APFParams(**kwargs)
    assert field in str(info.value)
    assert APFParams(repulsion_gain=0.0).repulsion_gain == 0.0  # K = 0 is allowed (pure attraction)


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"time_limit": 0.0}, "time_limit"),
        ({"time_limit": -1.0}, "time_limit"),
        ({"time_limit": float("nan")}, "time_limit"),
        ({"time_limit": float("inf")}, "time_limit"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"max_iterations": -5}, "max_iterations"),
        ({"max_checks": 0}, "max_checks"),
        ({"max_checks": -1}, "max_checks"),
    ],
)
def test_budget_limits_are_checked(kwargs, field):
    with pytest.raises(InvalidParameterError) as info:
        Budget(**kwargs)
    assert field in str(info.value)


@pytest.mark.parametrize(
    "make,field",
    [
        (lambda: DijkstraShortcut(densify_step=0.0), "densify_step"),
        (lambda: DijkstraShortcut(max_points=0), "max_points"),
        (lambda: BSplineSmoothing(degree=0), "degree"),
        (lambda: BSplineSmoothing(degree=6), "degree"),
        (lambda: BSplineSmoothing(degree=2.5), "degree"),
        (lambda: BSplineSmoothing(control_spacing=-1.0), "control_spacing"),
        (lambda: BSplineSmoothing(sample_spacing=0.0), "sample_spacing"),
        (lambda: BSplineSmoothing(max_control_points=0), "max_control_points"),
        (lambda: RRTConnect(max_connect_steps=0), "max_connect_steps"),
        (lambda: APFSteering(goal_weight=-0.1), "goal_weight"),
        (lambda: APFSteering(attraction="sample_and_goal"), "attraction"),
    ],
)
def test_other_settings_are_checked(make, field):
    with pytest.raises(InvalidParameterError) as info:
        make()
    assert field in str(info.value)


def test_attraction_error_lists_the_modes():
    with pytest.raises(InvalidParameterError) as info:
        APFSteering(attraction="goal")
    for mode in ("sample", "sample_and_goal"):
        assert mode in str(info.value)


@pytest.mark.parametrize("name", ["rrt", "RRT-Connect", "", "apf_rrt_connect"])
def test_unknown_planner_name_lists_the_valid_names(maze, name):
    for call in (lambda: make_planner(name), lambda: solve(maze, START, GOAL, name, seed=0)):
        with pytest.raises(UnknownNameError) as info:
            call()
        msg = str(info.value)
        assert repr(name) in msg
        for valid in PLANNERS:
            assert valid in msg
        assert set(info.value.valid) == set(PLANNERS)


def test_unknown_planner_setting_is_a_typed_error():
    """A misspelt setting must raise a ManipPlannerError naming it, not a bare TypeError."""
    with pytest.raises(ManipPlannerError, match="step_sise"):
        make_planner("rrt-connect", step_sise=0.5)
    with pytest.raises(ManipPlannerError, match="C"):
        make_planner("apf-rrt-connect", C=150.0)


# --------------------------------------------------------------------------- seeds
@pytest.mark.parametrize("seed", [None, -1, True, False, 1.5, "3", [1]])
def test_bad_seeds_are_rejected(maze, seed):
    c0 = maze.counts()
    with pytest.raises(InvalidParameterError) as info:
        _solve(maze, seed=seed)
    assert "seed" in str(info.value)
    assert maze.counts() == c0


def test_good_seeds_are_accepted(maze):
    for seed in (0, 7, np.int64(3), np.random.default_rng(1)):
        r = _solve(maze, seed=seed)
        assert r.status is Status.SOLVED


# --------------------------------------------------------------------------- statuses
def test_start_in_collision_is_a_status_not_an_exception(maze):
    inside = (16.0, 15.0)  # centre of a disc
    assert ps.maze_blocked(maze, np.array(inside))[0]
    r = _solve(maze, start=inside, seed=0)
    assert r.status is Status.INVALID_START
    assert not r.solved and r.path is None and r.paths == {}
    assert "start" in r.message
    with pytest.raises(PlanningFailedError) as info:
        r.raise_for_status()
    assert "invalid_start" in str(info.value) and r.planner in str(info.value)
    assert isinstance(info.value, ManipPlannerError)


def test_goal_in_collision_is_a_status_not_an_exception(maze):
    inside = (11.0, 5.0)  # inside the first wall
    assert ps.maze_blocked(maze, np.array(inside))[0]
    r = _solve(maze, goal=inside, seed=0)
    assert r.status is Status.INVALID_GOAL
    assert "goal" in r.message and r.path is None
    with pytest.raises(PlanningFailedError, match="invalid_goal"):
        r.raise_for_status()


def test_both_in_collision_reports_the_start(maze):
    r = _solve(maze, start=(16.0, 15.0), goal=(11.0, 5.0), seed=0)
    assert r.status is Status.INVALID_START


def test_start_on_an_obstacle_boundary_is_in_collision(maze):
    r = _solve(maze, start=(10.0, 5.0), seed=0)  # on the first wall's edge
    assert r.status is Status.INVALID_START


def test_arm_goal_in_collision_is_a_status():
    get_case("arm/box-1")  # skips while the arm world is missing
    from manip_planner.scene.scene import load_mbm_problem
    from manip_planner.spaces.arm import ArmSpace

    for pid in range(1, 11):  # the first dev cage problem with an invalid goal (the README reports 70 such goals)
        p = load_mbm_problem(ps.SHARED / "mbm" / "panda" / "cage.json", pid)
        space = ArmSpace(p.robot, p.scene)
        check = ps.ArmIndependentCheck(space)
        if check.state_ok(p.start) and not check.state_ok(p.goal):
            break
    else:
        raise AssertionError("no cage dev problem with a colliding goal")
    r = solve(space, p.start, p.goal, "apf-rrt-connect", seed=0)
    assert r.status is Status.INVALID_GOAL and r.path is None
    r = solve(space, p.goal, p.start, "apf-rrt-connect", seed=0)
    assert r.status is Status.INVALID_START


def test_start_equal_to_goal_is_solved_with_exact_endpoints(maze):
    r = _solve(maze, start=(3.0, 3.0), goal=(3.0, 3.0), seed=0)
    assert r.status is Status.SOLVED
    assert np.array_equal(r.path[0], [3.0, 3.0]) and np.array_equal(r.path[-1], [3.0, 3.0])


def test_failure_statuses_are_all_failures():
    for s in Status:
        assert s.solved is (s is Status.SOLVED)
