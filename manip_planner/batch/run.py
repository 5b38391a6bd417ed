"""``plan_many``: plan a batch of queries on an engine, into a resumable Parquet dataset."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from manip_planner import __version__
from manip_planner.batch.engines import TIMEOUT_FACTOR, TIMEOUT_GRACE_S, check_engine, make_engine
from manip_planner.batch.execute import STATUS_ERROR, STATUS_HUNG, STATUS_WORKER_DIED, Job
from manip_planner.batch.queries import Query, check_queries, file_hash, queries_hash, read_queries
from manip_planner.batch.seeds import check_batch_seed, query_seed
from manip_planner.batch.store import ResultStore, check_folder

#: Statuses that mean the query gave no result (as opposed to an unsolved query).
FAILURES = (STATUS_ERROR, STATUS_WORKER_DIED, STATUS_HUNG)


@dataclass(frozen=True)
class BatchSummary:
    """What one :func:`plan_many` call did.

    Attributes:
        total: queries in the batch; skipped: already in ``out`` (resumed); ran: planned by this call.
        solved: of ``ran``, solved; failed: of ``ran``, rows with a failure status (error, worker_died, hung).
        wall_s: seconds of this call; rate: ``ran / wall_s``, queries/s.
    """

    out: Path
    engine: str
    workers: int
    total: int
    skipped: int
    ran: int
    solved: int
    failed: int
    wall_s: float

    @property
    def rate(self) -> float:
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")


def code_version() -> str:
    """``manip_planner``'s version, plus ``+g<commit>`` (and ``.dirty``) when it runs from a git checkout."""
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5)
        if rev.returncode != 0 or not rev.stdout.strip():
            return __version__
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return f"{__version__}+g{rev.stdout.strip()}" + (".dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return __version__


def _refuse_in_a_worker() -> None:
    """Stop with one line when ``plan_many`` runs in a worker that is still starting: a script without the
    ``if __name__ == "__main__":`` guard, re-imported by multiprocessing's spawn start method."""
    import multiprocessing as mp

    if getattr(mp.current_process(), "_inheriting", False):  # set by spawn while it re-imports the main script
        raise SystemExit("manip-planner: plan_many() ran again in a worker process, which re-imports the main "
                         "script: put the script's top-level code under 'if __name__ == \"__main__\":'")


def _grouped(queries: Sequence[Query]) -> list[Query]:
    """The queries with those of one world together (in first-appearance order), for world reuse."""
    order: dict[str, int] = {}
    for q in queries:
        order.setdefault(q.world_key, len(order))
    return sorted(queries, key=lambda q: order[q.world_key])


def plan_many(
    queries: str | Path | Sequence[Query | dict],
    *,
    out: str | Path,
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    seed: int = 0,
    trajectory: bool = False,
    timeout_factor: float = TIMEOUT_FACTOR,
    timeout_grace: float = TIMEOUT_GRACE_S,
    rows_per_part: int = 1000,
    seconds_per_part: float = 30.0,
    progress: bool | None = None,
    source: str | None = None,
    execute: Callable[[Job], dict] | None = None,
) -> BatchSummary:
    """Plan every query into the Parquet dataset ``out``; a second call on the same ``out`` resumes.

    Args:
        queries: a ``.jsonl`` / ``.parquet`` query file, or queries (dicts in the file format, or
            :class:`Query` objects; e.g. from :mod:`manip_planner.batch.generate`).
        out: the results folder (see :mod:`manip_planner.batch.store`).
        engine: ``"local"`` or ``"ray"``.
        address: a Ray cluster address (``ray`` only); ``None`` starts a local Ray.
        workers: worker processes (local, default 2) or tasks in flight (ray, default the cluster's CPUs).
        seed: the batch seed; query ``id`` gets :func:`~manip_planner.batch.seeds.query_seed` (seed, id).
        trajectory: also store the trajectory's samples (``trajectory_times``, ``trajectory_positions``).
        timeout_factor, timeout_grace: a query is killed after ``time_limit x factor + grace`` s.
        rows_per_part, seconds_per_part: a part is written every this many rows, or this often (s).
        progress: show a progress bar (default: when stderr is a terminal).
        source: a name for in-memory queries in the manifest.
        execute: replaces the job function (fault injection in tests).

    Returns:
        A :class:`BatchSummary`.

    Raises (before any planning):
        QueryFileError: a malformed query (file, line and field named); DuplicateQueryIdError.
        DatasetMismatchError: ``out`` holds a dataset of another query source or seed.
        UnknownNameError, InvalidParameterError: a bad engine or setting.
        RayUnavailableError: Ray missing or the address unreachable.
    """
    _refuse_in_a_worker()
    t_start = time.monotonic()
    seed = check_batch_seed(seed)
    if isinstance(queries, (str, Path)):
        qs = read_queries(queries)
        q_hash, q_source = file_hash(queries), str(Path(queries).resolve())
    else:
        qs = check_queries(queries, source=source or "<queries>")
        q_hash, q_source = queries_hash(qs), source or "<in-memory queries>"
    check_engine(engine, workers=workers, address=address, timeout_factor=timeout_factor, timeout_grace=timeout_grace)
    check_folder(out, q_hash, seed)
    eng = make_engine(engine, workers=workers, address=address, timeout_factor=timeout_factor,
                      timeout_grace=timeout_grace, execute=execute)
    try:
        version = code_version()
        store = ResultStore(out, q_hash, seed, {"query_source": q_source, "queries": len(qs), "code_version": version},
                            rows_per_part=rows_per_part, seconds_per_part=seconds_per_part)  # locks ``out``
        try:
            done = store.done_ids()
            todo = [q for q in _grouped(qs) if q.id not in done]
            skipped = len(qs) - len(todo)
            show = sys.stderr.isatty() if progress is None else progress
            counts = {"solved": 0, "failed": 0}
            from tqdm import tqdm

            bar = tqdm(total=len(todo), unit="query", file=sys.stderr, disable=not show, mininterval=0.5,
                       dynamic_ncols=True, desc=f"batch ({eng.name}, {eng.workers} workers)")

            def emit(row: dict) -> None:
                store.add(row)
                counts["solved"] += bool(row.get("solved"))
                counts["failed"] += row.get("status") in FAILURES
                bar.update(1)
                bar.set_postfix(solved=counts["solved"], failed=counts["failed"], refresh=False)

            def jobs() -> Iterator[Job]:
                for q in todo:
                    yield Job(q, query_seed(seed, q.id), version, trajectory)

            try:
                eng.run(jobs(), emit)
            finally:
                bar.close()
                store.flush()
        finally:
            store.close()
    finally:
        eng.close()
    return BatchSummary(Path(out), eng.name, eng.workers, len(qs), skipped, store.written,
                        counts["solved"], counts["failed"], time.monotonic() - t_start)


__all__ = ["BatchSummary", "FAILURES", "code_version", "plan_many"]
