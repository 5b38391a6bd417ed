"""RRT-Connect (Kuffner and LaValle, 2000) with a pluggable steering rule.

With :class:`~manip_planner.planners.steering.StraightSteering` this is the
classic planner (the baseline); with
:class:`~manip_planner.planners.steering.APFSteering` it is the improved
APF-RRT-Connect of Zhu et al. The tree machinery is the same for both.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

import manip_planner.planners.arm_loop as arm_loop
from manip_planner.errors import InvalidParameterError, check_positive
from manip_planner.planners.arm_loop import LOOP_KINDS
from manip_planner.planners.output import PlannerOutput, joined_path
from manip_planner.planners.steering import APFSteering, Attraction, Steering, StraightSteering
from manip_planner.planners.tree import Tree
from manip_planner.query.budget import BudgetClock
from manip_planner.query.result import Status
from manip_planner.spaces.arm_compiled import ArmWorld
from manip_planner.spaces.base import APFParams, PlanningSpace

#: Samples are drawn from the generator this many at a time (cheaper than one by one).
_SAMPLE_BATCH = 256
#: With a goal sampler, the planner asks it for one more goal root every this many iterations.
GOAL_SAMPLE_INTERVAL = 16


class ExtendResult(enum.Enum):
    """Outcome of one EXTEND."""

    TRAPPED = "trapped"
    ADVANCED = "advanced"
    REACHED = "reached"


@dataclass(frozen=True)
class RRTConnect:
    """Bidirectional RRT with EXTEND/CONNECT and tree swapping.

    Attributes:
        steering: how a new node is placed (straight or APF).
        connect_steering: how CONNECT places its nodes; ``None`` (default) uses ``steering``, so
            the APF steers CONNECT too; ``StraightSteering()`` gives straight CONNECT steps.
        max_connect_steps: cap on EXTEND calls within one CONNECT; CONNECT also
            stops when a step does not bring the tree closer to its target.
        name: label used in results and reports.
        loop: ``"auto"`` (default): the compiled loop (:mod:`~manip_planner.planners.arm_loop`) when the space
            offers a compiled world and the steering is straight or APF, else the Python loop; ``"python"``:
            always the Python loop (the reference); ``"compiled"``: the compiled loop or an
            :class:`InvalidParameterError` saying why not. Both loops give the same trees from the same seed
            (up to floating-point rounding in the certificates' speed bounds).
    """

    steering: Steering = field(default_factory=StraightSteering)
    connect_steering: Steering | None = None
    max_connect_steps: int = 10_000
    name: str = ""
    loop: str = "auto"

    def __post_init__(self) -> None:
        check_positive("max_connect_steps", self.max_connect_steps)
        if self.loop not in LOOP_KINDS:
            raise InvalidParameterError(f"loop must be one of {', '.join(LOOP_KINDS)}; got {self.loop!r}")
        if not self.name:
            label = "apf-rrt-connect" if isinstance(self.steering, APFSteering) else "rrt-connect"
            object.__setattr__(self, "name", label)

    # ------------------------------------------------------------------ core
    def _compiled_loop(self, space: PlanningSpace) -> tuple[ArmWorld, tuple] | None:
        """The compiled world and steering kinds when this solve runs the compiled loop, else ``None``."""
        if self.loop == "python":
            return None
        world = arm_loop.compiled_world(space)
        kinds = arm_loop.steering_kinds(self.steering, self.connect_steering)
        if world is not None and kinds is not None:
            return world, kinds
        if self.loop == "compiled":
            why = ("the space has no compiled world (it needs an ArmSpace with certified motions, the compiled field, "
                   "no near scopes, and none of ArmSpace.COMPILED_LOOP_METHODS overridden, as a constrained "
                   "space does)" if world is None else
                   "the steering is not StraightSteering or APFSteering (or EXTEND and CONNECT differ in APF gains)")
            raise InvalidParameterError(f"loop='compiled' cannot run here: {why}; use loop='auto' or 'python'")
        return None

    def _extend(
        self,
        space: PlanningSpace,
        tree: Tree,
        target: np.ndarray,
        tree_goal: np.ndarray,
        step: float,
        it: int,
        near: tuple[int, float] | None = None,
        steering: Steering | None = None,
    ) -> tuple[ExtendResult, int, float]:
        """EXTEND ``tree`` toward ``target``; returns the outcome, the new (or nearest) node and its distance.

        ``near`` is the nearest node and its distance when the caller already knows them;
        ``steering`` overrides :attr:`steering` (CONNECT's own steering).
        """
        if near is None:
            i_near = tree.nearest(target)
            d = space.distance(tree.node(i_near), target)
        else:
            i_near, d = near
        q_near = tree.node(i_near)
        if d <= step:
            q_new, reached = target, True
        else:
            q_new = (steering or self.steering).steer(space, q_near, target, tree_goal, step)
            reached = False
            if space.distance(q_near, q_new) < 1e-12:
                return ExtendResult.TRAPPED, i_near, d
        if not space.is_motion_valid(q_near, q_new):
            return ExtendResult.TRAPPED, i_near, d
        i_new = tree.add(q_new, i_near, it)
        if reached:
            return ExtendResult.REACHED, i_new, 0.0
        return ExtendResult.ADVANCED, i_new, space.distance(q_new, target)

    def _connect(
        self,
        space: PlanningSpace,
        tree: Tree,
        target: np.ndarray,
        tree_goal: np.ndarray,
        step: float,
        it: int,
        clock: BudgetClock,
    ) -> tuple[ExtendResult, int]:
        """CONNECT: repeat EXTEND toward a fixed ``target`` while it advances.

        The target is fixed, so after the first nearest-neighbour query the
        nearest node is either the previous nearest or the node just added:
        tracking it gives the same answer as a fresh query at no cost.
        """
        steer = self.connect_steering
        result, i, d = self._extend(space, tree, target, tree_goal, step, it, steering=steer)
        for _ in range(self.max_connect_steps):
            if result is not ExtendResult.ADVANCED:
                return result, i
            if clock.exhausted():
                break
            best = d
            result, i, d = self._extend(space, tree, target, tree_goal, step, it, near=(i, d), steering=steer)
            if result is ExtendResult.ADVANCED and d >= best - 1e-12:
                # no progress (an APF equilibrium): give up like a trapped step
                return ExtendResult.TRAPPED, i
        return ExtendResult.TRAPPED, i

    def solve(
        self,
        space: PlanningSpace,
        start: np.ndarray,
        goal: np.ndarray,
        rng: np.random.Generator,
        clock: BudgetClock,
        *,
        goal_roots: Sequence[np.ndarray] = (),
        goal_sampler: Callable[[np.ndarray], np.ndarray | None] | None = None,
        goal_sample_interval: int = GOAL_SAMPLE_INTERVAL,
    ) -> PlannerOutput:
        """Grow trees from ``start`` and ``goal`` (both valid) until they connect or the budget ends.

        A goal region: ``goal_roots`` (valid states) are further roots of the goal tree, and
        ``goal_sampler`` (called every ``goal_sample_interval`` iterations with the start tree's
        nodes, ``(n, dof)``) may return one more valid goal state to add as a root, or ``None``.
        Reaching any root solves the query.
        """
        step = self.steering.step_size if self.steering.step_size is not None else space.default_step_size
        compiled = self._compiled_loop(space)
        t_start, t_goal = Tree(start), Tree(goal)
        for q in goal_roots:
            t_goal.add_root(q)
        ta, tb = t_start, t_goal
        status: Status | None = None
        path = None
        goal_index: int | None = None
        it = 0
        if space.is_motion_valid(start, goal):  # trivial query: the straight motion is free
            path = np.stack([start, goal])
            status, goal_index = Status.SOLVED, 0
        else:
            for k, q in enumerate(goal_roots, start=1):
                if space.is_motion_valid(start, q):
                    path = np.stack([start, np.asarray(q, dtype=float)])
                    status, goal_index = Status.SOLVED, k
                    break
        if status is None and compiled is not None:
            world, kinds = compiled
            return arm_loop.solve(self.max_connect_steps, space, world, kinds, step,  # type: ignore[arg-type]
                                  start, goal, rng, clock, goal_roots, goal_sampler, goal_sample_interval,
                                  _SAMPLE_BATCH)
        while status is None:
            reason = clock.stop_reason()
            if reason is not None:
                status = Status.from_stop(reason)
                break
            it += 1
            clock.iterations = it
            if goal_sampler is not None and it % goal_sample_interval == 0:
                q_goal = goal_sampler(t_start.nodes)
                if q_goal is not None:
                    t_goal.add_root(q_goal, it)
            if it % _SAMPLE_BATCH == 1:
                samples = space.sample_many(rng, _SAMPLE_BATCH)
            q_rand = samples[(it - 1) % _SAMPLE_BATCH]
            res_a, i_a, _ = self._extend(space, ta, q_rand, tb.root, step, it)
            if res_a is not ExtendResult.TRAPPED:
                q_new = ta.node(i_a)
                res_b, i_b = self._connect(space, tb, q_new, ta.root, step, it, clock)
                if res_b is ExtendResult.REACHED:
                    path, goal_index = joined_path(t_start, t_goal, ta is t_start, i_a, i_b)
                    status = Status.SOLVED
                    break
            ta, tb = tb, ta
        message = "" if status is Status.SOLVED else f"no connection after {it} iterations"
        return PlannerOutput(
            status=status,
            path=path,
            trees=(t_start.export(), t_goal.export()),
            iterations=it,
            nearest_queries=t_start.nearest_queries + t_goal.nearest_queries,
            message=message,
            goal_index=goal_index,
            goal_roots=len(t_goal.roots),
        )


def baseline(step_size: float | None = None) -> RRTConnect:
    """Plain RRT-Connect (straight steering)."""
    return RRTConnect(steering=StraightSteering(step_size))


def apf_rrt_connect(step_size: float | None = None, params: APFParams | None = None,
                    attraction: Attraction = Attraction.SAMPLE, goal_weight: float = 0.5) -> RRTConnect:
    """APF-RRT-Connect; the arguments are those of :class:`APFSteering`."""
    return RRTConnect(steering=APFSteering(step_size=step_size, params=params, attraction=attraction,
                                           goal_weight=goal_weight))
