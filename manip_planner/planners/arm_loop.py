"""The compiled RRT-Connect loop for arm spaces: the Python side that owns the buffers, polls the budget and
builds the result (the loop itself: :mod:`~manip_planner.planners.arm_loop_kernel`).

:meth:`RRTConnect.solve <manip_planner.planners.rrt_connect.RRTConnect.solve>` comes here when its space offers a
compiled world (:meth:`ArmSpace.compiled_world <manip_planner.spaces.arm.ArmSpace.compiled_world>`) and its
steering is one the kernel knows (:func:`steering_kinds`). Everything that decides the result is the same as
in the Python loop: the samples (drawn from ``rng`` in the same batches), the order of EXTEND and CONNECT, the
nearest neighbours (exact), the steering and the motion certificates; iteration and state-check limits stop
the loop at the same iteration. Between chunks of iterations (sized to take about :data:`CHUNK_SECONDS`) the
loop returns to Python to poll the clock and cancellation, to grow the trees and to ask a goal sampler for
roots.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

import manip_planner.planners.arm_loop_kernel as kernel
from manip_planner.planners.output import PlannerOutput, joined_path
from manip_planner.planners.steering import APFSteering, Attraction, Steering, StraightSteering
from manip_planner.planners.tree import Tree
from manip_planner.query.budget import BudgetClock
from manip_planner.query.result import Status
from manip_planner.spaces.arm_compiled import ArmWorld, LoopCounts
from manip_planner.spaces.arm_field_kernel import N_PARAMS
from manip_planner.spaces.base import APFParams

#: Wall time (s) one compiled chunk of iterations aims at; the budget and cancellation are polled between chunks.
CHUNK_SECONDS = 0.004
#: Iterations of the first chunk, and the most of any chunk.
FIRST_CHUNK, MAX_CHUNK = 4, 256
#: The loop's choices of :class:`~manip_planner.planners.rrt_connect.RRTConnect`'s ``loop``.
LOOP_KINDS = ("auto", "python", "compiled")

_ATTRACTION_KIND = {Attraction.SAMPLE: kernel.APF_SAMPLE, Attraction.SAMPLE_AND_GOAL: kernel.APF_SAMPLE_AND_GOAL,
                    Attraction.AS_WRITTEN: kernel.APF_AS_WRITTEN}


@runtime_checkable
class CompiledSpace(Protocol):
    """A space whose motion checks and field can run in compiled loops (:class:`~manip_planner.spaces.arm.ArmSpace`)."""

    def compiled_world(self) -> ArmWorld | None: ...

    def record_compiled(self, counts: LoopCounts) -> None: ...

    def default_apf_params(self) -> APFParams: ...


def steering_kinds(steering: Steering, connect: Steering | None) -> tuple[int, int, APFParams | None, float] | None:
    """``(extend kind, connect kind, APF params or None for the space's, goal weight)`` of the kernel for these
    steerings, or ``None`` when the kernel does not know one (a user-defined steering) or the two APF steerings
    differ in gains or goal weight (the kernel holds one field setting)."""

    def kind(s: Steering) -> int | None:
        if type(s) is StraightSteering:
            return kernel.STRAIGHT
        if type(s) is APFSteering:
            return _ATTRACTION_KIND[s.attraction]
        return None

    connect = steering if connect is None else connect
    k_extend, k_connect = kind(steering), kind(connect)
    if k_extend is None or k_connect is None:
        return None
    apf = [s for s in (steering, connect) if isinstance(s, APFSteering)]
    if len(apf) == 2 and (apf[0].params != apf[1].params or apf[0].goal_weight != apf[1].goal_weight):
        return None
    params = apf[0].params if apf else None
    goal_weight = apf[0].goal_weight if apf else 1.0
    return k_extend, k_connect, params, goal_weight


def compiled_world(space: object) -> ArmWorld | None:
    """The space's compiled world, or ``None`` when it has none."""
    return space.compiled_world() if isinstance(space, CompiledSpace) else None


class ArmLoop:
    """One solve's buffers: the two trees, the kernel's state, configuration and counters."""

    def __init__(self, max_connect_steps: int, space: CompiledSpace, world: ArmWorld, kinds: tuple, step: float,
                 start: np.ndarray, goal: np.ndarray, goal_roots: Sequence[np.ndarray], clock: BudgetClock) -> None:
        k_extend, k_connect, params, goal_weight = kinds
        params = params if params is not None else space.default_apf_params()
        self.space, self.world, self.clock = space, world, clock
        self.t_start, self.t_goal = Tree(start), Tree(goal)
        for q in goal_roots:
            self.t_goal.add_root(q)
        self.min_free = max_connect_steps + 2
        c, f = world.certify, world.field
        self.state = np.zeros(kernel.N_STATE, dtype=np.int64)
        self.config = np.zeros(kernel.N_CONFIG, dtype=np.int64)
        self.config[kernel.EXTEND_KIND], self.config[kernel.CONNECT_KIND] = k_extend, k_connect
        self.config[kernel.MAX_CONNECT] = max_connect_steps
        self.config[kernel.MIN_FREE] = self.min_free
        self.config[kernel.MAX_STATES], self.config[kernel.MAX_EXACT] = c.max_states, c.max_exact
        self.real = np.zeros(kernel.N_REAL)
        self.real[kernel.STEP] = step
        self.real[kernel.FLOOR], self.real[kernel.THRESHOLD] = c.floor, c.threshold
        self.real[kernel.PAD], self.real[kernel.TOL], self.real[kernel.MIN_REACH] = c.padding, c.tolerance, c.min_reach
        self.fparams = np.zeros(N_PARAMS)
        self.fparams[:8] = (params.attraction_gain, params.repulsion_gain, params.influence_radius, f.task_weight,
                            f.orientation_scale_sq, f.min_distance, goal_weight, 0.0)
        self.counts = np.zeros(kernel.N_COUNTS, dtype=np.int64)

    def run(self, samples: np.ndarray, first_sample: int, last: int) -> int:
        """Iterations up to ``last`` (or to a stop): a return code of :func:`kernel.run_chunk`; counters recorded."""
        for tree in (self.t_start, self.t_goal):
            tree.reserve(self.min_free)
        n0, p0, i0 = self.t_start.buffers()
        n1, p1, i1 = self.t_goal.buffers()
        st = self.state
        st[kernel.SIZE0], st[kernel.SIZE1] = self.t_start.size, self.t_goal.size
        budget = self.clock.budget
        self.config[kernel.LAST_ITERATION] = last
        self.config[kernel.MAX_ITERATIONS] = -1 if budget.max_iterations is None else budget.max_iterations
        left = self.clock.checks_left()
        self.config[kernel.CHECKS_LEFT] = -1 if left is None else left
        self.counts[:] = 0
        c, f = self.world.certify, self.world.field
        code = kernel.run_chunk(n0, p0, i0, n1, p1, i1, st, self.config, self.real, self.world.bounds, samples,
                                first_sample, self.fparams, f.ints, f.floats, f.allowed, c.speed_radii, c.ints,
                                c.floats, c.scratch, c.shape_ints, c.shape_floats, c.geom_link, c.stack, c.rows,
                                self.counts)
        k = self.counts
        self.t_start.grown_to(int(st[kernel.SIZE0]), int(k[kernel.NEAREST0]))
        self.t_goal.grown_to(int(st[kernel.SIZE1]), int(k[kernel.NEAREST1]))
        self.space.record_compiled(LoopCounts(int(k[kernel.MOTIONS]), int(k[kernel.UNPROVEN]), int(k[kernel.STATES]),
                                              int(k[kernel.EXACT]), int(k[kernel.APF_CALLS])))
        return int(code)


def solve(
    max_connect_steps: int,
    space: CompiledSpace,
    world: ArmWorld,
    kinds: tuple,
    step: float,
    start: np.ndarray,
    goal: np.ndarray,
    rng: np.random.Generator,
    clock: BudgetClock,
    goal_roots: Sequence[np.ndarray],
    goal_sampler: Callable[[np.ndarray], np.ndarray | None] | None,
    goal_sample_interval: int,
    sample_batch: int,
) -> PlannerOutput:
    """:meth:`RRTConnect.solve` with the compiled loop (CONNECT capped at ``max_connect_steps`` steps;
    ``start`` and ``goal`` valid, the direct motions tried)."""
    loop = ArmLoop(max_connect_steps, space, world, kinds, step, start, goal, goal_roots, clock)
    t_start, t_goal = loop.t_start, loop.t_goal
    status: Status | None = None
    path = None
    goal_index: int | None = None
    it = 0
    sampled_at = 0
    samples = np.empty((0, len(start)))
    first_sample = 1
    chunk = FIRST_CHUNK
    max_iterations = clock.budget.max_iterations
    while status is None:
        reason = clock.stop_reason()
        if reason is not None:
            status = Status.from_stop(reason)
            break
        nxt = it + 1
        last = nxt + chunk - 1
        if goal_sampler is not None:
            if nxt % goal_sample_interval == 0 and sampled_at != nxt:
                sampled_at = nxt
                q_goal = goal_sampler(t_start.nodes)
                if q_goal is not None:
                    t_goal.add_root(q_goal, nxt)
            last = min(last, (nxt // goal_sample_interval + 1) * goal_sample_interval - 1)
        if nxt % sample_batch == 1 or sample_batch == 1:
            samples = np.ascontiguousarray(space.sample_many(rng, sample_batch))  # type: ignore[attr-defined]
            first_sample = nxt
        last = min(last, first_sample + sample_batch - 1)
        if max_iterations is not None:
            last = min(last, max_iterations)
        t0 = time.perf_counter()
        code = loop.run(samples, first_sample, last)
        spent = time.perf_counter() - t0
        done = int(loop.state[kernel.ITERATION]) - it
        it = int(loop.state[kernel.ITERATION])
        clock.iterations = it
        if code == kernel.SOLVED:
            a, i_a, i_b = (int(x) for x in loop.state[kernel.SOLVED_TREE : kernel.SOLVED_B + 1])
            path, goal_index = joined_path(t_start, t_goal, a == 0, i_a, i_b)
            status = Status.SOLVED
            break
        if done > 0 and spent > 0.0:
            chunk = int(min(MAX_CHUNK, 2 * chunk, max(1.0, math.floor(done * CHUNK_SECONDS / spent))))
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


__all__ = ["CHUNK_SECONDS", "LOOP_KINDS", "ArmLoop", "CompiledSpace", "compiled_world", "solve", "steering_kinds"]
