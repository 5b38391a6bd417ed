"""Steering: where EXTEND places a new node on the way from a tree node to a target.

Choose the behaviour by choosing the object: :class:`StraightSteering` for
plain RRT-Connect, :class:`APFSteering` for the potential-field-guided variant.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from manip_planner.errors import InvalidParameterError, check_positive
from manip_planner.spaces.base import APFParams, PlanningSpace, unit


class Steering(Protocol):
    """Steering rule. ``step_size`` is in space units (rad for arms); ``None`` means the space's default."""

    @property
    def step_size(self) -> float | None: ...

    def steer(
        self, space: PlanningSpace, q_near: np.ndarray, target: np.ndarray, tree_goal: np.ndarray, step: float
    ) -> np.ndarray:
        """New state at most ``step`` from ``q_near``; ``target`` is farther than ``step``."""
        ...


def _check_step(step_size: float | None) -> None:
    if step_size is not None:
        check_positive("step_size", step_size)


@dataclass(frozen=True)
class StraightSteering:
    """Move ``step_size`` straight toward the target (Kuffner and LaValle)."""

    step_size: float | None = None

    def __post_init__(self) -> None:
        _check_step(self.step_size)

    def steer(self, space, q_near, target, tree_goal, step):
        return q_near + step * unit(target - q_near)


class Attraction(enum.Enum):
    """What attracts an APF step, and how.

    ``SAMPLE``: only the random sample (or the other tree's node in CONNECT), as the
    space's unit attraction ``C * unit(target - q)`` (for an arm, blended with the
    end effector's pull).
    ``SAMPLE_AND_GOAL``: the sample plus the tree's own goal (the other tree's
    root), to make the growth less blind.
    ``AS_WRITTEN``: the study's formula literally, ``C * (target - q) + K * unit(rep)``:
    the attraction grows with the distance to the target (joint space; no end-effector term).
    """

    SAMPLE = "sample"
    SAMPLE_AND_GOAL = "sample_and_goal"
    AS_WRITTEN = "as_written"


@dataclass(frozen=True)
class APFSteering:
    """Step along the normalised net APF force (Zhu et al.).

    The net force is ``C * att(target) [+ C * goal_weight * att(goal)] + K * unit(rep)``;
    the new node is ``q_near + step * unit(net)``, clipped to the bounds.

    Attributes:
        step_size: step in space units; ``None`` for the space's default.
        params: gains C, K and radius R; ``None`` for the space's defaults.
        attraction: what attracts (see :class:`Attraction`).
        goal_weight: weight of the goal attraction relative to the sample's (``SAMPLE_AND_GOAL`` only).
    """

    step_size: float | None = None
    params: APFParams | None = None
    attraction: Attraction = Attraction.SAMPLE
    goal_weight: float = 0.5

    def __post_init__(self) -> None:
        _check_step(self.step_size)
        if not isinstance(self.attraction, Attraction):
            valid = ", ".join(a.value for a in Attraction)
            raise InvalidParameterError(f"attraction must be an Attraction ({valid}), got {self.attraction!r}")
        check_positive("goal_weight", self.goal_weight, allow_zero=True)

    def steer(self, space, q_near, target, tree_goal, step):
        params = self.params if self.params is not None else space.default_apf_params()
        if self.attraction is Attraction.AS_WRITTEN:
            force = params.attraction_gain * (target - q_near)
            if params.repulsion_gain > 0.0:
                force = force + params.repulsion_gain * unit(space.repulsion(q_near, params.influence_radius))
        else:
            goal = tree_goal if self.attraction is Attraction.SAMPLE_AND_GOAL else None
            force = space.apf_force(q_near, target, params, goal=goal, goal_weight=self.goal_weight)
        direction = unit(force)
        if not direction.any():
            direction = unit(target - q_near)
        return space.clip(q_near + step * direction)
