"""Property tests (issue 6 item 5): random worlds, queries and settings.

Whatever the maze, the query and the settings, ``solve`` returns either SOLVED
with a path that passes the independent fine check and has exact endpoints,
or a failure status, and never raises (except typed input errors, which are
provoked deliberately below). Post-processing never lengthens a valid path and
never makes it invalid.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import planning_support as ps
from manip_planner import (
    APFParams,
    APFSteering,
    Attraction,
    BSplineSmoothing,
    Budget,
    Circle,
    DijkstraShortcut,
    InvalidParameterError,
    InvalidStateError,
    Maze2D,
    Rectangle,
    RRTConnect,
    Status,
    StraightSteering,
    solve,
)
from manip_planner.query.result import path_length

FAILURES = {Status.TIMEOUT, Status.ITERATION_LIMIT, Status.CHECK_LIMIT, Status.INVALID_START, Status.INVALID_GOAL,
            Status.VERIFICATION_FAILED}
PROPERTY_SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------- strategies
@st.composite
def mazes(draw, max_circles=10, max_rects=6):
    w = draw(st.floats(5.0, 60.0))
    h = draw(st.floats(5.0, 40.0))
    circles = draw(st.lists(
        st.tuples(st.floats(0, w), st.floats(0, h), st.floats(0.05, max(0.1, min(w, h) / 4))),
        max_size=max_circles,
    ))
    rects = draw(st.lists(
        st.tuples(st.floats(0, w), st.floats(0, h), st.floats(0.05, w / 3), st.floats(0.05, h / 3)),
        max_size=max_rects,
    ))
    return Maze2D(
        w, h,
        circles=[Circle(x, y, r) for x, y, r in circles],
        rectangles=[Rectangle(x, y, x + dx, y + dy) for x, y, dx, dy in rects],
        resolution=draw(st.floats(0.01, 1.0)),
        step_size=draw(st.floats(0.2, 3.0)),
    )


def point_in(maze, draw):
    return (draw(st.floats(0.0, maze.width)), draw(st.floats(0.0, maze.height)))


@st.composite
def planners(draw):
    step = draw(st.one_of(st.none(), st.floats(0.05, 6.0)))
    kind = draw(st.sampled_from(["straight", "apf"]))
    if kind == "straight":
        return RRTConnect(StraightSteering(step))
    params = draw(st.one_of(st.none(), st.builds(
        APFParams, st.floats(0.01, 500.0), st.floats(0.0, 300.0), st.floats(0.05, 40.0))))
    return RRTConnect(APFSteering(
        step_size=step,
        params=params,
        attraction=draw(st.sampled_from(list(Attraction))),
        goal_weight=draw(st.floats(0.0, 3.0)),
    ))


budgets = st.builds(
    Budget,
    time_limit=st.floats(0.002, 0.08),
    max_iterations=st.one_of(st.none(), st.integers(1, 3000)),
    max_checks=st.one_of(st.none(), st.integers(1, 50_000)),
)


def check_result(maze, r, start, goal, budget):
    assert r.status in FAILURES | {Status.SOLVED}
    start_blocked, goal_blocked = ps.maze_blocked(maze, np.array([start, goal]))
    if start_blocked:
        assert r.status is Status.INVALID_START
    elif goal_blocked:
        assert r.status is Status.INVALID_GOAL
    else:
        assert r.status not in (Status.INVALID_START, Status.INVALID_GOAL)
    if r.status is Status.ITERATION_LIMIT:
        assert r.iterations == budget.max_iterations
    if not r.solved:
        assert r.path is None
        return
    assert r.verified
    s, g = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    for name, path in list(r.paths.items()) + [("final", r.path)]:
        assert np.array_equal(path[0], s) and np.array_equal(path[-1], g), name
        bad = ps.maze_first_bad_segment(maze, path)
        assert bad is None, f"{name} path segment {bad} collides: {path[bad:bad + 2]}"
    lengths = [path_length(p) for p in r.paths.values()]
    assert all(b <= a + 1e-9 for a, b in zip(lengths, lengths[1:])), lengths


# --------------------------------------------------------------------------- solve
@PROPERTY_SETTINGS
@given(data=st.data(), maze=mazes(), planner=planners(), budget=budgets, seed=st.integers(0, 2**32))
def test_solve_returns_a_valid_path_or_a_failure_status(data, maze, planner, budget, seed):
    start, goal = point_in(maze, data.draw), point_in(maze, data.draw)
    r = solve(maze, start, goal, planner, seed=seed, budget=budget)
    event(r.status.value)
    check_result(maze, r, start, goal, budget)


@settings(max_examples=25, deadline=None)
@given(data=st.data(), planner=planners(), seed=st.integers(0, 1000))
def test_study_maze_with_free_endpoints(data, maze, planner, seed):
    """Free random endpoints in the study maze, a realistic budget: same guarantees."""
    rng = np.random.default_rng(seed)
    start, goal = ps.random_free_points(maze, rng, 2)
    budget = Budget(time_limit=data.draw(st.floats(0.005, 0.1)))
    r = solve(maze, start, goal, planner, seed=seed, budget=budget)
    event(r.status.value)
    check_result(maze, r, tuple(start), tuple(goal), budget)


@settings(max_examples=40, deadline=None)
@given(maze=mazes(max_circles=3, max_rects=2), data=st.data())
def test_only_typed_errors_for_bad_inputs(maze, data):
    bad = data.draw(st.sampled_from([
        (-1.0, 1.0), (1.0, maze.height + 1.0), (float("nan"), 1.0), (1.0, float("inf")), (1.0, 2.0, 3.0), (),
    ]))
    good = (maze.width / 2, maze.height / 2)
    which = data.draw(st.booleans())
    with pytest.raises(InvalidStateError):
        solve(maze, bad if which else good, good if which else bad, "rrt-connect", seed=0)
    with pytest.raises(InvalidParameterError):
        solve(maze, good, good, "rrt-connect", seed=data.draw(st.sampled_from([-1, None, True, 0.5])))


# --------------------------------------------------------------------------- post-processing
@st.composite
def mazes_with_valid_paths(draw):
    """A random maze and a valid random-walk path in it (built with the maze's exact check)."""
    maze = draw(mazes())
    rng = np.random.default_rng(draw(st.integers(0, 2**32)))
    free = ~ps.maze_blocked(maze, rng.uniform([0, 0], [maze.width, maze.height], size=(400, 2)))
    assume(free.any())
    pts = [rng.uniform([0, 0], [maze.width, maze.height]) for _ in range(1)]
    while ps.maze_blocked(maze, pts[-1])[0]:
        pts[-1] = rng.uniform([0, 0], [maze.width, maze.height])
    n = draw(st.integers(3, 40))
    tries = 0
    while len(pts) < n and tries < 2000:
        tries += 1
        reach = draw(st.sampled_from([0.5, 2.0, 8.0]))
        q = np.clip(pts[-1] + rng.uniform(-reach, reach, size=2), 0, [maze.width, maze.height])
        if maze.is_motion_valid(pts[-1], q) and ps.maze_first_bad_segment(maze, np.stack([pts[-1], q])) is None:
            pts.append(q)
    assume(len(pts) >= 3)
    if draw(st.booleans()):  # repeated waypoints
        k = draw(st.integers(0, len(pts) - 1))
        pts.insert(k, pts[k].copy())
    return maze, np.array(pts)


passes = st.one_of(
    st.builds(DijkstraShortcut, densify_step=st.one_of(st.none(), st.floats(0.05, 5.0)), max_points=st.integers(2, 80)),
    st.builds(
        BSplineSmoothing,
        degree=st.integers(1, 5),
        control_spacing=st.one_of(st.none(), st.floats(0.1, 5.0)),
        sample_spacing=st.one_of(st.none(), st.floats(0.05, 2.0)),
        max_control_points=st.integers(2, 100),
    ),
)


@PROPERTY_SETTINGS
@given(mp=mazes_with_valid_paths(), p=passes,
       budget=st.one_of(st.none(), st.builds(Budget, time_limit=st.just(30.0), max_checks=st.integers(1, 300))))
def test_post_processing_never_lengthens_or_invalidates(mp, p, budget):
    maze, path = mp
    assert ps.maze_first_bad_segment(maze, path) is None
    clock = (budget or Budget(time_limit=30.0)).start(maze.state_check_count)
    out = p.apply(maze, path, clock)
    assert np.all(np.isfinite(out))
    assert np.array_equal(out[0], path[0]) and np.array_equal(out[-1], path[-1])
    assert path_length(out) <= path_length(path) + 1e-9
    bad = ps.maze_first_bad_segment(maze, out)
    assert bad is None, f"{type(p).__name__} made segment {bad} collide: {out[bad:bad + 2]}"


# --------------------------------------------------------------------------- the arm
def _arm_module():
    return pytest.importorskip("manip_planner.spaces.arm")


@st.composite
def panda_box_scenes(draw):
    """1-4 random boxes in a shell around the Panda (kept off its base)."""
    from manip_planner.scene.scene import Obstacle, Scene

    boxes = []
    for _ in range(draw(st.integers(1, 4))):
        r = draw(st.floats(0.3, 0.8))
        theta = draw(st.floats(-math.pi, math.pi))
        z = draw(st.floats(-0.1, 0.9))
        he = [draw(st.floats(0.02, 0.2)) for _ in range(3)]
        boxes.append(Obstacle.box((r * math.cos(theta), r * math.sin(theta), z), he))
    return Scene.from_primitives(boxes, name="random-boxes")


def test_arm_random_box_scenes():
    arm = _arm_module()
    robot = ps.build_world(("mbm", "box", 1)).robot

    @settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(scene=panda_box_scenes(), seed=st.integers(0, 10_000), planner=st.sampled_from(list(ps.PLANNERS)),
           limit=st.floats(0.02, 0.3))
    def prop(scene, seed, planner, limit):
        space = arm.ArmSpace(robot, scene)
        check = ps.ArmIndependentCheck(space)
        rng = np.random.default_rng(seed)
        picks = []
        for _ in range(60):
            q = space.sample(rng)
            if check.state_ok(q):
                picks.append(q)
                if len(picks) == 2:
                    break
        if len(picks) < 2:  # a scene that leaves nothing free: the query must then be refused
            picks = [space.sample(rng), space.sample(rng)]
        start, goal = picks
        budget = Budget(time_limit=limit)
        r = solve(space, start, goal, ps.planner(planner), seed=seed, budget=budget)
        event(r.status.value)
        assert r.status in FAILURES | {Status.SOLVED}
        if not check.state_ok(start):
            assert r.status is Status.INVALID_START
        if r.solved:
            for name, path in list(r.paths.items()) + [("final", r.path)]:
                assert np.array_equal(path[0], start) and np.array_equal(path[-1], goal)
                bad = check.first_bad_segment(path)
                assert bad is None, f"{name} path segment {bad} fails the independent arm check"
            lengths = [path_length(p) for p in r.paths.values()]
            assert all(b <= a + 1e-9 for a, b in zip(lengths, lengths[1:])), lengths
        else:
            assert r.path is None

    prop()
