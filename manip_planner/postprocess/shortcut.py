"""Path shortening: the shortest route over the graph of collision-free shortcuts (lazy A*).

The path is densified so that shortcuts may start in the middle of long
segments. Every pair of states is a candidate edge weighted by its length;
the consecutive edges of the input are known to be valid, so a route always
exists and the result is never longer than the input.

Edges are checked lazily: the search pops candidate edges in order of the
route cost they would give and checks an edge only when it would settle a
state (Lazy Weighted A* with weight 1: priority = route cost so far + the
straight-line distance to the last state). That heuristic is consistent, so
the route is the shortest one, the same as Dijkstra's (zero heuristic) would
find, while only the states that can lie on a shorter route are settled; far
fewer than the n^2 / 2 candidate motions are checked.

A path with more than ``max_points`` waypoints (the planner's CONNECT step can
build chains of ~10^4 nodes) is shortened in windows of ``max_points``
consecutive waypoints, again and again on the shorter result, with the windows
shifted by half a window on every other round, until it fits in one window. So
memory stays O(max_points^2) and the time per window is bounded, whatever the
input's size. The search looks at the clock at every step; once the budget is
gone it stops, and windows not yet shortened are kept as they are.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from manip_planner.query.budget import BudgetClock
from manip_planner.errors import check_positive
from manip_planner.paths import densify
from manip_planner.spaces.base import PlanningSpace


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
        width = max(3, int(self.max_points))
        rounds = stalled = 0
        while len(path) > width and stalled < 2 and not clock.exhausted():
            shorter = _windowed(space, path, width, (width // 2) * (rounds % 2), clock)
            rounds += 1
            stalled = stalled + 1 if len(shorter) == len(path) else 0  # two rounds without progress: stop
            path = shorter
        if len(path) > width or clock.exhausted():
            return path.copy()
        step = self.densify_step if self.densify_step is not None else space.default_step_size
        pts = densify(path, step, width)
        return pts[_lazy_route(space, pts, clock)]


def _windowed(space: PlanningSpace, path: np.ndarray, width: int, offset: int, clock: BudgetClock) -> np.ndarray:
    """One round: shorten ``path[a : a + width]`` for consecutive windows (the first one ``offset``
    long when ``offset > 0``); windows left when the budget runs out are kept unchanged."""
    n = len(path)
    cuts = [0] + list(range(offset if offset > 0 else width - 1, n - 1, width - 1)) + [n - 1]
    cuts = sorted(set(cuts))
    pieces = [path[:1]]
    for a, b in zip(cuts[:-1], cuts[1:]):
        window = path[a : b + 1]
        if len(window) > 2 and not clock.exhausted():
            window = window[_lazy_route(space, window, clock)]
        pieces.append(window[1:])
    return np.concatenate(pieces)


def _lazy_route(space: PlanningSpace, pts: np.ndarray, clock: BudgetClock) -> list[int]:
    """Shortest route from the first to the last state, checking an edge only when it is popped.

    The clock is polled at every step; when the budget runs out the route is
    the input itself (all its edges are consecutive, so known valid).
    """
    diff = pts[:, None, :] - pts[None, :, :]
    length = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    n = len(pts)
    h = length[:, n - 1]  # straight-line distance to the goal: admissible and consistent
    settled = np.zeros(n, dtype=bool)
    pred = np.full(n, -1, dtype=np.int64)
    heap: list[tuple[float, float, int, int]] = [(h[0], 0.0, 0, -1)]
    out_of_time = False
    while heap:
        if not out_of_time and clock.exhausted():
            out_of_time = True
            break
        _, cost, v, u = heapq.heappop(heap)
        if settled[v]:
            continue
        if u >= 0 and abs(u - v) > 1:  # consecutive edges are known valid
            if not space.is_motion_valid(pts[u], pts[v]):
                continue
        settled[v] = True
        pred[v] = u
        if v == n - 1:
            break
        open_ = np.flatnonzero(~settled)
        costs = cost + length[v, open_]
        for w, c, f in zip(open_.tolist(), costs.tolist(), (costs + h[open_]).tolist()):
            heapq.heappush(heap, (f, c, w, v))
    if out_of_time:
        return list(range(n))  # the budget is gone: keep the input
    route = [n - 1]
    while route[-1] != 0:
        route.append(int(pred[route[-1]]))
    return route[::-1]
