"""Time parameterisation: a joint-space polyline -> a time-stamped trajectory within velocity and acceleration limits.

The executed path is the polyline itself with a parabolic *blend* at each interior waypoint: the corner
``P_i`` is replaced by the quadratic Bezier curve from ``P_i - l_i u_{i-1}`` to ``P_i + l_i u_i`` (control
point ``P_i``; ``u`` the unit segment directions, ``l_i`` the blend's half-length, rad), and the rest of
every segment is followed exactly. Every point of blend ``i`` lies within ``l_i`` of its corner (the
Bezier stays in the triangle of its control points) and within ``l_i |u_i - u_{i-1}| / 4`` of the polyline;
a corner with ``l_i = 0`` is passed at rest. Which ``l_i`` keep the padding is decided by certification
(:mod:`manip_planner.execution.blend_certify`); this module only times a given blended path.

Timing (:func:`time_parameterize`) is exact and has no grid: every piece (a straight part's acceleration,
cruise and braking, and each blend) moves along its curve with constant parameter acceleration, so the
whole trajectory is a piecewise polynomial evaluated in closed form, vectorised over any instants (no Python
per instant). The speeds where pieces meet are the largest that a forward pass (accelerating from the start)
and a backward pass (braking for the goal) allow; each piece is then time-optimal between them (a
trapezoidal or triangular profile on a straight part, one constant parameter acceleration on a blend). The
limits hold at every instant by construction, not only at samples: on a straight part ``qd = u s'`` and
``qdd = u s''`` with ``s' <= V`` and ``|s''| <= A``; on a blend, with path speeds ``s_0, s_1`` at its ends,
``|qd_j| <= m_j max(s)`` (``m_j = max(|u_{i-1,j}|, |u_{i,j}|)``) and the joint acceleration is linear in the
curve's parameter, so it is within its limit everywhere when it is at the blend's two ends (see :func:`_lspb`).
The limits used are the robot's times :data:`LIMIT_SAFETY`. Not modelled: jerk; a blend cannot switch
from accelerating to cruising inside itself (a few % slower than a time-optimal profile on the same curve).

:func:`stop_and_go` is the same timing with every blend length zero: the exact polyline, at rest at every waypoint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from manip_planner.errors import InvalidParameterError, check_positive

#: Ways of timing a path: blended corners (certified) or the exact polyline at rest at every waypoint.
TIMINGS = ("blend", "stop-and-go")
#: The limits used are the robot's times this (so that rounding never reaches the limit itself).
LIMIT_SAFETY = 1.0 - 1e-9
#: Direction changes up to this (per coordinate of the unit directions) are rounding: the path goes straight on.
STRAIGHT = 1e-12


@dataclass(frozen=True)
class TimeParameterization:
    """Settings of the time parameterisation.

    Attributes:
        velocity_scale: fraction of the joint velocity limits to use (0, 1].
        acceleration_scale: fraction of the acceleration limits to use (0, 1].
        sample_rate: rate at which the trajectory is sampled, Hz.
        timing: ``"blend"`` (certified blends at the corners) or ``"stop-and-go"`` (at rest at every waypoint).
        max_blend: largest blend half-length, rad of joint-space distance (the deviation bound per corner).
        blend_tries: blend lengths tried per corner, each a third of the one before, before it is passed at rest.
        budget: the trajectory stage's own budget, s (blend certification and timing); it starts when the
            stage starts and is not taken from the planning budget.
    """

    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0
    sample_rate: float = 250.0
    timing: str = "blend"
    max_blend: float = 0.25
    blend_tries: int = 3
    budget: float = 0.25

    def __post_init__(self) -> None:
        for name in ("velocity_scale", "acceleration_scale"):
            v = check_positive(name, getattr(self, name))
            if v > 1.0:
                raise InvalidParameterError(f"{name} must be in (0, 1], got {v}")
        check_positive("sample_rate", self.sample_rate)
        check_positive("max_blend", self.max_blend, allow_zero=True)
        check_positive("budget", self.budget)
        if self.timing not in TIMINGS:
            raise InvalidParameterError(f"timing must be one of {', '.join(TIMINGS)}, got {self.timing!r}")
        if isinstance(self.blend_tries, bool) or int(self.blend_tries) != self.blend_tries or self.blend_tries < 1:
            raise InvalidParameterError(f"blend_tries must be an integer >= 1, got {self.blend_tries!r}")


@dataclass(frozen=True)
class Trajectory:
    """A time-stamped joint trajectory, sampled at a fixed rate (plus the final instant).

    Attributes:
        times: ``(T,)`` s, from 0 to ``duration``.
        positions, velocities, accelerations: ``(T, dof)`` in rad, rad/s, rad/s^2.
        method: ``"blend"`` (blended corners) or ``"stop-and-go"`` (the exact polyline).
        waypoints: ``(N, dof)`` the polyline it follows (repeated waypoints dropped), rad.
        blends: ``(N,)`` blend half-length per waypoint, rad (0 at the ends and at corners passed at rest).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    method: str
    _evaluate: Callable[[np.ndarray, int], np.ndarray] | None = field(default=None, repr=False, compare=False)
    waypoints: np.ndarray | None = field(default=None, repr=False, compare=False)
    blends: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return float(self.times[-1]) if len(self.times) else 0.0

    @property
    def dof(self) -> int:
        return int(self.positions.shape[1])

    def sample(self, rate: float) -> Trajectory:
        """The same trajectory sampled at ``rate`` Hz (exact re-evaluation, not interpolation of samples)."""
        check_positive("rate", rate)
        times = _sample_times(self.duration, rate)
        if self._evaluate is None:
            pos = np.stack([np.interp(times, self.times, self.positions[:, j]) for j in range(self.dof)], axis=1)
            vel = np.stack([np.interp(times, self.times, self.velocities[:, j]) for j in range(self.dof)], axis=1)
            acc = np.stack([np.interp(times, self.times, self.accelerations[:, j]) for j in range(self.dof)], axis=1)
        else:
            pos, vel, acc = (self._evaluate(times, k) for k in range(3))
        return Trajectory(times, pos, vel, acc, self.method, self._evaluate, self.waypoints, self.blends)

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

    @property
    def corners(self) -> int:
        """Interior waypoints of the followed polyline where it turns (not straight on, to rounding)."""
        if self.waypoints is None or len(self.waypoints) < 3:
            return 0
        u = _directions(self.waypoints)
        return int(np.count_nonzero(np.any(np.abs(u[1:] - u[:-1]) > STRAIGHT, axis=1)))

    @property
    def corners_blended(self) -> int:
        """Interior waypoints passed along a blend (the others are passed at rest)."""
        return 0 if self.blends is None else int(np.count_nonzero(self.blends[1:-1] > 0.0))

    def deviation(self) -> float:
        """Largest joint-space distance between the executed path and the polyline, rad (an upper bound)."""
        if self.waypoints is None or self.blends is None or len(self.waypoints) < 3:
            return 0.0
        u = _directions(self.waypoints)
        turn = np.linalg.norm(u[1:] - u[:-1], axis=1)
        return float(np.max(self.blends[1:-1] * turn / 4.0))

    def summary(self) -> dict[str, object]:
        return {"method": self.method, "duration_s": self.duration, "samples": int(len(self.times)),
                "corners": self.corners, "corners_blended": self.corners_blended,
                "deviation_rad": self.deviation()}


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


def _directions(pts: np.ndarray) -> np.ndarray:
    d = np.diff(pts, axis=0)
    return d / np.linalg.norm(d, axis=1)[:, None]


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


def clean_path(path: np.ndarray) -> np.ndarray:
    """``path`` as the polyline the trajectory follows: ``(N, dof)`` float, repeated waypoints dropped."""
    return _clean(path)


def max_blends(pts: np.ndarray, max_blend: float) -> np.ndarray:
    """``(N,)`` the longest blend half-length per waypoint of the polyline ``pts`` (rad): ``max_blend``, at most
    half of each adjacent segment (so blends never overlap), 0 at the ends and where the path does not turn."""
    out = np.zeros(len(pts))
    if len(pts) < 3:
        return out
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    out[1:-1] = np.minimum(max_blend, 0.5 * np.minimum(seg[:-1], seg[1:]))
    u = _directions(pts)
    out[1:-1][np.all(np.abs(u[1:] - u[:-1]) <= STRAIGHT, axis=1)] = 0.0
    return out


def _static(q: np.ndarray, method: str) -> Trajectory:
    z = np.zeros((1, len(q)))
    return Trajectory(np.zeros(1), q[None, :].copy(), z, z.copy(), method, None, q[None, :].copy(), np.zeros(1))


def time_parameterize(
    path: np.ndarray,
    velocity_limits: np.ndarray,
    acceleration_limits: np.ndarray,
    settings: TimeParameterization = TimeParameterization(),
    blends: np.ndarray | None = None,
) -> Trajectory:
    """Time-optimal rest-to-rest trajectory along ``path`` with parabolic blends at its corners (see the module).

    Args:
        path: ``(N, dof)`` waypoints, rad (repeated consecutive waypoints are dropped).
        velocity_limits: ``(dof,)`` rad/s; acceleration_limits: ``(dof,)`` rad/s^2 (both scaled by ``settings``).
        blends: blend half-length per waypoint of the cleaned path (:func:`clean_path`), rad; clipped to
            :func:`max_blends`. ``None``: :func:`max_blends` at ``settings.max_blend`` (uncertified: use
            :func:`manip_planner.execution.blend_certify.certified_blends` for lengths that keep the padding).

    Returns:
        The trajectory, sampled at ``settings.sample_rate``; method ``"blend"``, or ``"stop-and-go"`` when no
        corner is blended.

    Raises:
        InvalidParameterError: malformed path or limits, or ``blends`` of the wrong shape or negative.
    """
    path, vlim, alim = _check_inputs(path, velocity_limits, acceleration_limits)
    pts = _clean(path)
    vlim = vlim * settings.velocity_scale * LIMIT_SAFETY
    alim = alim * settings.acceleration_scale * LIMIT_SAFETY
    if len(pts) < 2:
        return _static(path[0], "stop-and-go" if settings.timing == "stop-and-go" else "blend")
    cap = max_blends(pts, settings.max_blend if blends is None else np.inf)
    if blends is not None:
        blends = np.asarray(blends, dtype=float)
        if blends.shape != (len(pts),) or not np.all(np.isfinite(blends)) or np.any(blends < 0):
            raise InvalidParameterError(f"blends must be {len(pts)} lengths >= 0 (one per waypoint of the cleaned "
                                        f"path), got shape {blends.shape}")
        cap = np.minimum(cap, blends)
    if settings.timing == "stop-and-go":
        cap = np.zeros(len(pts))
    return _lspb(pts, cap, vlim, alim, settings.sample_rate)


def stop_and_go(
    path: np.ndarray,
    velocity_limits: np.ndarray,
    acceleration_limits: np.ndarray,
    settings: TimeParameterization = TimeParameterization(),
) -> Trajectory:
    """Follow the polyline ``path`` exactly, with a time-optimal trapezoidal (or triangular) profile on each segment.

    Each segment starts and ends at rest, so the trajectory never leaves the segments between the waypoints.
    """
    path, _, _ = _check_inputs(path, velocity_limits, acceleration_limits)
    return time_parameterize(path, velocity_limits, acceleration_limits, settings, np.zeros(len(_clean(path))))


def _blend_rows(half: np.ndarray, u0: np.ndarray, u1: np.ndarray, alim: np.ndarray) -> tuple[np.ndarray, ...]:
    """The acceleration limits of blends as bounds ``x_out <= min_r (a_r + b_r x_in)``: ``(a_f, b_f, a_b, b_b)``,
    ``(B, 2 dof)`` each for ``B`` blends of half-lengths ``half`` (``l`` below, > 0) between directions ``u0``
    and ``u1``.

    On a blend with squared path speeds ``x0, x1`` at its ends, the joint acceleration is linear in the
    curve's parameter, so it is largest at an end: ``qdd_j = u0_j (x1 - x0) / (4 l) + du_j x0 / (2 l)`` at the
    entry and ``u1_j (x1 - x0) / (4 l) + du_j x1 / (2 l)`` at the exit (``du = u1 - u0``). Each
    ``|p x_out + q x_in| <= amax_j`` gives ``x_out <= (amax_j - sign(p) q x_in) / |p|``; forward rows bound the
    exit given the entry, backward rows the entry given the exit. A row with ``p = 0`` bounds ``x_in`` alone
    and is met whenever ``x_in`` is within the blend's cap (then ``a = inf``)."""
    du = u1 - u0
    i4, i2 = 1.0 / (4.0 * half[:, None]), 1.0 / (2.0 * half[:, None])
    a2 = np.concatenate([alim, alim])[None, :]
    ends0 = (u0 * i4, du * i2 - u0 * i4)  # entry: coefficients of x1 and x0
    ends1 = (u1 * i4 + du * i2, -u1 * i4)  # exit: coefficients of x1 and x0
    out = []
    for p, q in ((np.hstack([ends0[0], ends1[0]]), np.hstack([ends0[1], ends1[1]])),
                 (np.hstack([ends0[1], ends1[1]]), np.hstack([ends0[0], ends1[0]]))):
        keep = np.abs(p) * 4.0 * half[:, None] > 1e-14
        ap = np.where(keep, np.abs(p), 1.0)
        out += [np.where(keep, a2 / ap, np.inf), np.where(keep, -np.sign(p) * q / ap, 0.0)]
    return tuple(out)


def _speeds(
    D: np.ndarray, A: np.ndarray, caps: np.ndarray, rows_f: list, rows_b: list
) -> tuple[np.ndarray, np.ndarray]:
    """Largest squared speeds ``(entry, exit)`` at each waypoint's blend (``(N,)`` each; 0 at the path's ends).

    A straight part of length ``D_k`` joins ``|x_b - x_a| <= 2 A_k D_k``; blend ``i`` joins its entry and exit
    within the rows of :func:`_blend_rows`; both ends of a blend are at most ``caps_i``. A forward pass
    (accelerating from the start) then a backward pass (braking for the goal) give the largest speeds that meet
    all of them: each constraint set is convex and holds on the diagonal ``x_in = x_out <= cap``, so lowering
    one end keeps a pair feasible."""
    n = len(caps)
    e = caps.tolist()
    x = caps.tolist()
    e[0] = x[0] = e[-1] = x[-1] = 0.0
    reach = (2.0 * A * D).tolist()

    def through(rows: list | None, lo: float) -> float:
        if rows is None:
            return lo
        return min([a + b * lo for a, b in rows], default=np.inf)

    for k in range(n - 1):  # forward
        lim = x[k] + reach[k]
        if e[k + 1] > lim:
            e[k + 1] = lim
        if 0 < k + 1 < n - 1:
            lim = through(rows_f[k + 1], e[k + 1])
            if x[k + 1] > lim:
                x[k + 1] = lim
    for k in range(n - 2, -1, -1):  # backward
        lim = e[k + 1] + reach[k]
        if x[k] > lim:
            x[k] = lim
        if 0 < k < n - 1:
            lim = through(rows_b[k], x[k])
            if e[k] > lim:
                e[k] = lim
    return np.maximum(np.array(e), 0.0), np.maximum(np.array(x), 0.0)


def _lspb(pts: np.ndarray, blends: np.ndarray, vlim: np.ndarray, alim: np.ndarray, rate: float) -> Trajectory:
    """Straight parts and quadratic Bezier blends of half-lengths ``blends`` along ``pts``, timed (see the module).

    Every piece is ``q = P + t W1 + t^2 W2`` in a parameter ``t`` with constant parameter acceleration:
    ``t(tau) = c1 tau + c2 tau^2 / 2``. Straight part: ``t`` is the distance (rad), ``W1 = u``, ``W2 = 0``, so
    velocity and acceleration are ``u t'`` and ``u t''``, within the limits when ``t' <= V`` and ``|t''| <= A``.
    Blend at corner ``i`` (``t`` in [0, 1], ``W1 = 2 l u_{i-1}``, ``W2 = l (u_i - u_{i-1})``), with path speeds
    ``s_0, s_1`` at its ends: ``|qd_j| <= m_j max(s)`` (``m_j = max(|u_{i-1,j}|, |u_{i,j}|)``; ``s^2`` is linear in
    ``t``) and ``qdd_j`` is linear in ``t``, so within its limit at both ends means within it all along
    (:func:`_blend_rows`); the speeds are chosen within both.
    """
    n, dof = pts.shape
    d = np.diff(pts, axis=0)
    L = np.linalg.norm(d, axis=1)
    u = d / L[:, None]
    au = np.abs(u)
    with np.errstate(divide="ignore"):
        V = np.min(np.where(au > 0, vlim / au, np.inf), axis=1)  # path speed limit per segment, rad/s
        A = np.min(np.where(au > 0, alim / au, np.inf), axis=1)  # path acceleration limit per segment, rad/s^2
    half = blends.copy()
    caps = np.zeros(n)
    rows_f: list = [None] * n
    rows_b: list = [None] * n
    if n > 2:
        du = np.abs(u[1:] - u[:-1])  # (n-2, dof)
        vcap = np.minimum(V[:-1], V[1:]) ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            acc_cap = np.min(np.where(du > 0, 2.0 * half[1:-1, None] * alim / du, np.inf), axis=1)
        acc_cap[(half[1:-1] == 0.0) & np.all(du <= STRAIGHT, axis=1)] = np.inf  # on a straight line, to rounding
        caps[1:-1] = np.minimum(vcap, acc_cap)
        on = np.flatnonzero(half[1:-1] > 0.0)
        if len(on):
            af, bf, ab, bb = _blend_rows(half[1:-1][on], u[:-1][on], u[1:][on], alim)
            finite_f, finite_b = np.isfinite(af).tolist(), np.isfinite(ab).tolist()
            af, bf, ab, bb = af.tolist(), bf.tolist(), ab.tolist(), bb.tolist()
            for r, i in enumerate((on + 1).tolist()):  # rows as (a, b) floats, the unbounded (a = inf) left out
                rows_f[i] = [(a, b) for a, b, f in zip(af[r], bf[r], finite_f[r], strict=True) if f]
                rows_b[i] = [(a, b) for a, b, f in zip(ab[r], bb[r], finite_b[r], strict=True) if f]
    e, x = _speeds(np.maximum(L - half[:-1] - half[1:], 0.0), A, caps, rows_f, rows_b)
    half[(e <= 0.0) & (x <= 0.0)] = 0.0
    x[half == 0.0] = e[half == 0.0] = np.minimum(e, x)[half == 0.0]
    D = np.maximum(L - half[:-1] - half[1:], 0.0)  # straight part of each segment
    xa, xb = x[:-1], e[1:]
    sa, sb = np.sqrt(xa), np.sqrt(xb)
    vp = np.minimum(V, np.sqrt(np.maximum(A * D + 0.5 * (xa + xb), 0.0)))
    vp = np.maximum(vp, np.maximum(sa, sb))
    t1, t3 = (vp - sa) / A, (vp - sb) / A
    d1, d3 = (vp * vp - xa) / (2.0 * A), (vp * vp - xb) / (2.0 * A)
    d2 = np.maximum(D - d1 - d3, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t2 = np.where(vp > 0, d2 / vp, 0.0)
    S = n - 1
    # pieces per segment: accelerate, cruise, decelerate, then the blend at its end waypoint (none after the last)
    dt = np.zeros((S, 4))
    P = np.zeros((S, 4, dof))
    W1 = np.zeros((S, 4, dof))
    W2 = np.zeros((S, 4, dof))
    c1 = np.zeros((S, 4))
    c2 = np.zeros((S, 4))
    base = pts[:-1] + half[:-1, None] * u
    dt[:, 0], dt[:, 1], dt[:, 2] = t1, t2, t3
    P[:, 0] = base
    P[:, 1] = base + d1[:, None] * u
    P[:, 2] = base + (d1 + d2)[:, None] * u
    W1[:, :3] = u[:, None, :]
    c1[:, 0], c1[:, 1], c1[:, 2] = sa, vp, vp
    c2[:, 0], c2[:, 2] = A, -A
    if n > 2:
        lb = half[1:-1]
        blended = lb > 0
        safe = np.where(blended, lb, 1.0)
        r0, r1 = np.sqrt(e[1:-1]) / (2.0 * safe), np.sqrt(x[1:-1]) / (2.0 * safe)  # parameter speeds at the ends
        with np.errstate(divide="ignore", invalid="ignore"):
            dt[:-1, 3] = np.where(blended, 2.0 / np.where(r0 + r1 > 0, r0 + r1, 1.0), 0.0)
        P[:-1, 3] = pts[1:-1] - lb[:, None] * u[:-1]
        W1[:-1, 3] = 2.0 * lb[:, None] * u[:-1]
        W2[:-1, 3] = lb[:, None] * (u[1:] - u[:-1])
        c1[:-1, 3] = r0
        c2[:-1, 3] = 0.5 * (r1 * r1 - r0 * r0)
    flat = [a.reshape(S * 4, *a.shape[2:]) for a in (dt, P, W1, W2, c1, c2)]
    keep = flat[0] > 0
    dt, P, W1, W2, c1, c2 = (a[keep] for a in flat)
    method = "blend" if np.any(half[1:-1] > 0) else "stop-and-go"
    if not len(dt):
        return _static(pts[0], method)
    t0 = np.concatenate([[0.0], np.cumsum(dt)[:-1]])
    duration = float(t0[-1] + dt[-1])
    goal = pts[-1].copy()

    def evaluate_all(times: np.ndarray, orders: tuple[int, ...] = (0, 1, 2)) -> list[np.ndarray]:
        """Positions (order 0), velocities (1) and accelerations (2) at ``times``, the ``orders`` asked for, in
        one pass over the pieces."""
        times = np.asarray(times, dtype=float)
        idx = np.clip(np.searchsorted(t0, times, side="right") - 1, 0, len(t0) - 1)
        tau = np.clip(times - t0[idx], 0.0, dt[idx])
        a1, a2 = c1[idx], c2[idx]
        t = (a1 * tau + 0.5 * a2 * tau * tau)[:, None]
        w1, w2 = W1[idx], W2[idx]
        out = []
        if 0 in orders:
            pos = P[idx] + t * w1 + t * t * w2
            pos[times >= duration] = goal
            out.append(pos)
        if 1 in orders or 2 in orders:
            td = (a1 + a2 * tau)[:, None]
            tangent = w1 + 2.0 * t * w2
            if 1 in orders:
                vel = tangent * td
                vel[(times <= 0.0) | (times >= duration)] = 0.0
                out.append(vel)
            if 2 in orders:
                out.append(tangent * a2[:, None] + 2.0 * w2 * td * td)
        return out

    def evaluate(times: np.ndarray, order: int) -> np.ndarray:
        return evaluate_all(times, (order,))[0]

    times = _sample_times(duration, rate)
    pos, vel, acc = evaluate_all(times)
    return Trajectory(times, pos, vel, acc, method, evaluate, pts.copy(), half)


__all__ = ["LIMIT_SAFETY", "TIMINGS", "TimeParameterization", "Trajectory", "clean_path", "max_blends",
           "stop_and_go", "time_parameterize"]
