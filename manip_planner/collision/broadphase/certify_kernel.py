"""Compiled certification of one straight motion: bisection on reaches, exact reaches near contact, one call.

An interval ``[a, b]`` (arc length, state units) is covered when ``reach(a) + reach(b) >= b - a``; otherwise
the middle of its uncovered part is bounded and both halves are examined, end state first (after
Schwarzer, Saha and Latombe's adaptive dynamic collision checking; here reaches come from clearance lower
bounds over closing-speed bounds). A state's reach is the sphere kernel's
(:func:`~manip_planner.collision.broadphase.reach.state_reach`) unless its spheres come within ``floor`` of
touching; then it is the exact one (:func:`~manip_planner.collision.broadphase.exact.exact_reach`, GJK on
MuJoCo's shapes), without leaving compiled code. Padding and allowed contacts are in the packed model (its
obstacles are grown by the padding, allowed pairs are masked); ``pad`` is subtracted from exact obstacle
distances. Units: m, rad.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from manip_planner.collision.broadphase import packed
from manip_planner.collision.broadphase.exact import exact_reach
from manip_planner.collision.broadphase.reach import state_reach


class CertifyStatus(IntEnum):
    """Outcome of a certified motion check."""

    PROVEN = 0  #: the motion is free
    COLLIDES = 1  #: a state on it is invalid
    UNPROVEN = 2  #: not provable within the limits (a reach below ``min_reach``, too many states or exact checks)


_PROVEN, _COLLIDES, _UNPROVEN = int(CertifyStatus.PROVEN), int(CertifyStatus.COLLIDES), int(CertifyStatus.UNPROVEN)


@njit(cache=True)
def _reach(q, v_link, ints, floats, scratch, si, sf, geom_link, floor, threshold, pad, tol, rows, cap, counts):
    """A state's reach (sphere, or exact when the spheres touch ``floor``); ``counts[0]`` states and
    ``counts[1]`` exact states are counted."""
    chain, spheres, links, pairs, scene, sc, _ = packed.unpack(ints, floats, scratch)
    counts[0] += 1
    r = state_reach(q, v_link, chain, spheres, links, pairs, scene, sc, floor, cap)
    if r >= 0.0:
        return r
    counts[1] += 1
    r, _ = exact_reach(q, v_link, ints, floats, scratch, si, sf, geom_link, threshold, pad, tol, rows)
    return r


@njit(cache=True)
def certify_motion(q0, q1, v_link, ints, floats, scratch, si, sf, geom_link, floor, threshold, pad, tol, min_reach,
                   max_states, max_exact, stack, rows):
    """Prove ``q0 -> q1`` free: ``(status, states, exact states)`` with ``status`` a :class:`CertifyStatus`.

    ``v_link`` is the speed profile of the direction (``SphereBroadPhase.speed_profile``); ``floor`` (m) sends
    a state to the exact reach, which refines the pairs within ``threshold`` (m); ``pad`` (m) is the padding
    and ``tol`` (m) is taken off every exact distance. More than ``max_states`` states, or ``max_exact`` exact
    ones, or a full ``stack`` (``(K, 4)`` scratch) leaves the motion unproven. ``rows`` is scratch of the
    exact reach.
    """
    n = q0.shape[0]
    d = q1 - q0
    L = math.sqrt(np.sum(d * d))
    q = np.empty(n)
    counts = np.zeros(2, dtype=np.int64)
    # the two ends, end state first
    q[:] = q1
    r_end = _reach(q, v_link, ints, floats, scratch, si, sf, geom_link, floor, threshold, pad, tol, rows, L, counts)
    if r_end < 0.0:
        return _COLLIDES, counts[0], counts[1]
    if r_end < min_reach:
        return _UNPROVEN, counts[0], counts[1]
    q[:] = q0
    r_start = _reach(q, v_link, ints, floats, scratch, si, sf, geom_link, floor, threshold, pad, tol, rows, L, counts)
    if r_start < 0.0:
        return _COLLIDES, counts[0], counts[1]
    if r_start < min_reach:
        return _UNPROVEN, counts[0], counts[1]
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = 0.0, L, r_start, r_end
    top = 1
    while top > 0:
        top -= 1
        a, b, ra, rb = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        if ra + rb >= b - a:
            continue
        if counts[0] >= max_states or counts[1] > max_exact:
            return _UNPROVEN, counts[0], counts[1]
        m = 0.5 * ((a + ra) + (b - rb))
        t = m / L
        for i in range(n):
            q[i] = q0[i] + t * d[i]
        r = _reach(q, v_link, ints, floats, scratch, si, sf, geom_link, floor, threshold, pad, tol, rows, 0.5 * (b - a),
                   counts)
        if r < 0.0:
            return _COLLIDES, counts[0], counts[1]
        if r < min_reach or counts[1] > max_exact or top + 2 > stack.shape[0]:
            return _UNPROVEN, counts[0], counts[1]
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = a, m, ra, r
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = m, b, r, rb
        top += 2
    return _PROVEN, counts[0], counts[1]


__all__ = ["CertifyStatus", "certify_motion"]
