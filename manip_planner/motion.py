"""Motion validators: is the straight motion between two states free?

OMPL's ``MotionValidator``, as objects of their own. One instance serves the
planners, the post-processing, the verification and (wrapped) the OMPL
baseline.

* :class:`DiscreteMotionValidator` checks states every ``resolution`` along
  the motion: the end state, then the interior in bisection order, in chunks,
  stopping at the first collision. It says nothing about what lies between
  its samples.
* :class:`CertifiedMotionValidator` proves a motion free. With ``v`` a bound on
  how fast any point of the robot moves per unit of joint-space motion
  (m/rad) and ``c`` a true lower bound of a state's clearance (m), the motion
  is free within ``c / v`` of that state (self pairs: ``c / 2v``, both links
  move). States on a grid are bounded in one batch; an interval the two
  balls do not cover is refined by conservative advancement. A motion whose
  freedom cannot be shown with a clearance of at least ``min_clearance`` within
  ``max_refinements`` steps is rejected, never assumed.

Both assume the start state valid (it is a tree node or a path waypoint).
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from manip_planner.errors import check_positive
from manip_planner.validity import StateValidityChecker


@runtime_checkable
class MotionValidator(Protocol):
    """Validity of straight motions between states.

    Attributes:
        motion_checks: motions checked so far.
    """

    motion_checks: int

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
        return np.array([self.is_valid(a, b) for a, b in zip(q0s, q1s)], dtype=bool)


@runtime_checkable
class ReachChecker(StateValidityChecker, Protocol):
    """A checker that bounds how far a state can move along a direction without contact.

    ``speed_profile(direction)`` describes how fast the robot's geometry moves
    along ``direction`` (opaque to the validator); a *reach* is a true lower
    bound (state-space units) of the free motion from a state at that speed.
    """

    def speed_profile(self, direction: np.ndarray) -> object: ...

    def segment_reach(self, q0: np.ndarray, q1: np.ndarray, n: int, profile: object) -> np.ndarray:
        """Reach at the ``n + 1`` evenly spaced states of ``q0 -> q1``; ``-1`` marks a colliding state."""
        ...

    def advance(
        self, q0: np.ndarray, unit_dir: np.ndarray, s_from: float, s_to: float, profile: object,
        min_reach: float, max_steps: int,
    ) -> int:
        """0: ``[s_from, s_to]`` proven free; 1: a state collides; 2: not provable within the limits."""
        ...


class CertifiedMotionValidator:
    """Proves motions free by clearance over speed.

    The motion's grid states (every ``resolution``) are bounded in one batch;
    the reach of each state is a proven free stretch on both sides of it. An
    interval that the reaches of its two ends do not cover is closed by
    conservative advancement. A motion whose freedom cannot be shown (reach
    below ``min_reach``, or more than ``max_steps`` steps in one interval) is
    rejected and counted in :attr:`unproven`.

    Args:
        checker: gives the reaches.
        resolution: grid step, state-space units (rad).
        min_reach: smallest useful reach, state-space units.
        max_steps: advancement steps allowed per grid interval.
    """

    def __init__(
        self, checker: ReachChecker, resolution: float, *, min_reach: float = 1e-7, max_steps: int = 256,
        max_states: int = 4096,
    ) -> None:
        self.checker = checker
        self.max_states = int(check_positive("max_states", max_states))
        self.resolution = check_positive("resolution", resolution)
        self.min_reach = check_positive("min_reach", min_reach)
        self.max_steps = int(check_positive("max_steps", max_steps))
        self.motion_checks = 0
        self.unproven = 0

    def is_valid(self, q0: np.ndarray, q1: np.ndarray) -> bool:
        self.motion_checks += 1
        q0 = np.asarray(q0, dtype=float)
        q1 = np.asarray(q1, dtype=float)
        diff = q1 - q0
        length = math.sqrt(float(diff @ diff))
        if length == 0.0:
            return self.checker.is_valid(q1)
        profile = self.checker.speed_profile(diff)
        certify = getattr(self.checker, "certify", None)
        if certify is not None:  # the checker bisects on reaches itself
            outcome = certify(q0, q1, profile, self.min_reach, self.max_states)
            if outcome == 2:
                self.unproven += 1
            return outcome == 0
        n = max(1, int(math.ceil(length / self.resolution)))
        reach = self.checker.segment_reach(q0, q1, n, profile)
        if reach.min() < 0.0:
            return False
        h = length / n
        gaps = np.flatnonzero(reach[:-1] + reach[1:] < h)
        if not gaps.size:
            return True
        unit_dir = diff / length
        for k in gaps.tolist():
            outcome = self.checker.advance(
                q0, unit_dir, k * h + reach[k], (k + 1) * h - reach[k + 1], profile, self.min_reach, self.max_steps
            )
            if outcome == 1:
                return False
            if outcome == 2:
                self.unproven += 1
                return False
        return True

    def are_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        return np.array([self.is_valid(a, b) for a, b in zip(q0s, q1s)], dtype=bool)


__all__ = ["CertifiedMotionValidator", "DiscreteMotionValidator", "MotionValidator", "ReachChecker", "bisection_order"]
