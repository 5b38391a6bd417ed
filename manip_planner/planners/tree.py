"""An array-backed search tree: add a node, find the nearest node, walk to the root."""

from __future__ import annotations

import numpy as np

from manip_planner.planners.nearest import KDTreeNeighbors, NearestNeighbors
from manip_planner.query.result import TreeData


class Tree:
    """Nodes in a growing ``(capacity, dof)`` array with a parent index per node.

    Nearest-neighbour search is exact and goes through a :class:`NearestNeighbors` object
    (default :class:`KDTreeNeighbors`: a vectorised brute-force scan below
    :data:`~manip_planner.planners.nearest.KD_TREE_MIN_SIZE` nodes, a k-d tree with a scanned
    tail above; ``benchmarks/nearest_neighbors.py`` measures where the k-d tree starts to pay).

    A tree may have several roots (a goal tree rooted at several goal
    configurations): :meth:`add_root` adds one, :attr:`roots` lists their node
    indices, and :attr:`root` stays the first.
    """

    def __init__(self, root: np.ndarray, capacity: int = 1024, neighbors: NearestNeighbors | None = None) -> None:
        root = np.asarray(root, dtype=float)
        self.dof = root.shape[0]
        self._nodes = np.empty((capacity, self.dof))
        self._parents = np.empty(capacity, dtype=np.int64)
        self._iters = np.empty(capacity, dtype=np.int64)
        self._nodes[0] = root
        self._parents[0] = -1
        self._iters[0] = 0
        self.size = 1
        self.nearest_queries = 0
        self.roots: list[int] = [0]
        self.neighbors: NearestNeighbors = KDTreeNeighbors() if neighbors is None else neighbors

    @property
    def root(self) -> np.ndarray:
        return self._nodes[0]

    @property
    def nodes(self) -> np.ndarray:
        """View of the ``(size, dof)`` node array."""
        return self._nodes[: self.size]

    def node(self, i: int) -> np.ndarray:
        return self._nodes[i]

    def reserve(self, free: int) -> None:
        """Make room for at least ``free`` more nodes (the buffers grow by doubling)."""
        need = self.size + int(free)
        cap = self._nodes.shape[0]
        if need <= cap:
            return
        while cap < need:
            cap *= 2
        self._nodes = np.resize(self._nodes, (cap, self.dof))
        self._parents = np.resize(self._parents, cap)
        self._iters = np.resize(self._iters, cap)

    def buffers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The whole ``(capacity, dof)`` node, parent and iteration buffers, for compiled loops that append rows
        and then report the new size with :meth:`grown_to` (a later :meth:`reserve` may replace them)."""
        return self._nodes, self._parents, self._iters

    def grown_to(self, size: int, nearest_queries: int = 0) -> None:
        """A compiled loop appended rows to :meth:`buffers` up to ``size`` and made ``nearest_queries`` queries."""
        if not self.size <= size <= self._nodes.shape[0]:
            raise ValueError(f"a tree of {self.size} nodes (capacity {self._nodes.shape[0]}) cannot grow to {size}")
        self.size = int(size)
        self.nearest_queries += int(nearest_queries)

    def add(self, q: np.ndarray, parent: int, iteration: int = 0) -> int:
        """Append ``q`` as a child of ``parent``; return its index."""
        if self.size == self._nodes.shape[0]:
            self.reserve(1)
        i = self.size
        self._nodes[i] = q
        self._parents[i] = parent
        self._iters[i] = iteration
        self.size += 1
        return i

    def add_root(self, q: np.ndarray, iteration: int = 0) -> int:
        """Add ``q`` as a further root (no parent); return its node index."""
        i = self.add(np.asarray(q, dtype=float), -1, iteration)
        self.roots.append(i)
        return i

    def root_of(self, i: int) -> int:
        """Index in :attr:`roots` of the root that node ``i`` descends from."""
        while int(self._parents[i]) >= 0:
            i = int(self._parents[i])
        return self.roots.index(i)

    def nearest(self, q: np.ndarray) -> int:
        """Index of the node nearest to ``q`` (Euclidean)."""
        self.nearest_queries += 1
        return self.neighbors.nearest(self._nodes[: self.size], q)

    def path_to_root(self, i: int) -> np.ndarray:
        """``(k, dof)`` states from node ``i`` up to the root, inclusive."""
        idx = []
        while i >= 0:
            idx.append(i)
            i = int(self._parents[i])
        return self._nodes[idx].copy()

    def export(self) -> TreeData:
        """A copy of the tree for results and replay."""
        n = self.size
        return TreeData(self._nodes[:n].copy(), self._parents[:n].copy(), self._iters[:n].copy())
