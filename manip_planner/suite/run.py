"""Running a suite: each query planned, checked and played back headless, in a fresh space with its seed.

:func:`run_query` gives one :class:`QueryOutcome`, :func:`run_suite` a :class:`SuiteReport` of them in
file order (cancellable). :func:`assert_query_passes` is the same for a user's own pytest test, and
:func:`query_failure` the error a failed query raises there (the pytest plugin raises it too).
"""

from __future__ import annotations

import re
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone

from manip_planner.api import ArmPlan
from manip_planner.api import plan as plan_query
from manip_planner.query.budget import Budget, CancelToken
from manip_planner.errors import InvalidParameterError, ManipPlannerError
from manip_planner.cartesian.plan import CartesianPlan, plan_cartesian
from manip_planner.suite.evaluate import evaluate_plan, evaluate_task, task_length
from manip_planner.tasks.load import load_task
from manip_planner.tasks.run import TaskResult, run_task
from manip_planner.suite.schema import QuerySpec, Suite
from manip_planner.testing import CheckFailedError, Violation
from manip_planner.spaces.arm import ArmSpace


@dataclass(frozen=True)
class QueryOutcome:
    """What running one query gave (built once, when the query has ended).

    Attributes:
        query: the query.
        status: the plan's status (``"solved"``, ``"timeout"``, ``"invalid_goal"`` ...), ``"error"`` when
            it raised, or ``"not_run"`` when the suite was cancelled before it.
        reasons: why it failed, one line each (empty when it passed).
        length: final path length, rad (``None`` when unsolved).
        seconds: wall-clock time of the query (planning, checks and playback), s.
        timings: seconds per stage (the plan's stages, plus ``"checks"``).
        metrics: measured values: ``planning_time`` s, ``resolution`` rad, ``min_clearance`` m (when
            checked and below the bound's radius), ``max_velocity_ratio``, ``max_acceleration_ratio``,
            ``duration`` s, ``max_tracking_error`` rad, ``playback_contact_steps``.
        error: the query raised an exception (``reasons`` holds it) rather than failing a check.
        details: the traceback of an unexpected exception (not a :class:`ManipPlannerError`), else "".
        plan: the :class:`~manip_planner.api.ArmPlan` (a ``CartesianPlan`` for a Cartesian move, a ``TaskResult``
            for a task), kept as :func:`run_suite`'s ``keep_plans`` says.
    """

    query: QuerySpec
    status: str
    reasons: list[str] = field(default_factory=list)
    length: float | None = None
    seconds: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    error: bool = False
    plan: ArmPlan | CartesianPlan | TaskResult | None = None
    details: str = ""

    @property
    def name(self) -> str:
        return self.query.name

    @property
    def passed(self) -> bool:
        return self.status == "solved" and not self.reasons

    @property
    def run(self) -> bool:
        return self.status != "not_run"


@dataclass(frozen=True)
class SuiteReport:
    """The outcomes of a suite run, in file order (built once, when the run has ended).

    Attributes:
        suite: the suite.
        outcomes: one per query run (or skipped because of a cancel).
        seconds: wall-clock time of the run, s.
        cancelled: the run was cancelled (Ctrl-C) before its end.
        started: when the run started (UTC).
    """

    suite: Suite
    outcomes: list[QueryOutcome]
    seconds: float = 0.0
    cancelled: bool = False
    started: datetime = field(default_factory=lambda: datetime.now(timezone.utc))

    @property
    def passed(self) -> bool:
        """True when every query ran and passed."""
        return not self.cancelled and all(o.passed for o in self.outcomes)

    @property
    def failed(self) -> list[QueryOutcome]:
        """The queries that ran and failed (a check, or an error)."""
        return [o for o in self.outcomes if o.run and not o.passed]

    def counts(self) -> dict[str, int]:
        """``{"queries", "passed", "failed", "errors", "not_run"}``."""
        return {
            "queries": len(self.outcomes),
            "passed": sum(o.passed for o in self.outcomes),
            "failed": sum(o.run and not o.passed and not o.error for o in self.outcomes),
            "errors": sum(o.error for o in self.outcomes),
            "not_run": sum(not o.run for o in self.outcomes),
        }


def run_query(suite: Suite, query: QuerySpec, *, cancel: CancelToken | None = None, check_golden: bool = True,
              keep_plan: bool = True) -> QueryOutcome:
    """Plan, check and play back one query of ``suite``, headless.

    Each query plans in a fresh :class:`~manip_planner.spaces.arm.ArmSpace` with its fixed seed, so
    its outcome does not depend on which queries ran before it.

    Args:
        cancel: a token that stops the query (status ``"cancelled"``).
        check_golden: compare the path length with the golden value (off while recording new ones).
        keep_plan: keep the :class:`~manip_planner.api.ArmPlan` in the outcome.
    """
    t0 = time.perf_counter()
    metrics: dict[str, float] = {"seed": float(query.seed)}
    timings: dict[str, float] = {}
    length: float | None = None
    try:
        if query.kind == "task":
            return _run_task_query(suite, query, t0, check_golden, keep_plan)
        space = ArmSpace(suite.robot, suite.scene, padding=query.expect.padding)
        if query.kind == "cartesian":
            move = plan_cartesian(space=space, start=_configuration_arg(query.start), move=query.cartesian,
                                  in_frame=query.cartesian_axes == "tool", time_parameterization=suite.trajectory,
                                  playback=suite.playback)
            length = float(move.result.length) if move.result.path is not None else None
            t1 = time.perf_counter()
            reasons = evaluate_plan(move, query.expect, check_golden=check_golden, metrics=metrics)
            timings = {**dict(move.timings), "checks": time.perf_counter() - t1}
            status = "solved" if move.move.completed else move.reason.value
            return QueryOutcome(query, status, reasons, length, time.perf_counter() - t0, timings, metrics,
                                plan=move if keep_plan else None)
        plan = plan_query(
            suite.robot, suite.scene, _configuration_arg(query.start), _configuration_arg(query.goal),
            suite.planner.build(space), seed=query.seed, budget=Budget(time_limit=query.expect.budget, cancel=cancel),
            postprocess=suite.planner.pipeline(), space=space, time_parameterization=suite.trajectory,
            playback=suite.playback,
        )
        timings = dict(plan.timings)
        length = float(plan.result.length) if plan.path is not None else None
        if cancel is not None and cancel.cancelled:  # stop now: the checks below take time
            return QueryOutcome(query, "cancelled", ["cancelled: the suite was cancelled while this query ran"],
                                length, time.perf_counter() - t0, timings, metrics)
        t1 = time.perf_counter()
        reasons = evaluate_plan(plan, query.expect, check_golden=check_golden, metrics=metrics)
        timings["checks"] = time.perf_counter() - t1
        return QueryOutcome(query, plan.status.value, reasons, length, time.perf_counter() - t0, timings, metrics,
                            plan=plan if keep_plan else None)
    except Exception as exc:  # noqa: BLE001 - one broken query must not stop the suite; the report names it
        # an unexpected exception (not a ManipPlannerError): keep the traceback for the report
        details = "" if isinstance(exc, ManipPlannerError) else traceback.format_exc()
        return QueryOutcome(query, "error", [f"error: {type(exc).__name__}: {exc}"], length, time.perf_counter() - t0,
                            timings, metrics, error=True, details=details)


def _run_task_query(suite: Suite, query: QuerySpec, t0: float, check_golden: bool, keep_plan: bool) -> QueryOutcome:
    """A task query: its task file run with the suite's trajectory and playback settings."""
    metrics: dict[str, float] = {"seed": float(query.seed)}
    task = load_task(query.task)  # type: ignore[arg-type]
    if task.robot != suite.robot.name:
        raise InvalidParameterError(f"task {task.name!r} is for {task.robot}; the suite's robot is {suite.robot.name}")
    padding = query.expect.padding if query.expect.padding is not None else task.padding
    task = replace(task, seed=query.seed, padding=padding)
    result = run_task(task, playback=suite.playback, time_parameterization=suite.trajectory)
    t1 = time.perf_counter()
    reasons = evaluate_task(result, query.expect, check_golden=check_golden, metrics=metrics)
    timings = {**{s.name: s.time for s in result.stages}, "checks": time.perf_counter() - t1}
    return QueryOutcome(query, "solved" if result.solved else "failed", reasons, task_length(result),
                        time.perf_counter() - t0, timings, metrics, plan=result if keep_plan else None)


def _configuration_arg(value: object) -> object:
    return list(value) if isinstance(value, tuple) else value


def run_suite(
    suite: Suite,
    *,
    only: Sequence[str] | None = None,
    progress: Callable[[QueryOutcome], None] | None = None,
    cancel: CancelToken | None = None,
    check_golden: bool = True,
    keep_plans: str = "failed",
) -> SuiteReport:
    """Run the queries of ``suite`` in file order (see :func:`run_query`).

    Args:
        only: run only the queries with these names (file order kept).
        progress: called with each outcome as soon as it is known (the command prints a line).
        cancel: a token that stops the run; the query in progress ends ``"cancelled"`` and the rest
            are reported ``"not_run"``.
        check_golden: compare path lengths with the golden values.
        keep_plans: which plans the outcomes keep: ``"all"``, ``"failed"`` (for recordings) or ``"none"``.

    Raises:
        UnknownNameError: a name in ``only`` is not a query of the suite (the names are listed).
        InvalidParameterError: a bad ``keep_plans``.
    """
    if keep_plans not in ("all", "failed", "none"):
        raise InvalidParameterError(f"keep_plans must be 'all', 'failed' or 'none', got {keep_plans!r}")
    queries = list(suite.queries)
    if only:
        wanted = {suite.query(n).name for n in only}
        queries = [q for q in queries if q.name in wanted]
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    outcomes: list[QueryOutcome] = []
    cancelled = False
    for q in queries:
        if cancelled or (cancel is not None and cancel.cancelled):
            cancelled = True
            outcomes.append(QueryOutcome(q, "not_run", ["not run: the suite was cancelled"]))
            continue
        try:
            out = run_query(suite, q, cancel=cancel, check_golden=check_golden, keep_plan=keep_plans != "none")
        except KeyboardInterrupt:  # a hard stop after a cancel (see commands.cancel_on_sigint): keep the report
            if cancel is None or not cancel.cancelled:
                raise
            out = QueryOutcome(q, "cancelled", ["cancelled: the suite was cancelled while this query ran"])
        if keep_plans == "failed" and out.passed and out.plan is not None:
            out = replace(out, plan=None)
        cancelled = cancelled or out.status == "cancelled"
        outcomes.append(out)
        if progress is not None:
            progress(out)
    return SuiteReport(suite, outcomes, time.perf_counter() - t0, cancelled, started)


def query_failure(suite: Suite, outcome: QueryOutcome) -> CheckFailedError:
    """The :class:`~manip_planner.testing.CheckFailedError` of a query that did not pass: one
    :class:`~manip_planner.testing.Violation` (check ``"suite"``) per reason, ``"<suite> / <query>: <reason>"``."""
    reasons = outcome.reasons or [outcome.status]
    return CheckFailedError([Violation("suite", f"{suite.name} / {outcome.name}: {r}") for r in reasons])


def assert_query_passes(suite: Suite, query: QuerySpec | str) -> QueryOutcome:
    """Run one query of ``suite`` (a :class:`QuerySpec` or its name) and raise
    :class:`~manip_planner.testing.CheckFailedError` with its reasons unless it passes; returns the outcome.

    For ``pytest.mark.parametrize("query", suite.queries, ids=lambda q: q.name)``.
    """
    spec = suite.query(query) if isinstance(query, str) else query
    outcome = run_query(suite, spec)
    if not outcome.passed:
        raise query_failure(suite, outcome)
    return outcome


def recording_name(outcome: QueryOutcome) -> str:
    """File name of a query's recording: ``<index>_<name>.rrd`` with unsafe characters replaced."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", outcome.name).strip("._") or "query"
    return f"{outcome.query.index:02d}_{safe[:80]}.rrd"


__all__ = [
    "QueryOutcome",
    "SuiteReport",
    "assert_query_passes",
    "query_failure",
    "recording_name",
    "run_query",
    "run_suite",
]
