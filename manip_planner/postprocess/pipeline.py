"""Post-processing as an ordered list of passes, each with its own settings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from manip_planner.budget import BudgetClock
from manip_planner.space import PlanningSpace


class PathPass(Protocol):
    """One post-processing step.

    ``stage`` names the output in results (``"shortened"``, ``"smoothed"``).
    ``apply`` takes a valid ``(N, dof)`` path with exact endpoints and returns a
    valid path with the same endpoints. When the clock runs out it returns the
    best valid path it has (at worst its input).
    """

    stage: str

    def apply(self, space: PlanningSpace, path: np.ndarray, clock: BudgetClock) -> np.ndarray: ...


def densify(path: np.ndarray, max_step: float, max_points: int | None = None) -> np.ndarray:
    """Insert states so that no segment is longer than ``max_step``.

    Original waypoints are kept. If that would exceed ``max_points`` states,
    the step grows to fit (never below the original waypoints).
    """
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if max_points is not None:
        total = float(seg.sum())
        budget_pts = max(max_points - len(path), 0)
        if total > 0 and np.ceil(seg / max_step).sum() - len(seg) > budget_pts:
            max_step = max(max_step, total / max(budget_pts, 1))
    pieces = [path[:1]]
    for a, b, L in zip(path[:-1], path[1:], seg):
        n = max(1, int(np.ceil(L / max_step)))
        t = np.arange(1, n + 1)[:, None] / n
        piece = a + t * (b - a)
        piece[-1] = b  # keep the original waypoint bit for bit
        pieces.append(piece)
    return np.concatenate(pieces)


@dataclass(frozen=True)
class Pipeline:
    """Passes applied in order. The default is Dijkstra shortening then B-spline smoothing."""

    passes: tuple[PathPass, ...] = field(default_factory=lambda: _default_passes())

    def __iter__(self):
        return iter(self.passes)


def _default_passes() -> tuple[PathPass, ...]:
    from manip_planner.postprocess.bspline import BSplineSmoothing
    from manip_planner.postprocess.shortcut import DijkstraShortcut

    return (DijkstraShortcut(), BSplineSmoothing())


NO_POSTPROCESSING = Pipeline(passes=())
