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

#: MuJoCo's ``opt.ccd_tolerance`` on every collision model of the project (m).
CCD_TOLERANCE = 1e-9
#: MuJoCo's ``opt.ccd_iterations`` on every collision model of the project.
CCD_ITERATIONS = 200
#: A separating-plane bound this far (m) below ``mj_geomDistance``'s figure counts as a non-converged GJK.
GAP_TOLERANCE = 1e-7


def set_ccd(model) -> None:
    """Set MuJoCo's convex-collision options on ``model`` (in place) to :data:`CCD_TOLERANCE` and :data:`CCD_ITERATIONS`."""
    model.opt.ccd_tolerance = CCD_TOLERANCE
    model.opt.ccd_iterations = CCD_ITERATIONS


class DistanceBound:
    """Proven lower bounds of ``mj_geomDistance`` on one model (see the module's docstring).

    Attributes:
        gaps: results whose separating-plane bound fell more than :data:`GAP_TOLERANCE` short (non-convergence).
        worst_gap: the largest such shortfall seen, m.
    """

    def __init__(self, model) -> None:
        self.model = model
        self._verts: dict[int, np.ndarray] = {}
        G = mujoco.mjtGeom
        self._kind = [int(t) for t in model.geom_type]
        for g in range(model.ngeom):
            if self._kind[g] == G.mjGEOM_MESH:
                m = int(model.geom_dataid[g])
                a, n = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
                self._verts[g] = np.asarray(model.mesh_vert[a : a + n], dtype=float)
        self._size = np.asarray(model.geom_size, dtype=float)
        self.gaps = 0
        self.worst_gap = 0.0
        self._fromto = np.zeros(6)

    def support(self, data, g: int, n: np.ndarray) -> float:
        """``max_{x in geom g} n . x`` at ``data``'s kinematics (world frame), m; ``inf`` for shapes without one."""
        G = mujoco.mjtGeom
        c = data.geom_xpos[g]
        R = data.geom_xmat[g].reshape(3, 3)
        local = R.T @ n  # n in the geom's frame
        s = self._size[g]
        kind = self._kind[g]
        base = float(n @ c)
        if kind == G.mjGEOM_SPHERE:
            return base + s[0]
        if kind == G.mjGEOM_CAPSULE:
            return base + s[0] + s[1] * abs(local[2])
        if kind == G.mjGEOM_CYLINDER:
            return base + s[1] * abs(local[2]) + s[0] * math.sqrt(max(0.0, 1.0 - local[2] ** 2))
        if kind == G.mjGEOM_BOX:
            return base + float(np.abs(local) @ s)
        if kind == G.mjGEOM_ELLIPSOID:
            return base + float(np.linalg.norm(local * s))
        if kind == G.mjGEOM_MESH:
            return base + float((self._verts[g] @ local).max())
        return math.inf

    def distance(self, data, g1: int, g2: int, distmax: float) -> float:
        """A proven lower bound of the distance between geoms ``g1`` and ``g2`` (m), up to ``distmax``: MuJoCo's
        figure, or the separating-plane bound along its witness direction when that is lower (counted)."""
        ft = self._fromto
        dist = mujoco.mj_geomDistance(self.model, data, g1, g2, distmax, ft)
        if dist >= distmax or dist <= 0.0:
            return dist  # beyond the query (bounding volumes) or touching: the callers' own rules apply
        n = ft[3:] - ft[:3]
        norm = float(np.linalg.norm(n))
        if norm == 0.0:
            return 0.0
        n /= norm
        bound = -self.support(data, g2, -n) - self.support(data, g1, n)
        gap = dist - bound
        if gap > GAP_TOLERANCE:
            self.gaps += 1
            self.worst_gap = max(self.worst_gap, gap)
            return bound
        return dist


__all__ = ["CCD_ITERATIONS", "CCD_TOLERANCE", "DistanceBound", "GAP_TOLERANCE", "set_ccd"]
