"""The arm's potential field in compiled code (numba), on the sphere model of the broad phase.

The same field as :class:`~manip_planner.spaces.arm_field.ArmPotentialField`'s MuJoCo reference
(attraction toward a target configuration blended with its end effector's pull; Khatib repulsion
``(1/d - 1/R) / d^2`` on the robot points within R of an obstacle, mapped to joint space by ``J^T``),
with one difference: the repulsion's distances and points come from the robot's covering spheres
(:func:`~manip_planner.collision.broadphase.spheres.robot_spheres`) against the exact obstacle
primitives, not from a margin-R MuJoCo model. Per (robot geom, obstacle) pair the nearest sphere
stands for the geom, as MuJoCo's nearest contact does: its surface point nearest the obstacle is pushed
along the obstacle's outward direction there. Spheres contain the hulls, so sphere distances are at most
the hull distances (the field pushes a little earlier than the MuJoCo one).

Data layout (built once per field by :func:`pack_field`; :class:`FieldPack` holds it):

* ``ints`` (int64): ``[J, G, S, O, ee_joint, slots]``, then ``j_parent (J)``, ``j_q (J)``, ``j_type (J)``
  (the chain of :func:`~manip_planner.collision.broadphase.model.pack_chain`), then per geom
  ``g_start (G)``, ``g_end (G)`` (its spheres' range), ``g_joint (G)`` (the chain joint carrying it),
  ``g_slot (G)`` (its collision slot: link index, or ``L + h`` for held object ``h``), then ``o_type (O)``.
* ``floats`` (float64): ``j_R (9J)``, ``j_p (3J)``, ``j_axis (3J)``, ``ee_R (9)``, ``ee_p (3)`` (the end
  effector in its joint's frame), ``s_c (3S)`` (sphere centres in their joint's frame, m), ``s_r (S)``,
  ``g_c (3G)``, ``g_r (G)`` (a sphere bounding each geom's spheres, joint frame), ``o_R (9O)``,
  ``o_p (3O)``, ``o_size (3O)`` (box half extents; cylinder and capsule radius and half length; sphere radius).
* ``params`` (float64, :data:`N_PARAMS`): ``C, K, R, task_weight, orientation_scale^2, min_distance,
  goal_weight, has_goal``.
* ``allowed`` (int8 ``(slots, O)``): 1 where a slot / obstacle contact is allowed (it does not repel).

Units: metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from manip_planner.collision.broadphase.kernel import PRISMATIC, forward_kinematics

#: Obstacle codes of the field's scene (a mesh is packed as the box of its vertices).
BOX, CYLINDER, SPHERE, CAPSULE = 0, 1, 2, 3
#: What :func:`field_eval` computes.
MODE_FORCE, MODE_ATTRACTION, MODE_REPULSION, MODE_EE_ATTRACTION = 0, 1, 2, 3
#: Length of the ``params`` vector.
N_PARAMS = 8
_HEADER = 6


@dataclass(frozen=True)
class FieldPack:
    """The packed field model (see the module docstring): ``ints``, ``floats``, the number of slots and
    obstacles (the shape of the ``allowed`` mask) and the degrees of freedom."""

    ints: np.ndarray
    floats: np.ndarray
    slots: int
    obstacles: int
    dof: int


def pack_field(chain: tuple, ee_joint: int, ee_R: np.ndarray, ee_p: np.ndarray, geoms: list[tuple],
               obstacles: list[tuple], slots: int, dof: int) -> FieldPack:
    """Pack the field model.

    Args:
        chain: :func:`pack_chain`'s tuple (its base transform is unused: the chain starts at the world).
        ee_joint: chain joint carrying the end effector (``-1``: the world); ``ee_R``, ``ee_p`` its placement.
        geoms: per repelled geom ``(joint, slot, centres (n, 3) in the joint frame, radii (n,))``.
        obstacles: per obstacle ``(code, R (3, 3), p (3,), size (3,))``.
        slots, dof: rows of the allowed mask; degrees of freedom.
    """
    j_parent, j_q, j_type, j_R, j_p, j_axis = chain[:6]
    J, G, n_obs = len(j_parent), len(geoms), len(obstacles)
    starts, ends, joints, gslots, centres, radii, g_c, g_r = [], [], [], [], [], [], [], []
    k = 0
    for joint, slot, c, r in geoms:
        c = np.asarray(c, dtype=float).reshape(-1, 3)
        r = np.asarray(r, dtype=float).reshape(-1)
        starts.append(k)
        k += len(r)
        ends.append(k)
        joints.append(int(joint))
        gslots.append(int(slot))
        centres.append(c)
        radii.append(r)
        mid = 0.5 * (c.min(axis=0) + c.max(axis=0)) if len(r) else np.zeros(3)
        g_c.append(mid)
        g_r.append(float((np.linalg.norm(c - mid, axis=1) + r).max()) if len(r) else -1.0)
    S = k
    ints = np.concatenate([
        np.array([J, G, S, n_obs, ee_joint, slots], dtype=np.int64),
        np.asarray(j_parent, dtype=np.int64), np.asarray(j_q, dtype=np.int64), np.asarray(j_type, dtype=np.int64),
        np.array(starts, dtype=np.int64), np.array(ends, dtype=np.int64), np.array(joints, dtype=np.int64),
        np.array(gslots, dtype=np.int64), np.array([o[0] for o in obstacles], dtype=np.int64),
    ])
    parts = [np.asarray(j_R, float).ravel(), np.asarray(j_p, float).ravel(), np.asarray(j_axis, float).ravel(),
             np.asarray(ee_R, float).ravel(), np.asarray(ee_p, float).ravel(),
             np.concatenate(centres).ravel() if centres else np.zeros(0),
             np.concatenate(radii) if radii else np.zeros(0),
             np.array(g_c, dtype=float).ravel(), np.array(g_r, dtype=float),
             np.array([o[1] for o in obstacles], dtype=float).ravel(),
             np.array([o[2] for o in obstacles], dtype=float).ravel(),
             np.array([o[3] for o in obstacles], dtype=float).ravel()]
    floats = np.concatenate([p for p in parts if p.size] or [np.zeros(0)])
    assert len(ints) == _HEADER + 3 * J + 4 * G + n_obs
    assert len(floats) == 15 * J + 12 + 4 * S + 4 * G + 15 * n_obs
    return FieldPack(ints, floats, int(slots), n_obs, int(dof))


@njit(cache=True)
def _surface(x, y, z, o, o_type, o_R, o_p, o_size):
    """Signed distance (m, negative inside) from a point to obstacle ``o``'s surface, and the unit outward
    direction ``(ux, uy, uz)`` there (from the nearest surface point toward the point, world axes)."""
    dx, dy, dz = x - o_p[o, 0], y - o_p[o, 1], z - o_p[o, 2]
    t = o_type[o]
    if t == SPHERE:
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n > 0.0:
            return n - o_size[o, 0], dx / n, dy / n, dz / n
        return -o_size[o, 0], 0.0, 0.0, 1.0
    lx = o_R[o, 0, 0] * dx + o_R[o, 1, 0] * dy + o_R[o, 2, 0] * dz
    ly = o_R[o, 0, 1] * dx + o_R[o, 1, 1] * dy + o_R[o, 2, 1] * dz
    lz = o_R[o, 0, 2] * dx + o_R[o, 1, 2] * dy + o_R[o, 2, 2] * dz
    ux, uy, uz = 0.0, 0.0, 1.0
    dist = 0.0
    if t == BOX:
        hx, hy, hz = o_size[o, 0], o_size[o, 1], o_size[o, 2]
        ex, ey, ez = abs(lx) - hx, abs(ly) - hy, abs(lz) - hz
        if ex > 0.0 or ey > 0.0 or ez > 0.0:
            vx = math.copysign(max(ex, 0.0), lx)
            vy = math.copysign(max(ey, 0.0), ly)
            vz = math.copysign(max(ez, 0.0), lz)
            dist = math.sqrt(vx * vx + vy * vy + vz * vz)
            ux, uy, uz = vx / dist, vy / dist, vz / dist
        elif ex >= ey and ex >= ez:  # inside: out through the nearest face
            dist, ux, uy, uz = ex, (1.0 if lx >= 0.0 else -1.0), 0.0, 0.0
        elif ey >= ez:
            dist, ux, uy, uz = ey, 0.0, (1.0 if ly >= 0.0 else -1.0), 0.0
        else:
            dist, ux, uy, uz = ez, 0.0, 0.0, (1.0 if lz >= 0.0 else -1.0)
    elif t == CAPSULE:
        cz = min(max(lz, -o_size[o, 1]), o_size[o, 1])
        vx, vy, vz = lx, ly, lz - cz
        n = math.sqrt(vx * vx + vy * vy + vz * vz)
        if n > 0.0:
            dist, ux, uy, uz = n - o_size[o, 0], vx / n, vy / n, vz / n
        else:
            dist, ux, uy, uz = -o_size[o, 0], 1.0, 0.0, 0.0
    else:  # cylinder along local z
        rr = math.sqrt(lx * lx + ly * ly)
        rx, ry = (lx / rr, ly / rr) if rr > 0.0 else (1.0, 0.0)
        er = rr - o_size[o, 0]
        ez = abs(lz) - o_size[o, 1]
        sz = 1.0 if lz >= 0.0 else -1.0
        if er > 0.0 or ez > 0.0:
            vr, vz = max(er, 0.0), sz * max(ez, 0.0)
            dist = math.sqrt(vr * vr + vz * vz)
            ux, uy, uz = rx * vr / dist, ry * vr / dist, vz / dist
        elif er >= ez:
            dist, ux, uy, uz = er, rx, ry, 0.0
        else:
            dist, ux, uy, uz = ez, 0.0, 0.0, sz
    # back to world axes: R u
    wx = o_R[o, 0, 0] * ux + o_R[o, 0, 1] * uy + o_R[o, 0, 2] * uz
    wy = o_R[o, 1, 0] * ux + o_R[o, 1, 1] * uy + o_R[o, 1, 2] * uz
    wz = o_R[o, 2, 0] * ux + o_R[o, 2, 1] * uy + o_R[o, 2, 2] * uz
    return dist, wx, wy, wz


@njit(cache=True)
def _place(j, c0, c1, c2, oR, op):
    """World position of the point ``c`` of joint ``j``'s frame (``j < 0``: the world)."""
    if j < 0:
        return c0, c1, c2
    return (op[j, 0] + oR[j, 0, 0] * c0 + oR[j, 0, 1] * c1 + oR[j, 0, 2] * c2,
            op[j, 1] + oR[j, 1, 0] * c0 + oR[j, 1, 1] * c1 + oR[j, 1, 2] * c2,
            op[j, 2] + oR[j, 2, 0] * c0 + oR[j, 2, 1] * c1 + oR[j, 2, 2] * c2)


@njit(cache=True)
def _add_jt(j, px, py, pz, fx, fy, fz, mx, my, mz, j_parent, j_q, j_type, wa, op, tau):
    """``tau += J(p)^T [f; m]`` for a point ``p`` carried by joint ``j``: per joint ``k`` from ``j`` up the chain,
    ``f . (a_k x (p - o_k)) + m . a_k`` (revolute) or ``f . a_k`` (prismatic), world axes ``a_k``."""
    k = j
    while k >= 0:
        ax, ay, az = wa[k, 0], wa[k, 1], wa[k, 2]
        if j_type[k] == PRISMATIC:
            tau[j_q[k]] += fx * ax + fy * ay + fz * az
        else:
            rx, ry, rz = px - op[k, 0], py - op[k, 1], pz - op[k, 2]
            # f . (a x r) = a . (r x f)
            cx, cy, cz = ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx
            tau[j_q[k]] += ax * cx + ay * cy + az * cz + mx * ax + my * ay + mz * az
        k = j_parent[k]


@njit(cache=True)
def _ee_attraction(q, target, ints, floats, rho2, oR, op, wa, out):
    """``out = J_ee(q)^T e`` (raw), ``e`` the end-effector pose error toward ``target``'s (see the reference)."""
    J, ej = ints[0], ints[4]
    j_parent = ints[_HEADER : _HEADER + J]
    j_q = ints[_HEADER + J : _HEADER + 2 * J]
    j_type = ints[_HEADER + 2 * J : _HEADER + 3 * J]
    j_R = floats[0 : 9 * J].reshape((J, 3, 3))
    j_p = floats[9 * J : 12 * J].reshape((J, 3))
    j_axis = floats[12 * J : 15 * J].reshape((J, 3))
    ee_R = floats[15 * J : 15 * J + 9].reshape((3, 3))
    ee_p = floats[15 * J + 9 : 15 * J + 12]
    out[:] = 0.0
    if ej < 0:
        return
    # target pose
    forward_kinematics(target, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    ptx, pty, ptz = _place(ej, ee_p[0], ee_p[1], ee_p[2], oR, op)
    Rt = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            Rt[r, c] = oR[ej, r, 0] * ee_R[0, c] + oR[ej, r, 1] * ee_R[1, c] + oR[ej, r, 2] * ee_R[2, c]
    # current pose and joint axes
    forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    for j in range(J):
        for r in range(3):
            wa[j, r] = oR[j, r, 0] * j_axis[j, 0] + oR[j, r, 1] * j_axis[j, 1] + oR[j, r, 2] * j_axis[j, 2]
    px, py, pz = _place(ej, ee_p[0], ee_p[1], ee_p[2], oR, op)
    Rc = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            Rc[r, c] = oR[ej, r, 0] * ee_R[0, c] + oR[ej, r, 1] * ee_R[1, c] + oR[ej, r, 2] * ee_R[2, c]
    # E = Rt Rc^T: E_ij = row i of Rt . row j of Rc
    e = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            e[i, j] = Rt[i, 0] * Rc[j, 0] + Rt[i, 1] * Rc[j, 1] + Rt[i, 2] * Rc[j, 2]
    h = 0.5 * rho2
    _add_jt(ej, px, py, pz, ptx - px, pty - py, ptz - pz, h * (e[2, 1] - e[1, 2]), h * (e[0, 2] - e[2, 0]),
            h * (e[1, 0] - e[0, 1]), j_parent, j_q, j_type, wa, op, out)


@njit(cache=True)
def _attraction(q, target, ints, floats, task_weight, rho2, oR, op, wa, task, out):
    """``out`` = the unit blend of the joint direction to ``target`` and the EE attraction (zero at the target)."""
    n = q.shape[0]
    nj = 0.0
    for i in range(n):
        out[i] = target[i] - q[i]
        nj += out[i] * out[i]
    nj = math.sqrt(nj)
    if nj == 0.0:
        return
    for i in range(n):
        out[i] /= nj
    if task_weight == 0.0:
        return
    _ee_attraction(q, target, ints, floats, rho2, oR, op, wa, task)
    nt = math.sqrt(np.sum(task * task))
    if nt > 0.0:
        s = task_weight / nt
        for i in range(n):
            out[i] += s * task[i]
    nv = math.sqrt(np.sum(out * out))
    for i in range(n):
        out[i] /= nv


@njit(cache=True)
def _repulsion(q, R, min_distance, ints, floats, allowed, oR, op, wa, out):
    """``out = sum J_i^T F_i`` (raw) over the (geom, obstacle) pairs within ``R``; returns their number."""
    J, G, S, n_obs = ints[0], ints[1], ints[2], ints[3]
    j_parent = ints[_HEADER : _HEADER + J]
    j_q = ints[_HEADER + J : _HEADER + 2 * J]
    j_type = ints[_HEADER + 2 * J : _HEADER + 3 * J]
    k = _HEADER + 3 * J
    g_start = ints[k : k + G]
    g_end = ints[k + G : k + 2 * G]
    g_joint = ints[k + 2 * G : k + 3 * G]
    g_slot = ints[k + 3 * G : k + 4 * G]
    o_type = ints[k + 4 * G : k + 4 * G + n_obs]
    j_R = floats[0 : 9 * J].reshape((J, 3, 3))
    j_p = floats[9 * J : 12 * J].reshape((J, 3))
    j_axis = floats[12 * J : 15 * J].reshape((J, 3))
    f = 15 * J + 12
    s_c = floats[f : f + 3 * S].reshape((S, 3))
    f += 3 * S
    s_r = floats[f : f + S]
    f += S
    g_c = floats[f : f + 3 * G].reshape((G, 3))
    f += 3 * G
    g_r = floats[f : f + G]
    f += G
    o_R = floats[f : f + 9 * n_obs].reshape((n_obs, 3, 3))
    f += 9 * n_obs
    o_p = floats[f : f + 3 * n_obs].reshape((n_obs, 3))
    f += 3 * n_obs
    o_size = floats[f : f + 3 * n_obs].reshape((n_obs, 3))
    out[:] = 0.0
    forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    for j in range(J):
        for r in range(3):
            wa[j, r] = oR[j, r, 0] * j_axis[j, 0] + oR[j, r, 1] * j_axis[j, 1] + oR[j, r, 2] * j_axis[j, 2]
    inv_R = 1.0 / R
    count = 0
    for g in range(G):
        if g_r[g] < 0.0:
            continue
        jg = g_joint[g]
        bx, by, bz = _place(jg, g_c[g, 0], g_c[g, 1], g_c[g, 2], oR, op)
        for o in range(n_obs):
            if allowed[g_slot[g], o]:
                continue
            db, _, _, _ = _surface(bx, by, bz, o, o_type, o_R, o_p, o_size)
            if db - g_r[g] >= R:
                continue
            best = math.inf
            px = py = pz = ux = uy = uz = 0.0
            for s in range(g_start[g], g_end[g]):
                cx, cy, cz = _place(jg, s_c[s, 0], s_c[s, 1], s_c[s, 2], oR, op)
                d, vx, vy, vz = _surface(cx, cy, cz, o, o_type, o_R, o_p, o_size)
                d -= s_r[s]
                if d < best:
                    best = d
                    px, py, pz = cx - s_r[s] * vx, cy - s_r[s] * vy, cz - s_r[s] * vz
                    ux, uy, uz = vx, vy, vz
            if best >= R:
                continue
            count += 1
            d = max(best, min_distance)
            mag = max(1.0 / d - inv_R, 0.0) / (d * d)
            _add_jt(jg, px, py, pz, mag * ux, mag * uy, mag * uz, 0.0, 0.0, 0.0, j_parent, j_q, j_type, wa, op, out)
    return count


@njit(cache=True)
def field_eval(mode, q, target, goal, params, ints, floats, allowed, out):
    """One compiled entry point (one specialisation) for every field quantity, written into ``out`` ``(dof,)``.

    ``mode``: :data:`MODE_FORCE` (the net force ``C att(target) [+ C w att(goal)] + K unit(rep)``),
    :data:`MODE_ATTRACTION`, :data:`MODE_REPULSION` (raw ``sum J^T F``, radius ``params[2]``) or
    :data:`MODE_EE_ATTRACTION` (raw ``J_ee^T e``). ``goal`` is read when ``params[7]`` is 1.
    Returns the number of repulsive pairs found (0 when the repulsion was not evaluated).
    """
    J = ints[0]
    C, K, R, tw, rho2, dmin, gw, has_goal = (params[0], params[1], params[2], params[3], params[4], params[5],
                                             params[6], params[7])
    oR = np.empty((J, 3, 3))
    op = np.empty((J, 3))
    wa = np.empty((J, 3))
    n = q.shape[0]
    tmp = np.empty(n)
    task = np.empty(n)
    if mode == MODE_EE_ATTRACTION:
        _ee_attraction(q, target, ints, floats, rho2, oR, op, wa, out)
        return 0
    if mode == MODE_REPULSION:
        return _repulsion(q, R, dmin, ints, floats, allowed, oR, op, wa, out)
    _attraction(q, target, ints, floats, tw, rho2, oR, op, wa, task, out)
    if mode == MODE_ATTRACTION:
        return 0
    for i in range(n):
        out[i] *= C
    if has_goal != 0.0:
        _attraction(q, goal, ints, floats, tw, rho2, oR, op, wa, task, tmp)
        for i in range(n):
            out[i] += C * gw * tmp[i]
    count = 0
    if K > 0.0:
        count = _repulsion(q, R, dmin, ints, floats, allowed, oR, op, wa, tmp)
        nr = math.sqrt(np.sum(tmp * tmp))
        if nr > 0.0:
            s = K / nr
            for i in range(n):
                out[i] += s * tmp[i]
    return count


__all__ = [
    "BOX",
    "CAPSULE",
    "CYLINDER",
    "MODE_ATTRACTION",
    "MODE_EE_ATTRACTION",
    "MODE_FORCE",
    "MODE_REPULSION",
    "N_PARAMS",
    "SPHERE",
    "FieldPack",
    "field_eval",
    "pack_field",
]
