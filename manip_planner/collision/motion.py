"""Motion validators: is the straight motion between two states free?

OMPL's ``MotionValidator``, as objects of their own. One instance serves the
planners, the post-processing, the verification and (wrapped) the OMPL
baseline.

* :class:`DiscreteMotionValidator` checks states every ``resolution`` along
  the motion: the end state, then the interior in bisection order, in chunks,
  stopping at the first collision. It says nothing about what lies between
  its samples.
* :class:`CertifiedMotionValidator` proves a motion free. With ``v`` a bound on
  how fast a pair's points close in per unit of joint-space motion (m/rad) and
  ``c`` a true lower bound of the pair's distance (m), the motion is free within
  ``c / v`` of that state; the checker covers the motion with such stretches by
  bisection. A motion whose freedom cannot be shown is rejected, never assumed.

Both assume the start state valid (it is a tree node or a path waypoint).
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from manip_planner.collision.validity import StateValidityChecker
from manip_planner.errors import check_positive


@runtime_checkable
class MotionValidator(Protocol):
    """Validity of straight motions between states.

    Attributes:
        motion_checks: motions checked so far.
    """

    @property
    def motion_checks(self) -> int: ...

    def is_valid(self, q0: np.ndarray, q1: np.ndarray) -> bool:
        """True when ``q0 -> q1`` is free (``q0`` is assumed valid)."""
        ...

    def are_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        """``(M,)`` bool, the validity of the motions ``q0s[i] -> q1s[i]``."""
        ...


def bisection_order(n: int) -> np.ndarray:
    """Indices ``1 .. n-1`` ordered by bisection (middle first), so collisions are found early."""
    if n <= 1:
        return np.zeros(0, dtype=np.int64)
    order: list[int] = []
    queue = [(0, n)]
    while queue:
        nxt = []
        for lo, hi in queue:
            if hi - lo < 2:
                continue
            mid = (lo + hi) // 2
            order.append(mid)
            nxt.append((lo, mid))
            nxt.append((mid, hi))
        queue = nxt
    return np.asarray(order, dtype=np.int64)


class _Orders:
    """Bisection orders by size (a pure cache: the same ``n`` always gives the same order)."""

    def __init__(self) -> None:
        self._orders: dict[int, np.ndarray] = {}

    def __call__(self, n: int) -> np.ndarray:
        order = self._orders.get(n)
        if order is None:
            order = self._orders[n] = bisection_order(n)
        return order


class DiscreteMotionValidator:
    """Checks states every ``resolution`` (state-space units) along a motion.

    Args:
        checker: decides each state.
        resolution: largest distance between two checked states.
        chunk: states handed to the checker per call (collisions still stop the check early).
    """

    def __init__(self, checker: StateValidityChecker, resolution: float, chunk: int = 32) -> None:
        self.checker = checker
        self.resolution = check_positive("resolution", resolution)
        self.chunk = int(check_positive("chunk", chunk))
        self.motion_checks = 0
        self._orders = _Orders()

    def states(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Interior states of ``q0 -> q1`` in bisection order (endpoints excluded)."""
        d = q1 - q0
        n = max(1, int(math.ceil(math.sqrt(float(d @ d)) / self.resolution)))
        t = self._orders(n) / n
        return q0 + t[:, None] * d

    def is_valid(self, q0: np.ndarray, q1: np.ndarray) -> bool:
        self.motion_checks += 1
        q0 = np.asarray(q0, dtype=float)
        q1 = np.asarray(q1, dtype=float)
        if not self.checker.is_valid(q1):
            return False
        states = self.states(q0, q1)
        for i in range(0, len(states), self.chunk):
            if not self.checker.all_valid(states[i : i + self.chunk]):
                return False
        return True

    def are_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        return np.array([self.is_valid(a, b) for a, b in zip(q0s, q1s, strict=False)], dtype=bool)


@runtime_checkable
class ReachChecker(StateValidityChecker, Protocol):
    """A checker that can prove a motion free by bounding how far states can move without contact.

    ``speed_profile(direction)`` describes how fast the robot's geometry moves
    along ``direction`` (opaque to the validator); ``certify`` proves or refutes
    the motion with it.
    """

    def speed_profile(self, direction: np.ndarray) -> object: ...

    def certify(self, q0: np.ndarray, q1: np.ndarray, profile: object, min_reach: float, max_states: int) -> int:
        """0: ``q0 -> q1`` proven free; 1: a state on it collides; 2: not provable within the limits."""
        ...


class CertifiedMotionValidator:
    """Proves motions free by clearance over speed.

    From a state with a true clearance lower bound, the motion is free for as long
    as no pair of the robot's points can close that clearance (its *reach*); the
    checker covers the motion with reaches by bisection (:meth:`ReachChecker.certify`).
    A motion whose freedom cannot be shown (a reach below ``min_reach``, or more
    than ``max_states`` states) is rejected and counted in :attr:`unproven`.

    Args:
        checker: proves the motions.
        min_reach: smallest useful reach, state-space units (rad).
        max_states: states the checker may bound for one motion.
    """

    def __init__(self, checker: ReachChecker, *, min_reach: float = 1e-7, max_states: int = 4096) -> None:
        self.checker = checker
        self.min_reach = check_positive("min_reach", min_reach)
        self.max_states = int(check_positive("max_states", max_states))
        self.motion_checks = 0
        self.unproven = 0

    def is_valid(self, q0: np.ndarray, q1: np.ndarray) -> bool:
        self.motion_checks += 1
        q0 = np.asarray(q0, dtype=float)
        q1 = np.asarray(q1, dtype=float)
        diff = q1 - q0
        if not diff.any():
            return self.checker.is_valid(q1)
        outcome = self.checker.certify(q0, q1, self.checker.speed_profile(diff), self.min_reach, self.max_states)
        if outcome == 2:
            self.unproven += 1
        return outcome == 0

    def record(self, motions: int, unproven: int) -> None:
        """Count ``motions`` checked (``unproven`` of them not provable) by a compiled loop on this validator's
        checker, with its ``min_reach`` and ``max_states``."""
        self.motion_checks += int(motions)
        self.unproven += int(unproven)

    def are_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        return np.array([self.is_valid(a, b) for a, b in zip(q0s, q1s, strict=False)], dtype=bool)


__all__ = ["CertifiedMotionValidator", "DiscreteMotionValidator", "MotionValidator", "ReachChecker", "bisection_order"]
