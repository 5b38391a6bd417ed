"""The local engine: worker processes on this machine (``concurrent.futures``), with a watchdog.

Each worker is a one-process :class:`~concurrent.futures.ProcessPoolExecutor`
(spawned) that runs one job at a time, so the job a worker was on is always
known: when its process dies the pool breaks, the job gets a ``worker_died``
row, and the pool is replaced; when a job runs past its deadline the watchdog
kills the process (SIGKILL), records ``hung``, and replaces the pool. The other
workers are not touched, and their world caches survive.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from manip_planner.batch.engines.contract import (
    TIMEOUT_FACTOR,
    TIMEOUT_GRACE_S,
    WORKER_START_TIMEOUT_S,
    EngineError,
    ResultSink,
    Task,
    TaskFunction,
    deadline_s,
)
from manip_planner.batch.execute import (
    STATUS_ERROR,
    STATUS_HUNG,
    STATUS_WORKER_DIED,
    execute_job,
    worker_init,
    worker_pid,
)

#: Seconds between two looks of the watchdog.
POLL_S = 0.1
#: Workers that may fail to start in a row before the engine gives up.
MAX_START_FAILURES = 3


@dataclass
class _Slot:
    pool: ProcessPoolExecutor
    future: Future
    pid: int | None = None
    job: Task | None = None
    since: float = 0.0

    @property
    def starting(self) -> bool:
        return self.pid is None


class LocalEngine:
    """``workers`` processes on this machine.

    Args:
        workers: worker processes.
        timeout_factor, timeout_grace: a job is killed after ``time_limit x factor + grace`` s.
        execute: the task function (default :func:`~manip_planner.batch.execute.execute_job`); must be picklable.
    """

    name = "local"

    def __init__(self, workers: int = 2, *, timeout_factor: float = TIMEOUT_FACTOR,
                 timeout_grace: float = TIMEOUT_GRACE_S, execute: TaskFunction = execute_job) -> None:
        self.workers = int(workers)
        self.timeout_factor, self.timeout_grace = float(timeout_factor), float(timeout_grace)
        self.execute = execute
        self._slots: list[_Slot] = []
        self._ctx = mp.get_context("spawn")
        self.replaced = 0

    # --------------------------------------------------------------- workers
    def _new_slot(self) -> _Slot:
        pool = ProcessPoolExecutor(1, mp_context=self._ctx, initializer=worker_init, initargs=(os.getpid(),))
        return _Slot(pool, pool.submit(worker_pid), since=time.monotonic())

    @staticmethod
    def _kill(slot: _Slot) -> None:
        if slot.pid is not None:
            try:
                os.kill(slot.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        slot.pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        """Stop every worker (running jobs are abandoned)."""
        for s in self._slots:
            if s.job is not None or s.starting:
                self._kill(s)
            else:
                s.pool.shutdown(wait=True)
        self._slots = []

    # --------------------------------------------------------------- running
    def run(self, jobs: Iterable[Task], emit: ResultSink) -> None:
        """Run ``jobs`` (tasks) and ``emit`` one result per task; see :mod:`manip_planner.batch.engines`."""
        it = iter(jobs)
        exhausted = False
        start_failures = 0
        if not self._slots:
            self._slots = [self._new_slot() for _ in range(self.workers)]
        try:
            while True:
                for i, s in enumerate(self._slots):  # idle workers take the next job
                    if s.starting or s.job is not None or exhausted:
                        continue
                    job = next(it, None)
                    if job is None:
                        exhausted = True
                        break
                    s.job, s.since, s.future = job, time.monotonic(), s.pool.submit(self.execute, job)
                if exhausted and all(s.job is None for s in self._slots):
                    return
                wait([s.future for s in self._slots if s.starting or s.job is not None],
                     timeout=POLL_S, return_when=FIRST_COMPLETED)
                now = time.monotonic()
                for i, s in enumerate(self._slots):
                    if s.starting:
                        if s.future.done():
                            try:
                                s.pid = s.future.result()
                                start_failures = 0
                            except BrokenProcessPool as exc:
                                start_failures += 1
                                if start_failures >= MAX_START_FAILURES:
                                    raise EngineError(
                                        f"local worker processes do not start: {exc} (in a script, is its "
                                        "top-level code under 'if __name__ == \"__main__\":'?)") from None
                                self._slots[i] = self._new_slot()
                        elif now - s.since > WORKER_START_TIMEOUT_S:
                            raise EngineError(f"a local worker did not start within {WORKER_START_TIMEOUT_S:g} s")
                        continue
                    if s.job is None:
                        continue
                    if s.future.done():
                        job = s.job
                        s.job = None
                        try:
                            emit(s.future.result())
                        except BrokenProcessPool:
                            emit(job.failure(STATUS_WORKER_DIED,
                                             f"the worker process (pid {s.pid}) died while running this task"))
                            self._replace(i)
                        except Exception as exc:  # e.g. a row that does not unpickle
                            emit(job.failure(STATUS_ERROR, f"{type(exc).__name__}: {exc}"))
                    elif now - s.since > deadline_s(s.job, self.timeout_factor, self.timeout_grace):
                        limit = deadline_s(s.job, self.timeout_factor, self.timeout_grace)
                        emit(s.job.failure(STATUS_HUNG,
                                         f"killed after {now - s.since:.1f} s (deadline {limit:g} s = "
                                         f"{s.job.budget_s:g} s x {self.timeout_factor:g} + {self.timeout_grace:g} s)"))
                        s.job = None
                        self._replace(i)
        except BaseException:
            self.close()
            raise

    def _replace(self, i: int) -> None:
        self._kill(self._slots[i])
        self._slots[i] = self._new_slot()
        self.replaced += 1


__all__ = ["LocalEngine"]
