"""Exact distances from ``mj_geomDistance`` with a proof: MuJoCo's GJK settings stated, and non-convergence caught.

MuJoCo's GJK stops at ``ccd_tolerance`` or after ``ccd_iterations``; a run that stops early returns the distance of
its last simplex, which can be *above* the true distance. :func:`set_ccd` fixes both options on a model
(:data:`CCD_TOLERANCE`, :data:`CCD_ITERATIONS`), and :class:`DistanceBound` turns each result into a proven lower
bound: along the direction of MuJoCo's own witness points ``n``, the two convex shapes are at least
``-h2(-n) - h1(n)`` apart (``h``: a shape's support function, from MuJoCo's geometry: sphere, capsule, cylinder,
box, ellipsoid, mesh vertices), whatever GJK did. When that separating-plane bound falls short of MuJoCo's figure
by more than :data:`GAP_TOLERANCE`, GJK did not converge: the bound is used instead and the event is counted
(``gaps``). Units: m.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit

#: MuJoCo's ``opt.ccd_tolerance`` on every collision model of the project (m).
CCD_TOLERANCE = 1e-9
#: MuJoCo's ``opt.ccd_iterations`` on every collision model of the project.
CCD_ITERATIONS = 200
#: The field's margin-R model (:class:`~manip_planner.collision.mujoco.ProximityModel`) states its own settings:
#: MuJoCo's defaults, on purpose. No validity verdict rests on it (it only shapes the reference field's
#: repulsion), and the planner's seeded paths with ``field="python"`` were recorded with these.
FIELD_CCD_TOLERANCE = 1e-6
FIELD_CCD_ITERATIONS = 35
#: A separating-plane bound this far (m) below ``mj_geomDistance``'s figure counts as a non-converged GJK.
GAP_TOLERANCE = 1e-7


def set_ccd(model, tolerance: float = CCD_TOLERANCE, iterations: int = CCD_ITERATIONS) -> None:
    """Set MuJoCo's convex-collision options on ``model`` (in place): ``tolerance`` (m), ``iterations``
    (default :data:`CCD_TOLERANCE`, :data:`CCD_ITERATIONS`)."""
    model.opt.ccd_tolerance = tolerance
    model.opt.ccd_iterations = iterations


_G = mujoco.mjtGeom
_SPHERE, _CAPSULE, _ELLIPSOID = int(_G.mjGEOM_SPHERE), int(_G.mjGEOM_CAPSULE), int(_G.mjGEOM_ELLIPSOID)
_CYLINDER, _BOX, _MESH = int(_G.mjGEOM_CYLINDER), int(_G.mjGEOM_BOX), int(_G.mjGEOM_MESH)


@njit(cache=True)
def support(kind: int, size: np.ndarray, c: np.ndarray, xmat: np.ndarray, verts: np.ndarray,
            nx: float, ny: float, nz: float) -> float:
    """``max_{x in geom} n . x`` (m) of a MuJoCo geom at world centre ``c`` and rotation ``xmat`` (row-major 9);
    ``inf`` for a shape without one here (a plane, a height field)."""
    lx = xmat[0] * nx + xmat[3] * ny + xmat[6] * nz  # n in the geom's frame: R^T n
    ly = xmat[1] * nx + xmat[4] * ny + xmat[7] * nz
    lz = xmat[2] * nx + xmat[5] * ny + xmat[8] * nz
    base = c[0] * nx + c[1] * ny + c[2] * nz
    if kind == _SPHERE:
        return base + size[0]
    if kind == _CAPSULE:
        return base + size[0] + size[1] * abs(lz)
    if kind == _CYLINDER:
        return base + size[1] * abs(lz) + size[0] * math.sqrt(max(0.0, 1.0 - lz * lz))
    if kind == _BOX:
        return base + size[0] * abs(lx) + size[1] * abs(ly) + size[2] * abs(lz)
    if kind == _ELLIPSOID:
        return base + math.sqrt((size[0] * lx) ** 2 + (size[1] * ly) ** 2 + (size[2] * lz) ** 2)
    if kind == _MESH:
        best = -math.inf
        for k in range(verts.shape[0]):
            x = verts[k, 0] * lx + verts[k, 1] * ly + verts[k, 2] * lz
            if x > best:
                best = x
        return base + best
    return math.inf


@njit(cache=True)
def plane_bound(ft: np.ndarray, k1: int, s1: np.ndarray, c1: np.ndarray, m1: np.ndarray, v1: np.ndarray,
                k2: int, s2: np.ndarray, c2: np.ndarray, m2: np.ndarray, v2: np.ndarray) -> float:
    """The separating-plane lower bound (m) of two geoms' distance along the witness direction ``ft[3:] - ft[:3]``
    (``mj_geomDistance``'s from-to points); ``-inf`` if the direction is degenerate."""
    nx, ny, nz = ft[3] - ft[0], ft[4] - ft[1], ft[5] - ft[2]
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    if norm == 0.0:
        return -math.inf
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    return -support(k2, s2, c2, m2, v2, -nx, -ny, -nz) - support(k1, s1, c1, m1, v1, nx, ny, nz)


class DistanceBound:
    """Proven lower bounds of ``mj_geomDistance`` on one model (see the module's docstring).

    Attributes:
        gaps: results whose separating-plane bound fell more than :data:`GAP_TOLERANCE` short (non-convergence).
        worst_gap: the largest such shortfall seen, m.
    """

    def __init__(self, model) -> None:
        self.model = model
        empty = np.zeros((0, 3))
        self._kind = [int(t) for t in model.geom_type]
        self._verts = []
        for g in range(model.ngeom):
            if self._kind[g] == _MESH:
                m = int(model.geom_dataid[g])
                a, n = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
                self._verts.append(np.ascontiguousarray(model.mesh_vert[a : a + n], dtype=float))
            else:
                self._verts.append(empty)
        self._size = [np.array(model.geom_size[g], dtype=float) for g in range(model.ngeom)]
        self.gaps = 0
        self.worst_gap = 0.0
        self._fromto = np.zeros(6)

    def distance(self, data, g1: int, g2: int, distmax: float) -> float:
        """A proven lower bound of the distance between geoms ``g1`` and ``g2`` (m), up to ``distmax``: MuJoCo's
        figure, or the separating-plane bound along its witness direction when that is lower (counted)."""
        ft = self._fromto
        dist = mujoco.mj_geomDistance(self.model, data, g1, g2, distmax, ft)
        if dist >= distmax or dist <= 0.0:
            return dist  # beyond the query (bounding volumes) or touching: the callers' own rules apply
        xpos, xmat = data.geom_xpos, data.geom_xmat
        bound = plane_bound(ft, self._kind[g1], self._size[g1], xpos[g1], xmat[g1], self._verts[g1],
                            self._kind[g2], self._size[g2], xpos[g2], xmat[g2], self._verts[g2])
        gap = dist - bound
        if gap > GAP_TOLERANCE:
            self.gaps += 1
            self.worst_gap = max(self.worst_gap, gap)
            return bound
        return dist


__all__ = [
    "CCD_ITERATIONS",
    "CCD_TOLERANCE",
    "FIELD_CCD_ITERATIONS",
    "FIELD_CCD_TOLERANCE",
    "GAP_TOLERANCE", "DistanceBound", "plane_bound", "set_ccd", "support"]
