"""The results of a batch: Parquet parts in one folder, a manifest, and resuming.

Layout of ``OUT/``::

    _manifest.json                  # the query source's hash, the batch seed, the code version
    .batch.lock                     # held (flock) by the run writing into the folder
    part-<run>-<n>.parquet          # result rows (one per query), schema SCHEMA

The folder is a Parquet dataset that standard readers open as it is
(``pyarrow.dataset.dataset(OUT)``, ``pyarrow.parquet.read_table(OUT)``,
``pandas.read_parquet(OUT)``, DuckDB's ``read_parquet('OUT/*.parquet')``): they skip
files whose names begin with ``_`` or ``.``. Folders of earlier versions, whose manifest
is ``manifest.json``, are still read, and renamed to ``_manifest.json`` by the next run.

Every file is written through :mod:`manip_planner.atomic` (a temporary file in the same
folder, then ``os.replace``), so a part is either whole or absent, even after SIGKILL.
One run at a time writes into a folder: a second one is refused with an ``OutputError``.
A run on a folder that holds parts reads their ``id`` columns and skips those
queries; rows not yet in a part when a run dies are simply planned again.
A folder whose manifest names another query source (a different hash) or
another batch seed is refused before any work.
"""

from __future__ import annotations

import json
import time
import uuid
from collections import Counter
from pathlib import Path

from manip_planner.atomic import FolderLock, atomic_path, write_text
from manip_planner.errors import InvalidParameterError, OutputError
from manip_planner.extras import require_extra

require_extra("batch", "manip_planner.batch.store (Parquet results)", ("pyarrow",))

import pyarrow as pa  # noqa: E402  (after the check, so that a missing pyarrow is named with its extra)
import pyarrow.compute as pc  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

#: The manifest's name (begins with ``_``, so that Parquet readers skip it).
MANIFEST = "_manifest.json"
#: The manifest's name in folders of earlier versions (still read).
OLD_MANIFEST = "manifest.json"
#: The lock file a run holds on the folder.
LOCK = ".batch.lock"
#: Version of the folder layout.
FORMAT = 1
_F, _I, _S, _B = pa.float64(), pa.int64(), pa.string(), pa.bool_()
_VEC, _PATH = pa.list_(pa.float64()), pa.list_(pa.list_(pa.float64()))

#: One row per query. ``time_*`` columns are timings (s); everything else is a pure function of
#: the query, its seed and the code version.
SCHEMA = pa.schema([
    ("id", _S), ("status", _S), ("solved", _B), ("verified", _B), ("message", _S),
    ("robot", _S), ("scene", _S), ("world", _S),
    ("start", _VEC), ("goal", _VEC), ("start_name", _S), ("goal_name", _S),
    ("planner", _S), ("planner_settings", _S), ("budget_s", _F), ("seed", _I), ("code_version", _S),
    ("time_world_s", _F), ("time_plan_s", _F), ("time_shortened_s", _F), ("time_smoothed_s", _F),
    ("time_verify_s", _F), ("time_time_parameterize_s", _F), ("time_trajectory_check_s", _F), ("time_total_s", _F),
    ("length_raw", _F), ("length_shortened", _F), ("length_smoothed", _F), ("length_final", _F),
    ("iterations", _I), ("tree_start", _I), ("tree_goal", _I),
    ("state_checks", _I), ("motion_checks", _I), ("nearest_queries", _I), ("waypoints", _I),
    ("path", _PATH),
    ("trajectory_method", _S), ("trajectory_duration_s", _F), ("trajectory_collision_free", _B),
    ("trajectory_times", _VEC), ("trajectory_positions", _PATH),
    ("padding_m", _F),
])
#: Columns that hold timings (differ run to run).
TIMING_COLUMNS = tuple(n for n in SCHEMA.names if n.startswith("time_"))


class DatasetMismatchError(InvalidParameterError):
    """``--out`` holds results of another query source or batch seed."""


def manifest_path(out: str | Path) -> Path:
    """The manifest of ``out``: ``_manifest.json``, or ``manifest.json`` in a folder of an earlier version."""
    out = Path(out)
    new, old = out / MANIFEST, out / OLD_MANIFEST
    return old if not new.is_file() and old.is_file() else new


def part_files(out: str | Path) -> list[Path]:
    """The Parquet parts of a results folder, sorted by name."""
    return sorted(Path(out).glob("part-*.parquet"))


def load_results(out: str | Path, columns: list[str] | None = None) -> pa.Table:
    """Every row of a results folder, sorted by id.

    Raises:
        InvalidParameterError: no parts, or an id in more than one row (a damaged folder).
    """
    parts = part_files(out)
    if not parts:
        raise InvalidParameterError(f"{out}: holds no result parts (part-*.parquet)")
    cols = None if columns is None else list(dict.fromkeys(["id", *columns]))
    table = pa.concat_tables([pq.read_table(p, columns=cols) for p in parts])
    table = table.sort_by("id")
    ids = table.column("id")
    if len(ids) != len(pc.unique(ids)):
        raise InvalidParameterError(f"{out}: an id appears in more than one row")
    return table


def check_folder(out: str | Path, query_hash: str, batch_seed: int) -> dict | None:
    """Check, without writing, that ``out`` can take this batch; return its manifest (``None`` if new).

    Raises:
        InvalidParameterError: ``out`` is a file, holds parts but no manifest, or an unreadable manifest.
        DatasetMismatchError: the manifest names another query hash or batch seed.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError(f"--out: {out} exists and is not a folder")
    path = manifest_path(out)
    if not path.is_file():
        if out.is_dir() and part_files(out):
            raise InvalidParameterError(f"--out {out} holds result parts but no {MANIFEST}; refusing to mix")
        return None
    try:
        manifest = json.loads(path.read_text())
    except ValueError as exc:
        raise InvalidParameterError(f"{path}: is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict):
        raise InvalidParameterError(f"{path}: is not a JSON object")
    if manifest.get("query_hash") != query_hash:
        raise DatasetMismatchError(
            f"--out {out} holds results of another query source ({manifest.get('query_source')!r}, "
            f"sha256 {str(manifest.get('query_hash'))[:12]}...); these queries hash to {query_hash[:12]}... "
            "Use another --out folder, or the same query file to resume."
        )
    if manifest.get("batch_seed") != batch_seed:
        raise DatasetMismatchError(
            f"--out {out} was planned with batch seed {manifest.get('batch_seed')}, not {batch_seed}; "
            "resuming with another seed would mix two datasets"
        )
    return manifest


class ResultStore:
    """The results folder of one batch: checks the manifest, knows the done ids, writes parts.

    Args:
        out: the folder (created).
        query_hash: sha256 of the query file (or of the queries' canonical JSON).
        batch_seed: the batch seed.
        info: more manifest entries (source, count, code version ...).
        rows_per_part: rows buffered before a part is written.
        seconds_per_part: a part is also written when the oldest buffered row is this old, s.

    The store holds the folder's lock (:data:`LOCK`) from its construction until :meth:`close`.

    Raises (in the constructor, before any work):
        InvalidParameterError: ``out`` is a file, or holds parts but no manifest.
        DatasetMismatchError: the manifest names another query hash or batch seed.
        OutputError: another run is writing into ``out``.
    """

    def __init__(self, out: str | Path, query_hash: str, batch_seed: int, info: dict[str, object] | None = None,
                 rows_per_part: int = 1000, seconds_per_part: float = 30.0) -> None:
        self.out = Path(out)
        if rows_per_part < 1:
            raise InvalidParameterError(f"rows_per_part must be >= 1, got {rows_per_part!r}")
        self.rows_per_part, self.seconds_per_part = int(rows_per_part), float(seconds_per_part)
        check_folder(self.out, query_hash, batch_seed)
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"--out: cannot create {self.out}: {exc.strerror or exc}") from None
        self._lock = FolderLock(self.out, LOCK, "--out", "batch run")
        try:
            manifest = check_folder(self.out, query_hash, batch_seed)  # again: another run may have written it
            if manifest is None:
                manifest = {"format": FORMAT, "query_hash": query_hash, "batch_seed": batch_seed,
                            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **(info or {})}
            self.manifest = manifest
            if not (self.out / MANIFEST).is_file():  # new, or a folder of an earlier version: rename it
                write_text(self.out / MANIFEST, json.dumps(self.manifest, indent=2, default=str) + "\n")
                (self.out / OLD_MANIFEST).unlink(missing_ok=True)
            for stale in self.out.glob(".part-*.tmp"):  # left by a run killed while writing a part
                stale.unlink(missing_ok=True)
        except BaseException:
            self._lock.release()
            raise
        self.run = uuid.uuid4().hex[:12]
        self._buffer: list[dict[str, object]] = []
        self._since = 0.0
        self._n = 0
        self.written = 0

    def done_ids(self) -> set[str]:
        """Ids already in a part.

        Raises:
            InvalidParameterError: an id in more than one row (a damaged folder; resuming would hide it).
        """
        done: set[str] = set()
        for p in part_files(self.out):
            ids = pq.read_table(p, columns=["id"]).column("id").to_pylist()
            twice = done.intersection(ids) or {i for i, n in Counter(ids).items() if n > 1}
            if twice:
                raise InvalidParameterError(f"--out {self.out} is damaged: id {sorted(twice)[0]!r} appears in "
                                            f"more than one row ({p.name}); remove the duplicate parts or use "
                                            "another folder")
            done.update(ids)
        return done

    def close(self) -> None:
        """Write what is buffered and release the folder's lock."""
        try:
            self.flush()
        finally:
            self._lock.release()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add(self, row: dict[str, object]) -> None:
        """Buffer one row; writes a part when the buffer is full or old."""
        if not self._buffer:
            self._since = time.monotonic()
        self._buffer.append(row)
        if len(self._buffer) >= self.rows_per_part or time.monotonic() - self._since >= self.seconds_per_part:
            self.flush()

    def flush(self) -> Path | None:
        """Write the buffered rows as one part (atomically); ``None`` when there was nothing."""
        if not self._buffer:
            return None
        table = pa.Table.from_pylist(self._buffer, schema=SCHEMA)
        path = self.out / f"part-{self.run}-{self._n:06d}.parquet"
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
        self._n += 1
        self.written += len(self._buffer)
        self._buffer = []
        return path


__all__ = ["DatasetMismatchError", "LOCK", "MANIFEST", "OLD_MANIFEST", "ResultStore", "SCHEMA", "TIMING_COLUMNS",
           "check_folder", "load_results", "manifest_path", "part_files"]
