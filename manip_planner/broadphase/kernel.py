"""Compiled (numba) kernels of the sphere broad phase: forward kinematics of sphere centres, and exact
sphere-versus-primitive and sphere-versus-sphere distances.

Everything here works on plain arrays packed once per robot and scene by
:class:`manip_planner.broadphase.model.SphereBroadPhase` (an empty numba call
costs about 0.4 us, so a call takes one bundle, not dozens of arguments).

Distances are lower bounds of the true clearance of the geometry the spheres
cover: each sphere contains part of a link's collision hull and the spheres of
a link cover all of it, so the smallest sphere distance never exceeds the
distance of the hull. They are exact for the spheres themselves (box: distance
to the clamped point; cylinder: radial and axial excess; sphere: centre
distance), and a centre inside a primitive gives a non-positive value.

Units: metres and radians.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Obstacle type codes of the packed scene.
BOX, CYLINDER, SPHERE = 0, 1, 2
#: Joint type codes of the packed chain.
REVOLUTE, PRISMATIC = 0, 1


@njit(cache=True, fastmath=False)
def _axis_rotation(axis, angle, out):
    """Rotation matrix of ``angle`` rad about the unit ``axis`` (Rodrigues), written into ``out`` (3x3)."""
    x, y, z = axis[0], axis[1], axis[2]
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    out[0, 0] = t * x * x + c
    out[0, 1] = t * x * y - s * z
    out[0, 2] = t * x * z + s * y
    out[1, 0] = t * x * y + s * z
    out[1, 1] = t * y * y + c
    out[1, 2] = t * y * z - s * x
    out[2, 0] = t * x * z - s * y
    out[2, 1] = t * y * z + s * x
    out[2, 2] = t * z * z + c


@njit(cache=True)
def forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op):
    """World rotation ``oR[j]`` and origin ``op[j]`` of every joint frame at configuration ``q`` (in place).

    Joints are in topological order; ``j_parent[j] = -1`` is the world.
    """
    J = j_parent.shape[0]
    M = np.empty((3, 3))
    A = np.empty((3, 3))
    for j in range(J):
        # local = placement * motion(q)
        if j_type[j] == REVOLUTE:
            _axis_rotation(j_axis[j], q[j_q[j]], M)
            for r in range(3):
                for c in range(3):
                    A[r, c] = j_R[j, r, 0] * M[0, c] + j_R[j, r, 1] * M[1, c] + j_R[j, r, 2] * M[2, c]
            tx, ty, tz = j_p[j, 0], j_p[j, 1], j_p[j, 2]
        else:
            for r in range(3):
                for c in range(3):
                    A[r, c] = j_R[j, r, c]
            d = q[j_q[j]]
            ax = j_axis[j]
            tx = j_p[j, 0] + d * (j_R[j, 0, 0] * ax[0] + j_R[j, 0, 1] * ax[1] + j_R[j, 0, 2] * ax[2])
            ty = j_p[j, 1] + d * (j_R[j, 1, 0] * ax[0] + j_R[j, 1, 1] * ax[1] + j_R[j, 1, 2] * ax[2])
            tz = j_p[j, 2] + d * (j_R[j, 2, 0] * ax[0] + j_R[j, 2, 1] * ax[1] + j_R[j, 2, 2] * ax[2])
        par = j_parent[j]
        if par < 0:
            for r in range(3):
                for c in range(3):
                    oR[j, r, c] = A[r, c]
            op[j, 0], op[j, 1], op[j, 2] = tx, ty, tz
        else:
            for r in range(3):
                for c in range(3):
                    oR[j, r, c] = oR[par, r, 0] * A[0, c] + oR[par, r, 1] * A[1, c] + oR[par, r, 2] * A[2, c]
            for r in range(3):
                op[j, r] = op[par, r] + oR[par, r, 0] * tx + oR[par, r, 1] * ty + oR[par, r, 2] * tz


@njit(cache=True)
def _place_all(idx_joint, local, oR, op, base_R, base_p, out):
    """World positions ``out[k]`` of the local points ``local[k]`` of joints ``idx_joint[k]`` (``-1``: the base)."""
    for k in range(idx_joint.shape[0]):
        j = idx_joint[k]
        c0, c1, c2 = local[k, 0], local[k, 1], local[k, 2]
        if j < 0:
            for r in range(3):
                out[k, r] = base_p[r] + base_R[r, 0] * c0 + base_R[r, 1] * c1 + base_R[r, 2] * c2
        else:
            for r in range(3):
                out[k, r] = op[j, r] + oR[j, r, 0] * c0 + oR[j, r, 1] * c1 + oR[j, r, 2] * c2


@njit(cache=True, inline="always")
def point_obstacle_distance(x, y, z, o, o_type, o_R, o_p, o_size):
    """Distance (m) from a point to obstacle ``o`` (0 inside a box or cylinder; negative inside a sphere)."""
    dx, dy, dz = x - o_p[o, 0], y - o_p[o, 1], z - o_p[o, 2]
    t = o_type[o]
    if t == SPHERE:
        return math.sqrt(dx * dx + dy * dy + dz * dz) - o_size[o, 0]
    # local coordinates: R^T d
    lx = o_R[o, 0, 0] * dx + o_R[o, 1, 0] * dy + o_R[o, 2, 0] * dz
    ly = o_R[o, 0, 1] * dx + o_R[o, 1, 1] * dy + o_R[o, 2, 1] * dz
    lz = o_R[o, 0, 2] * dx + o_R[o, 1, 2] * dy + o_R[o, 2, 2] * dz
    if t == BOX:
        ex = max(abs(lx) - o_size[o, 0], 0.0)
        ey = max(abs(ly) - o_size[o, 1], 0.0)
        ez = max(abs(lz) - o_size[o, 2], 0.0)
        return math.sqrt(ex * ex + ey * ey + ez * ez)
    # cylinder: size = (radius, half length, -)
    er = max(math.sqrt(lx * lx + ly * ly) - o_size[o, 0], 0.0)
    ez = max(abs(lz) - o_size[o, 1], 0.0)
    return math.sqrt(er * er + ez * ez)


@njit(cache=True)
def state_clearance(q, chain, spheres, links, pairs, scene, scratch, stop_at, prune=math.inf):
    """Lower bounds (m) of the obstacle and the self clearance of one state.

    Branch and bound: a link whose bounding sphere is no nearer than the best
    value so far is skipped, and so is one farther than ``prune`` (its bounding
    sphere's distance then stands for its spheres': still a lower bound). The
    search stops as soon as a bound falls to ``stop_at`` or below (the state
    then needs the exact check).

    Returns:
        ``(obstacle, self)``: the smallest sphere-to-obstacle and sphere-to-sphere
        (allowed self pairs) distances; ``inf`` when there is nothing to test.
    """
    j_parent, j_q, j_type, j_R, j_p, j_axis, base_R, base_p = chain
    s_joint, s_c, s_r = spheres
    l_start, l_end, l_joint, l_c, l_r, l_moving = links
    o_type, o_R, o_p, o_size = scene
    oR, op, sw, lw = scratch
    forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    L = l_start.shape[0]
    _place_all(l_joint, l_c, oR, op, base_R, base_p, lw)
    _place_all(s_joint, s_c, oR, op, base_R, base_p, sw)
    best = math.inf
    O = o_type.shape[0]
    for l in range(L):
        if not l_moving[l]:
            continue
        for o in range(O):
            dl = point_obstacle_distance(lw[l, 0], lw[l, 1], lw[l, 2], o, o_type, o_R, o_p, o_size) - l_r[l]
            if dl >= best:
                continue
            if dl > prune:  # the link's bound is a lower bound of its spheres' distances
                best = dl
                continue
            for s in range(l_start[l], l_end[l]):
                d = point_obstacle_distance(sw[s, 0], sw[s, 1], sw[s, 2], o, o_type, o_R, o_p, o_size) - s_r[s]
                if d < best:
                    best = d
            if best <= stop_at:
                return best, math.inf
    best_self = math.inf
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        d = _pair_distance(a, b, sw, s_r, lw, l_r, l_start, l_end, best_self, prune)
        if d < best_self:
            best_self = d
        if best_self <= stop_at:
            break
    return best, best_self


@njit(cache=True, inline="always")
def _pair_distance(a, b, sw, s_r, lw, l_r, l_start, l_end, best, prune):
    """A lower bound of the smallest sphere distance between links ``a`` and ``b``: exact unless it exceeds
    ``best`` or ``prune`` (then a bound from the links' bounding spheres)."""
    dx, dy, dz = lw[a, 0] - lw[b, 0], lw[a, 1] - lw[b, 1], lw[a, 2] - lw[b, 2]
    dl = math.sqrt(dx * dx + dy * dy + dz * dz) - l_r[a] - l_r[b]
    if dl >= best or dl > prune:
        return dl
    out = math.inf
    limit = min(best, prune)
    for i in range(l_start[a], l_end[a]):
        # sphere i against link b's bounding sphere first
        dx, dy, dz = sw[i, 0] - lw[b, 0], sw[i, 1] - lw[b, 1], sw[i, 2] - lw[b, 2]
        di = math.sqrt(dx * dx + dy * dy + dz * dz) - s_r[i] - l_r[b]
        if di >= out or di > limit:
            if di < out:
                out = di
            continue
        for j in range(l_start[b], l_end[b]):
            dx, dy, dz = sw[i, 0] - sw[j, 0], sw[i, 1] - sw[j, 1], sw[i, 2] - sw[j, 2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz) - s_r[i] - s_r[j]
            if d < out:
                out = d
    return out


@njit(cache=True)
def batch_clearance(Q, chain, spheres, links, pairs, scene, scratch, stop_at, out_obstacle, out_self):
    """:func:`state_clearance` for every row of ``Q`` ``(N, dof)``, into ``out_obstacle`` and ``out_self`` ``(N,)``."""
    for i in range(Q.shape[0]):
        a, b = state_clearance(Q[i], chain, spheres, links, pairs, scene, scratch, stop_at, stop_at if stop_at > -math.inf else math.inf)
        out_obstacle[i] = a
        out_self[i] = b


@njit(cache=True)
def segment_clearance(q0, q1, n, chain, spheres, links, pairs, scene, scratch, stop_at, out_obstacle, out_self):
    """:func:`state_clearance` at the ``n + 1`` states ``q0 + k / n (q1 - q0)``, ``k = 0 .. n`` (endpoints exact)."""
    q = np.empty(q0.shape[0])
    for k in range(n + 1):
        if k == n:
            q[:] = q1
        else:
            t = k / n
            for i in range(q0.shape[0]):
                q[i] = q0[i] + t * (q1[i] - q0[i])
        a, b = state_clearance(q, chain, spheres, links, pairs, scene, scratch, stop_at, stop_at if stop_at > -math.inf else math.inf)
        out_obstacle[k] = a
        out_self[k] = b


@njit(cache=True)
def geom_pair_bounds(q, chain, spheres, s_geom, n_geom, links, pairs, scene, scratch, out_obstacle, out_self):
    """Per robot geom and obstacle, and per pair of robot geoms on an allowed self pair, the smallest sphere
    distance (m) at ``q``: ``out_obstacle (G, O)`` and ``out_self (G, G)`` (``inf`` where not tested)."""
    j_parent, j_q, j_type, j_R, j_p, j_axis, base_R, base_p = chain
    s_joint, s_c, s_r = spheres
    l_start, l_end, l_joint, l_c, l_r, l_moving = links
    o_type, o_R, o_p, o_size = scene
    oR, op, sw, lw = scratch
    forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    _place_all(s_joint, s_c, oR, op, base_R, base_p, sw)
    out_obstacle[:, :] = math.inf
    out_self[:, :] = math.inf
    for l in range(l_start.shape[0]):
        if not l_moving[l]:
            continue
        for s in range(l_start[l], l_end[l]):
            g = s_geom[s]
            for o in range(o_type.shape[0]):
                d = point_obstacle_distance(sw[s, 0], sw[s, 1], sw[s, 2], o, o_type, o_R, o_p, o_size) - s_r[s]
                if d < out_obstacle[g, o]:
                    out_obstacle[g, o] = d
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        for i in range(l_start[a], l_end[a]):
            for j in range(l_start[b], l_end[b]):
                dx, dy, dz = sw[i, 0] - sw[j, 0], sw[i, 1] - sw[j, 1], sw[i, 2] - sw[j, 2]
                d = math.sqrt(dx * dx + dy * dy + dz * dz) - s_r[i] - s_r[j]
                gi, gj = s_geom[i], s_geom[j]
                if d < out_self[gi, gj]:
                    out_self[gi, gj] = d
                    out_self[gj, gi] = d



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
    j_parent, j_q, j_type, j_R, j_p, j_axis, base_R, base_p = chain
    s_joint, s_c, s_r = spheres
    l_start, l_end, l_joint, l_c, l_r, l_moving = links
    o_type, o_R, o_p, o_size = scene
    oR, op, sw, lw = scratch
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


@njit(cache=True)
def segment_reach(q0, q1, n, v_link, chain, spheres, links, pairs, scene, scratch, floor, cap, out):
    """:func:`state_reach` at the ``n + 1`` evenly spaced states of ``q0 -> q1`` (endpoints exact) into ``out``."""
    q = np.empty(q0.shape[0])
    for k in range(n + 1):
        if k == n:
            q[:] = q1
        else:
            t = k / n
            for i in range(q0.shape[0]):
                q[i] = q0[i] + t * (q1[i] - q0[i])
        out[k] = state_reach(q, v_link, chain, spheres, links, pairs, scene, scratch, floor, cap)


@njit(cache=True)
def advance(q0, unit_dir, s_from, s_to, v_link, chain, spheres, links, pairs, scene, scratch, floor, min_reach,
            max_steps):
    """Conservative advancement along ``q0 + s * unit_dir`` from arc length ``s_from`` to ``s_to``.

    Returns ``(status, s, steps)``: status 0 when ``[s_from, s_to]`` is proven
    free; 1 when the state at ``s`` has touching spheres (it needs the exact
    check); 2 when the reach fell below ``min_reach`` or ``max_steps`` ran out
    (nothing more can be proven with spheres).
    """
    q = np.empty(q0.shape[0])
    s = s_from
    steps = 0
    while s < s_to:
        if steps >= max_steps:
            return 2, s, steps
        for i in range(q0.shape[0]):
            q[i] = q0[i] + s * unit_dir[i]
        r = state_reach(q, v_link, chain, spheres, links, pairs, scene, scratch, floor, s_to - s)
        steps += 1
        if r < 0.0:
            return 1, s, steps
        if r < min_reach:
            return 2, s, steps
        s += r
    return 0, s, steps


# ----------------------------------------------------------------------------- packed entry points
# A call from Python pays for every array argument it passes; these take the whole model as two flat
# buffers (ints, floats) plus one scratch buffer, and unpack views of them inside compiled code.


@njit(cache=True)
def pack(chain, spheres, links, pairs, scene, s_slot):
    """Flatten the model tuples into ``(ints, floats)`` buffers (see :func:`unpack`)."""
    j_parent, j_q, j_type, j_R, j_p, j_axis, base_R, base_p = chain
    s_joint, s_c, s_r = spheres
    l_start, l_end, l_joint, l_c, l_r, l_moving = links
    o_type, o_R, o_p, o_size = scene
    J, S, L, P, O = j_parent.shape[0], s_joint.shape[0], l_start.shape[0], pairs.shape[0], o_type.shape[0]
    ints = np.empty(5 + 3 * J + 2 * S + 4 * L + 2 * P + O, dtype=np.int64)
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
    floats = np.empty(15 * J + 12 + 4 * S + 4 * L + 15 * O)
    k = 0
    for arr in (j_R.reshape(-1), j_p.reshape(-1), j_axis.reshape(-1), base_R.reshape(-1), base_p, s_c.reshape(-1),
                s_r, l_c.reshape(-1), l_r, o_R.reshape(-1), o_p.reshape(-1), o_size.reshape(-1)):
        floats[k : k + arr.shape[0]] = arr
        k += arr.shape[0]
    return ints, floats


@njit(cache=True, inline="always")
def unpack(ints, floats, scratch):
    """Views of the packed buffers as the model tuples used by the kernels above."""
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
    chain = (j_parent, j_q, j_type, j_R, j_p, j_axis, base_R, base_p)
    spheres = (s_joint, s_c, s_r)
    links = (l_start, l_end, l_joint, l_c, l_r, l_moving)
    scene = (o_type, o_R, o_p, o_size)
    return chain, spheres, links, pairs, scene, (oR, op, sw, lw), s_slot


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
def p_segment_clearance(q0, q1, n, ints, floats, scratch, stop_at, out_obstacle, out_self):
    chain, spheres, links, pairs, scene, sc, _ = unpack(ints, floats, scratch)
    segment_clearance(q0, q1, n, chain, spheres, links, pairs, scene, sc, stop_at, out_obstacle, out_self)


@njit(cache=True)
def p_geom_pair_bounds(q, ints, floats, scratch, out_obstacle, out_self):
    chain, spheres, links, pairs, scene, sc, s_slot = unpack(ints, floats, scratch)
    geom_pair_bounds(q, chain, spheres, s_slot, 0, links, pairs, scene, sc, out_obstacle, out_self)


@njit(cache=True)
def p_state_reach(q, v_link, ints, floats, scratch, floor, cap):
    chain, spheres, links, pairs, scene, sc, _ = unpack(ints, floats, scratch)
    return state_reach(q, v_link, chain, spheres, links, pairs, scene, sc, floor, cap)


@njit(cache=True)
def p_segment_reach(q0, q1, n, v_link, ints, floats, scratch, floor, cap, out):
    chain, spheres, links, pairs, scene, sc, _ = unpack(ints, floats, scratch)
    segment_reach(q0, q1, n, v_link, chain, spheres, links, pairs, scene, sc, floor, cap, out)


@njit(cache=True)
def p_advance(q0, unit_dir, s_from, s_to, v_link, ints, floats, scratch, floor, min_reach, max_steps):
    chain, spheres, links, pairs, scene, sc, _ = unpack(ints, floats, scratch)
    return advance(q0, unit_dir, s_from, s_to, v_link, chain, spheres, links, pairs, scene, sc, floor, min_reach,
                   max_steps)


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
    (``kind 0``) or robot geom / robot geom pair on an allowed self pair
    (``kind 1``) whose smallest sphere distance is below ``threshold``:
    ``(kind, geom slot, obstacle index or geom slot, sphere distance, A, B)``,
    where ``A s + B s^2`` bounds how far the pair's points close in after a
    motion ``s`` (see :func:`state_reach`). ``geom_link[g]`` is the link of geom slot ``g``.

    Returns ``(reach, count)``: the reach (state units) the far pairs allow and
    the number of rows (it may exceed the rows given; the caller then asks again with more).
    """
    chain, spheres, links, pairs, scene, sc, s_slot = unpack(ints, floats, scratch)
    j_parent, j_q, j_type, j_R, j_p, j_axis, base_R, base_p = chain
    s_joint, s_c, s_r = spheres
    l_start, l_end, l_joint, l_c, l_r, l_moving = links
    o_type, o_R, o_p, o_size = scene
    oR, op, sw, lw = sc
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
            if not l_moving[l] or v <= 0.0:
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


@njit(cache=True)
def p_certify(q0, q1, v_link, ints, floats, scratch, floor, min_reach, max_states, known_s, known_r, n_known,
              stack, top):
    """Prove the motion ``q0 -> q1`` free by bisection on reaches.

    An interval ``[a, b]`` (arc length) is covered when ``reach(a) + reach(b) >= b - a``;
    otherwise the middle of its uncovered part is bounded and both halves are
    examined, end state first. Reaches of states whose spheres touch
    (``<= floor``) are not known here: the first such state is returned to the
    caller, which computes its exact reach and calls again with it as the newest
    of the ``n_known`` pairs ``(known_s, known_r)`` (a negative reach: the state
    collides). The work left is kept in the caller's ``stack`` (rows ``a, b,
    reach(a), reach(b)``), ``top`` rows deep; a first call passes ``top = 0``.

    Returns ``(status, s, states, top)``: 0 proven; 1 the state at arc length ``s``
    needs its exact reach; 2 not provable (a reach below ``min_reach``, more than
    ``max_states`` states, or a full stack); 3 a known state collides.
    """
    chain, spheres, links, pairs, scene, sc, _ = unpack(ints, floats, scratch)
    n = q0.shape[0]
    d = q1 - q0
    L = math.sqrt(np.sum(d * d))
    q = np.empty(n)
    states = 0
    if top == 0:  # the two ends, end state first
        r_end = np.empty(2)
        for e in range(2):
            s = L if e == 0 else 0.0
            r = -2.0
            for k in range(n_known):
                if known_s[k] == s:
                    r = known_r[k]
                    break
            if r == -2.0:
                if e == 0:
                    q[:] = q1
                else:
                    q[:] = q0
                r = state_reach(q, v_link, chain, spheres, links, pairs, scene, sc, floor, L)
                states += 1
                if r < 0.0:
                    return 1, s, states, 0
            elif r < 0.0:
                return 3, s, states, 0
            if r < min_reach:
                return 2, s, states, 0
            r_end[e] = r
        stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = 0.0, L, r_end[1], r_end[0]
        top = 1
    while top > 0:
        top -= 1
        a, b, ra, rb = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        if ra + rb >= b - a:
            continue
        m = 0.5 * ((a + ra) + (b - rb))
        r = -2.0
        if n_known > 0 and known_s[n_known - 1] == m:  # the exact reach the caller just computed
            r = known_r[n_known - 1]
        if r == -2.0:
            if states >= max_states:
                return 2, m, states, top
            t = m / L
            for i in range(n):
                q[i] = q0[i] + t * d[i]
            r = state_reach(q, v_link, chain, spheres, links, pairs, scene, sc, floor, 0.5 * (b - a))
            states += 1
            if r < 0.0:
                top += 1  # keep the interval: it is examined again with m's exact reach
                return 1, m, states, top
        elif r < 0.0:
            return 3, m, states, top
        if r < min_reach:
            return 2, m, states, top
        if top + 2 > stack.shape[0]:
            return 2, m, states, top
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = a, m, ra, r
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = m, b, r, rb
        top += 2
    return 0, L, states, 0
