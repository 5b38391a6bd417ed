"""The sphere broad phase's entry points from Python: the robot and scene packed into two flat buffers.

A call from Python pays for every array argument it passes (about 0.4 us for an empty numba call, and
more per array), so these take the whole model as ``(ints, floats)`` plus one scratch buffer, and unpack
views of them inside compiled code before calling :mod:`~manip_planner.collision.broadphase.kernel` and
:mod:`~manip_planner.collision.broadphase.reach`. :func:`near_pairs` lives here because it
works on the packed layout directly (certification: :mod:`~manip_planner.collision.broadphase.certify_kernel`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from manip_planner.collision.broadphase.kernel import (
    _place_all,
    batch_clearance,
    forward_kinematics,
    geom_pair_bounds,
    point_obstacle_distance,
    state_clearance,
)
from manip_planner.collision.broadphase.layout import Chain, Links, Obstacles, Scratch, Spheres
from manip_planner.collision.broadphase.reach import _point_speed, reach_from, state_reach


# ----------------------------------------------------------------------------- packed entry points
# A call from Python pays for every array argument it passes; these take the whole model as two flat
# buffers (ints, floats) plus one scratch buffer, and unpack views of them inside compiled code.


@njit(cache=True)
def pack(chain, spheres, links, pairs, scene, s_slot):
    """Flatten the packs (:mod:`~manip_planner.collision.broadphase.layout`) into ``(ints, floats)`` buffers
    (see :func:`unpack`)."""
    j_parent, j_q, j_type, j_R, j_p, j_axis = chain.parent, chain.q_index, chain.kind, chain.R, chain.p, chain.axis
    base_R, base_p = chain.base_R, chain.base_p
    s_joint, s_c, s_r = spheres.joint, spheres.centre, spheres.radius
    l_start, l_end, l_joint = links.start, links.end, links.joint
    l_c, l_r, l_moving = links.centre, links.radius, links.moving
    o_type, o_R, o_p, o_size, o_skip = scene.kind, scene.R, scene.p, scene.size, scene.skip
    J, S, L, P, O = j_parent.shape[0], s_joint.shape[0], l_start.shape[0], pairs.shape[0], o_type.shape[0]
    ints = np.empty(5 + 3 * J + 2 * S + 4 * L + 2 * P + O + L * O, dtype=np.int64)
    ints[0], ints[1], ints[2], ints[3], ints[4] = J, S, L, P, O
    k = 5
    for arr in (j_parent, j_q, j_type, s_joint, s_slot, l_start, l_end, l_joint):
        ints[k : k + arr.shape[0]] = arr
        k += arr.shape[0]
    for i in range(L):
        ints[k + i] = 1 if l_moving[i] else 0
    k += L
    ints[k : k + 2 * P] = pairs.reshape(-1)
    k += 2 * P
    ints[k : k + O] = o_type
    k += O
    ints[k : k + L * O] = o_skip.reshape(-1)
    floats = np.empty(15 * J + 12 + 4 * S + 4 * L + 15 * O)
    k = 0
    for arr in (j_R.reshape(-1), j_p.reshape(-1), j_axis.reshape(-1), base_R.reshape(-1), base_p, s_c.reshape(-1),
                s_r, l_c.reshape(-1), l_r, o_R.reshape(-1), o_p.reshape(-1), o_size.reshape(-1)):
        floats[k : k + arr.shape[0]] = arr
        k += arr.shape[0]
    return ints, floats


@njit(cache=True, inline="always")
def unpack(ints, floats, scratch):
    """Views of the packed buffers: ``(Chain, Spheres, Links, pairs (P, 2), Obstacles, Scratch, s_slot (S,))``
    (:mod:`~manip_planner.collision.broadphase.layout`)."""
    J, S, L, P, O = ints[0], ints[1], ints[2], ints[3], ints[4]
    k = 5
    j_parent = ints[k : k + J]
    k += J
    j_q = ints[k : k + J]
    k += J
    j_type = ints[k : k + J]
    k += J
    s_joint = ints[k : k + S]
    k += S
    s_slot = ints[k : k + S]
    k += S
    l_start = ints[k : k + L]
    k += L
    l_end = ints[k : k + L]
    k += L
    l_joint = ints[k : k + L]
    k += L
    l_moving = ints[k : k + L]
    k += L
    pairs = ints[k : k + 2 * P].reshape((P, 2))
    k += 2 * P
    o_type = ints[k : k + O]
    k += O
    o_skip = ints[k : k + L * O].reshape((L, O))
    f = 0
    j_R = floats[f : f + 9 * J].reshape((J, 3, 3))
    f += 9 * J
    j_p = floats[f : f + 3 * J].reshape((J, 3))
    f += 3 * J
    j_axis = floats[f : f + 3 * J].reshape((J, 3))
    f += 3 * J
    base_R = floats[f : f + 9].reshape((3, 3))
    f += 9
    base_p = floats[f : f + 3]
    f += 3
    s_c = floats[f : f + 3 * S].reshape((S, 3))
    f += 3 * S
    s_r = floats[f : f + S]
    f += S
    l_c = floats[f : f + 3 * L].reshape((L, 3))
    f += 3 * L
    l_r = floats[f : f + L]
    f += L
    o_R = floats[f : f + 9 * O].reshape((O, 3, 3))
    f += 9 * O
    o_p = floats[f : f + 3 * O].reshape((O, 3))
    f += 3 * O
    o_size = floats[f : f + 3 * O].reshape((O, 3))
    g = 0
    oR = scratch[g : g + 9 * J].reshape((J, 3, 3))
    g += 9 * J
    op = scratch[g : g + 3 * J].reshape((J, 3))
    g += 3 * J
    sw = scratch[g : g + 3 * S].reshape((S, 3))
    g += 3 * S
    lw = scratch[g : g + 3 * L].reshape((L, 3))
    chain = Chain(j_parent, j_q, j_type, j_R, j_p, j_axis, base_R, base_p)
    spheres = Spheres(s_joint, s_c, s_r)
    links = Links(l_start, l_end, l_joint, l_c, l_r, l_moving)
    scene = Obstacles(o_type, o_R, o_p, o_size, o_skip)
    return chain, spheres, links, pairs, scene, Scratch(oR, op, sw, lw), s_slot


def scratch_size(ints: np.ndarray) -> int:
    """Length of the scratch buffer for a packed model."""
    J, S, L = int(ints[0]), int(ints[1]), int(ints[2])
    return 12 * J + 3 * S + 3 * L


@njit(cache=True)
def p_state_clearance(q, ints, floats, scratch, stop_at):
    chain, spheres, links, pairs, scene, sc, _ = unpack(ints, floats, scratch)
    return state_clearance(q, chain, spheres, links, pairs, scene, sc, stop_at, stop_at if stop_at > -math.inf else math.inf)


@njit(cache=True)
def p_batch_clearance(Q, ints, floats, scratch, stop_at, out_obstacle, out_self):
    chain, spheres, links, pairs, scene, sc, _ = unpack(ints, floats, scratch)
    batch_clearance(Q, chain, spheres, links, pairs, scene, sc, stop_at, out_obstacle, out_self)


@njit(cache=True)
def p_geom_pair_bounds(q, ints, floats, scratch, out_obstacle, out_self):
    chain, spheres, links, pairs, scene, sc, s_slot = unpack(ints, floats, scratch)
    geom_pair_bounds(q, chain, spheres, s_slot, links, pairs, scene, sc, out_obstacle, out_self)


@njit(cache=True)
def p_state_reach(q, v_link, ints, floats, scratch, floor, cap):
    chain, spheres, links, pairs, scene, sc, _ = unpack(ints, floats, scratch)
    return state_reach(q, v_link, chain, spheres, links, pairs, scene, sc, floor, cap)


@njit(cache=True)
def _geom_speeds(l, l_start, l_end, s_slot, sw, s_r, s_joint, j_parent, j_q, j_type, j_axis, oR, op, u_abs, gA, gS):
    """Per geom slot of link ``l``: the largest ``A`` over its spheres and ``S`` (see :func:`_point_speed`)."""
    for s in range(l_start[l], l_end[l]):
        gA[s_slot[s]] = 0.0
    for s in range(l_start[l], l_end[l]):
        A, S = _point_speed(sw[s, 0], sw[s, 1], sw[s, 2], s_r[s], s_joint[s], j_parent, j_q, j_type, j_axis, oR, op,
                            u_abs)
        g = s_slot[s]
        if A > gA[g]:
            gA[g] = A
        gS[g] = S


@njit(cache=True)
def near_pairs(q, v_link, ints, floats, scratch, threshold, geom_link, out_pairs):
    """Reach from ``q`` over the pairs whose sphere distance is at least ``threshold``, and the pairs below it.

    ``out_pairs`` ``(K_max, 6)`` receives one row per robot geom / obstacle pair
    (``kind 0``) or robot geom / robot geom pair on an checked self pair
    (``kind 1``) whose smallest sphere distance is below ``threshold``:
    ``(kind, geom slot, obstacle index or geom slot, sphere distance, A, B)``,
    where ``A s + B s^2`` bounds how far the pair's points close in after a
    motion ``s`` (see :func:`state_reach`). ``geom_link[g]`` is the link of geom slot ``g``.

    Returns ``(reach, count)``: the reach (state units) the far pairs allow and
    the number of rows (it may exceed the rows given; the caller then asks again with more).
    """
    chain, spheres, links, pairs, scene, sc, s_slot = unpack(ints, floats, scratch)
    j_parent, j_q, j_type, j_R, j_p, j_axis = chain.parent, chain.q_index, chain.kind, chain.R, chain.p, chain.axis
    base_R, base_p = chain.base_R, chain.base_p
    s_joint, s_c, s_r = spheres.joint, spheres.centre, spheres.radius
    l_start, l_end, l_joint = links.start, links.end, links.joint
    l_c, l_r, l_moving = links.centre, links.radius, links.moving
    o_type, o_R, o_p, o_size, o_skip = scene.kind, scene.R, scene.p, scene.size, scene.skip
    oR, op, sw, lw = sc.oR, sc.op, sc.sphere_w, sc.link_w
    L = l_start.shape[0]
    u_abs = v_link[L:]
    forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    _place_all(l_joint, l_c, oR, op, base_R, base_p, lw)
    _place_all(s_joint, s_c, oR, op, base_R, base_p, sw)
    G = geom_link.shape[0]
    best = math.inf
    count = 0
    O = o_type.shape[0]
    gmin = np.empty(G)
    gA = np.zeros(G)
    gS = np.zeros(G)
    done = np.zeros(L, dtype=np.bool_)
    for o in range(O):
        for l in range(L):
            v = v_link[l]
            if not l_moving[l] or v <= 0.0 or o_skip[l, o]:
                continue
            dl = point_obstacle_distance(lw[l, 0], lw[l, 1], lw[l, 2], o, o_type, o_R, o_p, o_size) - l_r[l]
            if dl >= threshold:
                if dl / v < best:
                    best = dl / v
                continue
            if not done[l]:
                _geom_speeds(l, l_start, l_end, s_slot, sw, s_r, s_joint, j_parent, j_q, j_type, j_axis, oR, op,
                             u_abs, gA, gS)
                done[l] = True
            first = s_slot[l_start[l]]
            last = s_slot[l_end[l] - 1]
            for g in range(first, last + 1):
                gmin[g] = math.inf
            for s in range(l_start[l], l_end[l]):
                d = point_obstacle_distance(sw[s, 0], sw[s, 1], sw[s, 2], o, o_type, o_R, o_p, o_size) - s_r[s]
                if d < gmin[s_slot[s]]:
                    gmin[s_slot[s]] = d
            for g in range(first, last + 1):
                d = gmin[g]
                B = 0.5 * v * gS[g]
                if d < threshold:
                    if count < out_pairs.shape[0]:
                        out_pairs[count, 0] = 0.0
                        out_pairs[count, 1] = g
                        out_pairs[count, 2] = o
                        out_pairs[count, 3] = d
                        out_pairs[count, 4] = gA[g]
                        out_pairs[count, 5] = B
                    count += 1
                else:
                    r = reach_from(d, gA[g], B, v)
                    if r < best:
                        best = r
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        v = v_link[a] + v_link[b]
        if v <= 0.0:
            continue
        dx, dy, dz = lw[a, 0] - lw[b, 0], lw[a, 1] - lw[b, 1], lw[a, 2] - lw[b, 2]
        dl = math.sqrt(dx * dx + dy * dy + dz * dz) - l_r[a] - l_r[b]
        if dl >= threshold:
            if dl / v < best:
                best = dl / v
            continue
        for x in (a, b):
            if not done[x]:
                _geom_speeds(x, l_start, l_end, s_slot, sw, s_r, s_joint, j_parent, j_q, j_type, j_axis, oR, op,
                             u_abs, gA, gS)
                done[x] = True
        fa, la = s_slot[l_start[a]], s_slot[l_end[a] - 1]
        fb, lb = s_slot[l_start[b]], s_slot[l_end[b] - 1]
        nb = lb - fb + 1
        pm = np.full((la - fa + 1) * nb, math.inf)
        for i in range(l_start[a], l_end[a]):
            for j in range(l_start[b], l_end[b]):
                dx, dy, dz = sw[i, 0] - sw[j, 0], sw[i, 1] - sw[j, 1], sw[i, 2] - sw[j, 2]
                d = math.sqrt(dx * dx + dy * dy + dz * dz) - s_r[i] - s_r[j]
                slot = (s_slot[i] - fa) * nb + (s_slot[j] - fb)
                if d < pm[slot]:
                    pm[slot] = d
        for x in range(la - fa + 1):
            for y in range(nb):
                d = pm[x * nb + y]
                ga, gb = fa + x, fb + y
                A = gA[ga] + gA[gb]
                B = 0.5 * (v_link[a] * gS[ga] + v_link[b] * gS[gb])
                if d < threshold:
                    if count < out_pairs.shape[0]:
                        out_pairs[count, 0] = 1.0
                        out_pairs[count, 1] = ga
                        out_pairs[count, 2] = gb
                        out_pairs[count, 3] = d
                        out_pairs[count, 4] = A
                        out_pairs[count, 5] = B
                    count += 1
                else:
                    r = reach_from(d, A, B, v)
                    if r < best:
                        best = r
    return best, count


__all__ = ["near_pairs", "pack", "p_batch_clearance", "p_geom_pair_bounds", "p_state_clearance",
           "p_state_reach", "scratch_size", "unpack"]
