"""OMPL's RRTConnect (and its PathSimplifier) as a reference planner on any :class:`PlanningSpace`.

OMPL plans in a ``RealVectorStateSpace`` with the space's bounds and checks
states through a validity callback that calls our own ``space.is_valid``: the
same collision checker as our planners. OMPL's discrete motion validator
checks a motion every ``fraction x maximum extent`` of the space; the
fraction is set to ``space.resolution / maximum extent``, so that OMPL checks
motions at the same absolute step as our planners (rad for an arm, map units
for the maze).

One OMPL plan gives up to three measured variants (:data:`VARIANTS`):

``ompl-rrtconnect``
    RRTConnect's raw path.
``ompl-rrtconnect-simplified``
    The raw path after OMPL's ``PathSimplifier`` (``simplify`` within the
    budget left after planning: OMPL's ``simplifyMax`` when time allows). Its
    return value says whether the result is valid; when it is False the run
    falls back to the raw path (as a careful user would) and records it.
``ompl-rrtconnect+ours``
    Our post-processing (Dijkstra shortening, B-spline smoothing) on the same
    raw path, timed separately: the two post-processors on the same inputs.

Validators and clock: by default OMPL checks motions with its own discrete
validator; with ``motion_validator=`` it checks them with our object, the very
instance our planners use (:func:`ompl_motion_validator`). The plan time covers
the start and goal checks and ``solve()`` up to the path in hand, as for our
planners; building the state space and the planner, and ``setup()``, is set-up,
recorded apart as ``settings["setup_s"]``.

OMPL is an optional dependency (the ``bench`` extra); it is imported only when
an OMPL planner runs.

Seeding: OMPL draws every random number generator's seed from one global
generator. :func:`run_ompl` reseeds it (``ompl.util.RNG.setSeed``) before
building the planner and the simplifier, so a run depends only on its seed,
whatever ran before in the same process.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from manip_planner.collision.motion import MotionValidator
from manip_planner.errors import MissingExtraError
from manip_planner.extras import install_hint, is_importable
from manip_planner.postprocess import Pipeline
from manip_planner.query.budget import Budget
from manip_planner.query.result import CheckCounts, Status
from manip_planner.spaces.base import PlanningSpace

RAW, SIMPLIFIED, OURS = "ompl-rrtconnect", "ompl-rrtconnect-simplified", "ompl-rrtconnect+ours"
#: The measured OMPL variants, in report order.
VARIANTS = (RAW, SIMPLIFIED, OURS)


class OMPLUnavailableError(MissingExtraError):
    """OMPL's Python bindings are not installed (they come with the ``bench`` extra)."""


INSTALL_HINT = f"install the bench extra: {install_hint('bench')} (PyPI package ompl>=2.0)"


def ompl_available() -> bool:
    """True when ``import ompl`` would find the bindings (nothing is imported)."""
    return is_importable("ompl")


def require_ompl():
    """Import and return ``(ompl.base, ompl.geometric, ompl.util)``, or raise :class:`OMPLUnavailableError`."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError as exc:
        raise OMPLUnavailableError(f"the OMPL planners need OMPL's Python bindings ({exc}); {INSTALL_HINT}") from None
    ou.setLogLevel(ou.LOG_NONE)  # reseeding the global generator logs an error on every run
    return ob, og, ou


@dataclass
class Outcome:
    """What one planner variant produced on one run (before metrics).

    Attributes:
        planner: the variant's name.
        status: a :class:`Status` value (``"solved"``, ``"timeout"`` ...), or ``"crash"``.
        paths: the path after each stage, in order (``"raw"``, then ``"simplified"``
            or ``"shortened"``, ``"smoothed"``), each ``(N, dof)``.
        path: the final path, ``None`` when unsolved.
        stage_times: seconds per stage (``"plan"``, ``"simplify"``, ``"shorten"``, ``"smooth"``).
        stage_counts: work per stage.
        tree_sizes: nodes per tree (OMPL reports one total for both trees).
        iterations: planner iterations, when known.
        extra: variant-specific facts (``simplify_ok`` ...).
    """

    planner: str
    status: str
    message: str = ""
    paths: dict[str, np.ndarray] = field(default_factory=dict)
    path: np.ndarray | None = None
    stage_times: dict[str, float] = field(default_factory=dict)
    stage_counts: dict[str, CheckCounts] = field(default_factory=dict)
    tree_sizes: tuple[int, ...] = ()
    iterations: int | None = None
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status == Status.SOLVED.value


def _ompl_seed(seed: int) -> int:
    """OMPL wants a seed > 0 that fits 32 bits."""
    return int(seed) % 0x7FFFFFFE + 1


def ompl_motion_validator(ob, si, space: PlanningSpace, validator: MotionValidator):
    """Our motion-validator object wrapped as an ``ompl.base.MotionValidator`` for ``si``.

    OMPL calls ``checkMotion(s1, s2)`` (and the overload with a last valid state,
    which gets only the verdict: no last valid state is reported); the wrapper
    hands the states, as arrays, to ``validator.is_valid`` after the bounds test
    our planners apply to a motion's end state. ``validator`` itself is kept on
    the wrapper as ``.validator``: the very object our planners use.
    """
    dof = space.dof
    idx = range(dof)
    lo, hi = (np.asarray(space.lower) - 1e-9).tolist(), (np.asarray(space.upper) + 1e-9).tolist()
    check = validator.is_valid

    class _Wrapped(ob.MotionValidator):
        def __init__(self) -> None:
            super().__init__(si)
            self.validator = validator

        def checkMotion(self, s1, s2, *last) -> bool:
            b = [s2[i] for i in idx]
            for x, low, high in zip(b, lo, hi, strict=True):
                if not low <= x <= high:
                    return False
            return bool(check(np.array([s1[i] for i in idx]), np.array(b)))

    return _Wrapped()


def run_ompl(
    space: PlanningSpace,
    start: np.ndarray,
    goal: np.ndarray,
    seed: int,
    time_limit: float,
    variants: tuple[str, ...] = VARIANTS,
    planner_range: float | None = None,
    postprocess: Pipeline | None = None,
    motion_validator: MotionValidator | None = None,
    goal_states: Sequence[np.ndarray] | None = None,
) -> list[Outcome]:
    """Plan once with OMPL's RRTConnect and return one :class:`Outcome` per requested variant.

    Args:
        space: the planning space; its ``is_valid`` is OMPL's validity callback.
        start, goal: the query (validated ``(dof,)`` arrays).
        seed: the run's seed (reseeds OMPL's global generator).
        time_limit: seconds for planning plus the variant's post-processing.
        variants: which of :data:`VARIANTS` to report.
        planner_range: RRTConnect's range (its step, space units); ``None`` keeps
            OMPL's default (0.2 x the space's maximum extent).
        postprocess: our passes for ``ompl-rrtconnect+ours`` (default pipeline).
        motion_validator: when given, OMPL checks motions with this object of ours
            (:func:`ompl_motion_validator`) instead of its own discrete validator.
        goal_states: several valid goal states (an OMPL ``GoalStates``: any one will do), for
            example the IK solutions of a pose goal; ``goal`` is then ignored except as a label.
            ``extra["settings"]["goal_index"]`` says which one the path ends at.
    """
    ob, og, ou = require_ompl()
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown OMPL variants {unknown}; valid: {VARIANTS}")
    dof = space.dof
    t0 = time.perf_counter()
    c0 = space.counts()
    ou.RNG.setSeed(_ompl_seed(seed))

    sp = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for i in range(dof):
        bounds.setLow(i, float(space.lower[i]))
        bounds.setHigh(i, float(space.upper[i]))
    sp.setBounds(bounds)
    si = ob.SpaceInformation(sp)
    is_valid = space.is_valid
    idx = range(dof)

    def valid(state) -> bool:
        return bool(is_valid(np.array([state[i] for i in idx])))

    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(float(space.resolution) / sp.getMaximumExtent())
    wrapped = None
    if motion_validator is not None:
        wrapped = ompl_motion_validator(ob, si, space, motion_validator)
        si.setMotionValidator(wrapped)
    si.setup()

    def to_state(q: np.ndarray):
        s = sp.allocState()
        for i in idx:
            s[i] = float(q[i])
        return s

    def to_array(path) -> np.ndarray:
        return np.array([[path.getState(k)[i] for i in idx] for k in range(path.getStateCount())], dtype=float)

    s_start, s_goal = to_state(start), to_state(goal)
    planner = None
    try:
        status, message = Status.SOLVED, ""
        goals = [np.asarray(goal, float)] if goal_states is None else [np.asarray(g, float) for g in goal_states]
        # the clock: the start and goal checks, then solve() and the path in hand, as for our planners;
        # building the state space, the planner and its setup() is set-up, reported apart
        t_checks = time.perf_counter()
        if not is_valid(start):
            status, message = Status.INVALID_START, "start is in collision"
        elif not goals or not all(is_valid(g) for g in goals):
            status, message = Status.INVALID_GOAL, "goal is in collision"
        check_time = time.perf_counter() - t_checks
        solve_time = 0.0
        raw = None
        tree_nodes = 0
        used_range = None
        if status is Status.SOLVED:
            pdef = ob.ProblemDefinition(si)
            if goal_states is None:
                pdef.setStartAndGoalStates(s_start, s_goal)
            else:
                pdef.addStartState(s_start)
                region = ob.GoalStates(si)
                for g in goals:
                    region.addState(to_state(g))
                pdef.setGoal(region)
            planner = og.RRTConnect(si)
            if planner_range is not None:
                planner.setRange(float(planner_range))
            planner.setProblemDefinition(pdef)
            planner.setup()
            used_range = float(planner.getRange())
            remaining = time_limit - check_time
            if remaining <= 0:
                status, message = Status.TIMEOUT, "budget spent before planning started"
            else:
                t_solve = time.perf_counter()
                result = planner.solve(float(remaining))
                code = result.getStatus()
                exact = pdef.hasExactSolution()
                if code == ob.PlannerStatus.EXACT_SOLUTION and exact:
                    ompl_path = pdef.getSolutionPath()
                    raw = to_array(ompl_path)
                elif code in (ob.PlannerStatus.TIMEOUT, ob.PlannerStatus.APPROXIMATE_SOLUTION):
                    status, message = Status.TIMEOUT, f"OMPL: {result.asString()}"
                elif code == ob.PlannerStatus.INVALID_START:
                    status, message = Status.INVALID_START, f"OMPL: {result.asString()}"
                elif code == ob.PlannerStatus.INVALID_GOAL:
                    status, message = Status.INVALID_GOAL, f"OMPL: {result.asString()}"
                else:
                    status, message = Status.TIMEOUT, f"OMPL: {result.asString()}"
                solve_time = time.perf_counter() - t_solve
            pd = ob.PlannerData(si)
            planner.getPlannerData(pd)
            tree_nodes = int(pd.numVertices())
        plan_time = check_time + solve_time
        setup_time = time.perf_counter() - t0 - plan_time
        plan_counts = space.counts() - c0 + CheckCounts(motion_checks=int(si.getCheckedMotionCount()))

        tree_sizes = (tree_nodes,) if tree_nodes else ()
        settings = {"range": used_range, "resolution": float(space.resolution),
                    "longest_valid_segment_fraction": float(space.resolution) / sp.getMaximumExtent(),
                    "motion_validator": type(motion_validator).__name__ if motion_validator is not None else "ompl",
                    "setup_s": round(setup_time, 6)}
        out: dict[str, Outcome] = {}
        if goal_states is not None and raw is not None:
            settings["goal_index"] = int(np.argmin([np.linalg.norm(raw[-1] - g) for g in goals]))
        if RAW in variants:
            o = Outcome(RAW, status=status.value, message=message, tree_sizes=tree_sizes, extra={"settings": settings})
            o.stage_times["plan"], o.stage_counts["plan"] = plan_time, plan_counts
            if raw is not None:
                o.paths["raw"] = raw
                o.path = raw
            out[RAW] = o
        # the two post-processors run in turns, so neither always has the warm cache
        order = [v for v in (SIMPLIFIED, OURS) if v in variants]
        if seed % 2:
            order.reverse()
        for variant in order:
            o = Outcome(variant, status=status.value, message=message, tree_sizes=tree_sizes,
                        extra={"settings": dict(settings)})
            o.stage_times["plan"], o.stage_counts["plan"] = plan_time, plan_counts
            out[variant] = o
            if raw is None:
                continue
            o.paths["raw"] = raw
            left = time_limit - plan_time
            if variant == SIMPLIFIED:
                t1, c1 = time.perf_counter(), space.counts()
                m1 = int(si.getCheckedMotionCount())
                simplifier = og.PathSimplifier(si)
                p = og.PathGeometric(ompl_path)
                ok = bool(simplifier.simplify(p, float(max(left, 0.0)), True))
                simplified = to_array(p)
                o.stage_times["simplify"] = time.perf_counter() - t1
                o.stage_counts["simplify"] = space.counts() - c1 + CheckCounts(
                    motion_checks=int(si.getCheckedMotionCount()) - m1
                )
                o.extra["simplify_ok"] = ok
                o.paths["simplified"] = simplified
                if ok and np.array_equal(simplified[0], raw[0]) and np.array_equal(simplified[-1], raw[-1]):
                    o.path = simplified
                else:  # OMPL says the simplified path may be invalid: keep the raw path
                    o.path = raw
                    o.message = "PathSimplifier returned False; the raw path is kept"
            else:
                pipeline = Pipeline() if postprocess is None else postprocess
                clock = Budget(time_limit=max(left, 1e-9)).start(space.state_check_count)
                path = raw
                for p in pipeline:
                    if clock.exhausted():
                        o.message = f"budget ran out before the {p.stage} pass"
                        break
                    t1, c1 = time.perf_counter(), space.counts()
                    path = o.paths[p.stage] = p.apply(space, path, clock)
                    o.stage_times[p.stage] = time.perf_counter() - t1
                    o.stage_counts[p.stage] = space.counts() - c1
                o.path = path
        return [out[v] for v in VARIANTS if v in out]
    finally:
        if planner is not None:
            planner.clear()


__all__ = [
    "INSTALL_HINT",
    "OMPLUnavailableError",
    "OURS",
    "Outcome",
    "RAW",
    "SIMPLIFIED",
    "VARIANTS",
    "ompl_available",
    "ompl_motion_validator",
    "require_ompl",
    "run_ompl",
]
