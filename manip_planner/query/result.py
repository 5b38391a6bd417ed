"""Outcomes of a query: :class:`Status` and the frozen :class:`PlanResult` record.

A :class:`PlanResult` is built once, when its query ends, and never changed afterwards: its
attributes cannot be assigned and its mappings (``paths``, ``stage_times``, ``stage_counts``) are
read-only. Code that needs a different result makes a new one with :func:`dataclasses.replace`.
"""

from __future__ import annotations

import copy
import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from manip_planner.errors import InvalidParameterError, PlanningFailedError
from manip_planner.paths import path_length
from manip_planner.query.budget import StopReason

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.query.goals import GoalReport


class Status(enum.Enum):
    """What a query ended with (after OMPL's PlannerStatus).

    ``SOLVED`` is the only success. Every other value is a failure with a reason.
    """

    SOLVED = "solved"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    TIMEOUT = "timeout"
    ITERATION_LIMIT = "iteration_limit"
    CHECK_LIMIT = "check_limit"
    CANCELLED = "cancelled"
    VERIFICATION_FAILED = "verification_failed"

    @property
    def solved(self) -> bool:
        return self is Status.SOLVED

    @classmethod
    def from_stop(cls, reason: StopReason) -> Status:
        """Map a budget :class:`StopReason` to a failure status."""
        return {
            StopReason.TIME: cls.TIMEOUT,
            StopReason.ITERATIONS: cls.ITERATION_LIMIT,
            StopReason.CHECKS: cls.CHECK_LIMIT,
            StopReason.CANCELLED: cls.CANCELLED,
        }[reason]


@dataclass(frozen=True)
class TreeData:
    """A search tree for replay.

    Attributes:
        nodes: ``(N, dof)`` states.
        parents: ``(N,)`` parent index of each node; the root has ``-1``.
        iterations: ``(N,)`` planner iteration at which each node was added.
    """

    nodes: np.ndarray
    parents: np.ndarray
    iterations: np.ndarray

    @property
    def size(self) -> int:
        return int(self.nodes.shape[0])


@dataclass(frozen=True)
class CheckCounts:
    """Work done by a stage or a query: state checks, motion checks, nearest-neighbour queries.

    ``exact_checks`` counts the state checks that reached an exact (narrow-phase)
    collision test, for worlds with a broad phase in front of it (the arms: MuJoCo's
    ``mj_collision`` or ``mj_geomDistance``); ``state_checks`` counts every state.
    """

    state_checks: int = 0
    motion_checks: int = 0
    nearest_queries: int = 0
    exact_checks: int = 0

    def __add__(self, other: CheckCounts) -> CheckCounts:
        return CheckCounts(
            self.state_checks + other.state_checks,
            self.motion_checks + other.motion_checks,
            self.nearest_queries + other.nearest_queries,
            self.exact_checks + other.exact_checks,
        )

    def __sub__(self, other: CheckCounts) -> CheckCounts:
        return CheckCounts(
            self.state_checks - other.state_checks,
            self.motion_checks - other.motion_checks,
            self.nearest_queries - other.nearest_queries,
            self.exact_checks - other.exact_checks,
        )


class FrozenDict(dict):
    """A ``dict`` that refuses every change after construction (it still pickles and copies).

    Used for the mappings of a frozen :class:`PlanResult`; ``dict(d)`` gives a mutable copy.
    """

    def _refuse(self, *args: object, **kwargs: object) -> None:
        raise TypeError(f"{type(self).__name__} is read-only; make a new one (dict(d) is a mutable copy)")

    __setitem__ = __delitem__ = __ior__ = _refuse  # type: ignore[assignment]
    clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]

    def __reduce__(self):
        return (type(self), (dict(self),))

    def __copy__(self) -> FrozenDict:
        return self

    def __deepcopy__(self, memo: dict) -> FrozenDict:
        return type(self)({k: copy.deepcopy(v, memo) for k, v in self.items()})


@dataclass(frozen=True)
class PlanResult:
    """Everything one query produced, built once when the query ends (frozen: see the module docstring).

    Only a solved result carries a final path: for every other status ``path`` is ``None`` and
    ``verified`` is False (the constructor refuses anything else), so a ``TIMEOUT`` result can never
    hold a verified path. The paths of the stages that ran stay in ``paths`` in every case.

    Attributes:
        status: how the query ended.
        planner: name of the planner that ran.
        start, goal: the query's endpoints, ``(dof,)``.
        paths: the path after each stage, in order: ``"raw"`` (the planner's), then one
            entry per post-processing pass (``"shortened"``, ``"smoothed"``), each ``(N, dof)``.
        path: the final verified path (the last stage that passed verification), or ``None``.
        stage_times: seconds per stage (``"plan"``, ``"shorten"``, ``"smooth"``, ``"verify"`` ...).
        stage_counts: :class:`CheckCounts` per stage.
        iterations: planner iterations (samples drawn).
        trees: the start tree and the goal tree, in that order.
        seed: the seed the query's generator was made from, if known.
        message: a human-readable reason for a failure, empty on success.
        verified: True when ``path`` passed the space's finer independent check.
        verification_fallbacks: the stages whose path failed that check, latest first (``("smoothed",)``: the
            smoothed path failed and ``path`` is an earlier stage's), and ``"start departure"`` /
            ``"goal departure"`` for a departure that failed it. Every path is certified, so any entry is a
            soundness failure of the certifier: benchmarks count it and the dev-split tests fail on it.
        goal_report: for goal objects (pose, position, set): the candidates tried, the one
            reached and the final pose error (:class:`~manip_planner.query.goals.GoalReport`); else ``None``.
    """

    status: Status
    planner: str
    start: np.ndarray
    goal: np.ndarray
    paths: Mapping[str, np.ndarray] = field(default_factory=FrozenDict)
    path: np.ndarray | None = None
    stage_times: Mapping[str, float] = field(default_factory=FrozenDict)
    stage_counts: Mapping[str, CheckCounts] = field(default_factory=FrozenDict)
    iterations: int = 0
    trees: tuple[TreeData, ...] = ()
    seed: int | None = None
    message: str = ""
    verified: bool = False
    goal_report: GoalReport | None = None
    verification_fallbacks: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("paths", "stage_times", "stage_counts"):
            value = getattr(self, name)
            if not isinstance(value, FrozenDict):
                object.__setattr__(self, name, FrozenDict(value))
        object.__setattr__(self, "trees", tuple(self.trees))
        object.__setattr__(self, "verification_fallbacks", tuple(str(x) for x in self.verification_fallbacks))
        if not isinstance(self.status, Status):
            raise InvalidParameterError(f"status must be a Status, got {self.status!r}")
        if not self.status.solved and (self.path is not None or self.verified):
            raise InvalidParameterError(
                f"a {self.status.value} result cannot carry a final path "
                "(path and verified are for solved results only)"
            )
        if self.verified and self.path is None:
            raise InvalidParameterError("verified=True needs a path")

    @property
    def solved(self) -> bool:
        return self.status.solved

    @property
    def raw_path(self) -> np.ndarray | None:
        """The planner's path before post-processing."""
        return self.paths.get("raw")

    @property
    def shortened_path(self) -> np.ndarray | None:
        """The path after Dijkstra shortening, if that pass ran."""
        return self.paths.get("shortened")

    @property
    def total_time(self) -> float:
        """Seconds spent over all stages."""
        return float(sum(self.stage_times.values()))

    @property
    def tree_sizes(self) -> tuple[int, ...]:
        return tuple(t.size for t in self.trees)

    @property
    def counts(self) -> CheckCounts:
        """Total work over all stages."""
        total = CheckCounts()
        for c in self.stage_counts.values():
            total = total + c
        return total

    @property
    def length(self) -> float:
        """Length of the final path in space units (``nan`` when unsolved)."""
        return path_length(self.path)

    def raise_for_status(self) -> PlanResult:
        """Return self if solved, else raise :class:`PlanningFailedError` with the reason."""
        if not self.solved:
            raise PlanningFailedError(f"{self.planner}: {self.status.value}: {self.message}".rstrip(": "))
        return self

    def summary(self) -> dict[str, object]:
        """A JSON-ready summary (no trees)."""

        def arr(a: np.ndarray | None):
            return None if a is None else np.asarray(a).tolist()

        return {
            "status": self.status.value,
            "planner": self.planner,
            "seed": self.seed,
            "message": self.message,
            "verified": self.verified,
            "verification_fallbacks": list(self.verification_fallbacks),
            "iterations": self.iterations,
            "tree_sizes": list(self.tree_sizes),
            "timings": dict(self.stage_times),
            "time_total_s": self.total_time,
            "lengths": {**{k: path_length(v) for k, v in self.paths.items()}, "final": self.length},
            "counts": {k: vars(v) for k, v in self.stage_counts.items()},
            "start": arr(self.start),
            "goal": arr(self.goal),
            "path": arr(self.path),
            **({} if self.goal_report is None else {"goal_report": self.goal_report.summary()}),
        }
