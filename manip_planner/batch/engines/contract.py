"""The contract of the engines: tasks, engines, their deadlines, errors and defaults.

Every engine has the same contract (:class:`Engine`): ``run(tasks, emit)`` runs each
:class:`Task` through the engine's ``execute`` function in a worker and calls
``emit(result)`` once per task, in any order, with what ``execute`` returned or,
when it gave nothing, with ``task.failure(status, message)`` (``error``: the
task raised out of ``execute`` or its result did not come back; ``worker_died``:
its worker process died; ``hung``: it ran past ``budget_s x timeout_factor +
timeout_grace`` s and its worker was killed). A failure never stops the run.

A batch query (:class:`~manip_planner.batch.execute.Job`, run by
:func:`~manip_planner.batch.execute.execute_job`) is one kind of task, a
benchmark run of one planner group (:class:`~manip_planner.bench.tasks.BenchTask`)
another.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Protocol

from manip_planner.errors import ManipPlannerError

#: Engine names.
ENGINES = ("local", "ray")
#: Default factor on a query's budget after which its worker is killed.
TIMEOUT_FACTOR = 3.0
#: Default seconds added to that deadline (world building, scheduling).
TIMEOUT_GRACE_S = 10.0
#: Seconds a new worker may take to start and import.
WORKER_START_TIMEOUT_S = 180.0
#: An engine's task function: called with each task given to ``run`` (the caller's task type, a
#: :class:`Task`), it returns the task's result.
TaskFunction = Callable[[Any], object]
#: Where ``run`` sends each result (what the task function returned, or the task's ``failure``).
ResultSink = Callable[[Any], None]


class EngineError(ManipPlannerError, RuntimeError):
    """An engine cannot run: workers do not start, or Ray is missing or unreachable."""


class RayUnavailableError(EngineError):
    """Ray is not installed, or the cluster address cannot be reached."""


class Task(Protocol):
    """A unit of work an engine runs (picklable plain data; the engine's ``execute`` does the work)."""

    @property
    def budget_s(self) -> float:
        """The task's own time budget, s; it counts as hung after ``budget_s x factor + grace``."""
        ...

    def failure(self, status: str, message: str) -> object:
        """The result to record when the task gave none (``status`` one of error, worker_died, hung)."""
        ...


class Engine(Protocol):
    name: str
    workers: int

    def run(self, tasks: Iterable[Task], emit: ResultSink) -> None: ...

    def close(self) -> None: ...


def deadline_s(task: Task, factor: float, grace: float) -> float:
    """Seconds after which ``task`` counts as hung."""
    return task.budget_s * factor + grace


__all__ = ["ENGINES", "Engine", "EngineError", "RayUnavailableError", "ResultSink", "TIMEOUT_FACTOR", "TIMEOUT_GRACE_S",
           "Task", "TaskFunction", "WORKER_START_TIMEOUT_S", "deadline_s"]
