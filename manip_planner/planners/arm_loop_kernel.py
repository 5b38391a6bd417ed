"""RRT-Connect's inner loop for arm spaces in compiled code (numba): EXTEND and CONNECT with straight or APF
steering, exact nearest neighbours, tree storage and certified motion checks, for a chunk of iterations per call.

The loop is the one of :meth:`~manip_planner.planners.rrt_connect.RRTConnect.solve`, step for step (the Python
loop is the reference; ``tests/test_arm_loop.py`` holds the two to the same verdicts and paths): iteration
``it`` (from 1) extends tree ``(it + 1) % 2`` (0: the start tree, 1: the goal tree) toward its sample, and on
success CONNECTs the other tree to the new node. Motions are proven free by
:func:`~manip_planner.collision.broadphase.certify_kernel.certify_motion` and the APF comes from
:func:`~manip_planner.spaces.arm_field_kernel.field_eval`, the kernels the Python loop calls one at a time.

Data layout (:class:`~manip_planner.planners.arm_loop.ArmLoop` builds and owns every buffer):

* trees ``t``: ``nodes_t (cap_t, dof)``, ``parents_t (cap_t,)`` (``-1`` for a root), ``iters_t (cap_t,)``;
  their sizes are ``state[SIZE0]``, ``state[SIZE1]``; the first row of each tree is its first root;
* ``state`` (int64, :data:`N_STATE`): sizes, the last iteration done, and on return the result nodes;
* ``config`` (int64, :data:`N_CONFIG`): steering kinds (:data:`STRAIGHT`, :data:`APF_SAMPLE`,
  :data:`APF_SAMPLE_AND_GOAL`, :data:`APF_AS_WRITTEN`) of EXTEND and CONNECT, the CONNECT cap, the last
  iteration of this chunk, the iteration cap (``-1``: none), the state checks left (``-1``: no limit), the
  free rows a tree needs before an iteration, and the certifier's state and exact-state caps;
* ``real`` (float64, :data:`N_REAL`): the step (rad), the certifier's floor, exact threshold, padding,
  tolerance (m) and smallest reach (rad);
* ``bounds (4, dof)``: lower and upper joint limits, and the same widened by 1e-9 rad (the in-bounds test);
* ``samples (B, dof)``: the samples of iterations ``first_sample ...``;
* ``counts`` (int64, :data:`N_COUNTS`): motions, unproven motions, states, exact states, APF evaluations and
  nearest-neighbour queries per tree, added to.

Units: rad for states, m for distances.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from manip_planner.collision.broadphase.certify_kernel import certify_motion
from manip_planner.spaces.arm_field_kernel import MODE_FORCE, MODE_REPULSION, field_eval

#: Steering kinds (``config[EXTEND_KIND]``, ``config[CONNECT_KIND]``).
STRAIGHT, APF_SAMPLE, APF_SAMPLE_AND_GOAL, APF_AS_WRITTEN = 0, 1, 2, 3
#: ``state`` slots: tree sizes, last iteration done, and the solved pair (extended tree, its node, the other's node).
SIZE0, SIZE1, ITERATION, SOLVED_TREE, SOLVED_A, SOLVED_B = 0, 1, 2, 3, 4, 5
N_STATE = 6
#: ``config`` slots.
EXTEND_KIND, CONNECT_KIND, MAX_CONNECT, LAST_ITERATION, MAX_ITERATIONS, CHECKS_LEFT, MIN_FREE, MAX_STATES, MAX_EXACT = (
    0, 1, 2, 3, 4, 5, 6, 7, 8)
N_CONFIG = 9
#: ``real`` slots.
STEP, FLOOR, THRESHOLD, PAD, TOL, MIN_REACH = 0, 1, 2, 3, 4, 5
N_REAL = 6
#: ``counts`` slots.
MOTIONS, UNPROVEN, STATES, EXACT, APF_CALLS, NEAREST0, NEAREST1 = 0, 1, 2, 3, 4, 5, 6
N_COUNTS = 7
#: Return codes of :func:`run_chunk`.
CHUNK_DONE, SOLVED, NEED_SPACE, CHECKS_OUT = 0, 1, 2, 3
#: EXTEND outcomes (as in :class:`~manip_planner.planners.rrt_connect.ExtendResult`).
_TRAPPED, _ADVANCED, _REACHED = 0, 1, 2
_PROVEN, _UNPROVEN = 0, 2


@njit(cache=True)
def _norm(v):
    return math.sqrt(np.sum(v * v))


@njit(cache=True)
def _distance(a, b):
    s = 0.0
    for k in range(a.shape[0]):
        d = b[k] - a[k]
        s += d * d
    return math.sqrt(s)


@njit(cache=True)
def _nearest(nodes, size, q):
    """Index of the row of ``nodes[:size]`` nearest to ``q`` (the first on ties)."""
    best = math.inf
    i_best = 0
    n = q.shape[0]
    for i in range(size):
        s = 0.0
        for k in range(n):
            d = nodes[i, k] - q[k]
            s += d * d
        if s < best:
            best = s
            i_best = i
    return i_best


@njit(cache=True)
def _motion_free(q0, q1, bounds, real, config, speed_radii, c_ints, c_floats, c_scratch, si, sf, geom_link, stack,
                 rows, v_link, counts):
    """The arm space's ``is_motion_valid(q0, q1)``: ``q1`` within the limits, then proven free (counted)."""
    n = q1.shape[0]
    for k in range(n):
        if not (bounds[2, k] <= q1[k] <= bounds[3, k]):
            return False
    counts[MOTIONS] += 1
    s = 0.0
    for k in range(n):
        d = q1[k] - q0[k]
        s += d * d
    if s == 0.0:  # a tree node again: valid (the Python validator checks it as one state)
        counts[STATES] += 1
        return True
    norm = math.sqrt(s)
    L = speed_radii.shape[0]
    for k in range(n):
        v_link[L + k] = abs(q1[k] - q0[k]) / norm
    for i in range(L):
        acc = 0.0
        for k in range(n):
            acc += speed_radii[i, k] * v_link[L + k]
        v_link[i] = acc
    status, states, exact = certify_motion(q0, q1, v_link, c_ints, c_floats, c_scratch, si, sf, geom_link,
                                           real[FLOOR], real[THRESHOLD], real[PAD], real[TOL], real[MIN_REACH],
                                           config[MAX_STATES], config[MAX_EXACT], stack, rows)
    counts[STATES] += states
    counts[EXACT] += exact
    if status == _UNPROVEN:
        counts[UNPROVEN] += 1
    return status == _PROVEN


@njit(cache=True)
def _steer(kind, q_near, target, tree_goal, step, bounds, fparams, f_ints, f_floats, f_allowed, force, tmp, out,
           counts):
    """The new state of a step from ``q_near`` toward ``target`` (farther than ``step``) into ``out``."""
    n = q_near.shape[0]
    if kind == STRAIGHT:
        nd = 0.0
        for k in range(n):
            nd += (target[k] - q_near[k]) ** 2
        nd = math.sqrt(nd)
        for k in range(n):
            out[k] = q_near[k] + step * ((target[k] - q_near[k]) / nd if nd > 0.0 else 0.0)
        return
    C, K = fparams[0], fparams[1]
    if kind == APF_AS_WRITTEN:
        for k in range(n):
            force[k] = C * (target[k] - q_near[k])
        if K > 0.0:
            counts[APF_CALLS] += 1
            field_eval(np.int64(MODE_REPULSION), q_near, q_near, q_near, fparams, f_ints, f_floats, f_allowed, tmp)
            nr = _norm(tmp)
            if nr > 0.0:
                for k in range(n):
                    force[k] += K * (tmp[k] / nr)
    else:
        if K > 0.0:
            counts[APF_CALLS] += 1
        fparams[7] = 1.0 if kind == APF_SAMPLE_AND_GOAL else 0.0
        goal = tree_goal if kind == APF_SAMPLE_AND_GOAL else target
        field_eval(np.int64(MODE_FORCE), q_near, target, goal, fparams, f_ints, f_floats, f_allowed, force)
    nf = _norm(force)
    if nf > 0.0:
        for k in range(n):
            tmp[k] = force[k] / nf
    else:
        nd = 0.0
        for k in range(n):
            nd += (target[k] - q_near[k]) ** 2
        nd = math.sqrt(nd)
        for k in range(n):
            tmp[k] = (target[k] - q_near[k]) / nd if nd > 0.0 else 0.0
    for k in range(n):
        x = q_near[k] + step * tmp[k]
        out[k] = min(max(x, bounds[0, k]), bounds[1, k])


@njit(cache=True)
def _near(t, nodes, state, target, counts):
    """The node of tree ``t`` nearest to ``target`` and its distance (one counted nearest-neighbour query)."""
    counts[NEAREST0 + t] += 1
    i_near = _nearest(nodes, state[t], target)
    return i_near, _distance(nodes[i_near], target)


@njit(cache=True)
def _extend(t, nodes, parents, iters, state, target, tree_goal, it, i_near, d_near, kind, config, real,
            bounds, fparams, f_ints, f_floats, f_allowed, speed_radii, c_ints, c_floats, c_scratch, si, sf, geom_link,
            stack, rows, v_link, force, tmp, q_new, counts):
    """EXTEND tree ``t`` from its node ``i_near`` (at ``d_near`` rad from ``target``, see :func:`_near`) toward
    ``target``: ``(outcome, node, distance to target)`` (RRTConnect._extend). Every argument has one type
    (no literals), so the function compiles once."""
    size = state[t]
    q_near = nodes[i_near]
    step = real[STEP]
    reached = d_near <= step
    if reached:
        q_new[:] = target
    else:
        _steer(kind, q_near, target, tree_goal, step, bounds, fparams, f_ints, f_floats, f_allowed, force, tmp, q_new,
               counts)
        if _distance(q_near, q_new) < 1e-12:
            return _TRAPPED, i_near, d_near
    if not _motion_free(q_near, q_new, bounds, real, config, speed_radii, c_ints, c_floats, c_scratch, si, sf,
                        geom_link, stack, rows, v_link, counts):
        return _TRAPPED, i_near, d_near
    nodes[size] = q_new
    parents[size] = i_near
    iters[size] = it
    state[t] = size + 1
    if reached:
        return _REACHED, size, 0.0
    return _ADVANCED, size, _distance(q_new, target)


@njit(cache=True)
def _limits_reached(it, config, counts, states0):
    """The Python loop's ``clock.exhausted()`` inside CONNECT, for the limits that are counts."""
    if config[MAX_ITERATIONS] >= 0 and it >= config[MAX_ITERATIONS]:
        return True
    return config[CHECKS_LEFT] >= 0 and counts[STATES] - states0 >= config[CHECKS_LEFT]


@njit(cache=True)
def run_chunk(nodes0, parents0, iters0, nodes1, parents1, iters1, state, config, real, bounds, samples, first_sample,
              fparams, f_ints, f_floats, f_allowed, speed_radii, c_ints, c_floats, c_scratch, si, sf, geom_link,
              stack, rows, counts):
    """Iterations ``state[ITERATION] + 1 .. config[LAST_ITERATION]`` of RRT-Connect; a code of this module.

    Before each iteration the chunk stops with :data:`NEED_SPACE` when a tree has fewer than
    ``config[MIN_FREE]`` free rows, and with :data:`CHECKS_OUT` when the state checks of the chunk reach
    ``config[CHECKS_LEFT]``; :data:`SOLVED` sets ``state[SOLVED_TREE]`` (the tree extended, 0 or 1),
    ``state[SOLVED_A]`` (its new node) and ``state[SOLVED_B]`` (the other tree's node equal to it).
    """
    n = nodes0.shape[1]
    v_link = np.empty(speed_radii.shape[0] + n)
    force = np.empty(n)
    tmp = np.empty(n)
    q_new = np.empty(n)
    target = np.empty(n)
    states0 = counts[STATES]
    max_connect = config[MAX_CONNECT]
    it = state[ITERATION]
    while it < config[LAST_ITERATION]:
        if state[SIZE0] + config[MIN_FREE] > nodes0.shape[0] or state[SIZE1] + config[MIN_FREE] > nodes1.shape[0]:
            return NEED_SPACE
        if config[CHECKS_LEFT] >= 0 and counts[STATES] - states0 >= config[CHECKS_LEFT]:
            return CHECKS_OUT
        it += 1
        state[ITERATION] = it
        a = (it + 1) % 2
        b = 1 - a
        na, pa, ia = (nodes0, parents0, iters0) if a == 0 else (nodes1, parents1, iters1)
        nb, pb, ib = (nodes1, parents1, iters1) if a == 0 else (nodes0, parents0, iters0)
        q_rand = samples[it - first_sample]
        i_n, d_n = _near(a, na, state, q_rand, counts)
        res_a, i_a, _ = _extend(a, na, pa, ia, state, q_rand, nb[0], it, i_n, d_n, config[EXTEND_KIND], config,
                                real, bounds, fparams, f_ints, f_floats, f_allowed, speed_radii, c_ints, c_floats,
                                c_scratch, si, sf, geom_link, stack, rows, v_link, force, tmp, q_new, counts)
        if res_a == _TRAPPED:
            continue
        target[:] = na[i_a]
        kind = config[CONNECT_KIND]
        i_n, d_n = _near(b, nb, state, target, counts)
        res, i, d = _extend(b, nb, pb, ib, state, target, na[0], it, i_n, d_n, kind, config, real, bounds,
                            fparams, f_ints, f_floats, f_allowed, speed_radii, c_ints, c_floats, c_scratch, si, sf,
                            geom_link, stack, rows, v_link, force, tmp, q_new, counts)
        steps = 0
        while res == _ADVANCED:  # CONNECT: at most max_connect further steps, then trapped whatever the last gave
            if _limits_reached(it, config, counts, states0):
                res = _TRAPPED
                break
            steps += 1
            best = d
            res, i, d = _extend(b, nb, pb, ib, state, target, na[0], it, i, d, kind, config, real, bounds,
                                fparams, f_ints, f_floats, f_allowed, speed_radii, c_ints, c_floats, c_scratch, si,
                                sf, geom_link, stack, rows, v_link, force, tmp, q_new, counts)
            if (res == _ADVANCED and d >= best - 1e-12) or steps >= max_connect:  # no progress, or the cap
                res = _TRAPPED
        if res == _REACHED:
            state[SOLVED_TREE], state[SOLVED_A], state[SOLVED_B] = a, i_a, i
            return SOLVED
    return CHUNK_DONE


__all__ = ["APF_AS_WRITTEN", "APF_SAMPLE", "APF_SAMPLE_AND_GOAL", "CHECKS_OUT", "CHUNK_DONE", "N_CONFIG",
           "N_COUNTS", "N_REAL", "N_STATE", "NEED_SPACE", "SOLVED", "STRAIGHT", "run_chunk"]
