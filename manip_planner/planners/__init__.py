"""Planners and their registry.

``make_planner("apf-rrt-connect")`` and ``make_planner("rrt-connect")`` build
the two planners by name; both are :class:`RRTConnect` with different steering.
"""

from __future__ import annotations

from collections.abc import Callable

import inspect

from manip_planner.errors import InvalidParameterError, UnknownNameError
from manip_planner.planners.nearest import BruteForceNeighbors, KDTreeNeighbors, NearestNeighbors
from manip_planner.planners.rrt_connect import ExtendResult, PlannerOutput, RRTConnect, apf_rrt_connect, baseline
from manip_planner.planners.steering import APFSteering, Attraction, Steering, StraightSteering
from manip_planner.planners.tree import Tree

PLANNERS: dict[str, Callable[..., RRTConnect]] = {
    "apf-rrt-connect": apf_rrt_connect,
    "rrt-connect": baseline,
}


def make_planner(name: str, **settings: object) -> RRTConnect:
    """Build a planner by registry name; ``settings`` go to its factory."""
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise UnknownNameError("planner", name, PLANNERS) from None
    valid = list(inspect.signature(factory).parameters)
    unknown = sorted(set(settings) - set(valid))
    if unknown:
        raise InvalidParameterError(
            f"planner {name!r} has no setting {', '.join(map(repr, unknown))}; valid settings: {', '.join(valid)}"
        )
    return factory(**settings)


__all__ = [
    "APFSteering",
    "Attraction",
    "BruteForceNeighbors",
    "ExtendResult",
    "KDTreeNeighbors",
    "NearestNeighbors",
    "PLANNERS",
    "PlannerOutput",
    "RRTConnect",
    "Steering",
    "StraightSteering",
    "Tree",
    "apf_rrt_connect",
    "baseline",
    "make_planner",
]
