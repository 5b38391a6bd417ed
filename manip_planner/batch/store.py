"""The results of a batch: Parquet parts in one folder, a manifest, and resuming.

Layout of ``OUT/``::

    manifest.json                   # the query source's hash, the batch seed, the code version
    part-<run>-<n>.parquet          # result rows (one per query), schema SCHEMA

Every file is written to a temporary file in the same folder and renamed
(``os.replace``), so a part is either whole or absent, even after SIGKILL.
A run on a folder that holds parts reads their ``id`` columns and skips those
queries; rows not yet in a part when a run dies are simply planned again.
A folder whose manifest names another query source (a different hash) or
another batch seed is refused before any work.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
import uuid
from pathlib import Path

from manip_planner.errors import InvalidParameterError
from manip_planner.extras import require_extra

require_extra("batch", "manip_planner.batch.store (Parquet results)", ("pyarrow",))

import pyarrow as pa  # noqa: E402  (after the check, so that a missing pyarrow is named with its extra)
import pyarrow.compute as pc  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

MANIFEST = "manifest.json"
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


def _atomic_write(path: Path, write) -> None:
    """Call ``write(tmp_path)`` on a temporary file next to ``path``, then rename it to ``path``."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
    manifest_path = out / MANIFEST
    if not manifest_path.is_file():
        if out.is_dir() and part_files(out):
            raise InvalidParameterError(f"--out {out} holds result parts but no {MANIFEST}; refusing to mix")
        return None
    try:
        manifest = json.loads(manifest_path.read_text())
    except ValueError as exc:
        raise InvalidParameterError(f"{manifest_path}: is not valid JSON ({exc})") from None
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

    Raises (in the constructor, before any work):
        InvalidParameterError: ``out`` is a file, or holds parts but no manifest.
        DatasetMismatchError: the manifest names another query hash or batch seed.
    """

    def __init__(self, out: str | Path, query_hash: str, batch_seed: int, info: dict[str, object] | None = None,
                 rows_per_part: int = 1000, seconds_per_part: float = 30.0) -> None:
        self.out = Path(out)
        if rows_per_part < 1:
            raise InvalidParameterError(f"rows_per_part must be >= 1, got {rows_per_part!r}")
        self.rows_per_part, self.seconds_per_part = int(rows_per_part), float(seconds_per_part)
        manifest = check_folder(self.out, query_hash, batch_seed)
        manifest_path = self.out / MANIFEST
        if manifest is not None:
            self.manifest = manifest
        else:
            self.out.mkdir(parents=True, exist_ok=True)
            self.manifest = {"format": FORMAT, "query_hash": query_hash, "batch_seed": batch_seed,
                             "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **(info or {})}
            text = json.dumps(self.manifest, indent=2, default=str) + "\n"
            _atomic_write(manifest_path, lambda p: p.write_text(text))
        for stale in self.out.glob(".part-*.tmp"):  # left by a run killed while writing a part
            stale.unlink(missing_ok=True)
        self.run = uuid.uuid4().hex[:12]
        self._buffer: list[dict[str, object]] = []
        self._since = 0.0
        self._n = 0
        self.written = 0

    def done_ids(self) -> set[str]:
        """Ids already in a part."""
        done: set[str] = set()
        for p in part_files(self.out):
            done.update(pq.read_table(p, columns=["id"]).column("id").to_pylist())
        return done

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
        _atomic_write(path, lambda p: pq.write_table(table, p))
        self._n += 1
        self.written += len(self._buffer)
        self._buffer = []
        return path


__all__ = ["DatasetMismatchError", "MANIFEST", "ResultStore", "check_folder", "SCHEMA", "TIMING_COLUMNS", "load_results", "part_files"]
