"""Inverse kinematics on Pinocchio: damped least squares (Levenberg-Marquardt) within the joint limits.

One descent (:meth:`IKSolver.descend`) starts from a seed configuration and repeats

    e = [p* - p ; log3(R* R^T)]                (world-aligned position and rotation errors; position only: p* - p)
    dq = (J^T J + lambda I)^-1 J^T e,  lambda = c e.e + damping   (Sugihara's LM damping, scaled)
    q <- clip(q + dq, lower, upper)            (the step capped at ``max_step`` rad)

with ``J`` the frame's world-aligned Jacobian, until both errors are below ``tolerance_factor`` x the
goal's tolerances (a margin under them) or ``max_iterations`` pass.

:class:`GoalRegion` turns a task-space goal into goal configurations for the planner: descents from
many seeds (the given ones, e.g. the start, then uniform ones drawn from the query's generator),
keeping a converged solution only if it is within tolerance, not within ``dedup_distance`` of a kept
one, and collision-free by ``space.is_valid``. Its :meth:`~GoalRegion.stage` finds the first few
(the query's ``"ik"`` stage); calling the region afterwards yields one more solution at a time,
for the planner to add as a new root of its goal tree while it plans (as OMPL's GoalLazySamples).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv as _posv  # Cholesky solve of the (SPD) LM system: 4x cheaper than np.linalg.solve

from manip_planner.errors import InvalidParameterError, UnknownNameError, check_positive
from manip_planner.query.budget import BudgetClock
from manip_planner.query.goals import PoseGoal, PositionGoal, TaskGoal
from manip_planner.robot.loader import Robot


@dataclass(frozen=True)
class IKSettings:
    """Settings of the IK descents and of how many solutions are looked for.

    Attributes:
        max_iterations: LM iterations per seed.
        damping, error_damping: the LM damping is ``lambda = error_damping * |e|^2 + damping``
            (e in m and rad).
        max_step: largest joint step per iteration (Euclidean norm), rad.
        stall_iterations, stall_ratio: a descent gives up when its squared error has not fallen
            below ``stall_ratio`` x its value ``stall_iterations`` iterations before (a local minimum).
        tolerance_factor: a descent converges at this fraction of the goal's tolerances (in (0, 1]).
        stage_solutions: the IK stage stops after this many collision-free solutions.
        stage_seeds: seeds the IK stage tries at most; none of them giving a solution means INVALID_GOAL.
        lazy_seeds: seeds tried per call for one more solution while planning.
        max_solutions: goal configurations at most (stage and planning together).
        max_seeds: seeds at most (stage and planning together).
        dedup_distance: a solution nearer than this (joint-space Euclidean, rad) to a kept one is a duplicate.
        seed_from_tree: while planning, every other seed is a state the start tree has reached
            (else all seeds are uniform).
    """

    max_iterations: int = 60
    damping: float = 1e-4
    error_damping: float = 0.1
    max_step: float = 1.0
    stall_iterations: int = 4
    stall_ratio: float = 0.5
    tolerance_factor: float = 0.1
    stage_solutions: int = 2
    stage_seeds: int = 400
    lazy_seeds: int = 2
    max_solutions: int = 16
    max_seeds: int = 2000
    dedup_distance: float = 0.1
    seed_from_tree: bool = True

    def __post_init__(self) -> None:
        for name in (
            "max_iterations",
            "stall_iterations",
            "stage_solutions",
            "stage_seeds",
            "lazy_seeds",
            "max_solutions",
            "max_seeds",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InvalidParameterError(f"{name} must be an integer >= 1, got {v!r}")
        check_positive("damping", self.damping)
        check_positive("error_damping", self.error_damping, allow_zero=True)
        check_positive("max_step", self.max_step)
        check_positive("stall_ratio", self.stall_ratio)
        check_positive("dedup_distance", self.dedup_distance)
        f = check_positive("tolerance_factor", self.tolerance_factor)
        if f > 1:
            raise InvalidParameterError(f"tolerance_factor must be in (0, 1], got {self.tolerance_factor!r}")


@dataclass(frozen=True)
class IKAttempt:
    """One descent: its final configuration, errors (m, rad; ``None`` when unconstrained) and iterations."""

    q: np.ndarray
    position_error: float
    orientation_error: float | None
    iterations: int
    converged: bool


class IKSolver:
    """LM inverse kinematics of one frame of ``robot`` (``frame=None``: the end effector).

    Raises:
        UnknownNameError: ``frame`` is not a frame of the robot's model (the valid frames are listed).
    """

    def __init__(self, robot: Robot, frame: str | None = None, settings: IKSettings | None = None) -> None:
        self.robot = robot
        self.model = robot.model
        self.frame = robot.ee_frame if frame is None else frame
        names = [f.name for f in self.model.frames]
        if self.frame not in names:
            raise UnknownNameError(f"{robot.name} frame", self.frame, names)
        self.frame_id = int(self.model.getFrameId(self.frame))
        self.settings = settings or IKSettings()
        self._data = self.model.createData()
        self._lo, self._hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
        self._eye = np.eye(self.model.nv)


    @property
    def lower(self) -> np.ndarray:
        """The joint limits the solver keeps to, rad (or m), ``(dof,)``."""
        return self._lo

    @property
    def upper(self) -> np.ndarray:
        """See :attr:`lower`."""
        return self._hi

    def reach(self) -> tuple[np.ndarray, float]:
        """The first joint's origin (fixed in the world, m) and a bound on the frame's distance from it, m.

        The links between consecutive joint origins (and from the last joint to the frame) are rigid,
        so by the triangle inequality no configuration puts the frame farther from the first joint's
        origin than the sum of their lengths (plus the travel of any prismatic joint). A target
        farther than that is out of reach by at least the excess.
        """
        d = self.model.createData()
        q0 = np.clip(np.zeros(self.model.nq), self._lo, self._hi)
        pin.framesForwardKinematics(self.model, d, q0)
        chain, j = [], int(self.model.frames[self.frame_id].parentJoint)
        while j > 0:
            chain.append(j)
            j = int(self.model.parents[j])
        points = [np.array(d.oMi[j].translation) for j in reversed(chain)] + [
            np.array(d.oMf[self.frame_id].translation)
        ]
        if len(points) == 1:  # a frame on the fixed base
            return points[0], 0.0
        length = float(sum(np.linalg.norm(b - a) for a, b in zip(points[:-1], points[1:], strict=True)))
        for j in chain:  # a prismatic joint lengthens its link by up to its travel
            kind = self.model.joints[j].shortname()
            if kind.startswith("JointModelP") or "Prismatic" in kind:
                i = self.model.joints[j].idx_q
                length += float(self._hi[i] - self._lo[i])
        return points[0], length

    def frame_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World position (m) and rotation matrix of the frame at ``q``."""
        pin.framesForwardKinematics(self.model, self._data, np.asarray(q, dtype=float))
        M = self._data.oMf[self.frame_id]
        return np.array(M.translation), np.array(M.rotation)

    def errors(self, goal: TaskGoal, q: np.ndarray) -> tuple[float, float | None]:
        """The goal's position error (m) and orientation error (rad, ``None`` for a position goal) at ``q``."""
        p, R = self.frame_pose(q)
        return goal.errors(p, R)

    def descend(self, goal: TaskGoal, q0: np.ndarray) -> IKAttempt:
        """One LM descent from ``q0`` toward ``goal`` within the joint limits."""
        s = self.settings
        m, d, fid = self.model, self._data, self.frame_id
        pose = isinstance(goal, PoseGoal)
        tp = np.asarray(goal.position)
        tR = goal.rotation if isinstance(goal, PoseGoal) else None
        p_tol = s.tolerance_factor * goal.position_tolerance
        o_tol = s.tolerance_factor * goal.orientation_tolerance if isinstance(goal, PoseGoal) else math.inf
        lo, hi, eye, max_step = self._lo, self._hi, self._eye, s.max_step
        damping, error_damping = s.damping, s.error_damping
        q = np.clip(np.asarray(q0, dtype=float), lo, hi)
        p_err = o_err = math.inf
        stall_every, e_check = s.stall_iterations, math.inf
        for k in range(s.max_iterations + 1):
            J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)
            M = d.oMf[fid]
            ep = tp - M.translation
            p_err = math.sqrt(float(ep @ ep))
            if pose:
                eo = pin.log3(tR @ M.rotation.T)
                o_err = math.sqrt(float(eo @ eo))
                e = np.concatenate([ep, eo])
            else:
                o_err, e, J = 0.0, ep, J[:3]
            if p_err <= p_tol and o_err <= o_tol:
                return IKAttempt(q, p_err, o_err if pose else None, k, True)
            if k == s.max_iterations:
                break
            if k % stall_every == 0:
                ee = float(e @ e)
                if ee > s.stall_ratio * e_check:  # no fast progress: a local minimum or a crawl along a limit
                    break
                e_check = ee
            dq = _posv(J.T @ J + (error_damping * float(e @ e) + damping) * eye, J.T @ e)[1]
            n = math.sqrt(float(dq @ dq))
            if n > max_step:
                dq *= max_step / n
            q = np.minimum(np.maximum(q + dq, lo), hi)
        return IKAttempt(q, p_err, o_err if pose else None, k, False)


@dataclass
class IKResult:
    """What the IK of one query found (the stage and, after planning, the lazy calls too).

    Attributes:
        solutions: the kept goal configurations, ``(K, dof)`` rad, in the order found.
        seeds: descents run.
        converged: descents that converged within tolerance.
        duplicates: converged solutions dropped as duplicates.
        in_collision: converged, distinct solutions dropped because they collide.
        iterations: LM iterations over all descents.
        stage_time: seconds of the IK stage (wall clock; ``stage_cpu_time``: this thread's CPU time);
            ``lazy_time``: seconds of the calls made while planning.
        best_position_error, best_orientation_error: the errors of the descent that came closest
            (m, rad): how far the pose is from what the arm reached, an upper bound on its distance
            to the workspace.
        reach_excess: how far (m) the target position lies beyond ``reach``, the bound on the frame's
            distance from the first joint (:meth:`IKSolver.reach`): a lower bound on its distance to
            the workspace, 0 when it is within that sphere.
        beyond_reach: ``reach_excess`` exceeds the goal's position tolerance: no configuration can satisfy the
            goal, so no descent is run (the stage ends at once, whatever the budget).
        frame: the frame the goal constrains.
    """

    frame: str
    solutions: np.ndarray
    seeds: int = 0
    converged: int = 0
    duplicates: int = 0
    in_collision: int = 0
    iterations: int = 0
    stage_time: float = 0.0
    stage_cpu_time: float = 0.0
    lazy_time: float = 0.0
    best_position_error: float = math.inf
    best_orientation_error: float | None = None
    reach_excess: float = 0.0
    reach: float = math.inf
    beyond_reach: bool = False

    @property
    def found(self) -> int:
        """Distinct solutions found, collision-free or not."""
        return self.converged - self.duplicates

    def reason(self) -> str:
        """Why there is no collision-free solution (for ``INVALID_GOAL``)."""
        if self.beyond_reach:
            return (
                f"the pose is out of reach: the target is at least {self.reach_excess:.4f} m outside the workspace "
                f"(beyond the {self.reach:.4f} m reach of {self.frame} from the first joint, more than the goal's "
                "position tolerance); no IK descent was needed"
            )
        if self.found == 0:
            ori = "" if self.best_orientation_error is None else f" and {self.best_orientation_error:.4f} rad"
            beyond = ""
            if self.reach_excess > 0:
                beyond = (f"the target is at least {self.reach_excess:.4f} m outside the workspace (beyond the "
                          f"{self.reach:.4f} m reach of {self.frame} from the first joint); ")
            return (
                f"the pose is out of reach: {beyond}no IK solution in {self.seeds} seeds; "
                "the closest configuration found "
                f"leaves {self.frame} {self.best_position_error:.4f} m{ori} from the target (an upper bound on the "
                "distance to the workspace)"
            )
        return (
            f"every IK solution is in collision: {self.found} distinct IK solutions found in {self.seeds} seeds, "
            f"{self.in_collision} of them in collision"
        )

    def summary(self) -> dict[str, object]:
        return {
            "frame": self.frame,
            "solutions": int(len(self.solutions)),
            "found": self.found,
            "in_collision": self.in_collision,
            "duplicates": self.duplicates,
            "seeds": self.seeds,
            "iterations": self.iterations,
            "stage_time_s": self.stage_time,
            "stage_cpu_time_s": self.stage_cpu_time,
            "lazy_time_s": self.lazy_time,
            "best_position_error_m": self.best_position_error,
            "best_orientation_error_rad": self.best_orientation_error,
            "reach_excess_m": self.reach_excess,
            "beyond_reach": self.beyond_reach,
        }


class GoalRegion:
    """The collision-free IK solutions of one task-space goal in one space, found on demand.

    Args:
        space: an arm space (``robot``, ``is_valid``).
        goal: a :class:`PoseGoal` or :class:`PositionGoal`.
        rng: the query's generator; random seeds are drawn from it, uniform within the joint limits.
        settings: IK settings (default :class:`IKSettings`).
        first_seeds: seeds tried before any random one (for example the start configuration).

    Raises:
        UnknownNameError: the goal's frame is unknown (valid frames listed).
    """

    def __init__(
        self,
        space,
        goal: TaskGoal,
        rng: np.random.Generator,
        settings: IKSettings | None = None,
        first_seeds: Sequence[np.ndarray] = (),
    ) -> None:
        if not isinstance(goal, (PoseGoal, PositionGoal)):
            raise InvalidParameterError(f"a GoalRegion needs a PoseGoal or a PositionGoal, got {goal!r}")
        self.space, self.goal, self.rng = space, goal, rng
        self.solver = IKSolver(space.robot, goal.frame, settings)
        self.settings = self.solver.settings
        self._first = [np.asarray(q, dtype=float) for q in first_seeds]
        self._kept: list[np.ndarray] = []
        self._found: list[np.ndarray] = []  # distinct converged solutions, valid or not (for deduplication)
        origin, reach = self.solver.reach()
        excess = max(0.0, float(np.linalg.norm(np.asarray(goal.position) - origin)) - reach)
        self.result = IKResult(self.solver.frame, np.empty((0, self.solver.model.nq)), reach_excess=excess, reach=reach,
                               beyond_reach=excess > goal.position_tolerance)
        self._best = math.inf

    @property
    def solutions(self) -> np.ndarray:
        return np.array(self._kept).reshape(-1, self.solver.model.nq)

    @property
    def exhausted(self) -> bool:
        s = self.settings
        return self.result.beyond_reach or len(self._kept) >= s.max_solutions or self.result.seeds >= s.max_seeds

    def _seed(self, reached: np.ndarray | None) -> np.ndarray:
        k = self.result.seeds
        if k < len(self._first):
            return self._first[k]
        if reached is not None and len(reached) and k % 2 == 0:
            return reached[int(self.rng.integers(len(reached)))]
        return self.rng.uniform(self.solver.lower, self.solver.upper)

    def _try_one(self, reached: np.ndarray | None = None) -> np.ndarray | None:
        """One descent from the next seed; the new collision-free solution, or ``None``."""
        r = self.result
        a = self.solver.descend(self.goal, self._seed(reached))
        r.seeds += 1
        r.iterations += a.iterations
        o = 0.0 if a.orientation_error is None else a.orientation_error
        tol_o = getattr(self.goal, "orientation_tolerance", 1.0)
        score = a.position_error / self.goal.position_tolerance + o / tol_o
        if score < self._best:
            self._best = score
            r.best_position_error, r.best_orientation_error = a.position_error, a.orientation_error
        if not a.converged:
            return None
        r.converged += 1
        if self._found:
            diff = np.asarray(self._found) - a.q
            if float(np.min(np.einsum("ij,ij->i", diff, diff))) < self.settings.dedup_distance**2:
                r.duplicates += 1
                return None
        self._found.append(a.q)
        if not self.space.is_valid(a.q):
            r.in_collision += 1
            return None
        self._kept.append(a.q)
        r.solutions = self.solutions
        return a.q

    def stage(self, clock: BudgetClock | None = None) -> IKResult:
        """The IK stage: seeds until ``stage_solutions`` solutions, ``stage_seeds`` seeds, or the budget ends."""
        t0, c0 = time.perf_counter(), time.thread_time()
        s = self.settings
        while len(self._kept) < s.stage_solutions and self.result.seeds < s.stage_seeds and not self.exhausted:
            if clock is not None and clock.exhausted():
                break
            self._try_one()
        self.result.stage_time += time.perf_counter() - t0
        self.result.stage_cpu_time += time.thread_time() - c0
        return self.result

    def __call__(self, reached: np.ndarray | None = None) -> np.ndarray | None:
        """One more collision-free solution while planning (up to ``lazy_seeds`` seeds), or ``None``.

        ``reached``: states the planner has reached from the start ``(n, dof)``; every other seed is
        one of them (drawn from the generator), so that new solutions lie near the explored space.
        """
        if self.exhausted:
            return None
        t0 = time.perf_counter()
        out = None
        for _ in range(self.settings.lazy_seeds):
            if self.exhausted:
                break
            out = self._try_one(reached if self.settings.seed_from_tree else None)
            if out is not None:
                break
        self.result.lazy_time += time.perf_counter() - t0
        return out


__all__ = ["GoalRegion", "IKAttempt", "IKResult", "IKSettings", "IKSolver"]
