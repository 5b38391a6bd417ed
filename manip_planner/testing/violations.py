"""What a failed check reports: :class:`Violation` records, and the :class:`CheckFailedError` that carries them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from manip_planner.errors import ManipPlannerError


@dataclass(frozen=True)
class Violation:
    """One failed check.

    Attributes:
        check: which check failed: ``"path"``, ``"clearance"``, ``"position_limits"``,
            ``"velocity_limits"``, ``"acceleration_limits"``, ``"contacts"`` or ``"tracking_error"``.
        message: what failed, where and why (one line).
        index: the waypoint (path checks) or sample (trajectory / playback checks) concerned, if any.
        time: the time concerned, s, if any.
    """

    check: str
    message: str
    index: int | None = None
    time: float | None = None

    def __str__(self) -> str:
        return self.message


class CheckFailedError(ManipPlannerError, AssertionError):
    """An ``assert_*`` check failed. ``violations`` holds every :class:`Violation` found."""

    def __init__(self, violations: Sequence[Violation]) -> None:
        self.violations = tuple(violations)
        super().__init__("; ".join(v.message for v in self.violations))


def raise_if(violations: list[Violation]) -> None:
    """Raise :class:`CheckFailedError` with ``violations`` unless there are none."""
    if violations:
        raise CheckFailedError(violations)


__all__ = ["CheckFailedError", "Violation", "raise_if"]
