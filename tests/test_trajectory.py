"""Time parameterisation: TOPP-RA along a spline through the path, and the exact stop-and-go fallback."""

from __future__ import annotations

import numpy as np
import pytest

from manip_planner.errors import InvalidParameterError
from manip_planner.execution.trajectory import TimeParameterization, stop_and_go, time_parameterize

VMAX = np.array([2.0, 1.0, 1.5])
AMAX = np.array([4.0, 2.0, 3.0])


def _path():
    t = np.linspace(0, 1, 40)[:, None]
    return np.hstack([np.sin(2 * t), t**2, 1.0 - t])  # a smooth curve, 3 joints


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
    np.testing.assert_allclose(traj.positions[0], path[0], atol=1e-9)
    np.testing.assert_allclose(traj.positions[-1], path[-1], atol=1e-9)
    np.testing.assert_allclose(traj.velocities[[0, -1]], 0.0, atol=1e-9)
    v, a = traj.sample(2000).limit_ratios(VMAX, AMAX)
    assert v <= 1.0 + 1e-6 and a <= 1.01
    assert v > 0.3  # and it uses the limits rather than crawling
    # derivatives are consistent with the positions
    dense = traj.sample(2000)
    fd = np.gradient(dense.positions, dense.times, axis=0)
    assert np.abs(fd - dense.velocities)[2:-2].max() < 0.01


def test_toppra_stays_on_a_dense_path_and_is_faster_than_stop_and_go():
    path = _path()
    spline = time_parameterize(path, VMAX, AMAX)
    exact = stop_and_go(path, VMAX, AMAX)
    assert _segment_distance(spline.sample(500).positions, path).max() < 1e-3
    assert _segment_distance(exact.sample(500).positions, path).max() < 1e-9
    assert spline.duration < exact.duration
    assert spline.method == "toppra" and exact.method == "stop-and-go"


def test_stop_and_go_stops_at_every_waypoint():
    path = np.array([[0.0, 0, 0], [0.5, 0.2, 0], [0.5, 0.2, 0.4]])
    traj = stop_and_go(path, VMAX, AMAX).sample(1000)
    for w in path[1:-1]:
        k = np.argmin(np.linalg.norm(traj.positions - w, axis=1))
        assert np.linalg.norm(traj.positions[k] - w) < 1e-3
        assert np.linalg.norm(traj.velocities[k]) < 0.01


def test_sampling_and_evaluation_agree():
    traj = time_parameterize(_path(), VMAX, AMAX)
    fine = traj.sample(1000)
    for k in (0, 17, len(fine.times) // 2, len(fine.times) - 1):
        np.testing.assert_allclose(traj.at(fine.times[k]), fine.positions[k], atol=1e-12)
    slower = time_parameterize(_path(), VMAX, AMAX, TimeParameterization(velocity_scale=0.5, acceleration_scale=0.25))
    assert slower.duration > 1.5 * traj.duration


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
    with pytest.raises(InvalidParameterError):
        TimeParameterization(velocity_scale=1.5)


def _toppra_own(path, vlim, alim, settings=TimeParameterization()):
    """TOPP-RA's own trajectory through its public API, on the spline and grid time_parameterize uses."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    n = int(np.clip(np.ceil(s[-1] / settings.grid_step) + 1, 20, settings.max_gridpoints))
    inst = algo.TOPPRA([constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
                       ta.SplineInterpolator(s, path, bc_type="clamped"), gridpoints=np.linspace(0, s[-1], n),
                       solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
    return inst.compute_trajectory(0.0, 0.0)


def test_the_trajectory_is_toppras_own_output_slowed_down_uniformly():
    """time_parameterize returns toppra's compute_trajectory() result, time-scaled by k >= 1, and
    the limits hold exactly at its check instants (1 / check_rate apart on toppra's time axis)."""
    path = _path()
    traj = time_parameterize(path, VMAX, AMAX)
    own = _toppra_own(path, VMAX, AMAX)
    k = traj.duration / own.duration
    assert 1.0 <= k < 1.1, k
    t = traj.sample(500).times[1:-1]
    np.testing.assert_allclose(traj.sample(500).positions[1:-1], own(t / k, 0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.sample(500).velocities[1:-1], own(t / k, 1) / k, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.sample(500).accelerations[1:-1], own(t / k, 2) / k**2, rtol=0, atol=1e-12)
    check = np.arange(0.0, own.duration, 1.0 / TimeParameterization().check_rate) * k
    v = np.abs(traj._evaluate(check, 1)) / VMAX
    a = np.abs(traj._evaluate(check, 2)) / AMAX
    assert v.max() <= 1.0 and a.max() <= 1.0
    # toppra alone exceeds the acceleration limit between its grid points: the slow-down is not idle
    dense = np.linspace(0.0, own.duration, 20_000)
    assert np.max(np.abs(own(dense, 2)) / AMAX) > 1.0
