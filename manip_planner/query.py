"""Run one query end to end: validate, plan, post-process, verify, under one budget."""

from __future__ import annotations

import time

import numpy as np

from manip_planner.budget import Budget, BudgetClock, StopReason
from manip_planner.errors import InvalidParameterError, check_real_coordinates
from manip_planner.planners import RRTConnect, make_planner
from manip_planner.postprocess import Pipeline
from manip_planner.result import CheckCounts, PlanResult, Status
from manip_planner.space import PlanningSpace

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
) -> PlanResult:
    """Plan from ``start`` to ``goal`` in ``space`` and post-process the path.

    Args:
        space: the planning space.
        start, goal: states, ``(dof,)`` (rad for arms, map units for the maze).
        planner: a planner object or a registry name (``"apf-rrt-connect"``, ``"rrt-connect"``).
        postprocess: passes to run on the raw path; default Dijkstra shortening then B-spline smoothing.
        seed: seed (or generator) for every random choice of the query.
        budget: limits over all stages together; default 1 s.
        verify: re-check the final path at ``VERIFY_RESOLUTION_FACTOR`` x the space's
            resolution before reporting success. Switch off for benchmarks only.

    Returns:
        A :class:`PlanResult`; its ``status`` says whether and why not it solved.

    Raises:
        InvalidStateError: ``start`` or ``goal`` has the wrong dimension, NaN, or is out of bounds.
        InvalidParameterError, UnknownNameError: bad settings.
    """
    if isinstance(planner, str):
        planner = make_planner(planner)
    elif not callable(getattr(planner, "solve", None)):
        raise InvalidParameterError(f"planner must be a planner name or a planner object, got {planner!r}")
    postprocess = Pipeline() if postprocess is None else postprocess
    budget = Budget() if budget is None else budget
    check_real_coordinates(start, "start")
    check_real_coordinates(goal, "goal")
    q_start = space.validate_state(start, "start")
    q_goal = space.validate_state(goal, "goal")
    rng, seed_int = _rng(seed)
    result = PlanResult(Status.SOLVED, planner.name, q_start, q_goal, seed=seed_int)
    clock = budget.start(space.state_check_count)
    reserve = VERIFY_RESERVE_FRACTION * budget.time_limit if (verify and budget.time_limit is not None) else 0.0
    work_clock = clock.with_reserve(reserve)

    def stage(name: str, t0: float, c0: CheckCounts) -> None:
        result.stage_times[name] = time.perf_counter() - t0
        result.stage_counts[name] = space.counts() - c0

    t0, c0 = time.perf_counter(), space.counts()
    if not space.is_valid(q_start):
        result.status, result.message = Status.INVALID_START, "start is in collision"
    elif not space.is_valid(q_goal):
        result.status, result.message = Status.INVALID_GOAL, "goal is in collision"
    if not result.solved:
        stage("plan", t0, c0)
        return result

    out = planner.solve(space, q_start, q_goal, rng, work_clock)
    stage("plan", t0, c0)
    result.stage_counts["plan"] = result.stage_counts["plan"] + CheckCounts(nearest_queries=out.nearest_queries)
    result.iterations, result.trees = out.iterations, out.trees
    result.status, result.message = out.status, out.message
    if not out.status.solved:
        return result
    path = result.paths["raw"] = out.path
    for p in postprocess:
        if work_clock.exhausted():
            result.message = f"budget ran out before the {p.stage} pass; returning the earlier path"
            break
        t0, c0 = time.perf_counter(), space.counts()
        path = result.paths[p.stage] = p.apply(space, path, work_clock)
        stage(p.stage, t0, c0)
    stages = list(result.paths.items())

    t0, c0 = time.perf_counter(), space.counts()
    if not verify:
        result.path = path
    else:
        fine = space.resolution * VERIFY_RESOLUTION_FACTOR
        for name, candidate in reversed(stages):
            verdict = _endpoints_exact(candidate, q_start, q_goal) and _verify(space, candidate, fine, clock)
            if verdict is None:
                result.status = Status.CANCELLED if clock.stop_reason() is StopReason.CANCELLED else Status.TIMEOUT
                result.message = f"the budget ran out while verifying the {name} path"
                break
            if verdict:
                result.path, result.verified = candidate, True
                if name != stages[-1][0]:
                    result.message = f"{stages[-1][0]} path failed verification; returning the {name} path"
                break
        else:
            result.status = Status.VERIFICATION_FAILED
            result.message = "no stage's path passed the fine independent check"
        stage("verify", t0, c0)
    return result


def _verify(space: PlanningSpace, path: np.ndarray, resolution: float, clock: BudgetClock) -> bool | None:
    """The fine check of ``path``, segment by segment; ``None`` if the time ran out first."""
    if not space.is_path_valid(path[:1], resolution):
        return False
    for a, b in zip(path[:-1], path[1:]):
        if clock.out_of_time():
            return None
        if not space.is_motion_valid(a, b, resolution):
            return False
    return True


def _endpoints_exact(path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> bool:
    return bool(np.array_equal(path[0], start) and np.array_equal(path[-1], goal))


__all__ = ["VERIFY_RESERVE_FRACTION", "VERIFY_RESOLUTION_FACTOR", "solve"]
