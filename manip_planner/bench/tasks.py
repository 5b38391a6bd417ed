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
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from manip_planner.batch.execute import STATUS_ERROR, STATUS_HUNG, STATUS_WORKER_DIED
from manip_planner.bench import groups, ompl_adapter
from manip_planner.bench.metrics import REQUIRED_KEYS, evaluate
from manip_planner.bench.ompl_adapter import Outcome
from manip_planner.bench.problems import Problem
from manip_planner.errors import InvalidStateError
from manip_planner.planners.spec import PlannerSpec
from manip_planner.spaces.base import PlanningSpace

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
    """

    problem: Problem
    group: tuple[PlannerSpec, ...]
    seed: int
    run_seed: int
    order: int
    time_limit: float
    independent_factor: float
    time_param: bool = True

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
        }

    def failure(self, status: str, message: str) -> list[dict]:
        """The records of a task that gave none (its engine status mapped by :data:`ENGINE_FAILURES`)."""
        ident = self.identity(None)
        return [failure_record(ident, s, ENGINE_FAILURES.get(status, status), message, self.time_limit)
                for s in self.group]


def failure_record(identity: dict, spec: PlannerSpec, status: str, message: str, time_limit: float) -> dict:
    """A record for a run that produced nothing (crash, overrun, broken problem): every metric empty."""
    rec: dict[str, Any] = {k: None for k in REQUIRED_KEYS}
    rec.update(identity)
    rec.update(planner=spec.label, planner_kind=spec.kind, solved=False, status=status, message=message,
               time_limit_s=time_limit, time_total_s=None, state_checks=None, valid_independent=None)
    return rec


def time_parameterizer(space: PlanningSpace) -> Callable | None:
    """The time-parameterisation stage for ``space``'s final paths: TOPP-RA within the robot's
    velocity and acceleration limits (:func:`manip_planner.execution.trajectory.time_parameterize`); ``None``
    for spaces without such limits (the maze)."""
    robot = getattr(space, "robot", None)
    if robot is None or getattr(robot, "velocity_limits", None) is None:
        return None
    try:
        from manip_planner.execution.trajectory import time_parameterize
    except ImportError:
        return None

    def duration(sp: PlanningSpace, path: np.ndarray) -> float:
        return time_parameterize(path, robot.velocity_limits, robot.acceleration_limits).duration

    return duration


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
    padding = task.group[0].get("padding")  # a group shares its settings
    if padding is not None and hasattr(space, "with_padding"):
        space = space.with_padding(float(padding))
    free = space.with_padding(0.0) if hasattr(space, "with_padding") else space  # a start within the padding departs
    valid = bool(free.is_valid(start) and free.is_valid(goal))
    tp = time_parameterizer(space) if task.time_param else None
    try:
        outcomes = groups.run_group(task.group, problem, space, start, goal, task.run_seed, task.time_limit)
    except ompl_adapter.OMPLUnavailableError:
        raise
    except Exception as exc:
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        outcomes = [Outcome(s.label, "crash", message=tb) for s in task.group]
    records = []
    for s, o in zip(task.group, outcomes, strict=True):
        rec_ident = {**ident, "planner": s.label, "planner_kind": s.kind, "started_at": time.time()}
        try:
            rec = evaluate(o, space, start, goal, task.time_limit, rec_ident, valid, tp, task.independent_factor)
        except Exception as exc:
            rec = failure_record(rec_ident, s, "crash", f"metrics failed: {type(exc).__name__}: {exc}", task.time_limit)
        records.append(rec)
    return records


__all__ = ["BenchTask", "ENGINE_FAILURES", "WORLD_CACHE_SIZE", "failure_record", "run_task", "time_parameterizer",
           "world"]
