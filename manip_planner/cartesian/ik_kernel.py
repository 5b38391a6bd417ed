"""Compiled (numba) kinematics of one frame for Cartesian moves: its pose, its Jacobian, damped least squares IK
with joint limits, and the check that a straight joint motion stays on a Cartesian segment.

One call per IK solve and one per deviation check, so a step of :func:`manip_planner.cartesian.follow.follow`
costs no Python per LM iteration. The chain is :func:`manip_planner.collision.broadphase.model.pack_chain`'s
(revolute and prismatic joints in topological order, the world as the root); the frame is given by its parent
joint and its placement in that joint's frame. Its results agree with Pinocchio's to rounding
(``tests/test_cartesian_kernel.py``).

Units: metres and radians.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from manip_planner.collision.broadphase.kernel import PRISMATIC, forward_kinematics

#: Entries of the ``params`` vector of :func:`solve_ik`, in order.
IK_PARAMS = ("position_tolerance", "orientation_tolerance", "iterations", "max_step", "damping", "stall_exit")


@njit(cache=True)
def frame_pose(q, j_parent, j_q, j_type, j_R, j_p, j_axis, fj, fR, fp, oR, op, P, R):
    """World position ``P`` (3,) and rotation ``R`` (3, 3) of the frame at ``q`` (in place); ``oR``/``op`` get
    the joint frames. ``fj = -1``: the frame is fixed to the world."""
    forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    if fj < 0:
        for r in range(3):
            P[r] = fp[r]
            for c in range(3):
                R[r, c] = fR[r, c]
        return
    for r in range(3):
        P[r] = op[fj, r] + oR[fj, r, 0] * fp[0] + oR[fj, r, 1] * fp[1] + oR[fj, r, 2] * fp[2]
        for c in range(3):
            R[r, c] = oR[fj, r, 0] * fR[0, c] + oR[fj, r, 1] * fR[1, c] + oR[fj, r, 2] * fR[2, c]


@njit(cache=True)
def _jacobian(j_q, j_type, j_axis, ancestor, oR, op, P, Jac):
    """The frame's Jacobian in Pinocchio's LOCAL_WORLD_ALIGNED convention (rows: linear, angular; world axes,
    about the frame's origin ``P``), from the joint frames of the last :func:`frame_pose`."""
    Jac[:, :] = 0.0
    for j in range(j_q.shape[0]):
        if not ancestor[j]:
            continue
        col = j_q[j]
        wx = oR[j, 0, 0] * j_axis[j, 0] + oR[j, 0, 1] * j_axis[j, 1] + oR[j, 0, 2] * j_axis[j, 2]
        wy = oR[j, 1, 0] * j_axis[j, 0] + oR[j, 1, 1] * j_axis[j, 1] + oR[j, 1, 2] * j_axis[j, 2]
        wz = oR[j, 2, 0] * j_axis[j, 0] + oR[j, 2, 1] * j_axis[j, 1] + oR[j, 2, 2] * j_axis[j, 2]
        if j_type[j] == PRISMATIC:
            Jac[0, col], Jac[1, col], Jac[2, col] = wx, wy, wz
        else:
            dx, dy, dz = P[0] - op[j, 0], P[1] - op[j, 1], P[2] - op[j, 2]
            Jac[0, col] = wy * dz - wz * dy
            Jac[1, col] = wz * dx - wx * dz
            Jac[2, col] = wx * dy - wy * dx
            Jac[3, col], Jac[4, col], Jac[5, col] = wx, wy, wz


@njit(cache=True)
def rotation_log(R, out):
    """The rotation vector (axis times angle, rad) of ``R`` into ``out`` (3,), as Pinocchio's ``log3``."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = min(1.0, max(-1.0, 0.5 * (tr - 1.0)))
    theta = math.acos(c)
    vx, vy, vz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    if theta < 1e-4:
        k = 0.5 * (1.0 + theta * theta / 6.0)  # theta / (2 sin theta) to O(theta^4)
        out[0], out[1], out[2] = k * vx, k * vy, k * vz
        return
    if theta < math.pi - 1e-3:
        k = theta / (2.0 * math.sin(theta))
        out[0], out[1], out[2] = k * vx, k * vy, k * vz
        return
    # near pi: the axis from R + R^T = 2 (1 - cos) a a^T + 2 cos I, its largest diagonal entry first
    i = 0
    if R[1, 1] > R[i, i]:
        i = 1
    if R[2, 2] > R[i, i]:
        i = 2
    a = np.empty(3)
    d = math.sqrt(max(0.0, (R[i, i] - c) / (1.0 - c)))
    for r in range(3):
        a[r] = d if r == i else 0.5 * (R[r, i] + R[i, r]) / ((1.0 - c) * d)
    # the sign from the skew part (sin theta > 0 gives it where it is not vanishingly small)
    if a[0] * vx + a[1] * vy + a[2] * vz < 0.0:
        a *= -1.0
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    for r in range(3):
        out[r] = theta * a[r] / n


@njit(cache=True)
def _solve_spd(A, b, n, x):
    """``x[:n] = A[:n, :n]^-1 b[:n]`` by Cholesky (``A`` symmetric positive definite; overwritten)."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= A[i, k] * A[j, k]
            A[i, j] = t / d
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= A[i, k] * x[k]
        x[i] = t / A[i, i]
    for i in range(n - 1, -1, -1):
        t = x[i]
        for k in range(i + 1, n):
            t -= A[k, i] * x[k]
        x[i] = t / A[i, i]


@njit(cache=True)
def solve_ik(q0, target_p, target_R, j_parent, j_q, j_type, j_R, j_p, j_axis, ancestor, fj, fR, fp, lo, hi,
             params, q_out):
    """Damped least squares (Levenberg-Marquardt) from ``q0`` to the frame pose ``target_p``, ``target_R``.

    ``params``: :data:`IK_PARAMS`. Each iteration solves ``(J^T J + (0.1 |e|^2 + damping) I) dq = J^T e`` over the
    joints not held at a limit (a joint the step pushes past the limit it sits at is fixed there and the others
    solve without it), caps ``|dq|`` at ``max_step`` rad and clamps ``q`` to the limits. With ``stall_exit`` > 0 it
    gives up when the squared error no longer falls by 4x over three iterations (from the sixth on); with 0 it
    runs all ``iterations``. The solution, in ``q_out``.

    Returns:
        ``(converged, iterations)``: whether the pose is within the tolerances, and the LM steps taken.
    """
    n = q0.shape[0]
    tol_p, tol_o, iters, max_step, damping = params[0], params[1], int(params[2]), params[3], params[4]
    stall_exit = params[5] > 0.0
    J = j_parent.shape[0]
    oR = np.empty((J, 3, 3))
    op = np.empty((J, 3))
    P = np.empty(3)
    Rf = np.empty((3, 3))
    E = np.empty((3, 3))
    Jac = np.empty((6, n))
    e = np.empty(6)
    eo = np.empty(3)
    A = np.empty((n, n))
    b = np.empty(n)
    x = np.empty(n)
    dq = np.empty(n)
    free = np.empty(n, dtype=np.bool_)
    push = np.empty(n, dtype=np.bool_)  # free joints this step pushes past the limit they sit at
    idx = np.empty(n, dtype=np.int64)
    history = np.empty(iters + 1)
    for i in range(n):
        q_out[i] = q0[i]
    steps = 0
    for k in range(iters + 1):
        frame_pose(q_out, j_parent, j_q, j_type, j_R, j_p, j_axis, fj, fR, fp, oR, op, P, Rf)
        for r in range(3):
            e[r] = target_p[r] - P[r]
            for c in range(3):
                E[r, c] = target_R[r, 0] * Rf[c, 0] + target_R[r, 1] * Rf[c, 1] + target_R[r, 2] * Rf[c, 2]
        rotation_log(E, eo)
        e[3], e[4], e[5] = eo[0], eo[1], eo[2]
        if (math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) <= tol_p
                and math.sqrt(eo[0] * eo[0] + eo[1] * eo[1] + eo[2] * eo[2]) <= tol_o):
            return True, steps
        ee = 0.0
        for r in range(6):
            ee += e[r] * e[r]
        history[k] = ee
        if stall_exit and k >= 6 and ee > 0.25 * history[k - 3]:  # no longer converging (fast or at all): give up
            break
        steps += 1
        _jacobian(j_q, j_type, j_axis, ancestor, oR, op, P, Jac)
        lam = 0.1 * ee + damping
        for i in range(n):
            free[i] = True
        for _ in range(n):
            m = 0
            for i in range(n):
                if free[i]:
                    idx[m] = i
                    m += 1
            for a in range(m):
                ca = idx[a]
                s = 0.0
                for r in range(6):
                    s += Jac[r, ca] * e[r]
                b[a] = s
                for c in range(a + 1):
                    cb = idx[c]
                    s = 0.0
                    for r in range(6):
                        s += Jac[r, ca] * Jac[r, cb]
                    A[a, c] = s
                    A[c, a] = s
                A[a, a] += lam
            _solve_spd(A, b, m, x)
            for i in range(n):
                dq[i] = 0.0
            for a in range(m):
                dq[idx[a]] = x[a]
            blocked = 0
            for i in range(n):
                push[i] = free[i] and ((q_out[i] + dq[i] < lo[i] and q_out[i] <= lo[i] + 1e-9)
                                       or (q_out[i] + dq[i] > hi[i] and q_out[i] >= hi[i] - 1e-9))
                blocked += push[i]
            if blocked == 0 or blocked == m:
                break
            for i in range(n):
                if push[i]:
                    free[i] = False
        norm = 0.0
        for i in range(n):
            norm += dq[i] * dq[i]
        norm = math.sqrt(norm)
        scale = max_step / norm if norm > max_step else 1.0
        for i in range(n):
            q_out[i] = min(max(q_out[i] + scale * dq[i], lo[i]), hi[i])
    return False, steps


@njit(cache=True)
def leaves_segment(qa, qb, pa, pb, R_refs, max_deviation, max_angle, j_parent, j_q, j_type, j_R, j_p, j_axis, fj,
                   fR, fp):
    """True when the straight motion ``qa -> qb`` takes the frame more than ``max_deviation`` m from the segment
    ``pa -> pb``, or more than ``max_angle`` rad from ``R_refs[k]``, at one of the ``len(R_refs)`` interior
    points ``t = k / (len(R_refs) + 1)``, ``k = 1..``."""
    n_checks = R_refs.shape[0]
    J = j_parent.shape[0]
    oR = np.empty((J, 3, 3))
    op = np.empty((J, 3))
    P = np.empty(3)
    Rf = np.empty((3, 3))
    q = np.empty(qa.shape[0])
    cx, cy, cz = pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]
    cc = cx * cx + cy * cy + cz * cz
    for k in range(1, n_checks + 1):
        t = k / (n_checks + 1)
        for i in range(qa.shape[0]):
            q[i] = qa[i] + t * (qb[i] - qa[i])
        frame_pose(q, j_parent, j_q, j_type, j_R, j_p, j_axis, fj, fR, fp, oR, op, P, Rf)
        vx, vy, vz = P[0] - pa[0], P[1] - pa[1], P[2] - pa[2]
        u = min(max((vx * cx + vy * cy + vz * cz) / cc, 0.0), 1.0) if cc > 0 else 0.0
        dx, dy, dz = vx - u * cx, vy - u * cy, vz - u * cz
        if math.sqrt(dx * dx + dy * dy + dz * dz) > max_deviation:
            return True
        tr = 0.0
        for r in range(3):
            for c in range(3):
                tr += R_refs[k - 1, r, c] * Rf[r, c]
        if math.acos(min(1.0, max(-1.0, 0.5 * (tr - 1.0)))) > max_angle:
            return True
    return False


__all__ = ["IK_PARAMS", "frame_pose", "leaves_segment", "rotation_log", "solve_ik"]
