"""Nearest-neighbour search over a tree's nodes: the :class:`NearestNeighbors` protocol, an exact
brute-force scan and an exact k-d tree (scipy's cKDTree) with a brute-force tail.

The nodes are an append-only ``(n, dof)`` array owned by the tree: rows are added at the end and
never change, so an index may cache a structure over a prefix of the rows.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from manip_planner.errors import InvalidParameterError

#: Tree size from which :class:`KDTreeNeighbors` answers with its k-d tree (below it, the scan).
#: Measured by ``benchmarks/nearest_neighbors.py`` (CPU time per query while the tree grows, the
#: rebuilds included; ``results/nearest_neighbors/crossover.json``): in 7 dimensions the k-d tree
#: with its tail took 0.44x the scan's time at 256-511 nodes, 1.05x at 1024-2047, 1.74x at
#: 2048-4095, 4.8x at 8192-16383 (2 dimensions: 0.93x, 1.55x, 2.7x at 1024, 2048, 4096). So the
#: crossover is between 1,000 and 2,000 nodes, and the k-d tree takes over from 2,048.
KD_TREE_MIN_SIZE = 2048

#: Largest unindexed tail, as a fraction of the rows the k-d tree covers, before it is rebuilt.
#: Measured: rebuilding only at power-of-two sizes (1.0) gave 2.06x the scan's speed at 8192-16383
#: nodes in 7 dimensions, 0.25 gave 3.97x, 0.125 4.80x, 0.0625 5.28x (but slower below 4,096 nodes).
KD_TREE_TAIL_FRACTION = 0.125


class NearestNeighbors(Protocol):
    """Finds the row of an append-only node array nearest to a query (Euclidean)."""

    def nearest(self, nodes: np.ndarray, q: np.ndarray) -> int:
        """Index of the row of ``nodes`` (``(n, dof)``, n >= 1) nearest to ``q`` (``(dof,)``).

        Between two calls ``nodes`` may only have grown by rows appended at the end.
        """
        ...


def _scan(nodes: np.ndarray, q: np.ndarray) -> tuple[int, float]:
    """Index of the nearest row and its squared distance (the first one on ties)."""
    diff = nodes - q
    d2 = np.einsum("ij,ij->i", diff, diff)
    i = int(np.argmin(d2))
    return i, float(d2[i])


class BruteForceNeighbors:
    """Exact linear scan (vectorised); the first of equally near rows wins."""

    def nearest(self, nodes: np.ndarray, q: np.ndarray) -> int:
        return _scan(nodes, q)[0]


class KDTreeNeighbors:
    """Exact search with a cKDTree over a prefix of the rows and a brute-force scan of the rest.

    The k-d tree is rebuilt over all rows whenever the tail it does not cover reaches
    ``tail_fraction`` times the prefix it covers, so the rows covered grow geometrically from
    ``min_size`` on (``tail_fraction=1``: at power-of-two multiples of ``min_size``) and each
    query scans at most ``tail_fraction`` x the covered rows. Below ``min_size`` rows every
    query is a plain scan. On ties between the k-d tree and the tail the lower index wins; ties
    inside the k-d tree are cKDTree's choice.
    """

    def __init__(self, min_size: int = KD_TREE_MIN_SIZE, tail_fraction: float = KD_TREE_TAIL_FRACTION) -> None:
        if not tail_fraction > 0:
            raise InvalidParameterError(f"tail_fraction must be > 0, got {tail_fraction!r}")
        self.min_size = max(1, int(min_size))
        self.tail_fraction = float(tail_fraction)
        self._kd: cKDTree | None = None
        self._covered = 0  # rows in the k-d tree
        self.builds = 0

    def nearest(self, nodes: np.ndarray, q: np.ndarray) -> int:
        n = len(nodes)
        if n < self.min_size:
            return _scan(nodes, q)[0]
        if self._kd is None or n - self._covered >= self.tail_fraction * self._covered:
            self._kd, self._covered = cKDTree(nodes), n
            self.builds += 1
        dist, i_kd = self._kd.query(q)
        if self._covered == n:
            return int(i_kd)
        i_tail, d2_tail = _scan(nodes[self._covered :], q)
        return int(i_kd) if float(dist) ** 2 <= d2_tail else self._covered + i_tail


__all__ = ["KD_TREE_MIN_SIZE", "KD_TREE_TAIL_FRACTION", "BruteForceNeighbors", "KDTreeNeighbors", "NearestNeighbors"]
