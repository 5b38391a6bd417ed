"""Per-query seeds: a hash of the batch seed and the query id.

A query's seed depends on nothing else, so its result does not depend on the
engine, the number of workers, the order the queries run in, or on which other
queries are in the batch.
"""

from __future__ import annotations

import hashlib

from manip_planner.errors import InvalidParameterError


def check_batch_seed(seed: object) -> int:
    """``seed`` as a non-negative int, or :class:`InvalidParameterError`."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidParameterError(f"the batch seed must be a non-negative integer, got {seed!r}")
    return seed


def query_seed(batch_seed: int, query_id: str) -> int:
    """The seed of query ``query_id``: the first 8 bytes of ``sha256("{batch_seed}|{query_id}")``, as a
    non-negative 63-bit integer."""
    digest = hashlib.sha256(f"{check_batch_seed(batch_seed)}|{query_id}".encode()).digest()
    return int.from_bytes(digest[:8], "little") & 0x7FFF_FFFF_FFFF_FFFF


__all__ = ["check_batch_seed", "query_seed"]
