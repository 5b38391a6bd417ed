"""Fault injection for the batch engine tests: job functions that misbehave on chosen query ids.

They run in worker processes (spawned local workers import this module by name; Ray gets it by value).
"""

from __future__ import annotations

import os
import signal
import time

from manip_planner.batch.execute import Job, execute_job

#: Query ids whose worker process kills itself (SIGKILL) mid-query.
KILL_IDS = ("shelf-7",)
#: Query ids that hang (sleep far past any deadline).
HANG_IDS = ("shelf-5",)
#: Query ids whose job raises.
RAISE_IDS = ("shelf-3",)


def killing(job: Job) -> dict:
    """Like execute_job, but the worker dies (SIGKILL) on KILL_IDS."""
    if job.query.id in KILL_IDS:
        os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(60)
    return execute_job(job)


def hanging(job: Job) -> dict:
    """Like execute_job, but hangs on HANG_IDS."""
    if job.query.id in HANG_IDS:
        time.sleep(3600)
    return execute_job(job)


def raising_world(job: Job) -> dict:
    """Like execute_job, but the query's world cannot be built on RAISE_IDS (execute_job records it)."""
    if job.query.id in RAISE_IDS:
        import manip_planner.batch.execute as ex

        real = ex.build_world

        def broken(query):
            raise RuntimeError("injected: the world cannot be built")

        ex.build_world = broken
        try:
            ex._CACHE._worlds.clear()
            return execute_job(job)
        finally:
            ex.build_world = real
    return execute_job(job)


#: Query id on which the worker presses Ctrl-C in the driver (SIGINT to its parent).
INTERRUPT_ID = "shelf-6"


def interrupting(job: Job) -> dict:
    """Like execute_job, but sends SIGINT to the driver on INTERRUPT_ID (as Ctrl-C in its terminal would)."""
    if job.query.id == INTERRUPT_ID:
        os.kill(os.getppid(), signal.SIGINT)
        time.sleep(5)
    return execute_job(job)


class SlowToStart:
    """A job function (execute_job) whose unpickling sleeps ``seconds``: a Ray actor unpickles it once, when it
    starts, so it stands for a worker start-up (imports, numba's cache) slower than a task's deadline."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def __reduce__(self):
        return _slow_to_start, (self.seconds,)

    def __call__(self, job: Job) -> dict:
        return execute_job(job)


def _slow_to_start(seconds: float) -> SlowToStart:
    time.sleep(seconds)
    return SlowToStart(seconds)


class PlainTask:
    """The smallest engine task (the contract's ``budget_s`` and ``failure``), for engine-level tests."""

    budget_s = 1.0

    def failure(self, status: str, message: str) -> dict:
        return {"status": status, "message": message}


def report_niceness(task: PlainTask) -> dict:
    """The worker process's niceness (``os.nice(0)``)."""
    return {"status": "ok", "niceness": os.nice(0)}
