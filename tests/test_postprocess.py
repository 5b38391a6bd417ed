"""DijkstraShortcut, BSplineSmoothing, densify and Pipeline on hand-made paths.

Validity is always re-checked independently (dense point sampling written here),
never with the space's own motion check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import BSpline

import planning_support as ps
from manip_planner import (
    BSplineSmoothing,
    Budget,
    CancelToken,
    Circle,
    DijkstraShortcut,
    Maze2D,
    Pipeline,
    Rectangle,
    SpaceBase,
    Status,
    solve,
)
from manip_planner.paths import densify
from manip_planner.postprocess import NO_POSTPROCESSING
from manip_planner.query.result import path_length
from manip_planner.spaces.base import unit

TOL = 1e-9


class DiscWorld(SpaceBase):
    """A 10 x 10 square with disc obstacles, checked by SpaceBase's bisection (not batched).

    Shortening checks its edges one at a time.
    """

    name = "discs"

    def __init__(self, discs=(), resolution=0.01, step=0.5):
        super().__init__(np.zeros(2), np.full(2, 10.0), resolution, step)
        self.discs = tuple(discs)

    def _is_valid(self, q):
        return all((q[0] - x) ** 2 + (q[1] - y) ** 2 > r * r for x, y, r in self.discs)

    def attraction(self, q, target):
        return unit(target - q)

    def repulsion(self, q, influence_radius):
        return np.zeros(2)


def disc_world_bad_segment(world: DiscWorld, path, spacing=0.002):
    """Independent check of a DiscWorld path: dense samples against the discs and the square."""
    path = np.asarray(path, dtype=float)
    for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
        pts = ps.dense_segment_points(a, b, spacing)
        if np.any(pts < 0) or np.any(pts > 10):
            return i
        for x, y, r in world.discs:
            if np.any((pts[:, 0] - x) ** 2 + (pts[:, 1] - y) ** 2 <= r * r):
                return i
    return None


def bad_segment(space, path):
    if isinstance(space, DiscWorld):
        return disc_world_bad_segment(space, path)
    return ps.maze_first_bad_segment(space, path)


def clock(**budget):
    budget.setdefault("time_limit", 30.0)
    return Budget(**budget).start()


def zigzag(n=40, x0=0.5, x1=9.5, y_lo=1.0, y_hi=2.0):
    xs = np.linspace(x0, x1, n)
    return np.stack([xs, np.where(np.arange(n) % 2, y_hi, y_lo)], axis=1)


def max_turn(path):
    """Largest turning angle (rad) between consecutive non-degenerate segments."""
    d = np.diff(path, axis=0)
    d = d[np.linalg.norm(d, axis=1) > 1e-12]
    u = d / np.linalg.norm(d, axis=1)[:, None]
    cos = np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)
    return float(np.arccos(cos).max()) if len(cos) else 0.0


def assert_good(space, path_in, path_out, what):
    assert path_out.ndim == 2 and path_out.shape[1] == path_in.shape[1]
    assert np.all(np.isfinite(path_out)), f"{what}: non-finite states"
    assert np.array_equal(path_out[0], path_in[0]), f"{what}: start not exact"
    assert np.array_equal(path_out[-1], path_in[-1]), f"{what}: end not exact"
    assert path_length(path_out) <= path_length(path_in) + TOL, f"{what}: lengthened the path"
    bad = bad_segment(space, path_out)
    assert bad is None, f"{what}: segment {bad} collides: {path_out[bad:bad + 2]}"


# a circle in the middle of an otherwise empty maze, and a path that detours around it
OBSTACLE_MAZE = Maze2D(20.0, 10.0, circles=[Circle(10.0, 5.0, 2.0)])
DETOUR = np.array(
    [[1, 5], [3, 1], [5, 2.5], [7, 0.5], [9, 2.5], [11, 0.5], [13, 2.5], [15, 0.5], [17, 2.5], [19, 5]], dtype=float
)


def _spaces():
    return {
        "maze": lambda: Maze2D(10.0, 10.0),
        "discworld": lambda: DiscWorld(),
    }


def _spaces_with_a_disc():
    disc = Circle(5.0, 5.0, 1.0)
    return {
        "maze": lambda: Maze2D(10.0, 10.0, circles=[disc]),
        "discworld": lambda: DiscWorld(discs=[(disc.x, disc.y, disc.radius)]),
    }


@pytest.fixture(params=list(_spaces()))
def free_space(request):
    return _spaces()[request.param]()


# --------------------------------------------------------------------------- shortening
def test_detour_in_free_space_becomes_a_straight_line(free_space):
    path = zigzag()
    assert ps.maze_first_bad_segment(Maze2D(10.0, 10.0), path) is None
    out = DijkstraShortcut().apply(free_space, path, clock())
    assert_good(free_space, path, out, "shortcut")
    straight = math.dist(path[0], path[-1])
    assert path_length(out) <= straight * (1 + 1e-9), f"{path_length(out)} vs straight {straight}"
    assert len(out) == 2


def test_shortcut_around_an_obstacle_is_valid_and_shorter():
    space = OBSTACLE_MAZE
    assert ps.maze_first_bad_segment(space, DETOUR) is None
    out = DijkstraShortcut().apply(space, DETOUR, clock())
    assert_good(space, DETOUR, out, "shortcut")
    assert path_length(out) < 0.75 * path_length(DETOUR)
    # the straight line is blocked, so the result must bend
    assert len(out) >= 3


def test_shortening_finds_the_shortest_route_through_the_densified_states():
    """Brute force over the same densified states (Floyd-Warshall on valid edges) gives the same length."""
    from manip_planner.paths import densify as dens

    space = OBSTACLE_MAZE
    pts = dens(DETOUR, space.default_step_size, 60)
    n = len(pts)
    dist = np.full((n, n), np.inf)
    for i in range(n):
        dist[i, i] = 0.0
        for j in range(i + 1, n):
            if ps.maze_first_bad_segment(space, pts[[i, j]]) is None and exact_free(space, pts[i], pts[j]):
                dist[i, j] = dist[j, i] = float(np.linalg.norm(pts[i] - pts[j]))
    for k in range(n):
        dist = np.minimum(dist, dist[:, k : k + 1] + dist[k : k + 1, :])
    out = DijkstraShortcut().apply(space, DETOUR, clock())
    assert path_length(out) == pytest.approx(dist[0, n - 1], abs=1e-9)


def exact_free(space, a, b):
    """Exact segment-vs-circle test (the obstacle maze has circles only)."""
    d = b - a
    for c in space.circles:
        cc = np.array([c.x, c.y])
        t = np.clip(np.dot(cc - a, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
        if np.sum((a + t * d - cc) ** 2) <= c.radius**2:
            return False
    return True


def test_shortcut_waypoints_lie_on_the_input_polyline():
    out = DijkstraShortcut(densify_step=0.5).apply(OBSTACLE_MAZE, DETOUR, clock())
    for q in out:
        d = min(_point_segment_distance(q, a, b) for a, b in zip(DETOUR[:-1], DETOUR[1:]))
        assert d < 1e-9, f"shortcut waypoint {q} is not on the input path"


def _point_segment_distance(p, a, b):
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(a + t * ab - p))


def test_lazy_edge_checking_uses_far_fewer_than_all_pairs():
    world = DiscWorld(discs=[(5.0, 3.0, 0.8)])
    path = zigzag(n=60)
    assert disc_world_bad_segment(world, path) is None
    c0 = world.counts()
    out = DijkstraShortcut(max_points=60).apply(world, path, clock())
    used = (world.counts() - c0).motion_checks
    n = len(densify(path, world.default_step_size, 60))
    assert_good(world, path, out, "lazy shortcut")
    assert used > 0
    assert used < (n * n / 2) / 5, f"{used} motion checks for {n} states (all pairs: {n * n // 2})"


@pytest.mark.parametrize("max_checks", [1, 3, 10, 30, 100])
def test_shortcut_budget_running_out_midway_keeps_a_valid_path(max_checks):
    world = DiscWorld(discs=[(5.0, 5.0, 1.5)])
    path = np.array([[1, 5], [2, 7.5], [3, 8], [4, 7.5], [5, 7], [6, 7.5], [7, 8], [8, 7.5], [9, 5]], dtype=float)
    assert disc_world_bad_segment(world, path) is None
    out = DijkstraShortcut().apply(world, path, clock(max_checks=max_checks))
    assert_good(world, path, out, f"shortcut with max_checks={max_checks}")


# --------------------------------------------------------------------------- smoothing
def test_smoothing_a_zigzag_in_free_space(free_space):
    path = zigzag(n=12)
    out = BSplineSmoothing().apply(free_space, path, clock())
    assert_good(free_space, path, out, "bspline")
    assert max_turn(out) < 0.5 * max_turn(path), "smoothing did not reduce the sharpest turn"


def _naive_spline(ctrl, degree, samples=2000):
    n = len(ctrl)
    inner = np.linspace(0.0, 1.0, n - degree + 1)[1:-1]
    t = np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
    return BSpline(t, ctrl, degree)(np.linspace(0.0, 1.0, samples))


def test_smoothing_repairs_a_path_that_hugs_an_obstacle_corner():
    rect = Rectangle(10.0, 0.0, 12.0, 20.0)
    space = Maze2D(30.0, 30.0, rectangles=[rect])
    path = np.array([[5.0, 5.0], [9.95, 20.05], [12.05, 20.05], [17.0, 5.0]])
    assert ps.maze_first_bad_segment(space, path) is None
    smoothing = BSplineSmoothing(control_spacing=1.0)
    # the unrepaired spline of the same control polygon cuts the corners: the repair is needed
    naive = _naive_spline(densify(path, 1.0, smoothing.max_control_points), smoothing.degree)
    assert ps.maze_blocked(space, naive).any(), "test setup: the naive spline should cut the corner"
    out = smoothing.apply(space, path, clock())
    assert_good(space, path, out, "repaired bspline")


def test_smoothing_a_detour_around_a_disc_stays_valid():
    out = BSplineSmoothing().apply(OBSTACLE_MAZE, DETOUR, clock())
    assert_good(OBSTACLE_MAZE, DETOUR, out, "bspline")


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_smoothing_any_degree(degree):
    out = BSplineSmoothing(degree=degree).apply(OBSTACLE_MAZE, DETOUR, clock())
    assert_good(OBSTACLE_MAZE, DETOUR, out, f"bspline degree {degree}")


# --------------------------------------------------------------------------- budgets
def _exhausted_clocks():
    token = CancelToken()
    token.cancel()
    c = Budget(time_limit=None, max_iterations=1).start()
    c.iterations = 1
    return {"cancelled": Budget(time_limit=30.0, cancel=token).start(), "iterations": c}


@pytest.mark.parametrize("how", ["cancelled", "iterations"])
@pytest.mark.parametrize("space_name", ["maze", "discworld"])
@pytest.mark.parametrize("pass_name", ["shortcut", "bspline"])
def test_exhausted_budget_still_returns_a_valid_path(how, space_name, pass_name):
    space = _spaces_with_a_disc()[space_name]()
    path = np.array([[1, 5], [3, 8], [5, 7], [7, 8], [9, 5]], dtype=float)
    assert bad_segment(space, path) is None
    p = DijkstraShortcut() if pass_name == "shortcut" else BSplineSmoothing()
    c = _exhausted_clocks()[how]
    assert c.exhausted()
    out = p.apply(space, path, c)
    assert_good(space, path, out, f"{pass_name} with an exhausted budget")


def test_lazy_shortcut_does_no_checks_once_the_budget_is_gone():
    world = DiscWorld(discs=[(5.0, 5.0, 1.0)])
    path = np.array([[1, 5], [3, 8], [5, 7], [7, 8], [9, 5]], dtype=float)
    c = _exhausted_clocks()["cancelled"]
    c0 = world.counts()
    out = DijkstraShortcut().apply(world, path, c)
    assert (world.counts() - c0).motion_checks == 0
    assert path_length(out) == pytest.approx(path_length(path))


def test_smoothing_does_no_checks_once_the_budget_is_gone():
    c = _exhausted_clocks()["cancelled"]
    c0 = OBSTACLE_MAZE.counts()
    out = BSplineSmoothing().apply(OBSTACLE_MAZE, DETOUR, c)
    assert (OBSTACLE_MAZE.counts() - c0).motion_checks == 0
    assert np.array_equal(out, DETOUR)


# --------------------------------------------------------------------------- degenerate inputs
@pytest.mark.parametrize("pass_name", ["shortcut", "bspline"])
def test_two_point_path_is_returned_as_a_copy(pass_name):
    p = DijkstraShortcut() if pass_name == "shortcut" else BSplineSmoothing()
    path = np.array([[1.0, 1.0], [4.0, 2.0]])
    out = p.apply(OBSTACLE_MAZE, path, clock())
    assert np.array_equal(out, path)
    assert out is not path
    out[0, 0] = 99.0
    assert path[0, 0] == 1.0


@pytest.mark.parametrize("pass_name", ["shortcut", "bspline"])
@pytest.mark.parametrize("space_name", ["maze", "discworld"])
def test_repeated_waypoints_and_loops(pass_name, space_name):
    space = _spaces()[space_name]()
    p = DijkstraShortcut() if pass_name == "shortcut" else BSplineSmoothing()
    repeated = np.array([[1, 1], [1, 1], [3, 4], [3, 4], [3, 4], [8, 2], [8, 2]], dtype=float)
    loop = np.array([[2, 2], [6, 2], [6, 6], [2, 6], [2, 2]], dtype=float)
    for path in (repeated, loop):
        out = p.apply(space, path, clock())
        assert_good(space, path, out, f"{pass_name} on {path.tolist()}")


# --------------------------------------------------------------------------- densify
def _kept_index(out, q, k):
    """Index of waypoint ``q`` (number ``k``) in ``out``; fails unless it is there bit for bit."""
    hits = np.flatnonzero(np.all(out == q, axis=1))
    off = float(np.abs(out - q).max(axis=1).min())
    assert hits.size, f"original waypoint {k} {q.tolist()} not kept exactly (nearest state off by {off:.3g})"
    return int(hits[0])


def test_densify_keeps_the_original_waypoints():
    rng = np.random.default_rng(0)
    path = rng.uniform(0, 10, size=(9, 3))
    out = densify(path, 0.3)
    # every original waypoint appears, exactly and in order
    idx = [_kept_index(out, q, k) for k, q in enumerate(path)]
    assert idx == sorted(idx) and idx[0] == 0 and idx[-1] == len(out) - 1
    assert np.all(np.linalg.norm(np.diff(out, axis=0), axis=1) <= 0.3 + 1e-12)
    assert path_length(out) == pytest.approx(path_length(path), rel=1e-12)
    # every inserted state lies on its original segment
    for k in range(len(idx) - 1):
        a, b = path[k], path[k + 1]
        for q in out[idx[k] : idx[k + 1] + 1]:
            assert _point_segment_distance(q, a, b) < 1e-9


@pytest.mark.parametrize("max_points", [2, 5, 20, 60])
def test_densify_respects_the_point_cap(max_points):
    rng = np.random.default_rng(1)
    path = rng.uniform(0, 10, size=(6, 2))
    out = densify(path, 0.01, max_points)
    assert len(out) <= max(max_points, len(path))
    for q in path:  # (kept bit for bit: test_densify_keeps_the_original_waypoints)
        assert float(np.abs(out - q).max(axis=1).min()) < 1e-12, "an original waypoint was dropped"
    assert np.array_equal(out[0], path[0]) and np.array_equal(out[-1], path[-1])


def test_densify_zero_length_segments():
    path = np.array([[1.0, 1.0], [1.0, 1.0], [2.0, 1.0]])
    out = densify(path, 0.25)
    assert np.all(np.isfinite(out))
    assert np.array_equal(out[0], path[0]) and np.array_equal(out[-1], path[-1])
    assert path_length(out) == pytest.approx(1.0)


# --------------------------------------------------------------------------- pipeline
def test_pipeline_default_order_and_names():
    names = [p.stage for p in Pipeline()]
    assert names == ["shortened", "smoothed"]


def test_no_postprocessing_keeps_only_the_raw_path(maze):
    r = solve(maze, (2, 2), (48, 24), "rrt-connect", NO_POSTPROCESSING, seed=0, budget=ps.SOLVE_BUDGET)
    assert r.solved
    assert list(r.paths) == ["raw"]
    assert np.array_equal(r.path, r.paths["raw"])


def test_custom_pipeline_runs_its_passes_in_order(maze):
    pipe = Pipeline(passes=(BSplineSmoothing(), DijkstraShortcut()))
    r = solve(maze, (2, 2), (48, 24), "rrt-connect", pipe, seed=0, budget=ps.SOLVE_BUDGET)
    assert r.status is Status.SOLVED
    assert list(r.paths) == ["raw", "smoothed", "shortened"]
    for k, v in r.paths.items():
        assert ps.maze_first_bad_segment(maze, v) is None, k
    assert path_length(r.paths["shortened"]) <= path_length(r.paths["smoothed"]) + TOL
