"""Leaving the padding: starts and goals nearer than the padding to an obstacle, but collision-free.

MoveIt plans from a padded start state that violates its padding by first moving it out. Here such a
start (or goal) is joined to a nearby *exit* state that keeps the padding by a short straight
*departure*, and the query is planned between the exits; the final path is
``start -> exit_start -> ... -> exit_goal -> goal``. The rule:

* the state is collision-free at zero padding (one in collision is still ``INVALID_START`` /
  ``INVALID_GOAL``, with the contacts named);
* the exit keeps the padding, and lies at most :data:`MAX_DEPARTURE` rad (joint-space distance) away;
* the departure is certified free with the padding ``max(0, d - DEPARTURE_SLACK)``, where ``d`` is the
  state's exact distance to the nearest obstacle (a lower bound from compiled GJK less the checker's
  tolerance): along it the robot never comes more than :data:`DEPARTURE_SLACK` nearer any obstacle than it
  started, and never touches one;
* the shortest such exit is taken among :data:`LENGTHS` along the potential field's repulsion and along
  :data:`DIRECTIONS` directions drawn from the query's generator.

Shortening and smoothing run on the padded part only (between the exits), so they cannot remove the
departures; verification re-checks each departure at its own padding at the fine resolution. The random
directions come from a generator seeded by the query's seed (an int), or by one draw from the query's
generator, only when a departure is needed.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from manip_planner.errors import check_real_coordinates
from manip_planner.query.budget import DEFAULT_TIME_LIMIT_S, Budget
from manip_planner.query.goals import GoalSet, JointGoal, PoseGoal, PositionGoal
from manip_planner.query.result import PlanResult, Status
from manip_planner.spaces.base import NamedConfigurations

#: Longest departure, rad (joint-space distance).
MAX_DEPARTURE = 0.3
#: How much nearer to an obstacle than at its start a departure may come, m.
DEPARTURE_SLACK = 0.001
#: Departure lengths tried, shortest first, rad.
LENGTHS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3)
#: Random directions tried besides the repulsion.
DIRECTIONS = 24
#: Radius of the repulsion's field when choosing the first direction, m.
_REPULSION_RADIUS = 0.05


@dataclass(frozen=True)
class Departure:
    """A certified way out of the padding.

    Attributes:
        state: the start or goal, ``(dof,)`` rad.
        exit: the nearby state that keeps the padding, ``(dof,)`` rad.
        distance: the state's exact distance to the nearest obstacle, m.
        floor: the padding the departure is certified at, m (``max(0, distance - DEPARTURE_SLACK)``).
    """

    state: np.ndarray
    exit: np.ndarray
    distance: float
    floor: float

    @property
    def length(self) -> float:
        """Joint-space length, rad."""
        return float(np.linalg.norm(self.exit - self.state))


def obstacle_distance(space, q: np.ndarray) -> float:
    """Exact distance (m) between the moving links and the obstacles at ``q``, looked for up to the
    space's padding (a lower bound: compiled GJK less the checker's tolerance; the padding if none is nearer)."""
    return space.with_padding(0.0).checker.nearest_obstacle(q, space.padding)


def find_departure(space, q: np.ndarray, rng: np.random.Generator) -> Departure | None:
    """The shortest departure from ``q`` under the rule above, or ``None`` if there is none to try.

    ``q`` must be collision-free at zero padding and nearer than the padding to an obstacle."""
    dist = obstacle_distance(space, q)
    floor = max(0.0, dist - DEPARTURE_SLACK)
    leave = space.with_padding(floor)
    dirs = []
    rep = np.asarray(space.repulsion(q, _REPULSION_RADIUS), dtype=float)
    if np.linalg.norm(rep) > 0:
        dirs.append(rep / np.linalg.norm(rep))
    for _ in range(DIRECTIONS):
        u = rng.normal(size=space.dof)
        dirs.append(u / np.linalg.norm(u))
    for length in LENGTHS:
        if length > MAX_DEPARTURE:
            break
        for u in dirs:
            x = np.clip(q + length * u, space.lower, space.upper)
            if space.is_valid(x) and leave.is_motion_valid(q, x):
                return Departure(q.copy(), x, dist, floor)
    return None


def departure_floor(space, path: np.ndarray) -> float:
    """The padding (m) a path of :func:`solve_departing` keeps everywhere, departures included: the space's,
    lowered to ``distance - DEPARTURE_SLACK`` of an end nearer than it (0 at the least)."""
    floor = space.padding
    for q in (path[0], path[-1]):
        if floor > 0.0 and not space.is_valid(q):
            floor = min(floor, max(0.0, obstacle_distance(space, q) - DEPARTURE_SLACK))
    return floor


def _state_of(space, value: object, what: str) -> np.ndarray | None:
    """The configuration of a start or joint goal (``None`` for goal objects, which need no departure)."""
    if isinstance(value, JointGoal):
        value = value.configuration
    if isinstance(value, str):
        return space.configuration(value, what) if isinstance(space, NamedConfigurations) else None
    if isinstance(value, (GoalSet, PoseGoal, PositionGoal)):
        return None  # GoalSet, PoseGoal, PositionGoal: their candidates are checked at the padding
    check_real_coordinates(value, what)
    return space.validate_state(value, what)


def _departure_rng(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return np.random.default_rng(int(seed.integers(2**63)))
    return np.random.default_rng((int(seed), 0xDE9A))


def solve_departing(
    solve: Callable[..., PlanResult], space, start: object, goal: object, planner, postprocess, *,
    seed, budget: Budget | None, verify: bool, ik, verify_factor: float,
) -> PlanResult:
    """:func:`manip_planner.query.solve` in a padded space, leaving the padding at the start and goal
    when they are nearer to an obstacle than it (see the module docstring). ``solve`` plans one query;
    ``verify_factor`` is its independent check's resolution factor (the departures get the same check)."""
    kwargs = dict(seed=seed, budget=budget, verify=verify, ik=ik)
    q_start, q_goal = _state_of(space, start, "start"), _state_of(space, goal, "goal")
    base = space.with_padding(0.0)
    within = [q is not None and not space.is_valid(q) and base.is_valid(q) for q in (q_start, q_goal)]
    if not any(within):
        return solve(space, start, goal, planner, postprocess, **kwargs)
    t0 = time.perf_counter()
    rng = _departure_rng(seed)
    departures: list[Departure | None] = [None, None]
    for k, (q, what) in enumerate(((q_start, "start"), (q_goal, "goal"))):
        if not within[k]:
            continue
        assert q is not None, "a state within the padding is a state"
        dep = find_departure(space, q, rng)
        if dep is None:
            status = Status.INVALID_START if k == 0 else Status.INVALID_GOAL
            name = planner if isinstance(planner, str) else getattr(planner, "name", str(planner))
            return PlanResult(
                status,
                name,
                q_start if q_start is not None else np.full(space.dof, np.nan),
                q_goal if q_goal is not None else np.full(space.dof, np.nan),
                message=f"{what} is within the padding ({space.explain(q)}) and no state keeping it was found "
                f"within {MAX_DEPARTURE} rad along a motion certified at "
                f"{1000 * max(0.0, obstacle_distance(space, q) - DEPARTURE_SLACK):.2f} mm",
            )
        departures[k] = dep
    spent = time.perf_counter() - t0
    if budget is not None and budget.time_limit is not None:
        kwargs["budget"] = dataclasses.replace(budget, time_limit=max(budget.time_limit - spent, 1e-6))
    elif budget is None:
        kwargs["budget"] = Budget(time_limit=max(DEFAULT_TIME_LIMIT_S - spent, 1e-6))
    s_exit = departures[0].exit if departures[0] is not None else start
    g_exit = departures[1].exit if departures[1] is not None else goal
    inner = solve(space, s_exit, g_exit, planner, postprocess, **kwargs)
    return _joined(space, inner, departures, q_start, q_goal, spent, verify, verify_factor)


def _joined(space, inner: PlanResult, departures, q_start, q_goal, spent: float, verify: bool,
            verify_factor: float) -> PlanResult:
    """``inner`` with the departures added to each stage's path and to the final one."""
    ds, dg = departures

    def join(path: np.ndarray) -> np.ndarray:
        parts = (
            ([ds.state[None, :]] if ds is not None else []) + [path] + ([dg.state[None, :]] if dg is not None else [])
        )
        return np.concatenate(parts)

    times = {"depart": spent, **inner.stage_times}
    notes = []
    for what, dep in (("start", ds), ("goal", dg)):
        if dep is not None:
            notes.append(f"{what} {1000 * dep.distance:.2f} mm from an obstacle leaves the padding along "
                         f"{dep.length:.3f} rad (certified at {1000 * dep.floor:.2f} mm)")
    status, verified, message = inner.status, inner.verified, inner.message
    fallbacks = list(inner.verification_fallbacks)
    path = inner.path
    if verify and inner.path is not None:
        t1 = time.perf_counter()
        fine = space.resolution * verify_factor
        for what, dep in (("start", ds), ("goal", dg)):
            if dep is not None and not departure_passes(space, dep, fine):
                # certified, so this is a soundness failure: loud in the status and in a field
                status, verified, path = Status.VERIFICATION_FAILED, False, None
                message = f"the {what} departure from the padding failed the fine independent check"
                fallbacks.append(f"{what} departure")
        times["verify"] = times.get("verify", 0.0) + time.perf_counter() - t1
    message = "; ".join([m for m in [message] if m] + notes)
    return dataclasses.replace(
        inner,
        status=status,
        start=q_start if q_start is not None else inner.start,
        goal=q_goal if (q_goal is not None and dg is not None) else inner.goal,
        paths={k: join(v) for k, v in inner.paths.items()},
        path=None if path is None else join(path),
        stage_times=times,
        verified=verified,
        message=message,
        verification_fallbacks=tuple(fallbacks),
    )


def departure_passes(space, dep: Departure, resolution: float) -> bool:
    """The fine independent check of a departure: its straight motion valid at its floor padding, ``resolution`` rad."""
    return bool(space.with_padding(dep.floor).is_motion_valid(dep.state, dep.exit, resolution))


__all__ = [
    "DEPARTURE_SLACK",
    "Departure",
    "departure_floor",
    "MAX_DEPARTURE",
    "departure_passes",
    "find_departure",
    "obstacle_distance",
    "solve_departing",
]
