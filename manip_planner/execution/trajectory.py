"""Time parameterisation: a joint-space path -> a time-stamped trajectory within velocity and acceleration limits.

:func:`time_parameterize` fits a cubic spline through the path's waypoints
(parameterised by joint-space arc length) and computes the time-optimal
rest-to-rest timing along it with TOPP-RA, through toppra's public API only
(``TOPPRA(..., parametrizer="ParametrizeConstAccel").compute_trajectory()``: the path
velocities at TOPP-RA's grid points become times with constant path acceleration between
grid points); the trajectory is slowed down uniformly if a dense check finds a limit
exceeded between grid points (TOPP-RA meets the limits at its grid points only). The spline stays very
close to a dense smoothed path, but it can cut or round the corners of a
polyline; callers that need the exact path (for example when the spline
trajectory fails a collision check) use :func:`stop_and_go`, which follows the
polyline exactly and stops at every waypoint.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

from manip_planner.errors import InvalidParameterError, check_positive

#: Upper bound on the time to evaluate one derivative order of a TOPP-RA trajectory at one instant
#: (toppra's ``ParametrizeConstAccel`` evaluates instant by instant in Python), s; measured at
#: about 1.0 µs on this machine, x2 for a margin.
SAMPLING_COST_S = 2e-6


@dataclass(frozen=True)
class TimeParameterization:
    """Settings of the time parameterisation.

    Attributes:
        velocity_scale: fraction of the joint velocity limits to use (0, 1].
        acceleration_scale: fraction of the acceleration limits to use (0, 1].
        sample_rate: rate at which the trajectory is sampled, Hz.
        grid_step: TOPP-RA grid spacing along the path, rad of joint-space arc length.
        max_gridpoints: most TOPP-RA grid points.
        check_rate: rate (Hz) at which the limits are checked; if a sample
            exceeds them, the whole trajectory is slowed down uniformly.
    """

    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0
    sample_rate: float = 250.0
    grid_step: float = 0.02
    max_gridpoints: int = 500
    check_rate: float = 1000.0

    def __post_init__(self) -> None:
        for name in ("velocity_scale", "acceleration_scale"):
            v = check_positive(name, getattr(self, name))
            if v > 1.0:
                raise InvalidParameterError(f"{name} must be in (0, 1], got {v}")
        check_positive("sample_rate", self.sample_rate)
        check_positive("grid_step", self.grid_step)
        check_positive("check_rate", self.check_rate)
        if int(self.max_gridpoints) != self.max_gridpoints or self.max_gridpoints < 10:
            raise InvalidParameterError(f"max_gridpoints must be an integer >= 10, got {self.max_gridpoints!r}")


@dataclass(frozen=True)
class Trajectory:
    """A time-stamped joint trajectory, sampled at a fixed rate (plus the final instant).

    Attributes:
        times: ``(T,)`` s, from 0 to ``duration``.
        positions, velocities, accelerations: ``(T, dof)`` in rad, rad/s, rad/s^2.
        method: ``"toppra"`` (spline through the waypoints) or ``"stop-and-go"`` (the exact polyline).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    method: str
    _evaluate: Callable[[np.ndarray, int], np.ndarray] | None = field(default=None, repr=False, compare=False)

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return float(self.times[-1]) if len(self.times) else 0.0

    @property
    def dof(self) -> int:
        return int(self.positions.shape[1])

    def sample(self, rate: float) -> "Trajectory":
        """The same trajectory sampled at ``rate`` Hz (exact re-evaluation, not interpolation of samples)."""
        check_positive("rate", rate)
        times = _sample_times(self.duration, rate)
        if self._evaluate is None:
            pos = np.stack([np.interp(times, self.times, self.positions[:, j]) for j in range(self.dof)], axis=1)
            vel = np.stack([np.interp(times, self.times, self.velocities[:, j]) for j in range(self.dof)], axis=1)
            acc = np.stack([np.interp(times, self.times, self.accelerations[:, j]) for j in range(self.dof)], axis=1)
        else:
            pos, vel, acc = (self._evaluate(times, k) for k in range(3))
        return Trajectory(times, pos, vel, acc, self.method, self._evaluate)

    def at(self, t: float) -> np.ndarray:
        """Position at time ``t`` (s), clamped to ``[0, duration]``."""
        t = float(np.clip(t, 0.0, self.duration))
        if self._evaluate is not None:
            return self._evaluate(np.array([t]), 0)[0]
        return np.array([np.interp(t, self.times, self.positions[:, j]) for j in range(self.dof)])

    def limit_ratios(self, velocity_limits: np.ndarray, acceleration_limits: np.ndarray) -> tuple[float, float]:
        """Largest ``|qd| / vmax`` and ``|qdd| / amax`` over the samples (1.0 = at the limit)."""
        v = float(np.max(np.abs(self.velocities) / velocity_limits)) if len(self.times) else 0.0
        a = float(np.max(np.abs(self.accelerations) / acceleration_limits)) if len(self.times) else 0.0
        return v, a

    def summary(self) -> dict[str, object]:
        return {"method": self.method, "duration_s": self.duration, "samples": int(len(self.times))}


def _sample_times(duration: float, rate: float) -> np.ndarray:
    n = int(np.floor(duration * rate + 1e-9))
    times = np.arange(n + 1) / rate
    if duration - times[-1] > 1e-9:
        times = np.append(times, duration)
    else:
        times[-1] = duration
    return times


def _clean(path: np.ndarray) -> np.ndarray:
    """Drop repeated consecutive waypoints."""
    path = np.asarray(path, dtype=float)
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9
    return path[keep]


def _check_inputs(path: np.ndarray, vlim: np.ndarray, alim: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or len(path) < 1 or not np.all(np.isfinite(path)):
        raise InvalidParameterError(f"path must be a finite (N, dof) array, got shape {path.shape}")
    vlim = np.asarray(vlim, dtype=float)
    alim = np.asarray(alim, dtype=float)
    for name, lim in (("velocity limits", vlim), ("acceleration limits", alim)):
        if lim.shape != (path.shape[1],) or not np.all(np.isfinite(lim)) or not np.all(lim > 0):
            raise InvalidParameterError(f"{name} must be {path.shape[1]} positive numbers, got {lim}")
    return path, vlim, alim


def _prepare(
    path: np.ndarray, velocity_limits: np.ndarray, acceleration_limits: np.ndarray, settings: "TimeParameterization"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Checked inputs: the path, its waypoints without repeats, and the scaled velocity and acceleration limits."""
    path, vlim, alim = _check_inputs(path, velocity_limits, acceleration_limits)
    return path, _clean(path), vlim * settings.velocity_scale, alim * settings.acceleration_scale


def _static(q: np.ndarray, method: str) -> Trajectory:
    z = np.zeros((1, len(q)))
    return Trajectory(np.zeros(1), q[None, :].copy(), z, z.copy(), method)


def time_parameterize(
    path: np.ndarray,
    velocity_limits: np.ndarray,
    acceleration_limits: np.ndarray,
    settings: TimeParameterization = TimeParameterization(),
    deadline: float | None = None,
) -> Trajectory:
    """Time-optimal rest-to-rest trajectory along a cubic spline through ``path`` (TOPP-RA).

    Args:
        path: ``(N, dof)`` waypoints, rad.
        velocity_limits: ``(dof,)`` rad/s; acceleration_limits: ``(dof,)`` rad/s^2 (both scaled by ``settings``).

    Returns:
        The trajectory sampled at ``settings.sample_rate``. TOPP-RA meets the limits at its grid
        points only (between them its output reached 1.20x the acceleration limit on the paths of
        ``benchmarks/toppra_limits.py``); the trajectory is slowed down uniformly until the limits
        hold at instants ``1 / settings.check_rate`` apart. Between those instants the acceleration
        can still exceed the limit slightly (at most 1.2% measured at 10 kHz over those 50 paths,
        the velocity none). Falls back to :func:`stop_and_go` if TOPP-RA
        finds no parameterisation, or if sampling TOPP-RA's result densely would not end by
        ``deadline`` (a ``time.perf_counter()`` value; sampling costs about
        :data:`SAMPLING_COST_S` per sample, and a badly conditioned spline can give a trajectory
        of minutes).
    """
    path, pts, vlim, alim = _prepare(path, velocity_limits, acceleration_limits, settings)
    if len(pts) < 2:
        return _static(path[0], "toppra")
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    spline = ta.SplineInterpolator(s, pts, bc_type="clamped")
    n_grid = int(np.clip(np.ceil(s[-1] / settings.grid_step) + 1, 20, settings.max_gridpoints))
    grid = np.linspace(0.0, s[-1], n_grid)
    logging.getLogger("toppra").setLevel(logging.ERROR)
    instance = algo.TOPPRA(
        [constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
        spline,
        gridpoints=grid,
        solver_wrapper="seidel",
        parametrizer="ParametrizeConstAccel",
    )
    raw = instance.compute_trajectory(0.0, 0.0)  # None when TOPP-RA finds no parameterisation
    if raw is None:
        return stop_and_go(path, velocity_limits, acceleration_limits, settings)
    base_duration = float(raw.duration)
    if deadline is not None:
        # the dense check evaluates 2 orders at check_rate, the output 3 orders at sample_rate
        evaluations = base_duration * (2.0 * settings.check_rate + 3.0 * settings.sample_rate)
        if time.perf_counter() + SAMPLING_COST_S * evaluations > deadline:
            return stop_and_go(path, velocity_limits, acceleration_limits, settings)

    # TOPP-RA meets the limits at its grid points; between them the joint
    # acceleration can exceed them slightly. Slow the whole trajectory down
    # uniformly until the limits hold at a dense check rate.
    check = _sample_times(base_duration, settings.check_rate)
    rv = float(np.max(np.abs(raw(check, 1)) / vlim))
    ra = float(np.max(np.abs(raw(check, 2)) / alim))
    k = max(1.0, rv, math.sqrt(ra)) * (1.0 + 1e-9)
    duration = base_duration * k

    def evaluate(times: np.ndarray, order: int) -> np.ndarray:
        times = np.asarray(times, dtype=float)
        out = np.asarray(raw(np.clip(times / k, 0.0, base_duration), order), dtype=float) / k**order
        if order == 0:
            out[times <= 0.0] = pts[0]
            out[times >= duration] = pts[-1]
        elif order == 1:
            out[(times <= 0.0) | (times >= duration)] = 0.0
        return out

    times = _sample_times(duration, settings.sample_rate)
    return Trajectory(times, evaluate(times, 0), evaluate(times, 1), evaluate(times, 2), "toppra", evaluate)


def stop_and_go(
    path: np.ndarray,
    velocity_limits: np.ndarray,
    acceleration_limits: np.ndarray,
    settings: TimeParameterization = TimeParameterization(),
) -> Trajectory:
    """Follow the polyline ``path`` exactly, with a time-optimal trapezoidal (or triangular) profile on each segment.

    Each segment starts and ends at rest, so the trajectory never leaves the
    segments between the waypoints; limits as in :func:`time_parameterize`.
    """
    path, pts, vlim, alim = _prepare(path, velocity_limits, acceleration_limits, settings)
    if len(pts) < 2:
        return _static(path[0], "stop-and-go")
    segs = []
    t0 = 0.0
    for a, b in zip(pts[:-1], pts[1:]):
        d = b - a
        L = float(np.linalg.norm(d))
        u = np.abs(d) / L
        with np.errstate(divide="ignore"):
            v = float(np.min(np.where(u > 0, vlim / u, np.inf)))  # path speed limit, rad/s along the segment
            acc = float(np.min(np.where(u > 0, alim / u, np.inf)))
        t_acc = v / acc
        if acc * t_acc**2 >= L:  # triangular profile
            t_acc = float(np.sqrt(L / acc))
            v = acc * t_acc
            T = 2 * t_acc
        else:
            T = 2 * t_acc + (L - acc * t_acc**2) / v
        segs.append((t0, T, L, v, acc, t_acc))
        t0 += T
    duration = t0
    seg = np.array(segs)  # columns: start time, duration, length, cruise speed, acceleration, ramp time
    origins = pts[:-1]
    directions = np.diff(pts, axis=0) / seg[:, 2:3]

    def evaluate(times: np.ndarray, order: int) -> np.ndarray:
        times = np.clip(np.asarray(times, dtype=float), 0.0, duration)
        idx = np.clip(np.searchsorted(seg[:, 0], times, side="right") - 1, 0, len(seg) - 1)
        t_start, T, L, v, acc, t_ramp = seg[idx].T
        tau = np.clip(times - t_start, 0.0, T)
        rest = T - tau
        ramp_up, ramp_down = tau < t_ramp, rest < t_ramp
        if order == 0:
            s = np.where(ramp_up, 0.5 * acc * tau**2, np.where(ramp_down, L - 0.5 * acc * rest**2, 0.5 * acc * t_ramp**2 + v * (tau - t_ramp)))
            out = origins[idx] + s[:, None] * directions[idx]
            out[times >= duration] = pts[-1]
            return out
        if order == 1:
            sd = np.where(ramp_up, acc * tau, np.where(ramp_down, acc * rest, v))
        else:
            sd = np.where(ramp_up, acc, np.where(ramp_down, -acc, 0.0))
        return sd[:, None] * directions[idx]

    times = _sample_times(duration, settings.sample_rate)
    return Trajectory(times, evaluate(times, 0), evaluate(times, 1), evaluate(times, 2), "stop-and-go", evaluate)


__all__ = ["TimeParameterization", "Trajectory", "stop_and_go", "time_parameterize"]
