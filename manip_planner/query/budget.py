"""Budgets: time, iteration and collision-check limits, and cancellation.

One :class:`Budget` covers a whole query (planning and every post-processing
stage together). :meth:`Budget.start` gives a :class:`BudgetClock` that every
stage polls.
"""

from __future__ import annotations

import enum
import numbers
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from manip_planner.errors import InvalidParameterError, check_positive

#: Largest ``time_limit`` a :class:`Budget` accepts, s (one hour). A query that may run longer
#: states ``time_limit=None`` and bounds itself with ``max_iterations`` or ``max_checks``.
MAX_TIME_LIMIT_S = 3600.0
#: ``time_limit`` of a default :class:`Budget`, s.
DEFAULT_TIME_LIMIT_S = 1.0


def _real(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidParameterError(f"{name} must be a number, got {value!r} ({type(value).__name__})")


def _count(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise InvalidParameterError(f"{name} must be a positive integer, got {value!r}")


class StopReason(enum.Enum):
    """Why a budget clock says stop."""

    TIME = "time"
    ITERATIONS = "iterations"
    CHECKS = "checks"
    CANCELLED = "cancelled"


class CancelToken:
    """A thread-safe flag to stop a running query from another thread."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def cancel(self) -> None:
        """Ask the running query to stop; it returns with status CANCELLED."""
        self._event.set()

    @property
    def cancelled(self) -> bool:
        return self._event.is_set()


@dataclass(frozen=True)
class Budget:
    """Limits for one query.

    Attributes:
        time_limit: wall-clock seconds for the whole query (all stages), at most
            :data:`MAX_TIME_LIMIT_S`; ``None`` for no limit.
        max_iterations: planner iterations (one sample each); ``None`` for no limit.
        max_checks: state validity checks, counted by the space; ``None`` for no limit.
        cancel: optional token to stop the query from another thread.
    """

    time_limit: float | None = DEFAULT_TIME_LIMIT_S
    max_iterations: int | None = None
    max_checks: int | None = None
    cancel: CancelToken | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.time_limit is not None:
            _real("time_limit", self.time_limit)
            check_positive("time_limit", self.time_limit)
            if self.time_limit > MAX_TIME_LIMIT_S:
                raise InvalidParameterError(
                    f"time_limit must be at most {MAX_TIME_LIMIT_S:g} s, got {self.time_limit!r}; for a longer run "
                    "give time_limit=None and bound it with max_iterations or max_checks")
            object.__setattr__(self, "time_limit", float(self.time_limit))
        if self.max_iterations is not None:
            _count("max_iterations", self.max_iterations)
        if self.max_checks is not None:
            _count("max_checks", self.max_checks)
        if self.cancel is not None and not isinstance(self.cancel, CancelToken):
            raise InvalidParameterError(f"cancel must be a CancelToken, got {type(self.cancel).__name__}")

    def start(self, check_counter: Callable[[], int] | None = None) -> BudgetClock:
        """Start the clock now. ``check_counter`` returns the space's current state-check count."""
        return BudgetClock(self, check_counter)


class BudgetClock:
    """A running budget. Cheap to poll from hot loops."""

    def __init__(self, budget: Budget, check_counter=None) -> None:
        self.budget = budget
        self.t0 = time.perf_counter()
        self.deadline = None if budget.time_limit is None else self.t0 + budget.time_limit
        self._checks0 = check_counter() if check_counter else 0
        self._check_counter = check_counter
        self.iterations = 0

    def with_reserve(self, seconds: float) -> BudgetClock:
        """A clock with the same limits whose deadline is ``seconds`` earlier.

        The query gives this to the planner and the post-processing passes, so
        that the reserve is left for verification.
        """
        child = BudgetClock.__new__(BudgetClock)
        child.__dict__.update(self.__dict__)
        if self.deadline is not None:
            child.deadline = self.deadline - max(0.0, seconds)
        return child

    def out_of_time(self) -> bool:
        """True when the deadline has passed or the query was cancelled (ignores iteration and check limits)."""
        b = self.budget
        if b.cancel is not None and b.cancel.cancelled:
            return True
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def elapsed(self) -> float:
        """Seconds since the clock started."""
        return time.perf_counter() - self.t0

    def remaining(self) -> float:
        """Seconds left (``inf`` without a time limit)."""
        if self.deadline is None:
            return float("inf")
        return self.deadline - time.perf_counter()

    def stop_reason(self) -> StopReason | None:
        """The reason to stop now, or ``None`` to go on."""
        b = self.budget
        if b.cancel is not None and b.cancel.cancelled:
            return StopReason.CANCELLED
        if self.deadline is not None and time.perf_counter() >= self.deadline:
            return StopReason.TIME
        if b.max_iterations is not None and self.iterations >= b.max_iterations:
            return StopReason.ITERATIONS
        if b.max_checks is not None and self._check_counter is not None:
            if self._check_counter() - self._checks0 >= b.max_checks:
                return StopReason.CHECKS
        return None

    def checks_left(self) -> int | None:
        """State checks the budget still allows (``None``: no check limit)."""
        b = self.budget
        if b.max_checks is None or self._check_counter is None:
            return None
        return max(0, b.max_checks - (self._check_counter() - self._checks0))

    def exhausted(self) -> bool:
        """True when any limit is reached."""
        return self.stop_reason() is not None
