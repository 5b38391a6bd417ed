"""The Ray engine: one Ray task per engine task (a batch query, a benchmark run), on a local Ray or on a cluster.

``RayEngine(address=None)`` starts a local Ray with ``workers`` CPUs (or
reuses the Ray already running in this process); ``address="HOST:PORT"``
(or ``"auto"``, or ``"ray://HOST:PORT"``) joins a cluster, after a check that
the address answers. Tasks run :func:`~manip_planner.batch.execute.execute_job`
with ``max_retries=0``: Ray reuses its worker processes across tasks, so the
per-process world cache of :mod:`manip_planner.batch.execute` works as in the
local engine. A task whose worker dies gives ``worker_died``; a task past its
deadline is cancelled with ``force=True`` (which kills its worker; Ray starts
another) and gives ``hung``. At most ``workers`` tasks are in flight, so a
task's deadline starts when it is submitted.
"""

from __future__ import annotations

import contextlib
import signal
import socket
import threading
import time
from collections.abc import Iterable, Iterator

from manip_planner.batch.engines.contract import (
    TIMEOUT_FACTOR,
    TIMEOUT_GRACE_S,
    RayUnavailableError,
    ResultSink,
    Task,
    TaskFunction,
    deadline_s,
)
from manip_planner.batch.execute import STATUS_ERROR, STATUS_HUNG, STATUS_WORKER_DIED, execute_job
from manip_planner.errors import InvalidParameterError
from manip_planner.extras import install_hint

#: Seconds to wait for a cluster address to accept a TCP connection.
CONNECT_TIMEOUT_S = 5.0
#: Seconds between two looks of the watchdog.
POLL_S = 0.1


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
        self._task = ray.remote(num_cpus=1, max_retries=0)(execute)

    def close(self) -> None:
        """Shut down the Ray this engine started (a Ray it joined or found stays up)."""
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
        self._started = False

    def run(self, jobs: Iterable[Task], emit: ResultSink) -> None:
        """Run ``jobs`` (tasks) and ``emit`` one result per task; see :mod:`manip_planner.batch.engines`."""
        ray = self._ray
        from ray.exceptions import RayError, TaskCancelledError, WorkerCrashedError

        it = iter(jobs)
        exhausted = False
        running: dict[object, tuple[Task, float]] = {}
        try:
            while True:
                while not exhausted and len(running) < self.workers:
                    job = next(it, None)
                    if job is None:
                        exhausted = True
                        break
                    running[self._task.remote(job)] = (job, time.monotonic())
                if not running:
                    return
                ready, _ = ray.wait(list(running), num_returns=1, timeout=POLL_S)  # returns at the first done
                for ref in ready:
                    job, _t = running.pop(ref)
                    try:
                        emit(ray.get(ref))
                    except WorkerCrashedError:
                        emit(job.failure(STATUS_WORKER_DIED, "the Ray worker process died while running this task"))
                    except TaskCancelledError:
                        emit(job.failure(STATUS_HUNG, "the Ray task was cancelled"))
                    except RayError as exc:
                        emit(job.failure(STATUS_ERROR, f"{type(exc).__name__}: {str(exc).splitlines()[0][:300]}"))
                now = time.monotonic()
                for ref, (job, since) in list(running.items()):
                    limit = deadline_s(job, self.timeout_factor, self.timeout_grace)
                    if now - since > limit:
                        ray.cancel(ref, force=True)
                        running.pop(ref)
                        emit(job.failure(STATUS_HUNG,
                                         f"killed after {now - since:.1f} s (deadline {limit:g} s = "
                                         f"{job.budget_s:g} s x {self.timeout_factor:g} + {self.timeout_grace:g} s)"))
        except BaseException:
            for ref in running:
                ray.cancel(ref, force=True)
            raise


__all__ = ["RayEngine", "check_address"]
