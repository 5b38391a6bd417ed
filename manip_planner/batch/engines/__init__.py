"""Engines that run batch jobs: ``local`` (processes on this machine) and ``ray`` (a Ray cluster).

Both have the same contract (:class:`Engine`): ``run(jobs, emit)`` calls
``emit(row)`` once per job, in any order, with the job's result row or a
failure row (``error``: the query raised; ``worker_died``: its worker process
died; ``hung``: it ran past ``time_limit x timeout_factor + timeout_grace`` s and
its worker was killed). A failure never stops the batch.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Protocol

from manip_planner.batch.execute import Job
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


class Engine(Protocol):
    workers: int

    def run(self, jobs: Iterable[Job], emit: Callable[[dict], None]) -> None: ...

    def close(self) -> None: ...


def deadline_s(job: Job, factor: float, grace: float) -> float:
    """Seconds after which ``job`` counts as hung."""
    return job.query.time_limit * factor + grace


def make_engine(name: str, *, workers: int | None = None, address: str | None = None,
                timeout_factor: float = TIMEOUT_FACTOR, timeout_grace: float = TIMEOUT_GRACE_S,
                execute: Callable[[Job], dict] | None = None) -> Engine:
    """An engine by name; every setting is checked (and a Ray address reached) before any work.

    ``execute`` replaces the job function (:func:`manip_planner.batch.execute.execute_job`), for fault injection.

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


__all__ = ["ENGINES", "Engine", "EngineError", "RayUnavailableError", "TIMEOUT_FACTOR", "TIMEOUT_GRACE_S", "deadline_s", "make_engine"]
