"""Maze2D: validity, exact segment checks, batch vs scalar, hardness, APF forces, scene files."""

from __future__ import annotations

import math
import statistics
import tomllib
from pathlib import Path

import numpy as np
import pytest

import planning_support as ps
from manip_planner import (
    APFParams,
    APFSteering,
    Attraction,
    Budget,
    Circle,
    InvalidParameterError,
    Maze2D,
    Rectangle,
    SceneFileError,
    UnknownNameError,
    load_maze,
    make_planner,
    solve,
)
from manip_planner.bench.maze_study import CASES
from manip_planner.data import data_dir
from manip_planner.spaces.base import unit

SCENE_FILE = data_dir("scenes") / "maze_2d.toml"


def random_maze(rng: np.random.Generator, n_circles=8, n_rects=5, w=40.0, h=25.0) -> Maze2D:
    circles = [Circle(*rng.uniform([0, 0], [w, h]), float(rng.uniform(0.3, 4.0))) for _ in range(n_circles)]
    rects = []
    for _ in range(n_rects):
        lo = rng.uniform([0, 0], [w - 1, h - 1])
        hi = lo + rng.uniform(0.2, 6.0, size=2)
        rects.append(Rectangle(lo[0], lo[1], hi[0], hi[1]))
    return Maze2D(w, h, circles=circles, rectangles=rects)


# --------------------------------------------------------------------------- an independent exact segment test
def _orient(p, q, r):
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])


def _on_segment(p, q, r):
    return min(p[0], r[0]) <= q[0] <= max(p[0], r[0]) and min(p[1], r[1]) <= q[1] <= max(p[1], r[1])


def _segments_meet(p1, p2, q1, q2):
    """Closed segments p1p2 and q1q2 share a point (orientation test)."""
    o1, o2, o3, o4 = _orient(p1, p2, q1), _orient(p1, p2, q2), _orient(q1, q2, p1), _orient(q1, q2, p2)
    if ((o1 > 0 and o2 < 0) or (o1 < 0 and o2 > 0)) and ((o3 > 0 and o4 < 0) or (o3 < 0 and o4 > 0)):
        return True
    return (
        (o1 == 0 and _on_segment(p1, q1, p2))
        or (o2 == 0 and _on_segment(p1, q2, p2))
        or (o3 == 0 and _on_segment(q1, p1, q2))
        or (o4 == 0 and _on_segment(q1, p2, q2))
    )


def exact_segment_free(maze: Maze2D, a, b) -> bool:
    """Independent exact test: the closed segment ab misses every closed obstacle and stays on the map."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if ps.maze_blocked(maze, np.stack([a, b])).any():
        return False
    d = b - a
    for c in maze.circles:
        cc = np.array([c.x, c.y])
        dd = float(d @ d)
        t = 0.0 if dd == 0 else min(1.0, max(0.0, float((cc - a) @ d) / dd))
        if float(np.sum((a + t * d - cc) ** 2)) <= c.radius**2:
            return False
    for r in maze.rectangles:
        corners = [(r.x_min, r.y_min), (r.x_max, r.y_min), (r.x_max, r.y_max), (r.x_min, r.y_max)]
        for k in range(4):
            if _segments_meet(tuple(a), tuple(b), corners[k], corners[(k + 1) % 4]):
                return False
    return True


def random_segments(maze, rng, n, max_len=None):
    """``n`` segments with free endpoints (some long, some short)."""
    pts = ps.random_free_points(maze, rng, 2 * n)
    a, b = pts[:n], pts[n:]
    if max_len is not None:
        v = b - a
        L = np.linalg.norm(v, axis=1, keepdims=True)
        b = np.clip(a + v / np.maximum(L, 1e-12) * np.minimum(L, max_len), 0, [maze.width, maze.height])
    return a, b


# --------------------------------------------------------------------------- points
def test_point_validity_matches_an_independent_test(maze):
    rng = np.random.default_rng(0)
    pts = rng.uniform([-2, -2], [maze.width + 2, maze.height + 2], size=(3000, 2))
    expected = ~ps.maze_blocked(maze, pts)
    scalar = np.array([maze.is_valid(q) for q in pts])
    assert np.array_equal(scalar, expected)
    assert np.array_equal(maze.are_valid(pts), expected)
    assert expected.any() and not expected.all()


def test_boundaries_are_closed(maze):
    m = Maze2D(10.0, 10.0, circles=[Circle(5.0, 5.0, 2.0)], rectangles=[Rectangle(1.0, 1.0, 2.0, 2.0)])
    assert not m.is_valid(np.array([7.0, 5.0]))  # on the circle
    assert m.is_valid(np.array([7.0 + 1e-9, 5.0]))
    assert not m.is_valid(np.array([2.0, 1.5]))  # on the rectangle's edge
    assert not m.is_valid(np.array([2.0, 2.0]))  # its corner
    assert m.is_valid(np.array([2.0 + 1e-9, 2.0]))
    assert m.is_valid(np.array([0.0, 0.0])) and m.is_valid(np.array([10.0, 10.0]))  # map corners are on the map


def test_map_without_obstacles_is_free_everywhere_on_the_map():
    m = Maze2D(7.0, 3.0)
    rng = np.random.default_rng(2)
    pts = rng.uniform([0, 0], [7, 3], size=(500, 2))
    assert all(m.is_valid(q) for q in pts)
    assert all(m.is_motion_valid(a, b) for a, b in zip(pts[:-1], pts[1:]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_constructor_with_arbitrary_obstacles(seed):
    rng = np.random.default_rng(seed)
    m = random_maze(rng, n_circles=int(rng.integers(0, 15)), n_rects=int(rng.integers(0, 10)))
    pts = rng.uniform([0, 0], [m.width, m.height], size=(2000, 2))
    assert np.array_equal(np.array([m.is_valid(q) for q in pts]), ~ps.maze_blocked(m, pts))
    assert m.dof == 2 and np.array_equal(m.upper, [m.width, m.height])


# --------------------------------------------------------------------------- segments
@pytest.mark.parametrize("which", ["study", "random0", "random1"])
def test_segment_check_is_exact_on_random_segments(maze, which):
    rng = np.random.default_rng(hash(which) % 1000)
    m = maze if which == "study" else random_maze(rng)
    for max_len in (None, 3.0):
        a, b = random_segments(m, rng, 300, max_len)
        scalar = np.array([m.is_motion_valid(p, q) for p, q in zip(a, b)])
        exact = np.array([exact_segment_free(m, p, q) for p, q in zip(a, b)])
        batch = m.motions_valid(a, b)
        assert np.array_equal(scalar, exact), f"scalar check disagrees with the exact test at {np.flatnonzero(scalar != exact)}"
        assert np.array_equal(batch, scalar), f"batch disagrees with scalar at {np.flatnonzero(batch != scalar)}"
        assert scalar.any() and not scalar.all()
        # soundness against dense sampling: a sampled collision is always reported
        for p, q, ok in zip(a, b, scalar):
            if ok:
                assert not ps.maze_blocked(m, ps.dense_segment_points(p, q, 0.005)).any()


GRAZE_MAZE = Maze2D(40.0, 20.0, circles=[Circle(10.0, 10.0, 2.0)], rectangles=[Rectangle(20.0, 5.0, 25.0, 8.0)])
EPS = 1e-9
GRAZING = [
    # (a, b, free?)  -- obstacles are closed sets: touching is a collision
    ((5.0, 12.0), (15.0, 12.0), False),  # tangent to the circle's top
    ((5.0, 12.0 + EPS), (15.0, 12.0 + EPS), True),
    ((12.0, 0.0), (12.0, 20.0), False),  # vertical tangent to the circle
    ((12.0 + EPS, 0.0), (12.0 + EPS, 20.0), True),
    ((15.0, 8.0), (30.0, 8.0), False),  # along the rectangle's top edge
    ((15.0, 8.0 + EPS), (30.0, 8.0 + EPS), True),
    ((20.0, 0.0), (20.0, 15.0), False),  # along its left side (dx = 0)
    ((20.0 - EPS, 0.0), (20.0 - EPS, 15.0), True),
    ((19.0, 7.0), (21.0, 9.0), False),  # through its corner (20, 8) only
    ((19.0, 7.0 + EPS), (21.0, 9.0 + EPS), True),
    ((21.0, 6.0), (24.0, 7.0), False),  # entirely inside, no edge crossed
    ((22.0, 0.0), (22.0, 19.0), False),  # crossing it, endpoints outside
    ((3.0, 3.0), (3.0, 3.0), True),  # zero length, free
    ((10.0, 10.0), (10.0, 10.0), False),  # zero length, inside the circle
    ((10.0, 12.0), (10.0, 12.0), False),  # zero length, on the circle
    ((0.0, 0.0), (0.0, 20.0), True),  # along the map's border
    ((-EPS, 1.0), (5.0, 1.0), False),  # starts off the map
    ((5.0, 1.0), (40.0 + EPS, 1.0), False),  # ends off the map
]


@pytest.mark.parametrize("a,b,free", GRAZING)
def test_grazing_segments(a, b, free):
    m = GRAZE_MAZE
    a, b = np.array(a), np.array(b)
    assert m.is_motion_valid(a, b) is free
    assert m.is_motion_valid(b, a) is free, "the check is not symmetric"
    assert bool(m.motions_valid(a[None], b[None])[0]) is free
    assert bool(m.motions_valid(b[None], a[None])[0]) is free
    assert exact_segment_free(m, a, b) is free  # (guards the table itself)


def test_near_tangent_segments_agree_between_batch_and_scalar():
    """Random lines within +-1e-12 of tangency: batch and scalar give the same answer."""
    rng = np.random.default_rng(5)
    m = GRAZE_MAZE
    a_list, b_list = [], []
    for _ in range(400):
        theta = rng.uniform(0, 2 * np.pi)
        n = np.array([math.cos(theta), math.sin(theta)])
        touch = np.array([10.0, 10.0]) + (2.0 + rng.uniform(-1e-12, 1e-12)) * n
        tangent = np.array([-n[1], n[0]])
        a_list.append(touch - rng.uniform(0.5, 5) * tangent)
        b_list.append(touch + rng.uniform(0.5, 5) * tangent)
    a, b = np.clip(np.array(a_list), 0, [40, 20]), np.clip(np.array(b_list), 0, [40, 20])
    scalar = np.array([m.is_motion_valid(p, q) for p, q in zip(a, b)])
    assert np.array_equal(m.motions_valid(a, b), scalar)


def test_motion_checks_are_counted():
    m = Maze2D(10.0, 10.0)
    c0 = m.counts()
    m.is_motion_valid(np.array([1.0, 1.0]), np.array([2.0, 2.0]))
    m.motions_valid(np.zeros((5, 2)), np.ones((5, 2)))
    d = m.counts() - c0
    assert d.motion_checks == 6


# --------------------------------------------------------------------------- hardness
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"case{c.number}")
def test_study_queries_have_no_straight_line(maze, case):
    s, g = np.array(case.start), np.array(case.goal)
    assert maze.is_valid(s) and maze.is_valid(g)
    assert not maze.is_motion_valid(s, g)
    assert ps.maze_first_bad_segment(maze, np.stack([s, g])) == 0


@pytest.mark.parametrize("case", [CASES[0], CASES[2]], ids=["case1", "case3"])
def test_plain_rrt_connect_needs_many_iterations(maze, case):
    its = []
    for seed in range(8):
        r = solve(maze, case.start, case.goal, "rrt-connect", seed=seed, budget=ps.SOLVE_BUDGET)
        assert r.solved
        its.append(r.iterations)
    assert min(its) > 5 and statistics.median(its) > 25, its


def test_study_cases_match_the_scene_file_configurations(maze):
    confs = maze.configurations
    for c in CASES:
        n = 1 if c.number in (1, 2) else 3
        assert np.array_equal(confs[f"case{n}_start"], c.start)
        assert np.array_equal(confs[f"case{n}_goal"], c.goal)


# --------------------------------------------------------------------------- APF
ONE_CIRCLE = Maze2D(30.0, 30.0, circles=[Circle(10.0, 10.0, 2.0)])
ONE_RECT = Maze2D(30.0, 30.0, rectangles=[Rectangle(10.0, 10.0, 14.0, 12.0)])


def test_repulsion_pushes_away_from_a_circle():
    q = np.array([12.5, 10.0])  # 0.5 right of the circle
    target = np.array([0.0, 20.0])  # to the left and up
    p = APFParams(attraction_gain=150.0, repulsion_gain=80.0, influence_radius=5.0)
    pure = p.attraction_gain * unit(target - q)
    f = ONE_CIRCLE.apf_force(q, target, p)
    assert f[0] > pure[0], "not pushed right relative to pure attraction"
    # the repulsion term is K * unit(rep), rep pointing from the centre to q (+x)
    assert np.allclose(f - pure, [p.repulsion_gain, 0.0], atol=1e-9)
    rep = ONE_CIRCLE.repulsion(q, p.influence_radius)
    assert rep[0] > 0 and abs(rep[1]) < 1e-12


def test_repulsion_from_a_rectangle_points_away_from_its_nearest_point():
    q = np.array([12.0, 13.0])  # 1 above the top edge
    rep = ONE_RECT.repulsion(q, 5.0)
    assert rep[1] > 0 and abs(rep[0]) < 1e-12
    q = np.array([15.0, 13.0])  # diagonal from the corner (14, 12)
    rep = ONE_RECT.repulsion(q, 5.0)
    assert np.allclose(unit(rep), unit(np.array([1.0, 1.0])))


def test_zero_repulsion_gain_gives_pure_attraction():
    q, target = np.array([12.5, 10.0]), np.array([0.0, 20.0])
    p = APFParams(attraction_gain=3.0, repulsion_gain=0.0, influence_radius=5.0)
    assert np.allclose(ONE_CIRCLE.apf_force(q, target, p), 3.0 * unit(target - q), atol=1e-12)


def test_no_repulsion_beyond_the_influence_radius():
    q, target = np.array([20.0, 10.0]), np.array([0.0, 0.0])  # 8 from the circle's boundary
    assert np.array_equal(ONE_CIRCLE.repulsion(q, 7.9), [0.0, 0.0])
    assert np.any(ONE_CIRCLE.repulsion(q, 8.1) != 0.0)
    p = APFParams(150.0, 80.0, 7.9)
    assert np.allclose(ONE_CIRCLE.apf_force(q, target, p), 150.0 * unit(target - q))
    q = np.array([12.0, 17.0])  # 5 above the rectangle
    assert np.array_equal(ONE_RECT.repulsion(q, 4.99), [0.0, 0.0])
    assert ONE_RECT.repulsion(q, 5.01)[1] > 0


def test_repulsion_weakens_with_distance():
    mags = [np.linalg.norm(ONE_CIRCLE.repulsion(np.array([12.0 + d, 10.0]), 10.0)) for d in (0.1, 0.5, 1.0, 3.0, 9.0)]
    assert all(x > y for x, y in zip(mags, mags[1:])), mags


def test_repulsion_is_normalised_whatever_its_magnitude():
    target = np.array([0.0, 20.0])
    p = APFParams(1.0, 2.0, 10.0)
    for d in (1e-4, 0.01, 1.0, 5.0):
        q = np.array([12.0 + d, 10.0])
        f = ONE_CIRCLE.apf_force(q, target, p)
        assert np.allclose(f - unit(target - q), [2.0, 0.0], atol=1e-9), d


def test_symmetric_repulsions_cancel():
    m = Maze2D(30.0, 30.0, circles=[Circle(10.0, 10.0, 2.0), Circle(20.0, 10.0, 2.0)])
    q, target = np.array([15.0, 10.0]), np.array([15.0, 25.0])
    assert np.allclose(m.repulsion(q, 10.0), 0.0, atol=1e-12)
    assert np.allclose(m.apf_force(q, target, APFParams(1.0, 5.0, 10.0)), [0.0, 1.0], atol=1e-9)


def test_goal_attraction_term():
    q, target, goal = np.array([25.0, 25.0]), np.array([25.0, 29.0]), np.array([29.0, 25.0])
    p = APFParams(2.0, 1.0, 1.0)
    f = ONE_CIRCLE.apf_force(q, target, p, goal=goal, goal_weight=0.5)
    assert np.allclose(f, 2.0 * np.array([0.0, 1.0]) + 2.0 * 0.5 * np.array([1.0, 0.0]))


@pytest.mark.parametrize("attraction", list(Attraction))
def test_apf_steering_moves_one_step_along_the_unit_force(attraction):
    p = APFParams(150.0, 80.0, 5.0)
    s = APFSteering(step_size=0.7, params=p, attraction=attraction)
    q, target, goal = np.array([12.5, 10.0]), np.array([0.0, 20.0]), np.array([25.0, 25.0])
    new = s.steer(ONE_CIRCLE, q, target, goal, 0.7)
    if attraction is Attraction.AS_WRITTEN:  # the study's formula: C (target - q) + K unit(rep)
        force = p.attraction_gain * (target - q) + p.repulsion_gain * unit(ONE_CIRCLE.repulsion(q, p.influence_radius))
    else:
        g = goal if attraction is Attraction.SAMPLE_AND_GOAL else None
        force = ONE_CIRCLE.apf_force(q, target, p, goal=g, goal_weight=s.goal_weight)
    expected = q + 0.7 * unit(force)
    assert np.allclose(new, expected)
    assert math.dist(new, q) == pytest.approx(0.7)


def test_apf_steering_stays_on_the_map():
    s = APFSteering(step_size=2.0, params=APFParams(1.0, 50.0, 5.0))
    m = Maze2D(10.0, 10.0, circles=[Circle(2.0, 5.0, 1.0)])
    new = s.steer(m, np.array([0.5, 5.0]), np.array([9.0, 5.0]), np.array([9.0, 9.0]), 2.0)
    assert np.all(new >= m.lower) and np.all(new <= m.upper)


# --------------------------------------------------------------------------- scene files
def test_load_maze_matches_the_scene_file():
    doc = tomllib.loads(SCENE_FILE.read_text())
    for m in (load_maze(), load_maze("maze_2d"), load_maze(str(SCENE_FILE))):
        assert (m.width, m.height) == (doc["map"]["width"], doc["map"]["height"])
        assert m.resolution == doc["map"]["resolution"] and m.default_step_size == doc["map"]["step_size"]
        assert [(c.x, c.y, c.radius) for c in m.circles] == [(*c["center"], c["radius"]) for c in doc["circles"]]
        assert [(r.x_min, r.y_min, r.x_max, r.y_max) for r in m.rectangles] == [
            (*r["min"], *r["max"]) for r in doc["rectangles"]
        ]
        assert set(m.configurations) == set(doc["configurations"])
        for k, v in doc["configurations"].items():
            assert np.array_equal(m.configurations[k], v)


BASE = """\
kind = "maze2d"

[map]
width = 50.0
height = 30.0

[[circles]]
center = [5.0, 5.0]
radius = 1.0

[[rectangles]]
min = [10.0, 0.0]
max = [12.0, 20.0]

[configurations]
start = [1.0, 1.0]
"""


def write(tmp_path: Path, text: str, name="scene.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_base_scene_loads(tmp_path):
    m = load_maze(str(write(tmp_path, BASE)))
    assert len(m.circles) == 1 and len(m.rectangles) == 1
    assert np.array_equal(m.configurations["start"], [1.0, 1.0])
    assert m.resolution == 0.1 and m.default_step_size == 1.0  # the documented defaults


CIRCLE_BLOCK = "[[circles]]\ncenter = [5.0, 5.0]\nradius = 1.0\n"
BAD_SCENES = [
    # (id, replace this, with this, field named, words in the problem)
    ("missing-width", "width = 50.0\n", "", "map.width", "missing"),
    ("missing-radius", "radius = 1.0\n", "", "circles[0].radius", "missing"),
    ("missing-center", "center = [5.0, 5.0]\n", "", "circles[0].center", "missing"),
    ("negative-radius", "radius = 1.0", "radius = -1.0", "circles[0].radius", "> 0"),
    ("zero-radius", "radius = 1.0", "radius = 0", "circles[0].radius", "> 0"),
    ("negative-width", "width = 50.0", "width = -5.0", "map.width", "> 0"),
    ("string-width", "width = 50.0", 'width = "fifty"', "map.width", "number"),
    ("bool-radius", "radius = 1.0", "radius = true", "circles[0].radius", "number"),
    ("center-too-short", "center = [5.0, 5.0]", "center = [5.0]", "circles[0].center", "2 numbers"),
    ("center-not-list", "center = [5.0, 5.0]", 'center = "here"', "circles[0].center", "list"),
    ("center-strings", "center = [5.0, 5.0]", 'center = ["a", "b"]', "circles[0].center", "finite numbers"),
    ("inverted-rectangle", "max = [12.0, 20.0]", "max = [8.0, 20.0]", "rectangles[0].max", "x_max > x_min"),
    ("wrong-kind", 'kind = "maze2d"', 'kind = "arm"', "kind", "maze2d"),
    ("kind-not-string", 'kind = "maze2d"', "kind = 3", "kind", "string"),
    ("circles-not-tables", CIRCLE_BLOCK, "", "circles[0]", "table", 'kind = "maze2d"\ncircles = [1, 2]'),
    ("circles-scalar", CIRCLE_BLOCK, "", "circles", "array of tables", 'kind = "maze2d"\ncircles = 5'),
    ("map-not-table", "[map]\nwidth = 50.0\nheight = 30.0\n", "", "map", "table", 'kind = "maze2d"\nmap = 3'),
    ("config-out-of-map", "start = [1.0, 1.0]", "start = [60.0, 1.0]", "configurations", "start"),
    ("config-wrong-length", "start = [1.0, 1.0]", "start = [1.0, 1.0, 1.0]", "configurations.start", "2 numbers"),
    ("resolution-zero", "height = 30.0\n", "height = 30.0\nresolution = 0\n", "map.resolution", "> 0"),
    ("step-negative", "height = 30.0\n", "height = 30.0\nstep_size = -1\n", "map.step_size", "> 0"),
    ("bad-syntax", "width = 50.0", "width = = 50.0", "(syntax)", ""),
    ("unterminated-table", "[map]", "[map", "(syntax)", ""),
]


@pytest.mark.parametrize("bad", BAD_SCENES, ids=[b[0] for b in BAD_SCENES])
def test_scene_file_errors_name_the_file_and_the_field(tmp_path, bad):
    _, old, new, field, words, *kind_line = bad
    assert old in BASE
    text = BASE.replace(old, new, 1)
    if kind_line:  # a top-level key must come before the first table
        text = text.replace('kind = "maze2d"', kind_line[0], 1)
    path = write(tmp_path, text)
    with pytest.raises(SceneFileError) as info:
        load_maze(str(path))
    msg = str(info.value)
    assert str(path) in msg, msg
    assert field in msg, msg
    assert words in msg, msg
    assert info.value.field.startswith(field.split("[")[0].split(".")[0]) or field in info.value.field


@pytest.mark.parametrize(
    "old,new,key",
    [
        ("[[circles]]", "[[circle]]", "circle"),  # a misspelt table would silently drop obstacles
        ("radius = 1.0", "radius = 1.0\nradus = 2.0", "radus"),
        ("height = 30.0", "height = 30.0\nhieght = 30.0", "hieght"),
    ],
    ids=["circle-table", "circle-field", "map-field"],
)
def test_unknown_keys_are_rejected(tmp_path, old, new, key):
    """A typo must not silently remove an obstacle or a setting from the world."""
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(SceneFileError, match=key):
        load_maze(str(path))


def test_unknown_scene_name_lists_the_valid_names():
    with pytest.raises(UnknownNameError) as info:
        load_maze("no_such_maze")
    msg = str(info.value)
    assert "no_such_maze" in msg and "maze_2d" in msg
    assert "maze_2d" in info.value.valid


@pytest.mark.parametrize("name", ["../maze_2d", "..", "../scenes/maze_2d", "..\\maze_2d", "./maze_2d", "/etc/passwd",
                                  "maze_2d/../maze_2d", ".hidden"])
def test_names_with_path_parts_are_rejected(name):
    with pytest.raises(UnknownNameError):
        load_maze(name)


def test_missing_explicit_file(tmp_path):
    with pytest.raises(UnknownNameError):
        load_maze(str(tmp_path / "nope.toml"))


@pytest.mark.parametrize("bad", [
    lambda: Maze2D(width=0.0),
    lambda: Maze2D(height=-1.0),
    lambda: Maze2D(resolution=0.0),
    lambda: Maze2D(step_size=float("nan")),
    lambda: Circle(1.0, 1.0, -1.0),
    lambda: Circle(float("nan"), 1.0, 1.0),
    lambda: Circle(1.0, float("inf"), 1.0),
    lambda: Rectangle(2.0, 0.0, 1.0, 1.0),
    lambda: Rectangle(0.0, 0.0, 1.0, 0.0),
    lambda: Rectangle(0.0, float("nan"), 1.0, 1.0),
    lambda: Maze2D(10.0, 10.0, configurations={"a": (11.0, 1.0)}),
])
def test_constructor_rejects_bad_values(bad):
    from manip_planner import ManipPlannerError

    with pytest.raises(ManipPlannerError):
        bad()


def test_steering_inputs_are_checked():
    with pytest.raises(InvalidParameterError, match="attraction"):
        APFSteering(attraction="sample")
    with pytest.raises(InvalidParameterError, match="goal_weight"):
        APFSteering(goal_weight=-1.0)
    make_planner("apf-rrt-connect", attraction=Attraction.SAMPLE_AND_GOAL, goal_weight=0.0)  # zero is allowed
    assert Budget(time_limit=None).time_limit is None


@pytest.mark.parametrize("circles", [[(5, 5, -1)], [(5, 5)], ["abc"], [(5, 5, 1j)], [object()], [(5, float("nan"), 1)]])
def test_bad_circles_are_typed_errors(circles):
    from manip_planner.errors import InvalidParameterError
    from manip_planner.spaces.maze2d import Maze2D

    with pytest.raises(InvalidParameterError):
        Maze2D(circles=circles)


def test_circles_and_rectangles_may_be_tuples():
    from manip_planner.spaces.maze2d import Circle, Maze2D, Rectangle

    m = Maze2D(circles=[(5, 5, 1)], rectangles=[(10, 10, 12, 12)])
    assert m.circles == (Circle(5, 5, 1),) and m.rectangles == (Rectangle(10, 10, 12, 12),)
    assert not m.is_valid((5, 5)) and not m.is_valid((11, 11)) and m.is_valid((20, 20))
