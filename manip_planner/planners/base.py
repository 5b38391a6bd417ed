"""The planner protocol: what :func:`manip_planner.solve` needs of a planner object."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from manip_planner.planners.rrt_connect import PlannerOutput
    from manip_planner.query.budget import BudgetClock
    from manip_planner.spaces.base import PlanningSpace


@runtime_checkable
class Planner(Protocol):
    """A planner grows a solution from ``start`` to ``goal`` (both valid states) within a running budget.

    ``goal_roots`` are further valid goal states; ``goal_sampler`` (called every ``goal_sample_interval``
    iterations with the start tree's nodes) may return one more. All randomness comes from ``rng``.
    """

    def solve(
        self,
        space: PlanningSpace,
        start: np.ndarray,
        goal: np.ndarray,
        rng: np.random.Generator,
        clock: BudgetClock,
        *,
        goal_roots: Sequence[np.ndarray] = (),
        goal_sampler: Callable[[np.ndarray], np.ndarray | None] | None = None,
        goal_sample_interval: int = ...,
    ) -> PlannerOutput: ...


__all__ = ["Planner"]
