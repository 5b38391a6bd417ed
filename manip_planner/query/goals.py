"""Goal types: where a query must end.

* :class:`JointGoal`: one configuration (a name or joint values, rad), as a plain array or name is;
* :class:`PoseGoal`: a pose of a named frame (the end effector by default), with tolerances;
* :class:`PositionGoal`: a position of a frame, any orientation;
* :class:`GoalSet`: several configurations, any one of which will do.

Task-space goals (pose, position) are turned into configurations by inverse kinematics
(:mod:`manip_planner.query.ik`); the planner's goal tree is rooted at those configurations.

Errors of a task-space goal: the position error is the Euclidean distance between the frame's
position and the target (m); the orientation error is the angle of the rotation between the
frame's orientation and the target one (rad, in [0, pi]).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from manip_planner.rotations import matrix_to_quat, quat_to_matrix, rotation_angle
from manip_planner.errors import InvalidParameterError, as_vec3, finite_vector
from manip_planner.scene.obstacle import MAX_EXTENT_M

#: Default position tolerance of a task-space goal, m.
DEFAULT_POSITION_TOLERANCE = 1e-3
#: Default orientation tolerance of a pose goal, rad.
DEFAULT_ORIENTATION_TOLERANCE = 0.01
#: Largest position tolerance, m: a looser goal is not a goal (a tolerance of 1e9 m "solves" anything).
MAX_POSITION_TOLERANCE = 0.5
#: Largest orientation tolerance, rad: every orientation is within pi of the target.
MAX_ORIENTATION_TOLERANCE = math.pi


def _target(value: object) -> tuple[float, float, float]:
    """A target position: 3 finite numbers within the scene-size bound (|x|, |y|, |z| <= 1 km, as obstacles)."""
    pos = finite_vector("position", value, 3)
    if max(abs(v) for v in pos) > MAX_EXTENT_M:
        raise InvalidParameterError(f"position must be within {MAX_EXTENT_M:g} m of the origin on each axis "
                                    f"(the scene-size bound), got {list(pos)}")
    return pos  # type: ignore[return-value]


def _tolerance(name: str, value: object, unit: str, largest: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidParameterError(f"{name} must be a number ({unit}), got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and 0 < v <= largest):
        raise InvalidParameterError(f"{name} must be > 0 and <= {largest:.4g} {unit}, got {value!r}")
    return v


def _frame(value: object) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise InvalidParameterError(f"frame must be a frame name (or None for the end effector), got {value!r}")
    return value


@dataclass(frozen=True)
class JointGoal:
    """One goal configuration: a configuration name, or joint values (rad)."""

    configuration: object


@dataclass(frozen=True)
class PoseGoal:
    """A pose of a frame: position (m) and orientation (unit quaternion w, x, y, z) in the world frame.

    Attributes:
        position: target position, m.
        quaternion: target orientation ``(w, x, y, z)``; normalised here.
        frame: the robot frame that must reach the pose (``None``: the robot's end effector).
        position_tolerance: largest accepted position error, m (> 0).
        orientation_tolerance: largest accepted orientation error, rad (> 0).

    Raises:
        InvalidParameterError: a non-finite value or one beyond 1 km, a zero quaternion, a tolerance <= 0 or
            above its bound (0.5 m, pi rad).
    """

    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    frame: str | None = None
    position_tolerance: float = DEFAULT_POSITION_TOLERANCE
    orientation_tolerance: float = DEFAULT_ORIENTATION_TOLERANCE

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _target(self.position))
        q = np.asarray(finite_vector("quaternion (w, x, y, z)", self.quaternion, 4))
        n = float(np.linalg.norm(q))
        if n < 1e-9:
            raise InvalidParameterError(f"quaternion (w, x, y, z) must not be zero, got {list(self.quaternion)}")
        object.__setattr__(self, "quaternion", tuple(float(v) for v in q / n))
        object.__setattr__(self, "frame", _frame(self.frame))
        object.__setattr__(self, "position_tolerance", _tolerance("position_tolerance", self.position_tolerance, "m",
                                                                          MAX_POSITION_TOLERANCE))
        object.__setattr__(
            self, "orientation_tolerance", _tolerance("orientation_tolerance", self.orientation_tolerance, "rad",
                                                     MAX_ORIENTATION_TOLERANCE)
        )

    @property
    def rotation(self) -> np.ndarray:
        """Target rotation matrix ``(3, 3)``."""
        return quat_to_matrix(self.quaternion)

    def errors(self, position: np.ndarray, rotation: np.ndarray) -> tuple[float, float]:
        """Position error (m) and orientation error (rad) of a frame pose."""
        return float(np.linalg.norm(np.asarray(position) - self.position)), rotation_angle(rotation, self.rotation)

    def satisfied(self, position: np.ndarray, rotation: np.ndarray) -> bool:
        p, o = self.errors(position, rotation)
        return p <= self.position_tolerance and o <= self.orientation_tolerance

    @classmethod
    def from_pose(cls, position: Sequence[float], rotation: np.ndarray, *, frame: str | None = None,
                  position_tolerance: float = DEFAULT_POSITION_TOLERANCE,
                  orientation_tolerance: float = DEFAULT_ORIENTATION_TOLERANCE) -> "PoseGoal":
        """A pose goal from a position and a rotation matrix (for example from forward kinematics)."""
        return cls(as_vec3(finite_vector("position", position, 3)), matrix_to_quat(rotation), frame=frame,
                   position_tolerance=position_tolerance, orientation_tolerance=orientation_tolerance)


@dataclass(frozen=True)
class PositionGoal:
    """A position of a frame (m, world frame); any orientation will do.

    Raises:
        InvalidParameterError: a non-finite position or one beyond 1 km, a tolerance <= 0 or above 0.5 m.
    """

    position: tuple[float, float, float]
    frame: str | None = None
    position_tolerance: float = DEFAULT_POSITION_TOLERANCE

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _target(self.position))
        object.__setattr__(self, "frame", _frame(self.frame))
        object.__setattr__(self, "position_tolerance", _tolerance("position_tolerance", self.position_tolerance, "m",
                                                                          MAX_POSITION_TOLERANCE))

    def errors(self, position: np.ndarray, rotation: np.ndarray | None = None) -> tuple[float, float | None]:
        """Position error (m); the orientation error is ``None`` (not constrained)."""
        return float(np.linalg.norm(np.asarray(position) - self.position)), None

    def satisfied(self, position: np.ndarray, rotation: np.ndarray | None = None) -> bool:
        return self.errors(position)[0] <= self.position_tolerance


@dataclass(frozen=True)
class GoalSet:
    """Several goal configurations (names or joint values, rad); reaching any one of them solves the query."""

    configurations: tuple[object, ...]

    def __post_init__(self) -> None:
        confs = tuple(self.configurations) if not isinstance(self.configurations, str) else (self.configurations,)
        if not confs:
            raise InvalidParameterError("a GoalSet needs at least one configuration")
        object.__setattr__(self, "configurations", confs)


#: A goal in task space, reached through inverse kinematics.
TaskGoal = PoseGoal | PositionGoal
#: Every goal type.
Goal = JointGoal | PoseGoal | PositionGoal | GoalSet


def as_goal(value: object) -> Goal:
    """``value`` as a goal object: goal objects as they are, anything else (a name, joint values) a :class:`JointGoal`."""
    if isinstance(value, (JointGoal, PoseGoal, PositionGoal, GoalSet)):
        return value
    return JointGoal(value)


def is_task_goal(value: object) -> bool:
    return isinstance(value, (PoseGoal, PositionGoal))


class Summarised(Protocol):
    """A stage's report that reads as a JSON-ready dict (the IK stage's :class:`~manip_planner.query.ik.IKResult`)."""

    def summary(self) -> dict[str, object]: ...


@dataclass(frozen=True)
class GoalReport:
    """How a query's goal was met (built once when the query ends, like the :class:`PlanResult` holding it).

    Attributes:
        kind: ``"pose"``, ``"position"`` or ``"set"``.
        candidates: goal configurations the goal tree was rooted at (IK solutions tried, or the set's valid members).
        reached: index (in the order they were added) of the candidate the final path ends at; ``None`` unsolved.
        position_error, orientation_error: of the final path's last state (m, rad); ``None`` when not applicable.
        within_tolerance: whether those errors are within the goal's tolerances.
        in_collision: candidates dropped because they collide.
        ik: the IK stage's :class:`~manip_planner.query.ik.IKResult` (task-space goals only).
        goal: the goal object itself.
    """

    kind: str
    candidates: int = 0
    reached: int | None = None
    position_error: float | None = None
    orientation_error: float | None = None
    within_tolerance: bool | None = None
    in_collision: int = 0
    ik: Summarised | None = field(default=None, repr=False)
    goal: object | None = field(default=None, repr=False)

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = {
            "kind": self.kind,
            "candidates": self.candidates,
            "reached": self.reached,
            "position_error_m": self.position_error,
            "orientation_error_rad": self.orientation_error,
            "within_tolerance": self.within_tolerance,
            "in_collision": self.in_collision,
        }
        if self.ik is not None:
            out["ik"] = self.ik.summary()
        return out


__all__ = [
    "DEFAULT_ORIENTATION_TOLERANCE",
    "DEFAULT_POSITION_TOLERANCE",
    "Goal",
    "GoalReport",
    "GoalSet",
    "JointGoal",
    "PoseGoal",
    "PositionGoal",
    "TaskGoal",
    "as_goal",
    "is_task_goal",
]
