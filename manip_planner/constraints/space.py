"""An arm space whose states and motions keep path constraints, with new states projected onto them.

:class:`ConstrainedArmSpace` is an :class:`~manip_planner.spaces.arm.ArmSpace` (so :func:`manip_planner.api.plan`,
``solve``, shortening, smoothing, verification and the trajectory check all take it) that changes four things:

* a state is valid only if it keeps every constraint (and is collision-free);
* a motion is valid only if the states every ``constraint_resolution`` rad along it keep them (0.01 rad by
  default), and the space's certified validator proves it free; shortening, smoothing (whose re-validation
  goes through the same check), verification and the trajectory check therefore keep the constraints too;
* ``clip`` (through which both steerings of RRT-Connect pass every new node) projects the node onto the
  constraints: damped least-squares steps on the frame's Jacobian until each constraint holds with ``margin``
  to spare (the projection of OMPL's projected state space, applied where the planner makes a state);
* ``configuration`` (the start and goal of ``plan``) raises :class:`ConstraintViolationError` naming the
  constraint a start or goal breaks, before any work.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
import pinocchio as pin

from manip_planner.collision.motion import bisection_order
from manip_planner.constraints.kinds import Constraint, OrientationConstraint, PositionConstraint
from manip_planner.errors import ConstraintViolationError, InvalidParameterError, UnknownNameError, check_positive
from manip_planner.spaces.arm import ArmSpace


class ConstrainedArmSpace(ArmSpace):
    """Build with :meth:`from_space`; see the module docstring."""

    constraints: tuple[Constraint, ...]
    constraint_resolution: float
    margin: tuple[float, float]
    projection_iterations: int
    _frames: list[int]
    _cdata: pin.Data

    @classmethod
    def from_space(
        cls,
        space: ArmSpace,
        constraints: Sequence[Constraint],
        *,
        resolution: float = 0.01,
        orientation_margin: float = 0.03,
        position_margin: float = 0.005,
        projection_iterations: int = 20,
    ) -> ConstrainedArmSpace:
        """``space`` with ``constraints`` (a new space; ``space`` is unchanged).

        Args:
            resolution: joint-space spacing (rad) of the constraint checks along motions.
            orientation_margin, position_margin: how far inside its tolerance (rad, m) the projection brings a
                state, so that the motion to it can keep the constraint between the states.
            projection_iterations: damped least-squares steps at most per projection.

        Raises:
            InvalidParameterError: no constraints, or an object that is not one.
            UnknownNameError: a constraint's frame is not a frame of the robot (valid frames listed).
        """
        if not isinstance(space, ArmSpace):
            raise InvalidParameterError(f"space must be an ArmSpace, got {type(space).__name__}")
        cs = tuple(constraints)
        if not cs or not all(isinstance(c, (OrientationConstraint, PositionConstraint)) for c in cs):
            raise InvalidParameterError(
                f"constraints must be OrientationConstraint / PositionConstraint objects, got {cs!r}"
            )
        out: Any = copy.copy(space)
        out.__class__ = cls
        out._padded = {}
        out.constraints = cs
        out.constraint_resolution = check_positive("resolution", resolution)
        out.margin = (
            check_positive("orientation_margin", orientation_margin, allow_zero=True),
            check_positive("position_margin", position_margin, allow_zero=True),
        )
        out.projection_iterations = int(projection_iterations)
        model: Any = space.robot.model
        names = [f.name for f in model.frames]
        out._frames = []
        for c in cs:
            frame = space.robot.ee_frame if c.frame is None else c.frame
            if frame not in names:
                raise UnknownNameError(f"{space.robot.name} frame", frame, names)
            out._frames.append(int(model.getFrameId(frame)))
        out._cdata = model.createData()
        out.name = f"{space.name}+constrained"
        return cast(ConstrainedArmSpace, out)

    # ----------------------------------------------------------------- the constraints
    def _poses(self, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        m, d = self.robot.model, self._cdata
        pin.forwardKinematics(m, d, q)
        out = []
        for f in self._frames:
            M = pin.updateFramePlacement(m, d, f)
            out.append((M.translation, M.rotation))
        return out

    def constraint_errors(self, q: np.ndarray) -> list[float]:
        """Each constraint's error at ``q`` (rad or m; within its tolerance when ``<= tolerance`` / 0)."""
        return [
            c.error(p, R) for c, (p, R) in zip(self.constraints, self._poses(np.asarray(q, dtype=float)), strict=False)
        ]

    def satisfies(self, q: np.ndarray) -> bool:
        """True when ``q`` keeps every constraint."""
        for c, (p, R) in zip(self.constraints, self._poses(np.asarray(q, dtype=float)), strict=False):
            e = c.error(p, R)
            if e > (c.tolerance if isinstance(c, OrientationConstraint) else 0.0):
                return False
        return True

    def project(self, q: np.ndarray) -> np.ndarray | None:
        """``q`` moved onto the constraints (each kept with its margin), within the joint limits; ``None`` when the
        projection does not converge."""
        q = np.clip(np.asarray(q, dtype=float), self.lower, self.upper)
        m, d = self.robot.model, self._cdata
        for _ in range(self.projection_iterations):
            pin.computeJointJacobians(m, d, q)
            pin.updateFramePlacements(m, d)
            rows, errs = [], []
            for c, f in zip(self.constraints, self._frames, strict=False):
                M = d.oMf[f]
                if isinstance(c, OrientationConstraint):
                    w = c.correction(M.translation, M.rotation, self.margin[0])
                    if w is not None:
                        rows.append(pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)[3:])
                        errs.append(w)
                else:
                    v = c.correction(M.translation, M.rotation, self.margin[1])
                    if v is not None:
                        rows.append(pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)[:3])
                        errs.append(v)
            if not rows:
                return q
            J = np.vstack(rows)
            e = np.concatenate(errs)
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(len(e)), e)
            q = np.clip(q + dq, self.lower, self.upper)
        return q if self.satisfies(q) else None

    def check_constraints(self, q: np.ndarray, what: str) -> None:
        """Raise :class:`ConstraintViolationError` naming each constraint ``q`` breaks."""
        bad = []
        for c, (p, R) in zip(self.constraints, self._poses(np.asarray(q, dtype=float)), strict=False):
            e = c.error(p, R)
            tol = c.tolerance if isinstance(c, OrientationConstraint) else 0.0
            if e > tol:
                unit = "rad" if isinstance(c, OrientationConstraint) else "m"
                bad.append(f"{c.describe()} ({e:.4f} {unit} off)")
        if bad:
            raise ConstraintViolationError(f"{what} breaks the path constraint " + "; ".join(bad))

    # ----------------------------------------------------------------- the space, changed
    def configuration(self, value: object, what: str = "configuration") -> np.ndarray:
        q = super().configuration(value, what)
        self.check_constraints(q, what if not isinstance(value, str) else f"{what} {value!r}")
        return q

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` clipped to the bounds and projected onto the constraints (unprojected if that fails: then it is
        invalid and the planner drops it)."""
        q = np.clip(q, self.lower, self.upper)
        p = self.project(q)
        return q if p is None else p

    def _is_valid(self, q: np.ndarray) -> bool:
        q = np.asarray(q, dtype=float)
        return self._in_bounds(q) and self.satisfies(q) and self.checker.is_valid(q)

    def _are_valid(self, qs: np.ndarray) -> bool:
        qs = np.asarray(qs, dtype=float)
        return all(self.satisfies(q) for q in qs) and self.checker.all_valid(qs)

    def states_valid(self, qs: np.ndarray) -> bool:
        qs = np.asarray(qs, dtype=float)
        return super().states_valid(qs) and all(self.satisfies(q) for q in qs)

    def motion_keeps_constraints(self, q0: np.ndarray, q1: np.ndarray) -> bool:
        """True when the states every ``constraint_resolution`` rad along ``q0 -> q1`` (ends included) keep them."""
        q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
        n = max(1, int(math.ceil(float(np.linalg.norm(q1 - q0)) / self.constraint_resolution)))
        if not self.satisfies(q1):
            return False
        for k in bisection_order(n):  # the middle first: a motion that leaves the constraint is refused early
            if not self.satisfies(q0 + (k / n) * (q1 - q0)):
                return False
        return True

    def is_motion_valid(self, q0: np.ndarray, q1: np.ndarray, resolution: float | None = None) -> bool:
        if not self.motion_keeps_constraints(q0, q1):
            return False
        return super().is_motion_valid(q0, q1, resolution)


def constrain(space: ArmSpace, *constraints: Constraint, **settings: float) -> ConstrainedArmSpace:
    """``space`` keeping ``constraints`` along every path (:meth:`ConstrainedArmSpace.from_space`)."""
    return ConstrainedArmSpace.from_space(space, constraints, **settings)  # type: ignore[arg-type]


__all__ = ["ConstrainedArmSpace", "constrain"]
