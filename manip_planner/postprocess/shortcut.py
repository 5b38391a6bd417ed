"""Path shortening by Dijkstra over the graph of collision-free shortcuts.

The path is densified so that shortcuts may start in the middle of long
segments. Every pair of states is a candidate edge weighted by its length;
the consecutive edges of the input are known to be valid, so a route always
exists and the result is never longer than the input.

Edges are checked lazily: the search pops candidate edges in order of the
route cost they would give and checks an edge only when it would settle a
state (Lazy Weighted A*). The straight-line distance to the last state is a
consistent heuristic, so the search is Dijkstra's with the same optimal
result while settling only the states that can lie on a shorter route; far
fewer than the n^2 / 2 candidate motions are checked.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from manip_planner.budget import BudgetClock
from manip_planner.errors import check_positive
from manip_planner.postprocess.pipeline import densify
from manip_planner.space import PlanningSpace


@dataclass(frozen=True)
class DijkstraShortcut:
    """Settings of the shortening pass.

    Attributes:
        densify_step: longest segment after densification (space units);
            ``None`` for the space's default step size.
        max_points: cap on states after densification (the graph has up to
            ``max_points**2 / 2`` candidate edges).
    """

    densify_step: float | None = None
    max_points: int = 60
    stage: str = "shortened"

    def __post_init__(self) -> None:
        if self.densify_step is not None:
            check_positive("densify_step", self.densify_step)
        check_positive("max_points", self.max_points)

    def apply(self, space: PlanningSpace, path: np.ndarray, clock: BudgetClock) -> np.ndarray:
        if len(path) <= 2:
            return path.copy()
        step = self.densify_step if self.densify_step is not None else space.default_step_size
        pts = densify(path, step, self.max_points)
        diff = pts[:, None, :] - pts[None, :, :]
        length = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
        return pts[_lazy_route(space, pts, length, clock)]


def _lazy_route(space: PlanningSpace, pts: np.ndarray, length: np.ndarray, clock: BudgetClock) -> list[int]:
    """Shortest route from the first to the last state, checking an edge only when it is popped.

    When the budget runs out, unchecked edges other than the input's own
    consecutive edges count as invalid, so the result stays valid.
    """
    n = len(pts)
    h = length[:, n - 1]  # straight-line distance to the goal: admissible and consistent
    settled = np.zeros(n, dtype=bool)
    pred = np.full(n, -1, dtype=np.int64)
    heap: list[tuple[float, float, int, int]] = [(h[0], 0.0, 0, -1)]
    out_of_time = False
    while heap:
        _, cost, v, u = heapq.heappop(heap)
        if settled[v]:
            continue
        if u >= 0 and abs(u - v) > 1:  # consecutive edges are known valid
            if not out_of_time and clock.exhausted():
                out_of_time = True
            if out_of_time or not space.is_motion_valid(pts[u], pts[v]):
                continue
        settled[v] = True
        pred[v] = u
        if v == n - 1:
            break
        open_ = np.flatnonzero(~settled)
        costs = cost + length[v, open_]
        for w, c, f in zip(open_.tolist(), costs.tolist(), (costs + h[open_]).tolist()):
            heapq.heappush(heap, (f, c, w, v))
    route = [n - 1]
    while route[-1] != 0:
        route.append(int(pred[route[-1]]))
    return route[::-1]
