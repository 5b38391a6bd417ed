"""Engines that run batch jobs: ``local`` (processes on this machine) and ``ray`` (a Ray cluster).

Both have the same contract (:class:`Engine`): ``run(tasks, emit)`` runs each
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
from typing import Protocol

from manip_planner.errors import InvalidParameterError, ManipPlannerError, UnknownNameError, check_positive

#: Engine names.
ENGINES = ("local", "ray")
#: Default factor on a query's budget after which its worker is killed.
TIMEOUT_FACTOR = 3.0
#: Default seconds added to that deadline (world building, scheduling).
TIMEOUT_GRACE_S = 10.0
#: Seconds a new worker may take to start and import.
WORKER_START_TIMEOUT_S = 180.0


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
    workers: int

    def run(self, tasks: Iterable[Task], emit: Callable[[object], None]) -> None: ...

    def close(self) -> None: ...


def deadline_s(task: Task, factor: float, grace: float) -> float:
    """Seconds after which ``task`` counts as hung."""
    return task.budget_s * factor + grace


def make_engine(name: str, *, workers: int | None = None, address: str | None = None,
                timeout_factor: float = TIMEOUT_FACTOR, timeout_grace: float = TIMEOUT_GRACE_S,
                execute: Callable[[Task], object] | None = None) -> Engine:
    """An engine by name; every setting is checked (and a Ray address reached) before any work.

    ``execute`` is the task function (default :func:`manip_planner.batch.execute.execute_job`, for batch
    jobs); it must be importable by name in a worker (a module-level function).

    Raises:
        UnknownNameError: an unknown engine.
        InvalidParameterError: bad workers or timeouts; ``address`` given to the local engine.
        RayUnavailableError: Ray is not installed, or the address cannot be reached.
    """
    if name not in ENGINES:
        raise UnknownNameError("engine", name, ENGINES)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InvalidParameterError(f"workers must be a positive integer, got {workers!r}")
    check_positive("timeout_factor", timeout_factor)
    check_positive("timeout_grace", timeout_grace, allow_zero=True)
    kwargs = dict(timeout_factor=timeout_factor, timeout_grace=timeout_grace)
    if execute is not None:
        kwargs["execute"] = execute
    if name == "local":
        if address is not None:
            raise InvalidParameterError("--address is for the ray engine; the local engine runs on this machine")
        from manip_planner.batch.engines.local import LocalEngine

        return LocalEngine(workers or 2, **kwargs)
    from manip_planner.batch.engines.ray_engine import RayEngine

    return RayEngine(workers, address, **kwargs)


__all__ = ["ENGINES", "Engine", "EngineError", "RayUnavailableError", "TIMEOUT_FACTOR", "TIMEOUT_GRACE_S", "Task", "deadline_s",
           "make_engine"]
