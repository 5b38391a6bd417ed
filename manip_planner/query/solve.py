"""Run one query end to end: validate, plan, post-process, verify, under one budget."""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING

import numpy as np

from manip_planner.errors import InvalidParameterError, check_real_coordinates
from manip_planner.planners import RRTConnect, make_planner
from manip_planner.planners.base import Planner
from manip_planner.postprocess import Pipeline
from manip_planner.query.budget import Budget, BudgetClock, StopReason
from manip_planner.query.departure import solve_departing
from manip_planner.query.goals import GoalReport, GoalSet, JointGoal, PoseGoal, PositionGoal
from manip_planner.query.result import CheckCounts, PlanResult, Status, TreeData
from manip_planner.spaces.base import NamedConfigurations, PaddedSpace, PlanningSpace, RobotSpace

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.query.ik import GoalRegion, IKSettings

#: The independent check runs at the space's resolution times this factor.
VERIFY_RESOLUTION_FACTOR = 0.25

#: Share of the time limit kept back from planning and post-processing for verification.
VERIFY_RESERVE_FRACTION = 0.05


def _rng(seed: int | np.random.Generator | None) -> tuple[np.random.Generator, int | None]:
    if isinstance(seed, np.random.Generator):
        return seed, None
    if seed is None:
        raise InvalidParameterError("seed must be an int or a numpy.random.Generator (randomness is explicit)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidParameterError(f"seed must be a non-negative int or a numpy.random.Generator, got {seed!r}")
    return np.random.default_rng(int(seed)), int(seed)


def solve(
    space: PlanningSpace,
    start: object,
    goal: object,
    planner: RRTConnect | str = "apf-rrt-connect",
    postprocess: Pipeline | None = None,
    *,
    seed: int | np.random.Generator = 0,
    budget: Budget | None = None,
    verify: bool = True,
    ik: IKSettings | None = None,
    padding: float | None = None,
) -> PlanResult:
    """Plan from ``start`` to ``goal`` in ``space`` and post-process the path.

    With a padding (``padding`` m, or the arm space's own, see :meth:`ArmSpace.with_padding`) every
    state of the path keeps at least that distance from the obstacles, except for the departures
    of a start or goal nearer than it (:mod:`manip_planner.query.departure`). Other arguments: see
    :func:`_solve`.

    Raises:
        InvalidParameterError: a negative padding (or above ``MAX_PADDING``), or one in a space without padding.
    """
    if padding is not None:
        if not isinstance(space, PaddedSpace):
            raise InvalidParameterError(f"padding needs an arm space (ArmSpace), not {type(space).__name__}")
        space = space.with_padding(padding)
    if isinstance(space, PaddedSpace) and space.padding > 0.0:
        return solve_departing(_solve, space, start, goal, planner, postprocess, seed=seed, budget=budget,
                               verify=verify, ik=ik, verify_factor=VERIFY_RESOLUTION_FACTOR)
    return _solve(space, start, goal, planner, postprocess, seed=seed, budget=budget, verify=verify, ik=ik)


def _solve(
    space: PlanningSpace,
    start: object,
    goal: object,
    planner: RRTConnect | str = "apf-rrt-connect",
    postprocess: Pipeline | None = None,
    *,
    seed: int | np.random.Generator = 0,
    budget: Budget | None = None,
    verify: bool = True,
    ik: IKSettings | None = None,
) -> PlanResult:
    """Plan from ``start`` to ``goal`` in ``space`` (at its padding) and post-process the path.

    Args:
        space: the planning space.
        start: a state, ``(dof,)`` (rad for arms, map units for the maze).
        goal: a state, or a goal object (:mod:`manip_planner.query.goals`): a :class:`JointGoal`, a
            :class:`GoalSet` (any member will do), or, in an arm space, a :class:`PoseGoal` /
            :class:`PositionGoal` reached through inverse kinematics (an ``"ik"`` stage before
            planning; the goal tree is rooted at its solutions, and more are added while planning).
        planner: a planner object or a registry name (``"apf-rrt-connect"``, ``"rrt-connect"``).
        postprocess: passes to run on the raw path; default Dijkstra shortening then B-spline smoothing.
        seed: seed (or generator) for every random choice of the query.
        budget: limits over all stages together; default 1 s.
        verify: re-check the final path at ``VERIFY_RESOLUTION_FACTOR`` x the space's
            resolution before reporting success. Switch off for benchmarks only.
        ik: IK settings for task-space goals (default :class:`~manip_planner.query.ik.IKSettings`).

    Returns:
        A :class:`PlanResult`; its ``status`` says whether and why not it solved. With a goal object,
        ``result.goal`` is the goal configuration reached and ``result.goal_report`` says which
        candidate it was, how many were tried and (task goals) the final pose error. A task goal
        without a collision-free IK solution gives ``INVALID_GOAL`` with the reason.

    Raises:
        InvalidStateError: ``start`` or ``goal`` has the wrong dimension, NaN, or is out of bounds.
        InvalidParameterError, UnknownNameError: bad settings, an unknown frame, a task goal outside an arm space.
    """
    if isinstance(planner, str):
        planner = make_planner(planner)
    elif not isinstance(planner, Planner):
        raise InvalidParameterError(f"planner must be a planner name or a planner object, got {planner!r}")
    postprocess = Pipeline() if postprocess is None else postprocess
    budget = Budget() if budget is None else budget
    check_real_coordinates(start, "start")
    check_real_coordinates(goal, "goal")
    q_start = space.validate_state(start, "start")
    if isinstance(goal, JointGoal):
        goal = _configuration(space, goal.configuration, "goal")
    task = goal if isinstance(goal, (PoseGoal, PositionGoal)) else None
    members = None
    if task is not None:
        if not isinstance(space, RobotSpace):
            raise InvalidParameterError(
                f"a {type(task).__name__} needs an arm space (ArmSpace), not {type(space).__name__}"
            )
        q_goal = np.full(space.dof, np.nan)
    elif isinstance(goal, GoalSet):
        members = [_configuration(space, c, f"goal set member {i}") for i, c in enumerate(goal.configurations)]
        q_goal = members[0]
    else:
        q_goal = space.validate_state(goal, "goal")
    rng, seed_int = _rng(seed)
    if ik is not None:
        from manip_planner.query.ik import IKSettings

        if not isinstance(ik, IKSettings):
            raise InvalidParameterError(f"ik must be an IKSettings, got {ik!r}")
    region = None
    if task is not None:
        from manip_planner.query.ik import GoalRegion

        ik_rng = np.random.default_rng(int(rng.integers(2**63)))
        region = GoalRegion(space, task, ik_rng, ik, first_seeds=(q_start,))  # an unknown frame fails here
    clock = budget.start(space.state_check_count)
    reserve = VERIFY_RESERVE_FRACTION * budget.time_limit if (verify and budget.time_limit is not None) else 0.0
    work_clock = clock.with_reserve(reserve)
    # the parts of the result, gathered as the stages run; the PlanResult is built once, at the end
    times: dict[str, float] = {}
    counts: dict[str, CheckCounts] = {}
    paths: dict[str, np.ndarray] = {}
    report: GoalReport | None = None  # for goal objects
    iterations = 0
    trees: tuple[TreeData, ...] = ()

    def stage(name: str, t0: float, c0: CheckCounts) -> None:
        times[name] = time.perf_counter() - t0
        counts[name] = space.counts() - c0

    fallbacks: list[str] = []  # stages whose path failed the fine check

    def finish(status: Status, message: str, path: np.ndarray | None = None, verified: bool = False) -> PlanResult:
        return PlanResult(
            status, planner.name, q_start, q_goal, paths=paths, path=path, stage_times=times, stage_counts=counts,
            iterations=iterations, trees=trees, seed=seed_int, message=message, verified=verified,
            goal_report=report, verification_fallbacks=tuple(fallbacks),
        )

    t0, c0 = time.perf_counter(), space.counts()
    goal_roots: list[np.ndarray] = []  # the other goal candidates (goal objects only)
    goal_sampler: GoalRegion | None = None
    many_goals = False
    status, message = Status.SOLVED, ""
    if not space.is_valid(q_start):
        status, message = Status.INVALID_START, "start is in collision"
    elif region is not None:
        pre_t, pre_c = time.perf_counter() - t0, space.counts() - c0
        t1, c1 = time.perf_counter(), space.counts()
        found = region.stage(work_clock)
        stage("ik", t1, c1)
        t0, c0 = time.perf_counter() - pre_t, space.counts() - pre_c
        report = GoalReport(kind=type(task).__name__.removesuffix("Goal").lower(), ik=found, goal=task)
        if len(found.solutions) == 0:
            status, message = Status.INVALID_GOAL, found.reason()
            reason = work_clock.stop_reason()
            if reason is not None and found.seeds < region.settings.stage_seeds and not found.beyond_reach:
                status = Status.from_stop(reason)
                message = f"the budget ran out in the IK stage; {found.reason()}"
        else:
            q_goal = found.solutions[0]
            goal_roots, goal_sampler, many_goals = list(found.solutions[1:]), region, True
    elif members is not None:
        valid = [q for q in members if space.is_valid(q)]
        report = GoalReport(kind="set", in_collision=len(members) - len(valid), goal=goal)
        if not valid:
            status, message = Status.INVALID_GOAL, f"all {len(members)} goal configurations are in collision"
        else:
            q_goal = valid[0]
            goal_roots, many_goals = valid[1:], True
    elif not space.is_valid(q_goal):
        status, message = Status.INVALID_GOAL, "goal is in collision"
    if not status.solved:
        stage("plan", t0, c0)
        return finish(status, message)

    out = planner.solve(space, q_start, q_goal, rng, work_clock, goal_roots=goal_roots, goal_sampler=goal_sampler)
    stage("plan", t0, c0)
    counts["plan"] = counts["plan"] + CheckCounts(nearest_queries=out.nearest_queries)
    iterations, trees = out.iterations, out.trees
    status, message = out.status, out.message
    if report is not None:
        report = dataclasses.replace(report, candidates=out.goal_roots, reached=out.goal_index)
    if not out.status.solved:
        return finish(status, message)
    assert out.path is not None, "a solved planner output has its path"
    if many_goals:
        q_goal = out.path[-1].copy()
    path = paths["raw"] = out.path
    for p in postprocess:
        if work_clock.exhausted():
            message = f"budget ran out before the {p.stage} pass; returning the earlier path"
            break
        t0, c0 = time.perf_counter(), space.counts()
        path = paths[p.stage] = p.apply(space, path, work_clock)
        stage(p.stage, t0, c0)
    stages = list(paths.items())

    t0, c0 = time.perf_counter(), space.counts()
    final, verified = None, False
    if not verify:
        final = path
    else:
        fine = space.resolution * VERIFY_RESOLUTION_FACTOR
        for name, candidate in reversed(stages):
            verdict = _endpoints_exact(candidate, q_start, q_goal) and _verify(space, candidate, fine, clock)
            if verdict is None:
                status = Status.CANCELLED if clock.stop_reason() is StopReason.CANCELLED else Status.TIMEOUT
                message = f"the budget ran out while verifying the {name} path"
                break
            if verdict:
                final, verified = candidate, True
                if fallbacks:
                    message = f"{', '.join(fallbacks)} path failed verification; returning the {name} path"
                break
            fallbacks.append(name)
        else:
            status = Status.VERIFICATION_FAILED
            message = "no stage's path passed the fine independent check"
        stage("verify", t0, c0)
    if region is not None and report is not None and final is not None:
        p_err, o_err, within = _task_goal_errors(region, final[-1])
        report = dataclasses.replace(report, position_error=p_err, orientation_error=o_err, within_tolerance=within)
        if not within:
            status, final, verified = Status.VERIFICATION_FAILED, None, False
            message = (f"the final pose error ({p_err:.2e} m, {o_err} rad) "
                       "exceeds the goal's tolerance")
    return finish(status, message, final, verified)


def _task_goal_errors(region: GoalRegion, q_end: np.ndarray) -> tuple[float, float | None, bool]:
    """The final state's pose error (forward kinematics): position error (m), orientation error (rad; ``None``
    for a position goal) and whether they are within the goal's tolerances (the :class:`GoalReport` fields)."""
    p_err, o_err = region.solver.errors(region.goal, q_end)
    within = region.goal.satisfied(*region.solver.frame_pose(q_end))
    return p_err, o_err, bool(within)


def _configuration(space: PlanningSpace, value: object, what: str) -> np.ndarray:
    """A named configuration (arm spaces) or a checked state."""
    if isinstance(value, str) and isinstance(space, NamedConfigurations):
        return space.configuration(value, what)
    return space.validate_state(value, what)


def _verify(space: PlanningSpace, path: np.ndarray, resolution: float, clock: BudgetClock) -> bool | None:
    """The fine check of ``path``, segment by segment; ``None`` if the time ran out first."""
    if not space.is_path_valid(path[:1], resolution):
        return False
    for a, b in zip(path[:-1], path[1:], strict=True):
        if clock.out_of_time():
            return None
        if not space.is_motion_valid(a, b, resolution):
            return False
    return True


def _endpoints_exact(path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> bool:
    return bool(np.array_equal(path[0], start) and np.array_equal(path[-1], goal))


__all__ = ["VERIFY_RESERVE_FRACTION", "VERIFY_RESOLUTION_FACTOR", "solve"]
