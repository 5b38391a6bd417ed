"""The state validity checker: what "valid" means for one state, and a true lower bound of its clearance.

OMPL's ``StateValidityChecker``, split out of the planning space so that it
can be tested alone and handed, as one object, to every consumer (our
planners, post-processing, verification and the OMPL baseline).

A checker decides validity of states that are already inside the state
space's bounds; bounds are the state space's business.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.collision.mujoco import CollisionChecker


@runtime_checkable
class StateValidityChecker(Protocol):
    """Validity of states (collision-free), one or a batch at a time.

    Attributes:
        state_checks: states checked so far (monotonic; every state counts once per call).
    """

    state_checks: int

    def is_valid(self, q: np.ndarray) -> bool:
        """True when the in-bounds state ``q`` ``(dof,)`` is collision-free."""
        ...

    def are_valid(self, qs: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: validity of every row of ``qs`` ``(N, dof)``."""
        ...

    def all_valid(self, qs: np.ndarray) -> bool:
        """True when every row is valid; rows are checked in the given order, stopping at the first invalid one."""
        ...


@runtime_checkable
class ClearanceChecker(StateValidityChecker, Protocol):
    """A checker that also bounds the distance to collision from below.

    ``clearances`` gives, per state, a true lower bound (m) of the distance from
    the robot to the obstacles and of the distance within its checked self pairs;
    a negative value means the state is invalid. A bound of 0 for a valid state is
    allowed (nothing is proven), never one above the true distance.
    """

    def clearance(self, q: np.ndarray) -> float:
        """``min(obstacle, self)`` lower bound (m) at ``q``; negative when ``q`` is invalid."""
        ...

    def clearances(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(obstacle (N,), self (N,))`` lower bounds (m) for the rows of ``qs``; negative rows are invalid."""
        ...


@runtime_checkable
class PaddedChecker(ClearanceChecker, Protocol):
    """A clearance checker whose valid states keep a padding from the obstacles, decided by MuJoCo.

    Attributes:
        padding: the distance (m) every valid state keeps from the obstacles.
        narrow: the zero-margin MuJoCo checker behind it (:class:`~manip_planner.collision.mujoco.CollisionChecker`).
        narrow_checks: states that reached MuJoCo so far.
    """

    padding: float
    narrow: CollisionChecker
    narrow_checks: int

    def with_padding(self, padding: float) -> "PaddedChecker":
        """This checker at another padding (m)."""
        ...


@runtime_checkable
class ExplainingChecker(Protocol):
    """A checker that names the pairs in collision at a state (for messages)."""

    def explain(self, q: np.ndarray) -> str:
        """Names of the pairs in collision at ``q`` ("" when free)."""
        ...


__all__ = ["ClearanceChecker", "ExplainingChecker", "PaddedChecker", "StateValidityChecker"]
