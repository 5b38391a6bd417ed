"""Exact distances of a robot's collision shapes, in compiled code: the one exact-refinement routine.

The shapes are MuJoCo's own (the zero-margin checker model's geoms: mesh convex hulls and primitives),
packed once per checker into a :class:`ShapePack` (handed to compiled code as two flat buffers,
:func:`flatten_shapes` / :func:`unpack_shapes`), and placed at a state by the broad phase's forward
kinematics (the kernel joint frames of :mod:`~manip_planner.collision.broadphase.kernel`). Distances come
from :func:`~manip_planner.collision.broadphase.gjk.shape_distance`'s dual lower bound, so every value here
is a true lower bound of the distance between the placed shapes (m), less ``tol``.

:func:`refine_pair` is the one routine that turns a sphere bound into an exact one; :func:`exact_tables`
(state clearance, padding, departures) and :func:`exact_reach` (certification) both call it.

**ShapePack layout** (``N = G + O`` shapes: the broad phase's geom slots in its ``geoms`` order, then the
scene's obstacles in order):

* ``code (N,) int64``: :class:`~manip_planner.collision.broadphase.gjk.ShapeCode`;
* ``frame (N,) int64``: the kernel joint that carries the shape, :data:`BASE_FRAME` (the chain's base) or
  :data:`WORLD_FRAME` (obstacles);
* ``R (N, 3, 3)``, ``p (N, 3)``: the shape's pose in that frame (m);
* ``size (N, 3)``: MuJoCo's size triple;
* ``v0, nv (N,) int64``: a mesh's hull vertices ``verts[v0 : v0 + nv]`` (geom frame, m);
* ``verts (V, 3) float64``: MuJoCo's (single precision) vertices, exactly widened.

Poses in joint frames are measured once against MuJoCo's kinematics (:func:`build_shape_pack`) and checked
at a second state: MuJoCo places the shapes the certificate reasons about.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from manip_planner.collision.broadphase import packed
from manip_planner.collision.broadphase.gjk import ShapeCode, shape_distance
from manip_planner.collision.broadphase.kernel import forward_kinematics
from manip_planner.collision.broadphase.reach import reach_from
from manip_planner.errors import StateDimensionError

#: ``ShapePack.frame`` of a shape on the chain's base, and of an obstacle (the world).
BASE_FRAME, WORLD_FRAME = -1, -2
#: Largest disagreement between the kernel's and MuJoCo's placement of a shape accepted, m.
PLACEMENT_TOLERANCE_M = 1e-9
_SUPPORTED = {int(c) for c in ShapeCode}


class ShapePack(NamedTuple):
    """The exact shapes of a checker (see the module docstring for the layout)."""

    code: np.ndarray
    frame: np.ndarray
    R: np.ndarray
    p: np.ndarray
    size: np.ndarray
    v0: np.ndarray
    nv: np.ndarray
    verts: np.ndarray


@njit(cache=True)
def kernel_frames(q, ints, floats, scratch):
    """``(oR (J, 3, 3), op (J, 3), base_R, base_p)``: copies of the kernel's joint frames at ``q``."""
    chain, _, _, _, _, sc, _ = packed.unpack(ints, floats, scratch)
    j_parent, j_q, j_type, j_R, j_p, j_axis = chain.parent, chain.q_index, chain.kind, chain.R, chain.p, chain.axis
    base_R, base_p = chain.base_R, chain.base_p
    oR, op = sc.oR, sc.op
    forward_kinematics(q, j_parent, j_q, j_type, j_R, j_p, j_axis, oR, op)
    return oR.copy(), op.copy(), base_R.copy(), base_p.copy()


def _frame_pose(frame: int, oR, op, bR, bp) -> tuple[np.ndarray, np.ndarray]:
    if frame == WORLD_FRAME:
        return np.eye(3), np.zeros(3)
    if frame == BASE_FRAME:
        return bR, bp
    return oR[frame], op[frame]


def build_shape_pack(
    model: mujoco.MjModel, data: mujoco.MjData, slot_geoms: np.ndarray, slot_frames: np.ndarray,
    obstacle_geoms: np.ndarray, ints: np.ndarray, floats: np.ndarray, q_ref: np.ndarray, q_check: np.ndarray,
) -> ShapePack:
    """The :class:`ShapePack` of ``slot_geoms`` (carried by the kernel joints ``slot_frames``) and
    ``obstacle_geoms`` (world) of ``model``; poses measured at ``q_ref`` and checked at ``q_check``.

    Raises:
        StateDimensionError: a geom type without an exact distance (the valid ones are listed), or a
            placement that disagrees with MuJoCo's by more than :data:`PLACEMENT_TOLERANCE_M`.
    """
    geoms = [int(g) for g in slot_geoms] + [int(g) for g in obstacle_geoms]
    frames = [int(f) for f in slot_frames] + [WORLD_FRAME] * len(obstacle_geoms)
    N = len(geoms)
    code = np.empty(N, dtype=np.int64)
    R = np.empty((N, 3, 3))
    p = np.empty((N, 3))
    size = np.zeros((N, 3))
    v0 = np.zeros(N, dtype=np.int64)
    nv = np.zeros(N, dtype=np.int64)
    verts = np.asarray(model.mesh_vert, dtype=np.float64).reshape(-1, 3) if model.nmesh else np.zeros((0, 3))
    scratch = np.empty(packed.scratch_size(ints))
    data.qpos[:] = q_ref
    mujoco.mj_kinematics(model, data)
    oR, op, bR, bp = kernel_frames(np.asarray(q_ref, dtype=float), ints, floats, scratch)
    for i, (g, f) in enumerate(zip(geoms, frames, strict=True)):
        t = int(model.geom_type[g])
        if t not in _SUPPORTED:
            valid = ", ".join(c.name.lower() for c in ShapeCode)
            raise StateDimensionError(f"geom {model.geom(g).name or g} of type {mujoco.mjtGeom(t).name} has no exact "
                                      f"distance; valid types: {valid}")
        code[i] = t
        size[i] = model.geom_size[g]
        if t == ShapeCode.MESH:
            mid = int(model.geom_dataid[g])
            v0[i], nv[i] = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        fR, fp = _frame_pose(f, oR, op, bR, bp)
        xmat = np.asarray(data.geom_xmat[g], dtype=float).reshape(3, 3)
        R[i] = fR.T @ xmat
        p[i] = fR.T @ (np.asarray(data.geom_xpos[g], dtype=float) - fp)
    pack = ShapePack(code, np.asarray(frames, dtype=np.int64), R, p, size, v0, nv, verts)
    data.qpos[:] = q_check
    mujoco.mj_kinematics(model, data)
    oR, op, bR, bp = kernel_frames(np.asarray(q_check, dtype=float), ints, floats, scratch)
    for i, (g, f) in enumerate(zip(geoms, frames, strict=True)):
        fR, fp = _frame_pose(f, oR, op, bR, bp)
        err = max(float(np.abs(fR @ R[i] - np.asarray(data.geom_xmat[g]).reshape(3, 3)).max()),
                  float(np.abs(fp + fR @ p[i] - data.geom_xpos[g]).max()))
        if err > PLACEMENT_TOLERANCE_M:  # pragma: no cover - the kernel follows the model MuJoCo compiles
            raise StateDimensionError(
                f"geom {model.geom(g).name or g}: the kernel places it {err:.3g} m away from MuJoCo"
            )
    return pack


def flatten_shapes(h: ShapePack) -> tuple[np.ndarray, np.ndarray]:
    """``(shape_ints, shape_floats)``: ``h`` as two flat buffers (a call into compiled code pays per argument,
    and much more for a tuple than for an array); :func:`unpack_shapes` gives the :class:`ShapePack` back."""
    N, V = len(h.code), len(h.verts)
    ints = np.concatenate([[N, V], h.code, h.frame, h.v0, h.nv]).astype(np.int64)
    floats = np.concatenate([h.R.reshape(-1), h.p.reshape(-1), h.size.reshape(-1), h.verts.reshape(-1)])
    return ints, np.ascontiguousarray(floats, dtype=np.float64)


@njit(cache=True, inline="always")
def unpack_shapes(si, sf):
    """Views of :func:`flatten_shapes`' buffers as a :class:`ShapePack`."""
    N, V = si[0], si[1]
    code, frame, v0, nv = si[2 : 2 + N], si[2 + N : 2 + 2 * N], si[2 + 2 * N : 2 + 3 * N], si[2 + 3 * N : 2 + 4 * N]
    R = sf[: 9 * N].reshape((N, 3, 3))
    p = sf[9 * N : 12 * N].reshape((N, 3))
    size = sf[12 * N : 15 * N].reshape((N, 3))
    verts = sf[15 * N : 15 * N + 3 * V].reshape((V, 3))
    return ShapePack(code, frame, R, p, size, v0, nv, verts)


@njit(cache=True)
def place_shapes(h, oR, op, base_R, base_p, wR, wp):
    """World poses ``wR (N, 3, 3)``, ``wp (N, 3)`` of every shape of ``h`` at the frames ``oR``, ``op``."""
    for i in range(h.code.shape[0]):
        f = h.frame[i]
        if f == WORLD_FRAME:
            wR[i] = h.R[i]
            wp[i] = h.p[i]
            continue
        if f == BASE_FRAME:
            FR, Fp = base_R, base_p
        else:
            FR, Fp = oR[f], op[f]
        for r in range(3):
            for c in range(3):
                wR[i, r, c] = FR[r, 0] * h.R[i, 0, c] + FR[r, 1] * h.R[i, 1, c] + FR[r, 2] * h.R[i, 2, c]
            wp[i, r] = Fp[r] + FR[r, 0] * h.p[i, 0] + FR[r, 1] * h.p[i, 1] + FR[r, 2] * h.p[i, 2]


@njit(cache=True)
def refine_pair(h, wR, wp, i, j, bound, tol):
    """The exact refinement of one pair: ``(lower, overlap)`` for shapes ``i`` and ``j`` placed at ``wR, wp``.

    ``lower`` is the larger of the sphere ``bound`` and GJK's lower bound less ``tol`` (m); ``overlap``
    is True when GJK proves the shapes overlapping by more than ``tol`` (its upper bound of the signed
    distance is below ``-tol``)."""
    lo, up = shape_distance(h.code[i], wR[i], wp[i], h.size[i], h.v0[i], h.nv[i],
                            h.code[j], wR[j], wp[j], h.size[j], h.v0[j], h.nv[j], h.verts)
    lo -= tol
    return (lo if lo > bound else bound), up < -tol


@njit(cache=True)
def exact_tables(q, ints, floats, scratch, si, sf, G, pad, tol, below_obstacle, below_self, out_obstacle, out_self):
    """Per-pair lower bounds (m) at ``q``: ``out_obstacle (G, O)`` (distance less ``pad``) and ``out_self (G, G)``.

    Sphere bounds (:func:`~manip_planner.collision.broadphase.packed.p_geom_pair_bounds`; ``inf`` where a
    pair is not tested), and where one is below ``below_obstacle`` / ``below_self`` the exact one
    (:func:`refine_pair`). Returns the number of pairs refined that overlap.
    """
    h = unpack_shapes(si, sf)
    packed.p_geom_pair_bounds(q, ints, floats, scratch, out_obstacle, out_self)
    chain, _, _, _, _, sc, _ = packed.unpack(ints, floats, scratch)
    N = h.code.shape[0]
    wR = np.empty((N, 3, 3))
    wp = np.empty((N, 3))
    place_shapes(h, sc.oR, sc.op, chain.base_R, chain.base_p, wR, wp)
    overlaps = 0
    n_obs = out_obstacle.shape[1]
    for g in range(G):
        for o in range(n_obs):
            b = out_obstacle[g, o]
            if b < below_obstacle:
                lo, ov = refine_pair(h, wR, wp, g, G + o, b + pad, tol)
                out_obstacle[g, o] = lo - pad
                overlaps += 1 if ov else 0
        for k in range(g + 1, G):
            b = out_self[g, k]
            if b < below_self and b != math.inf:
                lo, ov = refine_pair(h, wR, wp, g, k, b, tol)
                out_self[g, k] = lo
                out_self[k, g] = lo
                overlaps += 1 if ov else 0
    return overlaps


@njit(cache=True)
def exact_reach(q, v_link, ints, floats, scratch, si, sf, geom_link, threshold, pad, tol, rows):
    """Provable free motion (state units) from ``q`` along the direction of ``v_link``, from exact distances
    of the pairs whose spheres come within ``threshold`` (m); ``-1`` when ``q`` is invalid.

    The far pairs give their sphere reach (:func:`~manip_planner.collision.broadphase.packed.near_pairs`);
    each near pair its exact distance (:func:`refine_pair`), less ``pad`` for an obstacle pair: a padded
    pair below ``tol`` makes the state invalid. A pair within ``tol`` of touching makes it invalid when
    GJK finds the shapes overlapping, and gives reach 0 otherwise (nothing can be proven from it).
    ``rows`` is scratch of :func:`near_pairs` (``(K, 6)``; more are allocated when needed).
    Returns ``(reach, rows used)``.
    """
    best, count = packed.near_pairs(q, v_link, ints, floats, scratch, threshold, geom_link, rows)
    if count > rows.shape[0]:
        rows = np.empty((2 * count, 6))
        best, count = packed.near_pairs(q, v_link, ints, floats, scratch, threshold, geom_link, rows)
    if count == 0:
        return (best if best > 0.0 else 0.0), 0
    chain, _, _, _, _, sc, _ = packed.unpack(ints, floats, scratch)
    h = unpack_shapes(si, sf)
    N = h.code.shape[0]
    G = geom_link.shape[0]
    wR = np.empty((N, 3, 3))
    wp = np.empty((N, 3))
    place_shapes(h, sc.oR, sc.op, chain.base_R, chain.base_p, wR, wp)
    touching = False
    for k in range(count):
        kind, i, j = rows[k, 0], int(rows[k, 1]), int(rows[k, 2])
        bound, A, B = rows[k, 3], rows[k, 4], rows[k, 5]
        if kind == 0.0:
            lo, ov = refine_pair(h, wR, wp, i, G + j, -math.inf, tol)
            speed = v_link[geom_link[i]]
            if pad > 0.0:  # padded: a pair nearer than the padding makes the state invalid, outright
                lo -= pad
                if lo < 0.0:
                    return -1.0, count
        else:
            lo, ov = refine_pair(h, wR, wp, i, j, -math.inf, tol)
            speed = v_link[geom_link[i]] + v_link[geom_link[j]]
        if ov:
            return -1.0, count
        if lo <= 0.0:
            touching = True
            continue
        c = lo if lo > bound else bound
        r = reach_from(c, A, B, speed)
        if r < best:
            best = r
    if touching:
        return 0.0, count
    return (best if best > 0.0 else 0.0), count


class Verdict(IntEnum):
    """Outcome of :func:`state_verdicts` for one state."""

    INVALID = 0  #: a pair overlaps by more than ``tol`` (GJK), or an obstacle pair is nearer than the padding
    VALID = 1  #: every tested pair is apart: by spheres, or by its exact lower bound less ``tol`` (and the padding)
    UNDECIDED = 2  #: some pair is within ``tol`` of touching (or overlaps) at zero padding: MuJoCo decides


_INVALID, _VALID, _UNDECIDED = int(Verdict.INVALID), int(Verdict.VALID), int(Verdict.UNDECIDED)


@njit(cache=True)
def state_verdicts(Q, rows, ints, floats, scratch, si, sf, pad, tol, out):
    """:class:`Verdict` of the states ``Q[rows]`` into ``out`` (``len(rows)``), from the sphere bounds of every pair
    and the exact lower bounds (:func:`refine_pair`) of the pairs whose sphere bound is at or below zero.

    A pair GJK proves overlapping by more than ``tol`` makes the state invalid, and so does, with ``pad > 0``, an
    obstacle pair whose exact bound less ``tol`` is below ``pad`` (the padding rule). A pair within ``tol`` of
    touching otherwise leaves the state to MuJoCo.
    """
    chain, _, _, _, scene, sc, _ = packed.unpack(ints, floats, scratch)
    h = unpack_shapes(si, sf)
    n_obs = scene.kind.shape[0]
    N = h.code.shape[0]
    G = N - n_obs
    obs = np.empty((G, n_obs))
    slf = np.empty((G, G))
    wR = np.empty((N, 3, 3))
    wp = np.empty((N, 3))
    for k in range(rows.shape[0]):
        packed.p_geom_pair_bounds(Q[rows[k]], ints, floats, scratch, obs, slf)
        place_shapes(h, sc.oR, sc.op, chain.base_R, chain.base_p, wR, wp)
        verdict = _VALID
        for g in range(G):
            for o in range(n_obs):
                if obs[g, o] > 0.0:
                    continue
                lo, ov = refine_pair(h, wR, wp, g, G + o, -math.inf, tol)
                if ov or (pad > 0.0 and lo - pad < 0.0):
                    verdict = _INVALID
                    break
                if lo <= 0.0:
                    verdict = _UNDECIDED
            if verdict == _INVALID:
                break
        if verdict == _VALID:
            for g in range(G):
                for j in range(g + 1, G):
                    b = slf[g, j]
                    if b > 0.0 or b == math.inf:
                        continue
                    lo, ov = refine_pair(h, wR, wp, g, j, -math.inf, tol)
                    if ov:
                        verdict = _INVALID
                        break
                    if lo <= 0.0:
                        verdict = _UNDECIDED
                if verdict == _INVALID:
                    break
        out[k] = verdict


__all__ = ["BASE_FRAME", "PLACEMENT_TOLERANCE_M", "ShapePack", "Verdict", "WORLD_FRAME", "build_shape_pack",
           "exact_reach", "exact_tables", "flatten_shapes", "kernel_frames", "place_shapes", "refine_pair",
           "state_verdicts", "unpack_shapes"]
