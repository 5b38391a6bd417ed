"""Reading a rerun recording back: every entity of an ``.rrd`` file as Arrow record batches.

Used by the tests and the documentation's renderer to check what a recording holds, with rerun's own reader.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
from rerun import chunk

from manip_planner.errors import RecordingError


@dataclass
class RecordedEntity:
    """All chunks of one entity read back from an ``.rrd`` file.

    Attributes:
        path: entity path, without the leading ``/``.
        batches: the chunks as Arrow record batches, in file order.
    """

    path: str
    batches: list[pa.RecordBatch] = field(default_factory=list)

    @property
    def num_rows(self) -> int:
        """Rows over all chunks (static and temporal)."""
        return sum(b.num_rows for b in self.batches)

    @property
    def columns(self) -> set[str]:
        """Every column name seen (components such as ``Points2D:positions`` and timelines such as ``iteration``)."""
        return {n for b in self.batches for n in b.schema.names}

    def column(self, name: str) -> list[Any]:
        """The values of one column over every chunk that has it, one entry per row (Python objects).

        Duration timelines (``time``) come back as float seconds; sequence timelines as ints.
        """
        out: list[Any] = []
        for b in self.batches:
            if name in b.schema.names:
                col = b.column(name)
                if pa.types.is_duration(col.type):
                    ns = col.cast(pa.int64()).to_pylist()
                    out.extend(None if v is None else v / 1e9 for v in ns)
                else:
                    out.extend(col.to_pylist())
        return out

    def rows_with(self, name: str) -> int:
        """Rows whose chunk has column ``name``."""
        return sum(b.num_rows for b in self.batches if name in b.schema.names)


def read_recording(path: str | os.PathLike[str]) -> dict[str, RecordedEntity]:
    """Read an ``.rrd`` file back with rerun's own reader: entity path (no leading ``/``) -> :class:`RecordedEntity`.

    Only the recording store is read (not the blueprint). Entities that rerun adds itself
    (``__properties``) are included under their own names.

    Raises:
        RecordingError: the file does not exist or is not a rerun recording.
    """
    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"no recording at {p}")
    try:
        stream = chunk.RrdReader(p).stream()
        out: dict[str, RecordedEntity] = {}
        for c in stream:
            key = str(c.entity_path).lstrip("/")
            out.setdefault(key, RecordedEntity(key)).batches.append(c.to_record_batch())
    except (ValueError, OSError, RuntimeError) as exc:
        raise RecordingError(f"cannot read recording {p}: {exc}") from None
    return out


__all__ = ["RecordedEntity", "read_recording"]
