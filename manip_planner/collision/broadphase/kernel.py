"""Compiled (numba) kernels of the sphere broad phase: forward kinematics of sphere centres, and exact
sphere-versus-primitive and sphere-versus-sphere distances.

Everything here works on plain arrays prepared once per robot and scene by
:class:`manip_planner.collision.broadphase.model.SphereBroadPhase`; Python reaches these
kernels through the packed entry points of :mod:`manip_planner.collision.broadphase.packed`,
and the reaches of certification are in :mod:`manip_planner.collision.broadphase.reach`.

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
        (checked self pairs) distances; ``inf`` when there is nothing to test.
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
    best = math.inf
    O = o_type.shape[0]
    for l in range(L):
        if not l_moving[l]:
            continue
        for o in range(O):
            if o_skip[l, o]:  # an allowed contact
                continue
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
def geom_pair_bounds(q, chain, spheres, s_geom, links, pairs, scene, scratch, out_obstacle, out_self):
    """Per robot geom and obstacle, and per pair of robot geoms on an checked self pair, the smallest sphere
    distance (m) at ``q``: ``out_obstacle (G, O)`` and ``out_self (G, G)`` (``inf`` where not tested)."""
    j_parent, j_q, j_type, j_R, j_p, j_axis = chain.parent, chain.q_index, chain.kind, chain.R, chain.p, chain.axis
    base_R, base_p = chain.base_R, chain.base_p
    s_joint, s_c, s_r = spheres.joint, spheres.centre, spheres.radius
    l_start, l_end, l_joint = links.start, links.end, links.joint
    l_c, l_r, l_moving = links.centre, links.radius, links.moving
    o_type, o_R, o_p, o_size, o_skip = scene.kind, scene.R, scene.p, scene.size, scene.skip
    oR, op, sw, lw = scratch.oR, scratch.op, scratch.sphere_w, scratch.link_w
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
                if o_skip[l, o]:  # an allowed contact
                    continue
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


__all__ = ["BOX", "CYLINDER", "PRISMATIC", "REVOLUTE", "SPHERE", "batch_clearance", "forward_kinematics",
           "geom_pair_bounds", "point_obstacle_distance", "state_clearance"]
