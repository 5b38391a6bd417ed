"""Engines that run batch jobs and benchmark runs: ``local`` (processes on this machine) and ``ray`` (a Ray cluster).

The contract they share (:class:`Task`, :class:`Engine`, deadlines, errors) is :mod:`.contract`;
:func:`make_engine` picks one by name.
"""

from __future__ import annotations

from manip_planner.batch.engines.contract import (
    ENGINES,
    TIMEOUT_FACTOR,
    TIMEOUT_GRACE_S,
    WORKER_START_TIMEOUT_S,
    Engine,
    EngineError,
    RayUnavailableError,
    Task,
    TaskFunction,
    deadline_s,
)
from manip_planner.batch.engines.local import LocalEngine
from manip_planner.batch.engines.ray_engine import RayEngine
from manip_planner.batch.execute import execute_job
from manip_planner.errors import InvalidParameterError, UnknownNameError, check_positive


def make_engine(name: str, *, workers: int | None = None, address: str | None = None,
                timeout_factor: float = TIMEOUT_FACTOR, timeout_grace: float = TIMEOUT_GRACE_S,
                execute: TaskFunction | None = None) -> Engine:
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
    run = execute if execute is not None else execute_job
    if name == "local":
        if address is not None:
            raise InvalidParameterError("--address is for the ray engine; the local engine runs on this machine")
        return LocalEngine(workers or 2, timeout_factor=timeout_factor, timeout_grace=timeout_grace, execute=run)

    return RayEngine(workers, address, timeout_factor=timeout_factor, timeout_grace=timeout_grace, execute=run)


__all__ = ["ENGINES", "Engine", "EngineError", "LocalEngine", "RayUnavailableError", "TIMEOUT_FACTOR", "TIMEOUT_GRACE_S", "Task",
           "WORKER_START_TIMEOUT_S", "deadline_s",
           "make_engine"]
