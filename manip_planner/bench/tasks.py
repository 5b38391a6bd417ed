"""Benchmark tasks on the engine layer: one task is one planner group on one (problem, seed).

:class:`BenchTask` is a task of :mod:`manip_planner.batch.engines` (a budget and a
failure result) and :func:`run_task` the function the engines run for it, in a
worker process or a Ray worker, or in this process (``workers=0``). Its result is
the list of run records, one per planner of the group
(:func:`manip_planner.bench.metrics.evaluate`).

Failures
    A planner that raises, or whose metrics fail, gives a ``crash`` record; a
    problem whose world cannot be built gives ``crash`` records, one whose start or
    goal is invalid gives ``invalid_start`` / ``invalid_goal``. What the engine
    records for a task that gave nothing maps to the benchmark's statuses:
    a worker that died (``worker_died``) or a task that raised out of
    :func:`run_task` (``error``) is ``crash``; a task killed past its deadline
    (``hung``) is ``overrun``. The message says what happened.

World reuse
    A process keeps the worlds of the last :data:`WORLD_CACHE_SIZE` problems' world keys.
"""

from __future__ import annotations

import os
import time
import traceback
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from manip_planner.batch.execute import STATUS_ERROR, STATUS_HUNG, STATUS_WORKER_DIED
from manip_planner.bench import groups, ompl_adapter, roboplan_adapter
from manip_planner.bench.metrics import REQUIRED_KEYS, evaluate
from manip_planner.bench.ompl_adapter import Outcome
from manip_planner.bench.problems import Problem
from manip_planner.bench.trajectory_stage import time_parameterizer
from manip_planner.errors import InvalidStateError
from manip_planner.planners.spec import PlannerSpec
from manip_planner.query.goals import PoseGoal
from manip_planner.spaces.base import PaddedSpace, PlanningSpace

#: Worlds a process keeps.
WORLD_CACHE_SIZE = 2
#: The benchmark status of each engine failure status.
ENGINE_FAILURES = {STATUS_WORKER_DIED: "crash", STATUS_ERROR: "crash", STATUS_HUNG: "overrun"}


@dataclass(frozen=True)
class BenchTask:
    """One planner group on one run of a problem (plain data, picklable).

    Attributes:
        problem: the problem.
        group: the planners that run together (:func:`~manip_planner.bench.groups.planner_groups`).
        seed: the run index ``k`` of the problem; run_seed: its seed
            (:func:`~manip_planner.bench.problems.problem_seed`).
        order: the index of the (problem, seed) in the schedule.
        time_limit: s per run, planning plus post-processing.
        independent_factor: the independent check's resolution, as a fraction of the space's.
        time_param: run the time-parameterisation stage where the project has one.
        goals: ``"joint"`` (the problem's goal configuration) or ``"pose"`` (the end effector's pose there,
            reached through IK: :func:`pose_goal_of`).
    """

    problem: Problem
    group: tuple[PlannerSpec, ...]
    seed: int
    run_seed: int
    order: int
    time_limit: float
    independent_factor: float
    time_param: bool = True
    goals: str = "joint"

    @property
    def budget_s(self) -> float:
        """The run's budget, s (the engine's deadline is ``budget_s x factor + grace``)."""
        return self.time_limit

    def identity(self, worker: int | None) -> dict[str, object]:
        """The fields every record of this task has."""
        p = self.problem
        return {
            "problem": p.name, "scene": p.scene, "source": p.source, "split": p.split, "problem_id": p.id,
            "robot": p.robot, "seed": self.seed, "run_seed": self.run_seed, "order": self.order, "worker": worker,
            "goals": self.goals,
        }

    def failure(self, status: str, message: str) -> list[dict]:
        """The records of a task that gave none (its engine status mapped by :data:`ENGINE_FAILURES`)."""
        ident = self.identity(None)
        return [failure_record(ident, s, ENGINE_FAILURES.get(status, status), message, self.time_limit)
                for s in self.group]


def failure_record(identity: dict, spec: PlannerSpec, status: str, message: str, time_limit: float) -> dict:
    """A record for a run that produced nothing (crash, overrun, broken problem): every metric empty."""
    rec: dict[str, object] = {k: None for k in REQUIRED_KEYS}
    rec.update(identity)
    rec.update(planner=spec.label, planner_kind=spec.kind, solved=False, status=status, message=message,
               time_limit_s=time_limit, time_total_s=None, state_checks=None, valid_independent=None)
    return rec


#: Tolerances of the pose goals of ``goals="pose"`` (m, rad): the project's defaults.
POSE_GOAL_TOLERANCES = (1e-3, 0.01)


def pose_goal_of(space: PlanningSpace, q_goal: np.ndarray) -> PoseGoal:
    """The end effector's pose at ``q_goal`` (Pinocchio) as a :class:`PoseGoal` (1 mm, 0.01 rad)."""
    robot = space.robot  # type: ignore[attr-defined]
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.asarray(q_goal, dtype=float))
    M = data.oMf[robot.ee_frame_id]
    return PoseGoal.from_pose(M.translation, M.rotation, position_tolerance=POSE_GOAL_TOLERANCES[0],
                              orientation_tolerance=POSE_GOAL_TOLERANCES[1])


def _pose_end(space: PlanningSpace, goal: PoseGoal, outcome: Outcome) -> tuple[np.ndarray | None, dict[str, object]]:
    """Where a pose-goal run ended and its pose error there (Pinocchio): the end counts as the goal only if it
    is within the goal's tolerances (else the independent check finds the path not joining the goal)."""
    if outcome.path is None or len(outcome.path) == 0:
        return None, {}
    robot = space.robot  # type: ignore[attr-defined]
    data = robot.model.createData()
    q = np.asarray(outcome.path[-1], dtype=float)
    pin.framesForwardKinematics(robot.model, data, q)
    M = data.oMf[robot.ee_frame_id]
    pe, oe = goal.errors(M.translation, M.rotation)
    return (q if goal.satisfied(M.translation, M.rotation) else None), {"pose_error_m": pe, "pose_error_rad": oe,
                                                                        "pose_goal_end": q.tolist()}


_WORLDS: OrderedDict[str, PlanningSpace] = OrderedDict()


def world(problem: Problem) -> PlanningSpace:
    """The problem's world, built once per process for the last :data:`WORLD_CACHE_SIZE` world keys."""
    space = _WORLDS.get(problem.world_key)
    if space is not None:
        _WORLDS.move_to_end(problem.world_key)
        return space
    space = _WORLDS[problem.world_key] = problem.world()
    while len(_WORLDS) > WORLD_CACHE_SIZE:
        _WORLDS.popitem(last=False)
    return space


def run_task(task: BenchTask) -> list[dict]:
    """The records of one task (one per planner of its group); a planner's fault is a record, not an exception."""
    problem, ident = task.problem, task.identity(os.getpid())
    try:
        space = world(problem)
        bad = None
        try:
            start = space.validate_state(problem.start, "start")
        except InvalidStateError as exc:
            bad = ("invalid_start", str(exc))
        if bad is None:
            try:
                goal = space.validate_state(problem.goal, "goal")
            except InvalidStateError as exc:
                bad = ("invalid_goal", str(exc))
    except Exception as exc:  # a broken problem fails its runs; the benchmark goes on
        bad = ("crash", f"cannot build the problem: {type(exc).__name__}: {exc}")
    if bad is not None:  # no run possible: an endpoint outside the bounds, or no world
        status, msg = bad
        records = []
        for s in task.group:
            rec = failure_record(ident, s, status, msg, task.time_limit)
            if status != "crash":
                rec["problem_valid"] = False
            records.append(rec)
        return records
    padding = task.group[0].number("padding")  # a group shares its settings
    if padding is not None and isinstance(space, PaddedSpace):
        space = space.with_padding(padding)
    free = space.with_padding(0.0) if isinstance(space, PaddedSpace) else space  # a start within the padding departs
    valid = bool(free.is_valid(start) and free.is_valid(goal))
    tp = time_parameterizer(space) if task.time_param else None
    pose_goal = pose_goal_of(space, goal) if task.goals == "pose" else None
    target = goal if pose_goal is None else pose_goal
    try:
        outcomes = groups.run_group(task.group, problem, space, start, target, task.run_seed, task.time_limit)
    except (ompl_adapter.OMPLUnavailableError, roboplan_adapter.RoboPlanUnavailableError):
        raise
    except Exception as exc:
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        outcomes = [Outcome(s.label, "crash", message=tb) for s in task.group]
    records = []
    for s, o in zip(task.group, outcomes, strict=True):
        rec_ident = {**ident, "planner": s.label, "planner_kind": s.kind, "started_at": time.time()}
        end: np.ndarray = goal
        pose: dict[str, object] = {}
        if pose_goal is not None:
            reached, pose = _pose_end(space, pose_goal, o)
            end = reached if reached is not None else goal
        try:
            rec = evaluate(o, space, start, end, task.time_limit, rec_ident, valid, tp, task.independent_factor)
            rec.update(pose)
        except Exception as exc:
            rec = failure_record(rec_ident, s, "crash", f"metrics failed: {type(exc).__name__}: {exc}", task.time_limit)
        records.append(rec)
    return records


__all__ = ["BenchTask", "ENGINE_FAILURES", "WORLD_CACHE_SIZE", "failure_record", "run_task", "time_parameterizer",
           "world"]
