"""A benchmark's output folder: the default fresh run folder, the lock one run holds on it, the files a run owns.

One run owns its output folder: it holds ``OUT/.bench.lock`` (an OS file lock,
released even if the process is killed) and a second run on the same folder is
refused. At the start the previous run's outputs (:data:`RUN_FILES`) are removed.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from manip_planner.atomic import FolderLock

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


class OutputLock(FolderLock):
    """An exclusive lock on a benchmark output folder (``.bench.lock``, :class:`~manip_planner.atomic.FolderLock`).

    Raises:
        OutputError: another process holds the lock (its pid is in the message).
    """

    NAME = ".bench.lock"

    def __init__(self, folder: Path) -> None:
        super().__init__(folder, self.NAME, "--out", "bench run")


__all__ = ["OutputLock", "RUNS_FOLDER", "RUN_FILES", "default_run_folder", "remove_previous_run"]
