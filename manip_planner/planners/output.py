"""What a planner hands to the query runner (:class:`PlannerOutput`), and how a path is read off two trees."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manip_planner.planners.tree import Tree
from manip_planner.query.result import Status, TreeData


@dataclass
class PlannerOutput:
    """What a planner hands to the query runner: a status, the raw path and the trees.

    ``goal_index`` is the goal root the path ends at (0: ``goal``, then ``goal_roots``, then
    sampled roots, in the order added); ``goal_roots`` is how many roots the goal tree had.
    """

    status: Status
    path: np.ndarray | None
    trees: tuple[TreeData, ...]
    iterations: int
    nearest_queries: int
    message: str = ""
    goal_index: int | None = None
    goal_roots: int = 1



def joined_path(t_start: Tree, t_goal: Tree, extended_start: bool, i_a: int, i_b: int) -> tuple[np.ndarray, int]:
    """The path from the start root to a goal root through the connection of node ``i_a`` of the tree just
    extended (the start tree when ``extended_start``) and the equal node ``i_b`` of the other, and the index of
    the goal root it ends at."""
    ta, tb = (t_start, t_goal) if extended_start else (t_goal, t_start)
    pa = ta.path_to_root(i_a)[::-1]
    pb = tb.path_to_root(i_b)[1:]  # node i_b equals node i_a
    path = np.concatenate([pa, pb]) if extended_start else np.concatenate([pb[::-1], pa[::-1]])
    return path, t_goal.root_of(i_b if extended_start else i_a)


__all__ = ["PlannerOutput", "joined_path"]
