"""Time parameterisation: straight parts and quadratic-Bezier blends, timed exactly within the limits."""

from __future__ import annotations

import numpy as np
import pytest

from manip_planner.errors import InvalidParameterError
from manip_planner.execution.trajectory import (
    TimeParameterization,
    clean_path,
    max_blends,
    stop_and_go,
    time_parameterize,
)

VMAX = np.array([2.0, 1.0, 1.5])
AMAX = np.array([4.0, 2.0, 3.0])


def _path():
    t = np.linspace(0, 1, 40)[:, None]
    return np.hstack([np.sin(2 * t), t**2, 1.0 - t])  # a smooth curve, 3 joints


def _random_paths(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [np.cumsum(rng.normal(0.0, 0.3, size=(int(rng.integers(2, 12)), 3)), axis=0) for _ in range(n)]


def _segment_distance(points, path):
    """Distance of each point to the polyline ``path``."""
    out = np.full(len(points), np.inf)
    for a, b in zip(path[:-1], path[1:]):
        ab = b - a
        t = np.clip(((points - a) @ ab) / max(ab @ ab, 1e-18), 0, 1)
        out = np.minimum(out, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return out


@pytest.mark.parametrize("fn", [time_parameterize, stop_and_go])
def test_limits_endpoints_and_rest(fn):
    path = _path()
    traj = fn(path, VMAX, AMAX)
    assert traj.duration > 0
    assert np.all(np.diff(traj.times) > 0) and traj.times[0] == 0.0 and traj.times[-1] == traj.duration
    np.testing.assert_allclose(traj.positions[0], path[0], atol=1e-12)
    np.testing.assert_allclose(traj.positions[-1], path[-1], atol=1e-12)
    np.testing.assert_allclose(traj.velocities[[0, -1]], 0.0, atol=1e-12)
    v, a = traj.sample(20_000).limit_ratios(VMAX, AMAX)
    assert v <= 1.0 and a <= 1.0  # no tolerance: the limits hold by construction
    assert v > 0.3 and a > 0.99  # and it uses the limits rather than crawling
    dense = traj.sample(20_000)
    fd = np.gradient(dense.positions, dense.times, axis=0)
    assert np.abs(fd - dense.velocities)[2:-2].max() < 1e-3


def test_limits_hold_between_any_samples_on_random_paths():
    """Random polylines (sharp turns, short and long segments): at 20 kHz, and at random instants,
    no joint exceeds its velocity or acceleration limit at all."""
    rng = np.random.default_rng(1)
    for path in _random_paths(15):
        for settings in (TimeParameterization(), TimeParameterization(max_blend=0.05), TimeParameterization(
                velocity_scale=0.3, acceleration_scale=0.7)):
            traj = time_parameterize(path, VMAX, AMAX, settings)
            vlim, alim = VMAX * settings.velocity_scale, AMAX * settings.acceleration_scale
            for s in (traj.sample(20_000),):
                v, a = s.limit_ratios(vlim, alim)
                assert v <= 1.0 and a <= 1.0, (v, a)
            t = rng.uniform(0.0, traj.duration, 5000)
            assert np.all(np.abs(traj._evaluate(t, 1)) <= vlim)
            assert np.all(np.abs(traj._evaluate(t, 2)) <= alim)


def test_the_executed_path_is_the_polyline_with_bounded_blends():
    """Off the blends the trajectory is on the polyline exactly; every position is within the stated
    deviation of the polyline and within its blend's half-length of the nearest corner."""
    for path in _random_paths(20, seed=2):
        traj = time_parameterize(path, VMAX, AMAX, TimeParameterization(max_blend=0.2))
        pts = clean_path(path)
        pos = traj.sample(5000).positions
        dist = _segment_distance(pos, pts)
        assert dist.max() <= traj.deviation() + 1e-12
        near_corner = np.min(np.linalg.norm(pos[:, None, :] - pts[None, 1:-1, :], axis=2), axis=1) if len(pts) > 2 \
            else np.full(len(pos), np.inf)
        off_blends = near_corner > traj.blends.max() + 1e-9
        assert np.all(dist[off_blends] < 1e-12)
        if len(pts) > 2 and traj.blends.max() > 0:
            assert dist.max() > 1e-6  # the corners are really cut (the bound above is not vacuous)


def test_a_blend_is_the_quadratic_bezier_of_its_corner():
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    half = 0.3
    traj = time_parameterize(path, VMAX, AMAX, blends=np.array([0.0, half, 0.0]))
    a, c, b = np.array([1.0 - half, 0.0, 0.0]), path[1], np.array([1.0, half, 0.0])
    dense = traj.sample(20_000).positions
    mid = (a + 2 * c + b) / 4  # the Bezier's midpoint
    assert np.min(np.linalg.norm(dense - mid, axis=1)) < 1e-4
    inside = (dense[:, 0] > 1.0 - half) & (dense[:, 1] < half)
    # every blend state satisfies this Bezier's implicit equation: sqrt(x / half) + sqrt(y / half) = 1
    x, y = 1.0 - dense[inside, 0], dense[inside, 1]
    assert np.allclose(np.sqrt(x / half) + np.sqrt(y / half), 1.0, atol=1e-6)
    assert traj.corners == 1 and traj.corners_blended == 1
    assert traj.deviation() == pytest.approx(half * np.sqrt(2) / 4)


def test_straight_and_collinear_paths_time_as_the_analytic_trapezoid():
    q0, q1 = np.zeros(3), np.array([2.0, 0.5, 0.0])
    u = (q1 - q0) / np.linalg.norm(q1 - q0)
    on = u > 0
    v, acc = np.min(VMAX[on] / u[on]), np.min(AMAX[on] / u[on])
    length = np.linalg.norm(q1 - q0)
    expected = length / v + v / acc if length > v * v / acc else 2 * np.sqrt(length / acc)
    two = time_parameterize(np.stack([q0, q1]), VMAX, AMAX)
    three = time_parameterize(np.stack([q0, 0.3 * q1, q1]), VMAX, AMAX)
    assert two.duration == pytest.approx(expected, rel=1e-8)
    assert three.duration == pytest.approx(expected, rel=1e-8)  # a waypoint on the line costs nothing


def test_blends_are_faster_than_stop_and_go_which_stops_at_every_waypoint():
    path = np.array([[0.0, 0, 0], [0.5, 0.2, 0], [0.5, 0.2, 0.4], [0.9, 0.1, 0.3]])
    blended = time_parameterize(path, VMAX, AMAX)
    exact = stop_and_go(path, VMAX, AMAX)
    assert blended.method == "blend" and exact.method == "stop-and-go"
    assert blended.duration < 0.9 * exact.duration
    assert time_parameterize(path, VMAX, AMAX, TimeParameterization(timing="stop-and-go")).duration == exact.duration
    s = exact.sample(1000)
    assert _segment_distance(s.positions, path).max() < 1e-12
    for w in path[1:-1]:
        k = np.argmin(np.linalg.norm(s.positions - w, axis=1))
        assert np.linalg.norm(s.positions[k] - w) < 1e-3 and np.linalg.norm(s.velocities[k]) < 0.01


def test_sampling_and_evaluation_agree():
    traj = time_parameterize(_path(), VMAX, AMAX)
    fine = traj.sample(1000)
    for k in (0, 17, len(fine.times) // 2, len(fine.times) - 1):
        np.testing.assert_allclose(traj.at(fine.times[k]), fine.positions[k], atol=1e-12)
    slower = time_parameterize(_path(), VMAX, AMAX, TimeParameterization(velocity_scale=0.5, acceleration_scale=0.25))
    assert slower.duration > 1.5 * traj.duration


def test_max_blends_never_overlap_and_skip_straight_waypoints():
    path = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.2, 1.0, 0], [0.2, 1.0, 3.0]])
    b = max_blends(path, 0.25)
    assert b[0] == b[-1] == 0.0 and b[1] == 0.0  # the ends, and a waypoint on a straight line
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert np.all(b[:-1] + b[1:] <= seg + 1e-15)
    assert b[3] == 0.25


def test_degenerate_and_bad_inputs():
    one = time_parameterize(np.zeros((1, 3)), VMAX, AMAX)
    assert one.duration == 0.0 and one.positions.shape == (1, 3)
    same = stop_and_go(np.zeros((3, 3)), VMAX, AMAX)
    assert same.duration == 0.0
    with pytest.raises(InvalidParameterError):
        time_parameterize(_path(), VMAX[:2], AMAX)
    with pytest.raises(InvalidParameterError):
        time_parameterize(_path(), VMAX, -AMAX)
    with pytest.raises(InvalidParameterError):
        time_parameterize(np.full((3, 3), np.nan), VMAX, AMAX)
    with pytest.raises(InvalidParameterError, match="blends"):
        time_parameterize(_path(), VMAX, AMAX, blends=np.zeros(3))
    with pytest.raises(InvalidParameterError, match="blends"):
        time_parameterize(_path(), VMAX, AMAX, blends=-np.ones(40))
    with pytest.raises(InvalidParameterError):
        TimeParameterization(velocity_scale=1.5)
    with pytest.raises(InvalidParameterError, match="blend, stop-and-go"):
        TimeParameterization(timing="spline")
    with pytest.raises(InvalidParameterError):
        TimeParameterization(max_blend=-0.1)
    with pytest.raises(InvalidParameterError):
        TimeParameterization(budget=0.0)
