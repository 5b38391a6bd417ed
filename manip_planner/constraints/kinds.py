"""Path constraints on a frame of the robot: an axis within a tolerance of a direction, a position in a box.

* :class:`OrientationConstraint`: the frame's axis ``axis`` (frame coordinates) stays within
  ``tolerance`` rad of the world direction ``direction`` (keep the cup upright: the hand's z within
  0.1 rad of world down). Its error is the angle between the two, rad.
* :class:`PositionConstraint`: the frame's origin stays in the axis-aligned box ``[lower, upper]``
  (world, m). Its error is the distance from the box, m.

Each gives its error at a pose and, for the projection (:mod:`manip_planner.constraints.space`), the
task-space correction that brings it ``margin`` inside: an angular velocity (rad) or a displacement (m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from manip_planner.errors import InvalidParameterError, check_positive, finite_vector


def _unit(v: object, what: str) -> tuple[float, float, float]:
    a = np.asarray(finite_vector(what, v, 3))
    n = float(np.linalg.norm(a))
    if n < 1e-9:
        raise InvalidParameterError(f"{what} must not be zero")
    return tuple(float(x) for x in a / n)  # type: ignore[return-value]


@dataclass(frozen=True)
class OrientationConstraint:
    """The frame's ``axis`` (its own coordinates) within ``tolerance`` rad of the world ``direction``.

    Attributes:
        axis, direction: unit vectors (normalised here).
        tolerance: rad, in (0, pi).
        frame: the frame (``None``: the end effector).
        name: for messages.
    """

    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    tolerance: float = 0.1
    frame: str | None = None
    name: str = "orientation"

    def __post_init__(self) -> None:
        object.__setattr__(self, "axis", _unit(self.axis, "axis"))
        object.__setattr__(self, "direction", _unit(self.direction, "direction"))
        t = check_positive("tolerance", self.tolerance)
        if t >= math.pi:
            raise InvalidParameterError(f"tolerance must be below pi rad, got {self.tolerance!r}")

    def error(self, p: np.ndarray, R: np.ndarray) -> float:
        """The angle (rad) between the frame's axis and the direction."""
        c = float(np.asarray(self.direction) @ (R @ np.asarray(self.axis)))
        return math.acos(min(1.0, max(-1.0, c)))

    def correction(self, p: np.ndarray, R: np.ndarray, margin: float) -> np.ndarray | None:
        """The rotation vector (world, rad) that brings the axis to ``tolerance - margin`` of the direction, or
        ``None`` when it is already there."""
        a = R @ np.asarray(self.axis)
        d = np.asarray(self.direction)
        theta = self.error(p, R)
        goal = max(0.0, self.tolerance - margin)
        if theta <= goal:
            return None
        k = np.cross(a, d)
        n = float(np.linalg.norm(k))
        if n < 1e-12:  # opposite: any perpendicular axis
            k = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
            n = float(np.linalg.norm(k))
        return k / n * (theta - goal)

    def describe(self) -> str:
        return (
            f"{self.name}: axis {list(self.axis)} of {self.frame or 'the end effector'} within "
            f"{self.tolerance:g} rad of {list(self.direction)}"
        )


@dataclass(frozen=True)
class PositionConstraint:
    """The frame's origin in the world box ``[lower, upper]`` (m)."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    frame: str | None = None
    name: str = "position"

    def __post_init__(self) -> None:
        lo = finite_vector("lower", self.lower, 3)
        hi = finite_vector("upper", self.upper, 3)
        if any(a >= b for a, b in zip(lo, hi, strict=False)):
            raise InvalidParameterError(f"lower must be below upper on every axis, got {list(lo)} and {list(hi)}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    def error(self, p: np.ndarray, R: np.ndarray) -> float:
        """Distance (m) of the frame's origin from the box (0 inside)."""
        q = np.clip(p, self.lower, self.upper)
        return float(np.linalg.norm(p - q))

    def correction(self, p: np.ndarray, R: np.ndarray, margin: float) -> np.ndarray | None:
        """The displacement (world, m) from outside the box to the box shrunk by ``margin`` (at most half its
        size), or ``None`` when the origin is in the box."""
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        if np.all(p >= lo) and np.all(p <= hi):
            return None
        m = np.minimum(margin, 0.499 * (hi - lo))
        return np.clip(p, lo + m, hi - m) - p

    def describe(self) -> str:
        return f"{self.name}: {self.frame or 'the end effector'} in the box {list(self.lower)} .. {list(self.upper)} m"


Constraint = OrientationConstraint | PositionConstraint

__all__ = ["Constraint", "OrientationConstraint", "PositionConstraint"]
