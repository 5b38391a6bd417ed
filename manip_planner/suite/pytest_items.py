"""A suite file as a pytest collector, and each of its queries as a test item (see :mod:`manip_planner_pytest`).

An item runs :func:`~manip_planner.suite.run.run_query` (the same code as ``manip-planner check``):
it passes when the query passes, and fails with the query's reasons, one a line. The measured values
(status, length in rad, planning time in s, limit ratios, tracking error ...) are the item's
``user_properties``, which ``pytest --junitxml`` writes as the test case's ``<properties>``.
A malformed suite is a collection error naming the file, the line and the field.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest

from manip_planner.api import warm_up_trajectory
from manip_planner.errors import ManipPlannerError
from manip_planner.suite.parse import load_suite
from manip_planner.suite.run import QueryOutcome, query_failure, run_query
from manip_planner.suite.schema import QuerySpec, Suite
from manip_planner.testing import CheckFailedError

if TYPE_CHECKING:  # pytest's own names for these types (it exports no public alias)
    from _pytest._code.code import TerminalRepr, TracebackStyle


class SuiteFile(pytest.File):
    """A suite file: one :class:`SuiteQuery` per query, in file order."""

    suite: Suite

    def collect(self) -> Iterator[SuiteQuery]:
        try:
            self.suite = load_suite(self.path)
        except ManipPlannerError as exc:  # bad input: the message names the file, line and field
            raise self.CollectError(str(exc)) from None
        for query in self.suite.queries:
            yield SuiteQuery.from_parent(self, name=query.name, query=query)

    def setup(self) -> None:
        """Before the file's first query: the trajectory stage's warm-up, as ``manip-planner check`` does."""
        if self.suite.trajectory is not None:
            warm_up_trajectory(self.suite.robot, self.suite.trajectory)


class SuiteQuery(pytest.Item):
    """One query of a suite as a test.

    Attributes:
        query: the query.
        outcome: what running it gave (``None`` before it ran).
    """

    def __init__(self, *, query: QuerySpec, **kwargs) -> None:
        super().__init__(**kwargs)
        self.query = query
        self.outcome: QueryOutcome | None = None

    @property
    def suite(self) -> Suite:
        parent = self.parent
        assert isinstance(parent, SuiteFile), "a SuiteQuery is collected by its SuiteFile"
        return parent.suite

    def runtest(self) -> None:
        self.outcome = outcome = run_query(self.suite, self.query, keep_plan=False)
        self.user_properties.append(("status", outcome.status))
        if outcome.length is not None:
            self.user_properties.append(("length_rad", f"{outcome.length:.6f}"))
        self.user_properties += [(k, f"{v:.6g}") for k, v in outcome.metrics.items()]
        self.user_properties += [(f"time_{k}_s", f"{v:.4f}") for k, v in outcome.timings.items()]
        if not outcome.passed:
            raise query_failure(self.suite, outcome)

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException],
                     style: TracebackStyle | None = None) -> str | TerminalRepr:
        if isinstance(excinfo.value, CheckFailedError) and self.outcome is not None:
            lines = [v.message for v in excinfo.value.violations]
            if self.outcome.details:  # an unexpected exception inside the query: its traceback
                lines.append(self.outcome.details.rstrip())
            return "\n".join(lines)
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self) -> tuple[os.PathLike[str] | str, int | None, str]:
        line = None if self.query.line is None else self.query.line - 1
        return self.path, line, f"suite {self.suite.name}, query {self.query.name}"


__all__ = ["SuiteFile", "SuiteQuery"]
