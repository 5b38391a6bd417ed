"""Engines that run batch jobs and benchmark runs: ``local`` (processes on this machine) and ``ray`` (a Ray cluster).

The contract they share (:class:`Task`, :class:`Engine`, deadlines, errors) is :mod:`.contract`;
:func:`make_engine` picks one by name.
"""

from __future__ import annotations

import os
import warnings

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

#: Most worker processes (or Ray actors) of one engine, as for ``bench --workers``.
MAX_WORKERS = 64


class WorkersWarning(UserWarning):
    """More workers than this machine has CPUs: they only compete for them."""


def check_engine(name: str, *, workers: int | None = None, address: str | None = None,
                 timeout_factor: float = TIMEOUT_FACTOR, timeout_grace: float = TIMEOUT_GRACE_S) -> None:
    """Check an engine's settings without starting anything; warns (:class:`WorkersWarning`) when ``workers``
    exceeds the CPU count of a local engine.

    Raises:
        UnknownNameError: an unknown engine.
        InvalidParameterError: workers not in 1..:data:`MAX_WORKERS`, bad timeouts, ``address`` for the local engine.
    """
    if name not in ENGINES:
        raise UnknownNameError("engine", name, ENGINES)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= MAX_WORKERS):
        raise InvalidParameterError(f"workers must be an integer from 1 to {MAX_WORKERS}, got {workers!r}")
    check_positive("timeout_factor", timeout_factor)
    check_positive("timeout_grace", timeout_grace, allow_zero=True)
    if name == "local":
        if address is not None:
            raise InvalidParameterError("--address is for the ray engine; the local engine runs on this machine")
        cpus = os.cpu_count() or 1
        if workers is not None and workers > cpus:
            warnings.warn(f"{workers} workers on {cpus} CPUs: they will compete for the CPUs and each query's "
                          "time limit counts wall time", WorkersWarning, stacklevel=3)


def make_engine(name: str, *, workers: int | None = None, address: str | None = None,
                timeout_factor: float = TIMEOUT_FACTOR, timeout_grace: float = TIMEOUT_GRACE_S,
                execute: TaskFunction | None = None) -> Engine:
    """An engine by name; every setting is checked (:func:`check_engine`; a Ray address reached) before any work.

    ``execute`` is the task function (default :func:`manip_planner.batch.execute.execute_job`, for batch
    jobs); it must be importable by name in a worker (a module-level function).

    Raises:
        UnknownNameError: an unknown engine.
        InvalidParameterError: bad workers or timeouts; ``address`` given to the local engine.
        RayUnavailableError: Ray is not installed, or the address cannot be reached.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WorkersWarning)  # the caller has been warned by check_engine already
        check_engine(name, workers=workers, address=address, timeout_factor=timeout_factor, timeout_grace=timeout_grace)
    run = execute if execute is not None else execute_job
    if name == "local":
        return LocalEngine(workers or 2, timeout_factor=timeout_factor, timeout_grace=timeout_grace, execute=run)

    return RayEngine(workers, address, timeout_factor=timeout_factor, timeout_grace=timeout_grace, execute=run)


__all__ = ["ENGINES", "Engine", "EngineError", "LocalEngine", "MAX_WORKERS", "RayUnavailableError", "TIMEOUT_FACTOR",
           "TIMEOUT_GRACE_S", "Task", "WORKER_START_TIMEOUT_S", "WorkersWarning", "check_engine", "deadline_s",
           "make_engine"]
