"""A benchmark's output folder: the default fresh run folder, the lock one run holds on it, the files a run owns.

One run owns its output folder: it holds ``OUT/.bench.lock`` (an OS file lock,
released even if the process is killed) and a second run on the same folder is
refused. At the start the previous run's outputs (:data:`RUN_FILES`) are removed.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import time
from pathlib import Path

from manip_planner.errors import OutputError

#: Files of a previous run that a new run in the same folder removes before it starts.
RUN_FILES = ("runs.jsonl", "runs.jsonl.partial", "meta.json", "report.md", "summary.json", "benchmark.db",
             "plots/time_boxplot.png", "plots/length_boxplot.png", "plots/success_vs_budget.png")
#: Where ``bench`` writes when no ``--out`` is given (relative to the working directory; git-ignored).
RUNS_FOLDER = Path("bench_runs")


def default_run_folder(settings: dict[str, object], base: Path = RUNS_FOLDER, now: float | None = None) -> Path:
    """A fresh folder name under ``base``: ``<UTC time>-<hash>``, the hash (8 hex digits) of the run's
    ``settings`` (the same settings give the same hash), with ``-2``, ``-3`` ... added if it exists.
    Nothing is created."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(time.time() if now is None else now))
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()[:8]
    folder, n = base / f"{stamp}-{digest}", 1
    while folder.exists():
        n += 1
        folder = base / f"{stamp}-{digest}-{n}"
    return folder


def remove_previous_run(folder: Path) -> None:
    """Remove the files a previous run left in ``folder`` (:data:`RUN_FILES`)."""
    for name in RUN_FILES:
        (folder / name).unlink(missing_ok=True)


class OutputLock:
    """An exclusive lock on a benchmark output folder (``.bench.lock``, :func:`fcntl.flock`).

    The OS releases it when the process ends, even if it is killed, so a stale lock file never blocks.

    Raises:
        OutputError: another process holds the lock (its pid is in the message).
    """

    NAME = ".bench.lock"

    def __init__(self, folder: Path) -> None:
        self.path = folder / self.NAME
        try:
            self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(f"--out: cannot create the lock file {self.path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            other = os.pread(self._fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            raise OutputError(f"--out: another bench run (pid {other}) is writing to {folder}; wait for it to "
                              "finish or give another --out folder") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


__all__ = ["OutputLock", "RUNS_FOLDER", "RUN_FILES", "default_run_folder", "remove_previous_run"]
