"""The Ray engine: engine tasks (batch queries, benchmark runs) on Ray actors, on a local Ray or on a cluster.

``RayEngine(address=None)`` starts a local Ray with ``workers`` CPUs (or
reuses the Ray already running in this process); ``address="HOST:PORT"``
(or ``"auto"``, or ``"ray://HOST:PORT"``) joins a cluster, after a check that
the address answers. Each of the ``workers`` slots is one Ray actor (one
process, one CPU) that runs :func:`~manip_planner.batch.execute.execute_job`
for one task at a time, so the per-process world cache of
:mod:`manip_planner.batch.execute` works as in the local engine, and a task's
deadline starts when its actor takes it. An actor's start (a new process,
the imports, numba's cache) is awaited apart, within
:data:`~manip_planner.batch.engines.contract.WORKER_START_TIMEOUT_S`, and never
counts against a task: on a loaded machine a task that lands on a fresh worker
is not killed for the worker's start-up. The actors run at niceness 0 (:data:`ACTOR_RUNTIME_ENV`), not at
Ray's default 15. A task whose actor dies gives
``worker_died``; a task past its deadline gets its actor killed
(``ray.kill``) and gives ``hung``; the slot then starts a new actor.
"""

from __future__ import annotations

import contextlib
import signal
import socket
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from manip_planner.batch.engines.contract import (
    TIMEOUT_FACTOR,
    TIMEOUT_GRACE_S,
    WORKER_START_TIMEOUT_S,
    EngineError,
    RayUnavailableError,
    ResultSink,
    Task,
    TaskFunction,
    deadline_s,
)
from manip_planner.batch.execute import STATUS_ERROR, STATUS_HUNG, STATUS_WORKER_DIED, execute_job, worker_pid
from manip_planner.errors import InvalidParameterError
from manip_planner.extras import install_hint

#: Seconds to wait for a cluster address to accept a TCP connection.
CONNECT_TIMEOUT_S = 5.0
#: Seconds between two looks of the watchdog.
POLL_S = 0.1
#: Actors that may fail to start in a row before the engine gives up.
MAX_START_FAILURES = 3
#: The actors' runtime environment: Ray starts its worker processes at niceness 15, where a machine whose
#: cores are taken leaves them a few % of a CPU (a query then runs tens of times slower than on the local
#: engine's workers and past its deadline); the engine's workers run at the driver's priority, as Ray's own job
#: supervisor does for its driver. Env vars merge with a job-level runtime environment.
ACTOR_RUNTIME_ENV = {"env_vars": {"RAY_worker_niceness": "0"}}


class _Worker:
    """The body of a Ray actor: one process that runs one task at a time."""

    def __init__(self, execute: TaskFunction) -> None:
        self._execute = execute

    def ready(self) -> int:
        """The actor's pid, after the heavy imports (called once, before its first task)."""
        return worker_pid()

    def run(self, task: Task) -> object:
        return self._execute(task)


@dataclass
class _Slot:
    """One actor and what it is doing: starting (``started`` pending), idle, or running ``job``."""

    actor: Any
    started: Any  # the ObjectRef of ``ready()``, None once the actor is up
    since: float
    job: Task | None = None
    ref: Any = None  # the ObjectRef of ``run(job)``


@contextlib.contextmanager
def _sigint_held_from_children() -> Iterator[None]:
    """Block SIGINT while Ray starts its processes (GCS, raylet, agents): they inherit the blocked signal,
    so a Ctrl-C sent to the terminal's process group reaches only this driver, which shuts Ray down in
    order (:meth:`RayEngine.close`) instead of having Ray's processes killed under it (a C++ "Check failed"
    abort, exit 1, agents left orphaned). A Ctrl-C during the start-up is delivered when the block ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def check_address(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise :class:`RayUnavailableError` unless ``HOST:PORT`` accepts a TCP connection within ``timeout`` s
    (``"auto"`` is left to Ray)."""
    if address == "auto":
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise RayUnavailableError(f"Ray address {address!r} is not HOST:PORT (or auto, or ray://HOST:PORT)")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise RayUnavailableError(
            f"cannot reach a Ray cluster at {address!r}: {exc.strerror or exc}. Start one with "
            "'ray start --head --port=6379' and pass the address it prints."
        ) from None


class RayEngine:
    """Ray tasks on a local Ray (``address=None``) or a cluster.

    Args:
        workers: tasks in flight (and the CPUs of a local Ray); default: the cluster's CPUs.
        address: a cluster address, or ``None`` for a local Ray.
        timeout_factor, timeout_grace: a task is cancelled after ``time_limit x factor + grace`` s.
        execute: the task function (default :func:`~manip_planner.batch.execute.execute_job`).

    Raises:
        RayUnavailableError: Ray is not installed, or the address does not answer (before any work).
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None, *,
                 timeout_factor: float = TIMEOUT_FACTOR, timeout_grace: float = TIMEOUT_GRACE_S,
                 execute: TaskFunction = execute_job) -> None:
        try:
            import ray
        except ImportError:
            raise RayUnavailableError(f"the ray engine needs Ray: {install_hint('batch')}") from None
        self._ray = ray
        self.timeout_factor, self.timeout_grace = float(timeout_factor), float(timeout_grace)
        self._started = False
        self._slots: list[_Slot] = []
        if address is not None:
            check_address(address)
        if not ray.is_initialized():
            try:
                with _sigint_held_from_children():
                    ray.init(address=address, include_dashboard=False, log_to_driver=False,
                             num_cpus=(workers or 2) if address is None else None)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise RayUnavailableError(f"cannot start or join Ray (address {address!r}): {exc}") from None
            except KeyboardInterrupt:  # a Ctrl-C held during the start-up: stop the Ray just started
                if ray.is_initialized():
                    ray.shutdown()
                raise
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        if workers and workers > cpus:
            self.close()
            raise InvalidParameterError(
                f"--workers {workers} is more than the Ray cluster's {cpus} CPUs (queued tasks would count "
                "against their deadline); leave --workers out to use every CPU"
            )
        self.workers = int(workers) if workers else max(1, cpus)
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0,
                                       runtime_env=ACTOR_RUNTIME_ENV)(_Worker)
        self._execute = execute

    def close(self) -> None:
        """Stop this engine's actors, and shut down the Ray it started (a Ray it joined or found stays up)."""
        self._kill_all()
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
        self._started = False

    # --------------------------------------------------------------- actors
    def _new_slot(self) -> _Slot:
        actor: Any = self._actor_class.remote(self._execute)  # an ActorHandle: Ray's methods have .remote
        return _Slot(actor, actor.ready.remote(), time.monotonic())

    def _kill(self, slot: _Slot) -> None:
        with contextlib.suppress(Exception):  # an actor already gone
            self._ray.kill(slot.actor, no_restart=True)

    def _kill_all(self) -> None:
        if self._ray.is_initialized():
            for slot in self._slots:
                self._kill(slot)
        self._slots = []

    def _replace(self, i: int) -> None:
        self._kill(self._slots[i])
        self._slots[i] = self._new_slot()

    # --------------------------------------------------------------- running
    def run(self, jobs: Iterable[Task], emit: ResultSink) -> None:
        """Run ``jobs`` (tasks) and ``emit`` one result per task; see :mod:`manip_planner.batch.engines`."""
        ray = self._ray
        from ray.exceptions import RayActorError, RayError

        it = iter(jobs)
        exhausted = False
        start_failures = 0
        if not self._slots:
            self._slots = [self._new_slot() for _ in range(self.workers)]
        try:
            while True:
                for s in self._slots:  # idle actors take the next task
                    if s.started is not None or s.job is not None or exhausted:
                        continue
                    job = next(it, None)
                    if job is None:
                        exhausted = True
                        break
                    s.job, s.since, s.ref = job, time.monotonic(), s.actor.run.remote(job)
                if exhausted and all(s.job is None for s in self._slots):
                    return
                pending = [s.started if s.started is not None else s.ref for s in self._slots
                           if s.started is not None or s.job is not None]
                ready = set(ray.wait(pending, num_returns=1, timeout=POLL_S)[0]) if pending else set()
                now = time.monotonic()
                for i, s in enumerate(self._slots):
                    if s.started is not None:
                        if s.started in ready:
                            try:
                                ray.get(s.started)
                                s.started = None
                                start_failures = 0
                            except RayError as exc:
                                start_failures += 1
                                if start_failures >= MAX_START_FAILURES:
                                    raise EngineError(f"Ray workers do not start: {str(exc).splitlines()[0][:300]}"
                                                      ) from None
                                self._replace(i)
                        elif now - s.since > WORKER_START_TIMEOUT_S:
                            raise EngineError(f"a Ray worker did not start within {WORKER_START_TIMEOUT_S:g} s")
                        continue
                    if s.job is None:
                        continue
                    job = s.job
                    if s.ref in ready:
                        s.job = None
                        try:
                            emit(ray.get(s.ref))
                        except RayActorError:
                            emit(job.failure(STATUS_WORKER_DIED, "the Ray worker process died while running this task"))
                            self._replace(i)
                        except RayError as exc:
                            emit(job.failure(STATUS_ERROR, f"{type(exc).__name__}: {str(exc).splitlines()[0][:300]}"))
                    elif now - s.since > (limit := deadline_s(job, self.timeout_factor, self.timeout_grace)):
                        s.job = None
                        emit(job.failure(STATUS_HUNG,
                                         f"killed after {now - s.since:.1f} s (deadline {limit:g} s = "
                                         f"{job.budget_s:g} s x {self.timeout_factor:g} + {self.timeout_grace:g} s)"))
                        self._replace(i)
        except BaseException:
            self._kill_all()
            raise


__all__ = ["RayEngine", "check_address"]
