"""The planning-space interface: everything planners and post-processing may use.

A space is a box of states (joint positions, or x/y for the point robot) with a
validity test. Planners and post-processing passes talk to a world only
through :class:`PlanningSpace`; :class:`SpaceBase` implements the parts that do
not depend on the world (validation of inputs, interpolation, motion checks by
bisection, the APF force composition, counting).
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Protocol, Self, runtime_checkable

import numpy as np

from manip_planner.errors import (
    NonFiniteStateError,
    OutOfBoundsError,
    StateDimensionError,
    check_positive,
)
from manip_planner.collision.motion import MotionValidator
from manip_planner.collision.motion import bisection_order  # noqa: F401  (re-exported: it lived here)
from manip_planner.query.result import CheckCounts


@dataclass(frozen=True)
class APFParams:
    """Artificial-potential-field gains, after Zhu et al.

    Attributes:
        attraction_gain: C, weight of the (unit) attraction toward the target.
        repulsion_gain: K, weight of the normalised repulsion.
        influence_radius: R, obstacles nearer than this repel (space's distance
            units: map units for the maze, metres in task space for an arm).
    """

    attraction_gain: float = 150.0
    repulsion_gain: float = 80.0
    influence_radius: float = 20.0

    def __post_init__(self) -> None:
        check_positive("attraction_gain (C)", self.attraction_gain)
        check_positive("repulsion_gain (K)", self.repulsion_gain, allow_zero=True)
        check_positive("influence_radius (R)", self.influence_radius)


@runtime_checkable
class PlanningSpace(Protocol):
    """What a planner sees of a world.

    Attributes:
        dof: number of coordinates of a state.
        lower, upper: ``(dof,)`` bounds (rad for revolute joints, map units for the maze).
        resolution: largest joint-space step (space units) between two states
            checked along a motion.
        default_step_size: planner step (space units) used when a planner sets none.
        name: a short label for reports.
        motion_validator: the object that decides motions (a
            :class:`~manip_planner.collision.motion.MotionValidator`): ``is_motion_valid`` with no
            explicit resolution is this object's verdict, and the benchmark hands the same
            object to OMPL.
    """

    dof: int
    default_step_size: float
    lower: np.ndarray
    upper: np.ndarray
    resolution: float
    name: str

    @property
    def motion_validator(self) -> MotionValidator: ...

    def validate_state(self, q: object, what: str = "state") -> np.ndarray: ...
    def sample(self, rng: np.random.Generator) -> np.ndarray: ...
    def sample_many(self, rng: np.random.Generator, n: int) -> np.ndarray: ...
    def is_valid(self, q: np.ndarray) -> bool: ...
    def is_motion_valid(self, q0: np.ndarray, q1: np.ndarray, resolution: float | None = None) -> bool: ...
    def motions_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray: ...
    def is_path_valid(self, path: np.ndarray, resolution: float | None = None) -> bool: ...
    def distance(self, q0: np.ndarray, q1: np.ndarray) -> float: ...
    def interpolate(self, q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray: ...
    def apf_force(
        self, q: np.ndarray, target: np.ndarray, params: APFParams, goal: np.ndarray | None = None,
        goal_weight: float = 1.0,
    ) -> np.ndarray: ...
    def default_apf_params(self) -> APFParams: ...
    def counts(self) -> CheckCounts: ...
    def state_check_count(self) -> int: ...


@runtime_checkable
class PaddedSpace(Protocol):
    """A space whose valid states keep a padding (m) from the obstacles, and that can be re-made at another."""

    padding: float

    def with_padding(self, padding: float) -> Self: ...


@runtime_checkable
class RobotSpace(Protocol):
    """A space of a robot arm: task-space goals (poses, positions) need its ``robot``."""

    robot: object


@runtime_checkable
class NamedConfigurations(Protocol):
    """A space that knows named configurations (``"home"`` ...)."""

    def configuration(self, name: str, what: str = "configuration") -> np.ndarray: ...


def unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|``, or zeros for a zero vector."""
    n = math.sqrt(float(v @ v))
    return v / n if n > 0.0 else np.zeros_like(v)


class SpaceBase(abc.ABC):
    """Common machinery of every space. Subclasses implement ``_is_valid``,
    ``attraction`` and ``repulsion``; they may override ``_are_valid`` with a batched check."""

    name: str = "space"

    def __init__(self, lower: np.ndarray, upper: np.ndarray, resolution: float, default_step_size: float) -> None:
        self.lower = np.asarray(lower, dtype=float).copy()
        self.upper = np.asarray(upper, dtype=float).copy()
        if self.lower.shape != self.upper.shape or self.lower.ndim != 1:
            raise StateDimensionError("lower and upper bounds must be 1-D arrays of the same length")
        if not np.all(self.upper > self.lower):
            raise OutOfBoundsError(f"every upper bound must exceed its lower bound: {self.lower} .. {self.upper}")
        self.dof = int(self.lower.shape[0])
        self.resolution = check_positive("resolution", resolution)
        self.default_step_size = check_positive("default_step_size", default_step_size)
        self._state_checks = 0
        self._motion_checks = 0
        self._orders: dict[int, np.ndarray] = {}

    # ------------------------------------------------------------------ inputs
    def validate_state(self, q: object, what: str = "state") -> np.ndarray:
        """Return ``q`` as a float ``(dof,)`` array, or raise a typed error naming ``what``."""
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise StateDimensionError(f"{what} must be {self.dof} numbers, got {q!r}") from None
        if arr.shape != (self.dof,):
            raise StateDimensionError(f"{what} must have {self.dof} coordinates, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise NonFiniteStateError(f"{what} holds NaN or infinity: {arr.tolist()}")
        bad = np.flatnonzero((arr < self.lower - 1e-9) | (arr > self.upper + 1e-9))
        if bad.size:
            parts = [
                f"{self.coordinate_name(int(i))}={arr[i]:.6g} not in [{self.lower[i]:.6g}, {self.upper[i]:.6g}]"
                for i in bad
            ]
            raise OutOfBoundsError(f"{what} outside the bounds of {self.name}: " + "; ".join(parts))
        return arr

    def coordinate_name(self, i: int) -> str:
        """Name of coordinate ``i`` for messages (joint name for arms)."""
        return f"q[{i}]"

    # ---------------------------------------------------------------- geometry
    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform random state within the bounds."""
        return rng.uniform(self.lower, self.upper)

    def sample_many(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, dof)`` uniform random states; the same stream as ``n`` calls of a batch draw."""
        return rng.uniform(self.lower, self.upper, size=(n, self.dof))

    def distance(self, q0: np.ndarray, q1: np.ndarray) -> float:
        """Euclidean distance in the space's units."""
        d = np.asarray(q1) - np.asarray(q0)
        return math.sqrt(float(d @ d))

    def interpolate(self, q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray:
        """The state a fraction ``t`` in [0, 1] of the way from ``q0`` to ``q1``."""
        return q0 + t * (q1 - q0)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` clipped to the bounds."""
        return np.clip(q, self.lower, self.upper)

    # --------------------------------------------------------------- validity
    def is_valid(self, q: np.ndarray) -> bool:
        """True when ``q`` is inside the bounds and collision-free."""
        self._state_checks += 1
        return self._is_valid(q)

    @abc.abstractmethod
    def _is_valid(self, q: np.ndarray) -> bool:
        """World-specific validity of one in-bounds state (not counted)."""

    def _are_valid(self, qs: np.ndarray) -> bool:
        """True when every row of ``qs`` is valid; checks in the given order and stops at the first failure."""
        for q in qs:
            self._state_checks += 1
            if not self._is_valid(q):
                return False
        return True

    def motion_states(self, q0: np.ndarray, q1: np.ndarray, resolution: float | None = None) -> np.ndarray:
        """Interior states checked along ``q0 -> q1``, in bisection order (endpoints excluded)."""
        res = self.resolution if resolution is None else resolution
        d = float(np.linalg.norm(q1 - q0))
        n = max(1, int(np.ceil(d / res)))
        order = self._orders.get(n)
        if order is None:
            order = self._orders[n] = bisection_order(n)
        t = order / n
        return q0 + t[:, None] * (q1 - q0)

    def is_motion_valid(self, q0: np.ndarray, q1: np.ndarray, resolution: float | None = None) -> bool:
        """True when the straight motion ``q0 -> q1`` is free at ``resolution`` (default: the space's).

        The end state ``q1`` is checked; ``q0`` is assumed valid (it is a tree node or a path waypoint).
        """
        self._motion_checks += 1
        q0 = np.asarray(q0, dtype=float)
        q1 = np.asarray(q1, dtype=float)
        if not self._are_valid(q1[None, :]):
            return False
        return self._are_valid(self.motion_states(q0, q1, resolution))

    def motions_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        """Validity of many motions ``q0s[i] -> q1s[i]`` (``(M, dof)`` each) at the space's resolution.

        The default loops over :meth:`is_motion_valid`; worlds with a batched
        check override it.
        """
        return np.array([self.is_motion_valid(a, b) for a, b in zip(q0s, q1s)], dtype=bool)

    def is_path_valid(self, path: np.ndarray, resolution: float | None = None) -> bool:
        """True when every waypoint and every segment of ``path`` is free at ``resolution``."""
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != self.dof or len(path) == 0:
            return False
        if not np.all(np.isfinite(path)):
            return False
        if np.any(path < self.lower - 1e-9) or np.any(path > self.upper + 1e-9):
            return False
        if not self._are_valid(path[:1]):
            return False
        return all(self.is_motion_valid(a, b, resolution) for a, b in zip(path[:-1], path[1:]))

    # --------------------------------------------------------------------- APF
    def default_apf_params(self) -> APFParams:
        """APF gains suited to this space's units (the class attribute ``apf_defaults``)."""
        return self.apf_defaults

    #: APF gains used when a planner sets none; worlds override this.
    apf_defaults: APFParams = APFParams()

    @abc.abstractmethod
    def attraction(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Unit-length (or zero) attraction direction at ``q`` toward ``target``, in state coordinates."""

    @abc.abstractmethod
    def repulsion(self, q: np.ndarray, influence_radius: float) -> np.ndarray:
        """Raw (not normalised) repulsion at ``q`` from obstacles nearer than ``influence_radius``.

        Zeros when no obstacle is within the radius.
        """

    def apf_force(
        self,
        q: np.ndarray,
        target: np.ndarray,
        params: APFParams,
        goal: np.ndarray | None = None,
        goal_weight: float = 1.0,
    ) -> np.ndarray:
        """Net APF force at ``q``: ``C * att(target) [+ C * w * att(goal)] + K * unit(rep)``.

        The caller normalises the result and scales it by its step size.
        """
        f = params.attraction_gain * self.attraction(q, target)
        if goal is not None:
            f = f + params.attraction_gain * goal_weight * self.attraction(q, goal)
        rep = self.repulsion(q, params.influence_radius)
        return f + params.repulsion_gain * unit(rep)

    # ---------------------------------------------------------------- counting
    def counts(self) -> CheckCounts:
        """Checks done so far by this space (monotonic)."""
        return CheckCounts(self._state_checks, self._motion_checks, 0)

    def state_check_count(self) -> int:
        return self._state_checks
