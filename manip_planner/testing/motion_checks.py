"""Checks of the executed motion: a trajectory against the joint limits, and a MuJoCo playback
(contacts, tracking error).

Units: rad, rad/s, rad/s^2, s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from manip_planner.errors import InvalidParameterError
from manip_planner.execution.playback import PlaybackReport
from manip_planner.execution.trajectory import Trajectory
from manip_planner.testing.violations import Violation, raise_if

#: Relative slack (on top of any tolerance) for floating-point noise in limit comparisons.
_LIMIT_EPS = 1e-9


def _limit_violation(kind: str, values: np.ndarray, limits: np.ndarray, times: np.ndarray, names: Sequence[str],
                     unit: str, tolerance: float) -> Violation | None:
    ratio = np.abs(values) / limits
    over = ratio > 1.0 + tolerance + _LIMIT_EPS
    if not over.any():
        return None
    rows = np.flatnonzero(over.any(axis=1))
    k = int(rows[0])
    j = int(np.argmax(np.where(over[k], ratio[k], -np.inf)))
    wk, wj = (int(i) for i in np.unravel_index(int(np.argmax(ratio)), ratio.shape))
    worst = ""
    if (wk, wj) != (k, j):
        worst = f"; worst {100 * (ratio[wk, wj] - 1):.2f} % over ({names[wj]} at t = {times[wk]:.3f} s)"
    return Violation(
        f"{kind}_limits",
        f"{kind} of {names[j]} is {values[k, j]:.4g} {unit} at t = {times[k]:.3f} s (sample {k}), "
        f"{100 * (ratio[k, j] - 1):.2f} % over its limit {limits[j]:.4g} {unit} (tolerance {100 * tolerance:.2f} %); "
        f"{len(rows)} of {len(times)} samples over a limit{worst}",
        k,
        float(times[k]),
    )


def find_limit_violations(robot: Any, trajectory: Trajectory, tolerance: float = 0.0,
                          rate: float | None = None) -> list[Violation]:
    """Check a trajectory against the robot's joint position, velocity and acceleration limits.

    Args:
        robot: a :class:`~manip_planner.robot.loader.Robot`, or any object with ``velocity_limits`` (rad/s) and
            ``acceleration_limits`` (rad/s^2), optionally ``lower`` / ``upper`` (rad) and ``joint_names``.
        trajectory: a :class:`~manip_planner.execution.trajectory.Trajectory`.
        tolerance: allowed relative excess over a velocity or acceleration limit (0.01 = 1 %).
        rate: re-sample the trajectory at this rate (Hz) before checking; default: its own samples.

    Returns:
        At most one :class:`Violation` per kind (position, velocity, acceleration): the first sample in
        time that exceeds a limit, naming the joint, the time, the value and the limit.
    """
    tol = float(tolerance)
    if not (math.isfinite(tol) and tol >= 0):
        raise InvalidParameterError(f"tolerance must be a finite number >= 0, got {tolerance!r}")
    traj = trajectory.sample(rate) if rate is not None else trajectory
    dof = traj.dof
    names = list(getattr(robot, "joint_names", None) or [f"joint {j}" for j in range(dof)])
    vlim = np.asarray(robot.velocity_limits, dtype=float)
    alim = np.asarray(robot.acceleration_limits, dtype=float)
    if vlim.shape != (dof,) or alim.shape != (dof,):
        raise InvalidParameterError(f"the robot's limits have {vlim.shape[0]} / {alim.shape[0]} joints; "
                                    f"the trajectory has {dof}")
    times = np.asarray(traj.times, dtype=float)
    out: list[Violation] = []
    lower, upper = getattr(robot, "lower", None), getattr(robot, "upper", None)
    if lower is not None and upper is not None:
        pos = np.asarray(traj.positions, dtype=float)
        lo, hi = np.asarray(lower, float), np.asarray(upper, float)
        bad = (pos < lo - 1e-9) | (pos > hi + 1e-9)
        if bad.any():
            k = int(np.flatnonzero(bad.any(axis=1))[0])
            j = int(np.flatnonzero(bad[k])[0])
            out.append(Violation(
                "position_limits",
                f"position of {names[j]} is {pos[k, j]:.6g} rad at t = {times[k]:.3f} s (sample {k}), "
                f"outside its limits [{lo[j]:.6g}, {hi[j]:.6g}] rad",
                k, float(times[k]),
            ))
    for kind, values, limits, unit in (("velocity", traj.velocities, vlim, "rad/s"),
                                       ("acceleration", traj.accelerations, alim, "rad/s^2")):
        v = _limit_violation(kind, np.asarray(values, dtype=float), limits, times, names, unit, tol)
        if v is not None:
            out.append(v)
    return out


def assert_trajectory_within_limits(robot: Any, trajectory: Trajectory, tolerance: float = 0.0,
                                    rate: float | None = None) -> None:
    """Raise :class:`CheckFailedError` if ``trajectory`` exceeds a joint position, velocity or acceleration
    limit of ``robot`` (by more than ``tolerance``, relative); see :func:`find_limit_violations`."""
    raise_if(find_limit_violations(robot, trajectory, tolerance, rate))



# ------------------------------------------------------------------------------------------ playback
def find_playback_violations(report: PlaybackReport, max_tracking_error: float | None = None, *,
                             allow_contacts: bool = False, joint_names: Sequence[str] | None = None) -> list[Violation]:
    """Check a MuJoCo playback: no contact (robot-obstacle or self) unless ``allow_contacts``, and the largest
    tracking error ``|q - q_ref|`` at most ``max_tracking_error`` rad (not checked when ``None``).

    Returns:
        The violations: the first contact (its pair, time and depth) and the largest tracking error
        (its joint and time).
    """
    out: list[Violation] = []
    if not allow_contacts and report.contacts:
        first = report.contacts[0]
        kind = "obstacle" if first.with_obstacle else "self"
        counts = []
        if report.obstacle_contacts:
            counts.append(f"{report.obstacle_contacts} steps with obstacle contact")
        if report.self_contacts:
            counts.append(f"{report.self_contacts} steps with self contact")
        out.append(Violation(
            "contacts",
            f"playback ({report.mode}): {kind} contact between {first.geom1} and {first.geom2} "
            f"at t = {first.time:.3f} s "
            f"({max(0.0, -1000 * first.dist):.1f} mm deep); {', '.join(counts) or 'contacts seen'}",
            None, first.time,
        ))
    if max_tracking_error is not None and report.max_tracking_error > float(max_tracking_error):
        err = np.abs(np.asarray(report.positions) - np.asarray(report.reference))
        k, j = np.unravel_index(int(np.argmax(err)), err.shape)
        names = list(joint_names) if joint_names is not None else [f"joint {i}" for i in range(err.shape[1])]
        out.append(Violation(
            "tracking_error",
            f"playback ({report.mode}): tracking error {report.max_tracking_error:.4g} rad "
            f"> {float(max_tracking_error):.4g} rad "
            f"({names[int(j)]} at t = {float(report.times[k]):.3f} s)",
            int(k), float(report.times[k]),
        ))
    return out


def assert_playback_ok(report: PlaybackReport, max_tracking_error: float | None = None, *,
                       allow_contacts: bool = False, joint_names: Sequence[str] | None = None) -> None:
    """Raise :class:`CheckFailedError` on a playback contact or a tracking error above ``max_tracking_error`` rad."""
    raise_if(find_playback_violations(report, max_tracking_error, allow_contacts=allow_contacts,
                                       joint_names=joint_names))


__all__ = [
    "assert_playback_ok",
    "assert_trajectory_within_limits",
    "find_limit_violations",
    "find_playback_violations",
]
