"""Compiled (numba) reach kernels: how far a state provably moves along a direction without contact.

A reach (state-space units) is a clearance lower bound divided by a bound on how fast the pair's
points close in (see :func:`state_reach`); the certified motion validator covers motions with them.
Clearances come from :mod:`manip_planner.collision.broadphase.kernel`'s sphere distances. Units: m, rad.
"""

from __future__ import annotations

import math

from numba import njit

from manip_planner.collision.broadphase.kernel import (
    PRISMATIC,
    _pair_distance,
    _place_all,
    forward_kinematics,
    point_obstacle_distance,
)


@njit(cache=True, inline="always")
def _point_speed(x, y, z, r, joint, j_parent, j_q, j_type, j_axis, oR, op, u_abs):
    """``(A, S)`` for a ball of radius ``r`` at ``(x, y, z)`` carried by ``joint``, for the unit direction whose
    absolute coordinates are ``u_abs``: ``A = sum_k |u_k| (dist(centre, axis_k) + r)`` over the joints ``k`` that
    move it (``|u_k|`` for a prismatic joint) bounds its points' speed now (m per unit of motion), and
    ``S = sum_k |u_k|``."""
    A = 0.0
    S = 0.0
    k = joint
    while k >= 0:
        uk = u_abs[j_q[k]]
        if uk > 0.0:
            S += uk
            if j_type[k] == PRISMATIC:
                A += uk
            else:
                ax = oR[k, 0, 0] * j_axis[k, 0] + oR[k, 0, 1] * j_axis[k, 1] + oR[k, 0, 2] * j_axis[k, 2]
                ay = oR[k, 1, 0] * j_axis[k, 0] + oR[k, 1, 1] * j_axis[k, 1] + oR[k, 1, 2] * j_axis[k, 2]
                az = oR[k, 2, 0] * j_axis[k, 0] + oR[k, 2, 1] * j_axis[k, 1] + oR[k, 2, 2] * j_axis[k, 2]
                dx, dy, dz = x - op[k, 0], y - op[k, 1], z - op[k, 2]
                t = dx * ax + dy * ay + dz * az
                px, py, pz = dx - t * ax, dy - t * ay, dz - t * az
                A += uk * (math.sqrt(px * px + py * py + pz * pz) + r)
        k = j_parent[k]
    return A, S


@njit(cache=True, inline="always")
def reach_from(c, A, B, v):
    """Free motion (state units) provable from a clearance ``c`` (m) when the displacement after ``s`` is at most
    ``A s + B s^2`` and at most ``v s``: the larger of the two roots."""
    if c <= 0.0:
        return 0.0
    quad = 2.0 * c / (A + math.sqrt(A * A + 4.0 * B * c)) if A > 0.0 or B > 0.0 else math.inf
    lin = c / v if v > 0.0 else math.inf
    return quad if quad > lin else lin


@njit(cache=True)
def state_reach(q, v_link, chain, spheres, links, pairs, scene, scratch, floor, cap):
    """How far (state-space units) the robot provably moves from ``q`` along a direction without contact.

    ``v_link[:L]`` bounds the speed (m per unit of motion) of every point of link
    ``l`` along that direction over any motion (the chain bound); ``v_link[L:]``
    holds the direction's absolute coordinates. Per sphere pair with distance
    ``c``, the reach is the larger of ``c / v`` and the root of
    ``A s + B s^2 = c``, where ``A`` bounds the sphere's speed at ``q`` from its
    distances to the joint axes and ``B s^2`` bounds how much that speed can
    grow on the way (:func:`_point_speed`, :func:`reach_from`); for self pairs
    both links' bounds add up. The state's reach is the smallest over pairs. Returns ``-1`` as soon as some sphere
    pair touches (distance ``<= floor``): that state needs the exact check.
    A reach beyond ``cap`` is of no use to the caller, so the search starts from it.
    """
    j_parent, j_q, j_type, j_R, j_p, j_axis = chain.parent, chain.q_index, chain.kind, chain.R, chain.p, chain.axis
    base_R, base_p = chain.base_R, chain.base_p
    s_joint, s_c, s_r = spheres.joint, spheres.centre, spheres.radius
    l_start, l_end, l_joint = links.start, links.end, links.joint
    l_c, l_r, l_moving = links.centre, links.radius, links.moving
    o_type, o_R, o_p, o_size, o_skip = scene.kind, scene.R, scene.p, scene.size, scene.skip
    oR, op, sw, lw = scratch.oR, scratch.op, scratch.sphere_w, scratch.link_w
    forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    L = l_start.shape[0]
    _place_all(l_joint, l_c, oR, op, base_R, base_p, lw)
    _place_all(s_joint, s_c, oR, op, base_R, base_p, sw)
    best = cap
    O = o_type.shape[0]
    u_abs = v_link[L:]
    for l in range(L):
        if not l_moving[l]:
            continue
        v = v_link[l]
        if v <= 0.0:
            continue
        for o in range(O):
            if o_skip[l, o]:  # an allowed contact
                continue
            dl = point_obstacle_distance(lw[l, 0], lw[l, 1], lw[l, 2], o, o_type, o_R, o_p, o_size) - l_r[l]
            if dl / v >= best:
                continue
            for s in range(l_start[l], l_end[l]):
                d = point_obstacle_distance(sw[s, 0], sw[s, 1], sw[s, 2], o, o_type, o_R, o_p, o_size) - s_r[s]
                if d <= floor:
                    return -1.0
                if d / v >= best:  # the chain bound is the smaller reach: nothing to gain here
                    continue
                A, S = _point_speed(sw[s, 0], sw[s, 1], sw[s, 2], s_r[s], s_joint[s], j_parent, j_q, j_type, j_axis,
                                    oR, op, u_abs)
                r = reach_from(d, A, 0.5 * v * S, v)
                if r < best:
                    best = r
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        v = v_link[a] + v_link[b]
        if v <= 0.0:
            continue
        d = _pair_distance(a, b, sw, s_r, lw, l_r, l_start, l_end, best * v, math.inf)
        if d <= floor:
            return -1.0
        if d / v >= best:
            continue
        Aa, Sa = _point_speed(lw[a, 0], lw[a, 1], lw[a, 2], l_r[a], l_joint[a], j_parent, j_q, j_type, j_axis, oR, op,
                              u_abs)
        Ab, Sb = _point_speed(lw[b, 0], lw[b, 1], lw[b, 2], l_r[b], l_joint[b], j_parent, j_q, j_type, j_axis, oR, op,
                              u_abs)
        r = reach_from(d, Aa + Ab, 0.5 * (v_link[a] * Sa + v_link[b] * Sb), v)
        if r < best:
            best = r
    return best


__all__ = ["reach_from", "state_reach"]
