"""Compiled (numba) exact distances between convex shapes: GJK with a dual lower bound.

A shape is a MuJoCo geom as MuJoCo collides it, placed in the world by a rotation ``R`` (3x3) and a
position ``p`` (m), with MuJoCo's size triple ``size`` and, for a mesh, the vertices of its convex
hull in the geom frame (``verts[v0 : v0 + nv]``):

============  ==========================================  =====================================
code          shape                                        ``size``
============  ==========================================  =====================================
``SPHERE``    ball about ``p``                             ``(radius, -, -)``
``CAPSULE``   segment ``p +- h R e_z`` grown by a radius   ``(radius, half length h, -)``
``BOX``       box                                          half extents
``CYLINDER``  solid cylinder along ``R e_z``               ``(radius, half length, -)``
``ELLIPSOID`` ellipsoid                                    semi-axes
``MESH``      convex hull of ``verts[v0 : v0 + nv]``       unused
``PLANE``     half-space ``(x - p) . R e_z <= 0``          unused
============  ==========================================  =====================================

Spheres and capsules are a *core* (a point, a segment) grown by a radius: GJK runs on the cores and the
radii are subtracted after, which is exact and converges in a few iterations. A plane is a half-space
(as MuJoCo collides it): the distance of a shape to it is exact from the shape's support point.

:func:`shape_distance` returns ``(lower, upper)`` bounds (m) of the Euclidean distance between the two
shapes, ``lower <= 0`` when they touch or overlap:

* ``upper`` is the length of a point of the Minkowski difference ``A - B`` (a pair of points, one in
  each shape), so it is never below the distance;
* ``lower`` is the *dual bound*: for any unit direction ``n``, every point ``z`` of ``A - B`` has
  ``|z| >= n . z >= min_{A-B} n . z``, and that minimum is ``n . w`` for the support point ``w`` in the
  direction ``-n``. GJK evaluates it at every iterate and keeps the largest, less
  :data:`ROUNDING_M` for floating-point rounding of the support points (coordinates of a few metres:
  rounding is below 1e-14 m). It is a lower bound whether or not GJK has converged.

**Termination:** GJK stops when ``upper - lower <= GJK_EPS_ABS + GJK_EPS_REL * upper``, when an iterate no
longer shortens ``v`` (it is then optimal to rounding), when the simplex encloses the origin (the shapes
overlap: ``upper = 0``), or after :data:`GJK_MAX_ITERATIONS` iterations. On polytopes GJK converges in
finitely many iterations; on curved shapes (cylinder, ellipsoid) it converges linearly and the cap only
loosens ``lower``, never makes it wrong.

Units: metres.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit


class ShapeCode(IntEnum):
    """Shape codes of :func:`shape_distance` (MuJoCo's ``mjtGeom`` numbering for the shapes it has)."""

    PLANE = 0
    SPHERE = 2
    CAPSULE = 3
    ELLIPSOID = 4
    CYLINDER = 5
    BOX = 6
    MESH = 7


PLANE, SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX, MESH = 0, 2, 3, 4, 5, 6, 7
#: GJK stops when its bounds are this close, m (absolute and relative to the upper bound).
GJK_EPS_ABS = 1e-10
GJK_EPS_REL = 1e-9
#: Most GJK iterations per pair (the lower bound stays a bound when it is reached).
GJK_MAX_ITERATIONS = 64
#: Subtracted from every lower bound for floating-point rounding of support points and dot products, m.
ROUNDING_M = 1e-12


@njit(cache=True, inline="always")
def _radius(t, size):
    """Radius of a shape's core (spheres and capsules), else 0."""
    if t == SPHERE or t == CAPSULE:
        return size[0]
    return 0.0


@njit(cache=True)
def support(t, R, p, size, verts, v0, nv, dx, dy, dz, out):
    """Write into ``out`` the point of the shape's core farthest along ``(dx, dy, dz)`` (world frame)."""
    # direction in the shape's frame
    lx = R[0, 0] * dx + R[1, 0] * dy + R[2, 0] * dz
    ly = R[0, 1] * dx + R[1, 1] * dy + R[2, 1] * dz
    lz = R[0, 2] * dx + R[1, 2] * dy + R[2, 2] * dz
    sx, sy, sz = 0.0, 0.0, 0.0
    if t == SPHERE:
        pass
    elif t == CAPSULE:
        sz = size[1] if lz >= 0.0 else -size[1]
    elif t == BOX:
        sx = size[0] if lx >= 0.0 else -size[0]
        sy = size[1] if ly >= 0.0 else -size[1]
        sz = size[2] if lz >= 0.0 else -size[2]
    elif t == CYLINDER:
        rr = math.sqrt(lx * lx + ly * ly)
        if rr > 0.0:
            sx, sy = size[0] * lx / rr, size[0] * ly / rr
        sz = size[1] if lz >= 0.0 else -size[1]
    elif t == ELLIPSOID:
        ax, ay, az = size[0] * lx, size[1] * ly, size[2] * lz
        nrm = math.sqrt(ax * ax + ay * ay + az * az)
        if nrm > 0.0:
            sx, sy, sz = size[0] * ax / nrm, size[1] * ay / nrm, size[2] * az / nrm
    else:  # MESH: the hull's support is a vertex's
        best = -math.inf
        k = v0
        for i in range(v0, v0 + nv):
            d = verts[i, 0] * lx + verts[i, 1] * ly + verts[i, 2] * lz
            if d > best:
                best = d
                k = i
        sx, sy, sz = verts[k, 0], verts[k, 1], verts[k, 2]
    out[0] = p[0] + R[0, 0] * sx + R[0, 1] * sy + R[0, 2] * sz
    out[1] = p[1] + R[1, 0] * sx + R[1, 1] * sy + R[1, 2] * sz
    out[2] = p[2] + R[2, 0] * sx + R[2, 1] * sy + R[2, 2] * sz


@njit(cache=True)
def _closest_on_simplex(W, n, out_v, keep):
    """Closest point to the origin of the convex hull of ``W[:n]`` (``n <= 4``), into ``out_v``.

    Every face of the simplex (15 subsets at most) whose affine hull's closest point lies strictly inside
    it is a candidate; the nearest candidate is the answer (the closest point lies inside some face).
    ``keep[:n]`` marks the points of that face. Returns ``(|v|^2, size of the face)``; ``size == 4``: the
    origin lies inside the tetrahedron.
    """
    best = math.inf
    best_mask = 1
    G = np.empty((3, 3))
    rhs = np.empty(3)
    lam = np.empty(4)
    x = np.empty(3)
    for mask in range(1, 1 << n):
        idx = np.empty(4, dtype=np.int64)
        k = 0
        for i in range(n):
            if mask & (1 << i):
                idx[k] = i
                k += 1
        i0 = idx[0]
        m = k - 1
        # E_a = W[idx[a+1]] - W[i0]; minimise |W[i0] + sum mu_a E_a|
        for a in range(m):
            for b in range(m):
                s = 0.0
                for c in range(3):
                    s += (W[idx[a + 1], c] - W[i0, c]) * (W[idx[b + 1], c] - W[i0, c])
                G[a, b] = s
            s = 0.0
            for c in range(3):
                s -= (W[idx[a + 1], c] - W[i0, c]) * W[i0, c]
            rhs[a] = s
        ok = True
        mu0, mu1, mu2 = 0.0, 0.0, 0.0
        if m == 1:
            if G[0, 0] <= 1e-30:
                ok = False
            else:
                mu0 = rhs[0] / G[0, 0]
        elif m == 2:
            det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
            if det <= 1e-24 * (G[0, 0] * G[1, 1] + 1e-300):
                ok = False
            else:
                mu0 = (rhs[0] * G[1, 1] - G[0, 1] * rhs[1]) / det
                mu1 = (G[0, 0] * rhs[1] - G[1, 0] * rhs[0]) / det
        elif m == 3:
            c00 = G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1]
            c01 = G[1, 2] * G[2, 0] - G[1, 0] * G[2, 2]
            c02 = G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]
            det = G[0, 0] * c00 + G[0, 1] * c01 + G[0, 2] * c02
            if abs(det) <= 1e-24 * (G[0, 0] * G[1, 1] * G[2, 2] + 1e-300):
                ok = False
            else:
                c10 = G[0, 2] * G[2, 1] - G[0, 1] * G[2, 2]
                c11 = G[0, 0] * G[2, 2] - G[0, 2] * G[2, 0]
                c12 = G[0, 1] * G[2, 0] - G[0, 0] * G[2, 1]
                c20 = G[0, 1] * G[1, 2] - G[0, 2] * G[1, 1]
                c21 = G[0, 2] * G[1, 0] - G[0, 0] * G[1, 2]
                c22 = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
                # inverse = adjugate / det (G is symmetric)
                mu0 = (c00 * rhs[0] + c10 * rhs[1] + c20 * rhs[2]) / det
                mu1 = (c01 * rhs[0] + c11 * rhs[1] + c21 * rhs[2]) / det
                mu2 = (c02 * rhs[0] + c12 * rhs[1] + c22 * rhs[2]) / det
        if not ok:
            continue
        lam[1], lam[2], lam[3] = mu0, mu1, mu2
        lam[0] = 1.0 - mu0 - mu1 - mu2
        inside = True
        for a in range(k):
            if lam[a] <= 0.0 and k > 1:
                inside = False
        if not inside:
            continue
        for c in range(3):
            s = W[i0, c]
            for a in range(m):
                s += lam[a + 1] * (W[idx[a + 1], c] - W[i0, c])
            x[c] = s
        nn = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
        if nn < best:
            best = nn
            best_mask = mask
            out_v[0], out_v[1], out_v[2] = x[0], x[1], x[2]
    size = 0
    for i in range(n):
        if best_mask & (1 << i):
            keep[i] = True
            size += 1
        else:
            keep[i] = False
    return best, size


@njit(cache=True)
def _depth_inside(W):
    """Distance from the origin to the nearest face plane of the tetrahedron ``W[:4]`` that contains it: a lower
    bound of how deep the origin lies inside any convex set containing the tetrahedron."""
    best = math.inf
    for f in range(4):
        i, j, k = (f + 1) % 4, (f + 2) % 4, (f + 3) % 4
        ux, uy, uz = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
        vx, vy, vz = W[k, 0] - W[i, 0], W[k, 1] - W[i, 1], W[k, 2] - W[i, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if nn <= 0.0:
            return 0.0
        d = abs(nx * W[i, 0] + ny * W[i, 1] + nz * W[i, 2]) / nn
        if d < best:
            best = d
    return best


@njit(cache=True)
def _halfspace_distance(ta, Ra, pa, sa, verts, va0, van, Rb, pb):
    """Exact distance of shape ``a`` (with its core radius) to the half-space ``(x - pb) . Rb e_z <= 0``."""
    nx, ny, nz = Rb[0, 2], Rb[1, 2], Rb[2, 2]
    w = np.empty(3)
    support(ta, Ra, pa, sa, verts, va0, van, -nx, -ny, -nz, w)
    return (w[0] - pb[0]) * nx + (w[1] - pb[1]) * ny + (w[2] - pb[2]) * nz - _radius(ta, sa)


@njit(cache=True)
def shape_distance(ta, Ra, pa, sa, va0, van, tb, Rb, pb, sb, vb0, vbn, verts):
    """``(lower, upper)`` bounds (m) of the distance between two placed shapes (see the module docstring).

    ``lower`` is a true lower bound (its rounding allowance subtracted); ``lower <= 0`` when the shapes
    touch or overlap. ``upper`` bounds the *signed* distance from above: when GJK encloses the origin in a
    tetrahedron of ``A - B`` it is minus the origin's depth in that tetrahedron (so ``upper < 0`` proves the
    shapes overlap by at least ``-upper``, less rounding).
    """
    if tb == PLANE and ta == PLANE:
        return -math.inf, 0.0  # two half-spaces always meet unless parallel: never needed
    if tb == PLANE:
        d = _halfspace_distance(ta, Ra, pa, sa, verts, va0, van, Rb, pb)
        return d - ROUNDING_M, d
    if ta == PLANE:
        d = _halfspace_distance(tb, Rb, pb, sb, verts, vb0, vbn, Ra, pa)
        return d - ROUNDING_M, d
    radii = _radius(ta, sa) + _radius(tb, sb)
    W = np.empty((4, 3))
    keep = np.zeros(4, dtype=np.bool_)
    sA = np.empty(3)
    sB = np.empty(3)
    v = np.empty(3)
    # start from a point of A - B: the support points along the line between the two frames
    dx, dy, dz = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
    if dx == 0.0 and dy == 0.0 and dz == 0.0:
        dx = 1.0
    support(ta, Ra, pa, sa, verts, va0, van, -dx, -dy, -dz, sA)
    support(tb, Rb, pb, sb, verts, vb0, vbn, dx, dy, dz, sB)
    v[0], v[1], v[2] = sA[0] - sB[0], sA[1] - sB[1], sA[2] - sB[2]
    W[0, 0], W[0, 1], W[0, 2] = v[0], v[1], v[2]
    n = 1
    lower = -math.inf
    upper = math.inf
    depth = 0.0
    vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    for _ in range(GJK_MAX_ITERATIONS):
        if vv <= 0.0:
            upper = 0.0
            break
        nv = math.sqrt(vv)
        if nv < upper:
            upper = nv
        support(ta, Ra, pa, sa, verts, va0, van, -v[0], -v[1], -v[2], sA)
        support(tb, Rb, pb, sb, verts, vb0, vbn, v[0], v[1], v[2], sB)
        wx, wy, wz = sA[0] - sB[0], sA[1] - sB[1], sA[2] - sB[2]
        lb = (v[0] * wx + v[1] * wy + v[2] * wz) / nv
        if lb > lower:
            lower = lb
        if upper - lower <= GJK_EPS_ABS + GJK_EPS_REL * upper:
            break
        # w joins the simplex unless it is already there
        dup = False
        for i in range(n):
            if W[i, 0] == wx and W[i, 1] == wy and W[i, 2] == wz:
                dup = True
        if dup:
            break
        W[n, 0], W[n, 1], W[n, 2] = wx, wy, wz
        n += 1
        new_vv, size = _closest_on_simplex(W, n, v, keep)
        if size == 4:  # the origin is inside the tetrahedron: the cores overlap, at least this deep
            depth = _depth_inside(W) - ROUNDING_M
            if depth < 0.0:
                depth = 0.0
            vv = 0.0
            break
        # keep the points of the face that holds the closest point
        k = 0
        for i in range(n):
            if keep[i]:
                W[k, 0], W[k, 1], W[k, 2] = W[i, 0], W[i, 1], W[i, 2]
                k += 1
        n = k
        if new_vv >= vv:  # no progress: v is optimal to rounding
            vv = new_vv
            break
        vv = new_vv
    if vv <= 0.0:
        upper = -depth
    elif math.sqrt(vv) < upper:
        upper = math.sqrt(vv)
    if lower > upper:  # rounding: the bounds met (the smaller one is kept)
        lower = upper
    return lower - radii - ROUNDING_M, upper - radii


__all__ = ["BOX", "CAPSULE", "CYLINDER", "ELLIPSOID", "GJK_EPS_ABS", "GJK_EPS_REL", "GJK_MAX_ITERATIONS", "MESH",
           "PLANE", "ROUNDING_M", "SPHERE", "ShapeCode", "shape_distance", "support"]
