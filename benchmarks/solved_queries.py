"""The solved apf-rrt-connect queries of a MotionBenchMaker split (its defaults, seed per problem), for the
trajectory benchmarks (``blend_tuning.py``, ``trajectory_libraries.py``); this folder is on ``sys.path`` when
one of them runs."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from manip_planner import solve
from manip_planner.bench.problems import problem_seed, select_problems
from manip_planner.errors import InvalidStateError
from manip_planner.planners import make_planner
from manip_planner.query.budget import Budget


def solved_queries(split: str, budget: Budget) -> Iterator[tuple[object, object, object]]:
    """``(problem, space, result)`` per solved query of ``split`` (endpoints outside the limits skipped).
    An iteration cap with no time limit (``Budget(time_limit=None, max_iterations=...)``) makes the paths
    independent of the machine's load."""
    for prob in select_problems("mbm", split):
        space = prob.world()
        try:
            result = solve(space, np.array(prob.start), np.array(prob.goal), make_planner("apf-rrt-connect"), None,
                           seed=problem_seed(prob, 0), budget=budget)
        except InvalidStateError:
            continue
        if result.solved:
            yield prob, space, result
