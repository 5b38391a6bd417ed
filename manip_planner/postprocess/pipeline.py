"""Post-processing as an ordered list of passes, each with its own settings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from manip_planner.query.budget import BudgetClock
from manip_planner.postprocess.bspline import BSplineSmoothing
from manip_planner.postprocess.shortcut import DijkstraShortcut
from manip_planner.spaces.base import PlanningSpace


class PathPass(Protocol):
    """One post-processing step.

    ``stage`` names the output in results (``"shortened"``, ``"smoothed"``).
    ``apply`` takes a valid ``(N, dof)`` path with exact endpoints and returns a
    valid path with the same endpoints. When the clock runs out it returns the
    best valid path it has (at worst its input).
    """

    @property
    def stage(self) -> str: ...

    def apply(self, space: PlanningSpace, path: np.ndarray, clock: BudgetClock) -> np.ndarray: ...


@dataclass(frozen=True)
class Pipeline:
    """Passes applied in order. The default is Dijkstra shortening then B-spline smoothing."""

    passes: tuple[PathPass, ...] = field(default_factory=lambda: _default_passes())

    def __iter__(self):
        return iter(self.passes)


def _default_passes() -> tuple[PathPass, ...]:
    return (DijkstraShortcut(), BSplineSmoothing())


NO_POSTPROCESSING = Pipeline(passes=())
