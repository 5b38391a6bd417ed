"""Sphere models of a robot's collision geometry whose union contains every geom's convex hull.

MuJoCo collides a mesh through the convex hull of its vertices, so each geom is
treated as the convex polytope ``H`` of its body-frame hull vertices
(:func:`geom_hull_vertices`; primitives get a circumscribing polytope). Its
spheres come from a rule under which the union contains ``H``:

1. take any centres ``c_1..c_k`` and weights ``w_1..w_k``;
2. split ``H`` into the power cells ``P_i = H ∩ {x : |x - c_i|^2 - w_i <= |x - c_j|^2 - w_j for all j}``
   (Voronoi cells when all weights are 0); each is a convex polytope, the
   intersection of the hull's facet halfspaces and the bisector halfspaces
   (:class:`scipy.spatial.HalfspaceIntersection`);
3. give sphere ``i`` the radius ``max |v - c_i|`` over the vertices ``v`` of ``P_i``,
   plus :data:`RADIUS_EPSILON`.

A ball is convex, so it contains ``P_i = conv(vertices of P_i)``; the cells
cover ``H``, so the union of the balls contains ``H``, whatever the centres and
weights. Those only decide how tight the spheres are. They start as slab
centres along the hull's principal axis or as k-means centres of points sampled
in ``H``; then, a few times, the weights become the squared radii and each centre
moves towards the centre of the smallest ball around its cell. With those
weights every cell lies in its previous ball, so no radius grows (beyond
the epsilon).

The number of spheres per geom grows from 1 until the mean overshoot (the
distance outside ``H`` of the union's boundary, measured with the hull's facet
planes) is below :data:`TARGET_MEAN_OVERSHOOT` or stops improving.

Results are cached on disk (``.npz``, keyed by a sha256 of the geometry and of
the fitting parameters) and in memory per robot.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from manip_planner.errors import InvalidParameterError, ManipPlannerError, UnknownNameError

#: Bump when the fitting rule or the cache layout changes (part of the cache key).
ALGORITHM_VERSION = 1
#: Added to every radius, m; covers the rounding of the cell-vertex computation.
RADIUS_EPSILON = 1e-7
#: A geom is fitted with more spheres until its mean overshoot is below this, m.
TARGET_MEAN_OVERSHOOT = 0.006
#: ... or until one more sphere lowers the mean overshoot by less than this share.
MIN_RELATIVE_GAIN = 0.08
#: Hulls thinner than this (m) in some direction are thickened by it on every side.
THICKEN = 1e-6
#: Points sampled in each hull's volume for k-means.
VOLUME_SAMPLES = 2000
#: Minimax refinement rounds per sphere count.
REFINE_ROUNDS = 5
#: k-means starts per sphere count (the best after refinement is kept).
KMEANS_RESTARTS = 1
#: Sphere counts in a row without a gain of MIN_RELATIVE_GAIN before the search stops.
PATIENCE = 3
#: Seed of the fitting's random generator (fixed: the same geometry gives the same spheres).
SEED = 20_261_215
#: Unit directions per sphere used to measure the overshoot while fitting.
_SCORE_DIRECTIONS = 128

_CACHE_FORMAT = "manip_planner.spheres"

if TYPE_CHECKING:
    import mujoco

    from manip_planner.robots import Robot


class SphereFitError(ManipPlannerError, ValueError):
    """A link's collision geometry cannot be covered by spheres. The message names the link and why."""


class SphereCacheWarning(UserWarning):
    """A sphere cache file was unusable (rebuilt) or could not be written (not cached)."""


@dataclass(frozen=True, eq=False)
class RobotSpheres:
    """Spheres covering a robot's collision geometry, in each link's body frame.

    Attributes:
        links: ``robot.links`` (links with collision geometry), in that order.
        centers: ``(S, 3)`` sphere centres, m, in the body frame of the sphere's link.
        radii: ``(S,)`` radii, m.
        link_index: ``(S,)`` index into ``links``.
        geom: ``(S,)`` MuJoCo geom id (in ``robot.mj_spec().compile()``) that the sphere helps cover.
    """

    links: tuple[str, ...]
    centers: np.ndarray
    radii: np.ndarray
    link_index: np.ndarray
    geom: np.ndarray

    def for_link(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Centres ``(n, 3)`` (m, body frame) and radii ``(n,)`` of one link's spheres.

        Raises:
            UnknownNameError: ``name`` is not one of :attr:`links` (the message lists them).
        """
        if name not in self.links:
            raise UnknownNameError("link with spheres", name, self.links)
        mask = self.link_index == self.links.index(name)
        return self.centers[mask], self.radii[mask]

    def __len__(self) -> int:
        return int(self.radii.shape[0])


# ----------------------------------------------------------------------------- geometry
def _quat_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _unit_sphere_polytope(n: int = 32) -> np.ndarray:
    """Vertices of a polytope that contains the unit ball: the intersection of ``n`` tangent halfspaces."""
    from scipy.spatial import HalfspaceIntersection

    u = _fibonacci_directions(n)
    halfspaces = np.hstack([u, -np.ones((n, 1))])  # u·x - 1 <= 0: tangent planes of the unit sphere
    return HalfspaceIntersection(halfspaces, np.zeros(3)).intersections


def _geom_local_vertices(model, geom_id: int) -> np.ndarray:
    """Vertices, in the geom's own frame, of a polytope containing the geom's collision shape."""
    import mujoco

    t = int(model.geom_type[geom_id])
    size = np.asarray(model.geom_size[geom_id], dtype=float)
    G = mujoco.mjtGeom
    if t == G.mjGEOM_MESH:
        m = int(model.geom_dataid[geom_id])
        a, n = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        return np.asarray(model.mesh_vert[a : a + n], dtype=float)
    if t == G.mjGEOM_BOX:
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        return corners * size
    if t == G.mjGEOM_SPHERE:
        return _unit_sphere_polytope() * size[0]
    if t == G.mjGEOM_ELLIPSOID:  # an affine image of a polytope containing the ball contains the ellipsoid
        return _unit_sphere_polytope() * size[:3]
    if t == G.mjGEOM_CAPSULE:  # segment ⊕ ball ⊂ segment ⊕ polytope
        p = _unit_sphere_polytope() * size[0]
        return np.vstack([p + [0, 0, size[1]], p - [0, 0, size[1]]])
    if t == G.mjGEOM_CYLINDER:  # prism over a polygon circumscribing the circle
        n = 24
        ang = 2 * np.pi * (np.arange(n) + 0.5) / n
        rr = size[0] / math.cos(math.pi / n)
        ring = np.stack([rr * np.cos(ang), rr * np.sin(ang)], axis=1)
        return np.vstack([np.hstack([ring, np.full((n, 1), z)]) for z in (-size[1], size[1])])
    name = mujoco.mjtGeom(t).name
    raise InvalidParameterError(f"geom {geom_id} has type {name}; supported: mesh, box, sphere, ellipsoid, capsule, cylinder")


def geom_hull_vertices(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """``(V, 3)`` body-frame vertices, m, whose convex hull contains geom ``geom_id``'s collision shape.

    Meshes: the mesh vertices (MuJoCo collides their convex hull), placed by
    ``geom_pos``/``geom_quat``. Boxes: the 8 corners. Spheres, ellipsoids,
    capsules and cylinders: the vertices of a circumscribing polytope.

    Raises:
        InvalidParameterError: ``geom_id`` out of range or a geom type without a supported shape.
    """
    if not 0 <= int(geom_id) < model.ngeom:
        raise InvalidParameterError(f"geom_id must be in [0, {model.ngeom}), got {geom_id}")
    local = _geom_local_vertices(model, int(geom_id))
    R = _quat_matrix(model.geom_quat[geom_id])
    return local @ R.T + np.asarray(model.geom_pos[geom_id], dtype=float)


def _fibonacci_directions(n: int) -> np.ndarray:
    """``n`` unit vectors spread evenly over the sphere (deterministic)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    phi = np.pi * (1 + 5**0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@dataclass(frozen=True)
class _Hull:
    points: np.ndarray  # (V, 3) hull vertices
    equations: np.ndarray  # (F, 4): n·x + d <= 0 inside, |n| = 1
    thickened: bool


def _hull(vertices: np.ndarray, link: str) -> _Hull:
    """The convex hull of ``vertices``; thin or flat point sets are first thickened by :data:`THICKEN`."""
    from scipy.spatial import ConvexHull
    from scipy.spatial import QhullError

    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    if v.shape[0] == 0:
        raise SphereFitError(f"link {link!r}: a collision geom has no vertices")
    if not np.all(np.isfinite(v)):
        raise SphereFitError(f"link {link!r}: a collision geom has non-finite vertices")
    centred = v - v.mean(axis=0)
    thin = v.shape[0] < 4 or np.linalg.svd(centred, compute_uv=False)[-1] / math.sqrt(v.shape[0]) < THICKEN
    if thin:
        cube = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * THICKEN
        v = (v[:, None, :] + cube[None]).reshape(-1, 3)
    try:
        h = ConvexHull(v)
    except (QhullError, ValueError) as exc:
        raise SphereFitError(f"link {link!r}: the convex hull of a collision geom cannot be built: {exc}") from None
    return _Hull(points=v[h.vertices], equations=h.equations, thickened=bool(thin))


# ----------------------------------------------------------------------------- fitting one hull
def _sample_volume(hull: _Hull, n: int, rng: np.random.Generator) -> np.ndarray:
    """About ``n`` points uniform in the hull (rejection in its principal-axes box)."""
    mean = hull.points.mean(axis=0)
    _, _, vt = np.linalg.svd(hull.points - mean, full_matrices=False)
    local = (hull.points - mean) @ vt.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    A, b = hull.equations[:, :3], hull.equations[:, 3]
    kept: list[np.ndarray] = []
    count = 0
    for _ in range(50):
        p = rng.uniform(lo, hi, size=(2 * n, 3)) @ vt + mean
        p = p[np.all(p @ A.T + b <= 0, axis=1)]
        kept.append(p)
        count += len(p)
        if count >= n:
            break
    pts = np.vstack(kept)[:n]
    if len(pts) < 8:  # pathological shape: convex combinations of the vertices are inside too
        w = rng.dirichlet(np.ones(len(hull.points)), size=n)
        pts = w @ hull.points
    return pts


def _kmeans(points: np.ndarray, k: int, rng: np.random.Generator, iterations: int = 25) -> np.ndarray:
    """k-means (k-means++ seeding) centres of ``points``."""
    centres = [points[rng.integers(len(points))]]
    d2 = np.sum((points - centres[0]) ** 2, axis=1)
    for _ in range(1, k):
        total = d2.sum()
        idx = rng.choice(len(points), p=d2 / total) if total > 0 else rng.integers(len(points))
        centres.append(points[idx])
        d2 = np.minimum(d2, np.sum((points - points[idx]) ** 2, axis=1))
    C = np.array(centres)
    for _ in range(iterations):
        labels = _nearest(points, C)
        new = np.array([points[labels == i].mean(axis=0) if np.any(labels == i) else C[i] for i in range(k)])
        if np.allclose(new, C, atol=1e-9):
            break
        C = new
    return C


def _slabs(points: np.ndarray, k: int) -> np.ndarray:
    """Centres of ``k`` equal-count slabs of ``points`` across their principal axis (good for elongated hulls)."""
    mean = points.mean(axis=0)
    axis = np.linalg.svd(points - mean, full_matrices=False)[2][0]
    order = np.argsort((points - mean) @ axis)
    return np.array([points[part].mean(axis=0) for part in np.array_split(order, k)])


def _nearest(points: np.ndarray, centres: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Index of each point's power cell: argmin ``|x - c_i|^2 - w_i`` (Voronoi for zero weights)."""
    d = np.sum(centres**2, axis=1)[None] - 2.0 * points @ centres.T  # |x|^2 is the same for every centre
    if weights is not None:
        d = d - weights[None]
    return np.argmin(d, axis=1)


def _bisectors(centres: np.ndarray, weights: np.ndarray, i: int) -> np.ndarray:
    """Halfspaces ``[n, d]`` (``n·x + d <= 0``, unit ``n``) of power cell ``i``.

    Power cell ``i``: ``|x - c_i|^2 - w_i <= |x - c_j|^2 - w_j`` for all ``j``,
    i.e. ``(c_j - c_i)·x <= (|c_j|^2 - |c_i|^2 - w_j + w_i) / 2``.
    """
    c = centres[i]
    others = np.delete(centres, i, axis=0)
    wo = np.delete(weights, i)
    n = others - c
    d = -0.5 * (np.sum(others**2, axis=1) - c @ c - wo + weights[i])
    norm = np.linalg.norm(n, axis=1)
    return np.hstack([n / norm[:, None], (d / norm)[:, None]])


def _chebyshev_centre(halfspaces: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The centre and radius of the largest ball inside ``{x : n·x + d <= 0}`` (unit normals), or None."""
    from scipy.optimize import linprog

    A = np.hstack([halfspaces[:, :3], np.ones((len(halfspaces), 1))])
    res = linprog(c=[0, 0, 0, -1], A_ub=A, b_ub=-halfspaces[:, 3], bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if not res.success:
        return None
    return res.x[:3], float(res.x[3])


def _cells(
    hull: _Hull, centres: np.ndarray, weights: np.ndarray, samples: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Centres and weights kept (those whose power cell ∩ hull has an interior) and each kept cell's vertices.

    Centres whose cell ∩ hull has no interior are dropped and the cells recomputed
    (the remaining cells then cover the hull on their own).
    """
    from scipy.spatial import HalfspaceIntersection
    from scipy.spatial import QhullError

    C, W = centres, weights
    while True:
        labels = _nearest(samples, C, W)
        cells: list[np.ndarray] = []
        bad = -1
        for i in range(len(C)):
            bis = _bisectors(C, W, i)
            inner = samples[labels == i]
            point = inner.mean(axis=0) if len(inner) else C[i]
            hs = np.vstack([hull.equations, bis])
            slack = -(hs[:, :3] @ point + hs[:, 3]).max()
            if not slack > 1e-7:
                found = _chebyshev_centre(hs)
                if found is None or found[1] <= 1e-8:
                    bad = i
                    break
                point = found[0]
            try:
                cells.append(HalfspaceIntersection(hs, point).intersections)
            except QhullError:
                bad = i
                break
        if bad < 0:
            return C, W, cells
        if len(C) == 1:
            raise QhullError("the hull has no interior")
        C, W = np.delete(C, bad, axis=0), np.delete(W, bad)


def _radii(centres: np.ndarray, cells: list[np.ndarray]) -> np.ndarray:
    return np.array([np.sqrt(np.max(np.sum((v - c) ** 2, axis=1))) for c, v in zip(centres, cells)]) + RADIUS_EPSILON


def _minimax_step(centres: np.ndarray, cells: list[np.ndarray], steps: int = 24) -> np.ndarray:
    """Move each centre towards the centre of the smallest ball around its cell (Badoiu-Clarkson steps)."""
    width = max(len(v) for v in cells)
    V = np.stack([np.vstack([v, np.repeat(v[:1], width - len(v), axis=0)]) for v in cells])  # (k, W, 3)
    c = centres.copy()
    for t in range(steps):
        far = V[np.arange(len(c)), np.argmax(np.sum((V - c[:, None]) ** 2, axis=2), axis=1)]
        c = c + (far - c) / (t + 2)
    return c


def _boundary_points(centres: np.ndarray, radii: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points on the spheres' surfaces that no other sphere contains, and their area weights."""
    pts = (centres[:, None, :] + radii[:, None, None] * directions[None]).reshape(-1, 3)
    w = np.repeat(radii**2, len(directions))
    owner = np.repeat(np.arange(len(radii)), len(directions))
    d = np.sqrt(np.sum((pts[:, None, :] - centres[None]) ** 2, axis=2))  # (P, k)
    d[np.arange(len(pts)), owner] = np.inf
    outside = np.all(d >= radii[None], axis=1)
    return pts[outside], w[outside]


def _overshoot(hull_equations: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance of each point outside the hull, by its facet planes (a lower bound on the Euclidean one), m."""
    return np.maximum(0.0, (pts @ hull_equations[:, :3].T + hull_equations[:, 3]).max(axis=1))


def _score(hull: _Hull, centres: np.ndarray, radii: np.ndarray, directions: np.ndarray) -> float:
    pts, w = _boundary_points(centres, radii, directions)
    if len(pts) == 0:
        return 0.0
    return float(np.sum(w * _overshoot(hull.equations, pts)) / np.sum(w))


def _refine(hull: _Hull, centres: np.ndarray, weights: np.ndarray, samples: np.ndarray, directions: np.ndarray):
    """Power-cell radii, then rounds of (weights = radii^2, centres -> cell minimax centres); the best by score.

    Every round is a valid cover by the radius rule, whatever the centres and weights.
    """
    best = None
    for _ in range(REFINE_ROUNDS):
        centres, weights, cells = _cells(hull, centres, weights, samples)
        radii = _radii(centres, cells)
        score = _score(hull, centres, radii, directions)
        if best is None or score < best[0] - 1e-12:
            best = (score, centres, radii)
        moved = _minimax_step(centres, cells)
        keep = _radii(moved, cells) < radii
        centres = np.where(keep[:, None], moved, centres)
        weights = np.where(keep, _radii(centres, cells), radii) ** 2
    return best


def _fit_hull(hull: _Hull, max_spheres: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(k, 3)`` and radii ``(k,)`` of spheres whose union contains the hull (k <= max_spheres).

    The sphere count grows until the mean overshoot is at most
    :data:`TARGET_MEAN_OVERSHOOT`, or until :data:`PATIENCE` counts in a row
    fail to lower the best score by :data:`MIN_RELATIVE_GAIN`. Each count starts
    from slab centres along the principal axis and from k-means centres.
    """
    samples = _sample_volume(hull, VOLUME_SAMPLES, rng)
    directions = _fibonacci_directions(_SCORE_DIRECTIONS)
    best = None
    misses = 0
    for k in range(1, max_spheres + 1):
        starts = [_slabs(samples, k)] + [_kmeans(samples, k, rng) for _ in range(KMEANS_RESTARTS if k > 1 else 0)]
        for start in starts:
            cand = _refine(hull, start, np.zeros(k), samples, directions)
            if best is None or cand[0] < (1 - MIN_RELATIVE_GAIN) * best[0]:
                best, misses = cand, -1
            elif cand[0] < best[0] and len(cand[2]) <= len(best[2]):
                best = cand
        misses += 1
        if best[0] <= TARGET_MEAN_OVERSHOOT or misses >= PATIENCE:
            break
    return best[1], best[2]


# ----------------------------------------------------------------------------- the robot's spheres
def _robot_geoms(robot, model) -> list[tuple[int, int]]:
    """``(geom id, link index)`` of every geom of the robot's links; each link must have one."""
    import mujoco

    index = {}
    for g in range(model.ngeom):
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[g]))
        if body not in robot.links:
            raise SphereFitError(f"geom {g} belongs to body {body!r}, which is not a link with collision geometry {list(robot.links)}")
        G = mujoco.mjtGeom
        supported = (G.mjGEOM_MESH, G.mjGEOM_BOX, G.mjGEOM_SPHERE, G.mjGEOM_ELLIPSOID, G.mjGEOM_CAPSULE, G.mjGEOM_CYLINDER)
        if int(model.geom_type[g]) not in supported:
            raise SphereFitError(
                f"link {body!r}: geom {g} has type {G(int(model.geom_type[g])).name}, which has no hull to cover"
                " (supported: mesh, box, sphere, ellipsoid, capsule, cylinder)"
            )
        index.setdefault(body, []).append(g)
    out = []
    for li, link in enumerate(robot.links):
        if link not in index:
            raise SphereFitError(f"link {link!r} has no collision geom in the MuJoCo model; nothing to cover")
        out.extend((g, li) for g in index[link])
    return out


def _geometry_key(robot, model, geoms: list[tuple[int, int]], max_spheres: int) -> str:
    """sha256 of the geometry (types, sizes, poses, vertices), the links and every fitting parameter."""
    h = hashlib.sha256()
    params = (
        ALGORITHM_VERSION, RADIUS_EPSILON, TARGET_MEAN_OVERSHOOT, MIN_RELATIVE_GAIN, THICKEN, VOLUME_SAMPLES,
        REFINE_ROUNDS, KMEANS_RESTARTS, PATIENCE, SEED, _SCORE_DIRECTIONS, max_spheres,
    )
    h.update(repr(params).encode())
    h.update(repr(tuple(robot.links)).encode())
    for g, li in geoms:
        h.update(repr((g, li, int(model.geom_type[g]))).encode())
        for arr in (model.geom_size[g], model.geom_pos[g], model.geom_quat[g], _geom_local_vertices(model, g)):
            a = np.ascontiguousarray(arr, dtype="<f8")
            h.update(repr(a.shape).encode())
            h.update(a.tobytes())
    return h.hexdigest()


def _fit_robot(robot, model, geoms: list[tuple[int, int]], max_spheres: int) -> RobotSpheres:
    centres, radii, links, gids = [], [], [], []
    for g, li in geoms:
        link = robot.links[li]
        try:
            vertices = geom_hull_vertices(model, g)
        except InvalidParameterError as exc:
            raise SphereFitError(f"link {link!r}: {exc}") from None
        hull = _hull(vertices, link)
        try:
            c, r = _fit_hull(hull, max_spheres, np.random.default_rng([SEED, g]))
        except Exception as exc:  # qhull / linprog failures on a pathological hull
            raise SphereFitError(f"link {link!r}: geom {g} cannot be fitted with spheres: {exc}") from None
        # independent check of the rule's output on the hull's own vertices
        d = np.sqrt(np.sum((hull.points[:, None, :] - c[None]) ** 2, axis=2))
        if not np.all(np.any(d <= r[None], axis=1)):
            raise SphereFitError(f"link {link!r}: geom {g}: the fitted spheres miss a hull vertex (numerical failure)")
        centres.append(c)
        radii.append(r)
        links.append(np.full(len(r), li, dtype=np.int64))
        gids.append(np.full(len(r), g, dtype=np.int64))
    return _frozen(robot.links, np.vstack(centres), np.concatenate(radii), np.concatenate(links), np.concatenate(gids))


def _frozen(links, centers, radii, link_index, geom) -> RobotSpheres:
    arrays = [np.array(a, dtype=t) for a, t in ((centers, np.float64), (radii, np.float64), (link_index, np.int64), (geom, np.int64))]
    for a in arrays:
        a.flags.writeable = False
    return RobotSpheres(tuple(links), *arrays)


def default_cache_dir() -> Path:
    """``$MANIP_PLANNER_CACHE`` if set, else ``~/.cache/manip_planner/spheres``."""
    env = os.environ.get("MANIP_PLANNER_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "manip_planner" / "spheres"


def _checksum(key: str, s: RobotSpheres) -> str:
    h = hashlib.sha256(key.encode())
    for a in (s.centers, s.radii, s.link_index, s.geom):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update("\0".join(s.links).encode())
    return h.hexdigest()


def _cache_path(folder: Path, robot, key: str) -> Path:
    return folder / f"{robot.name}-{key[:32]}.npz"


def _load(path: Path, key: str, robot, model, geoms: list[tuple[int, int]]) -> tuple[RobotSpheres | None, str]:
    """The cached spheres, or None and why the file cannot be used."""
    try:
        with np.load(path, allow_pickle=False) as z:
            fmt, stored_key, check = str(z["format"]), str(z["key"]), str(z["checksum"])
            s = _frozen(tuple(str(x) for x in z["links"]), z["centers"], z["radii"], z["link_index"], z["geom"])
    except Exception as exc:  # a truncated zip, garbage, missing arrays: all mean "rebuild"
        return None, f"unreadable ({type(exc).__name__}: {exc})"
    if fmt != _CACHE_FORMAT or stored_key != key:
        return None, "its stored key does not match the geometry"
    if check != _checksum(key, s):
        return None, "its checksum does not match its arrays"
    n = len(s.radii)
    if s.links != tuple(robot.links) or n == 0 or s.centers.shape != (n, 3) or s.link_index.shape != (n,) or s.geom.shape != (n,):
        return None, "its arrays have the wrong links or shapes"
    if not (np.all(np.isfinite(s.centers)) and np.all(np.isfinite(s.radii)) and np.all(s.radii > 0)):
        return None, "it holds non-finite centres or non-positive radii"
    link_of = dict(geoms)
    if set(s.geom.tolist()) != set(link_of) or any(link_of[g] != li for g, li in zip(s.geom.tolist(), s.link_index.tolist())):
        return None, "its geoms or links do not match the model"
    for g in link_of:  # every vertex of every geom must be inside that geom's spheres
        v = geom_hull_vertices(model, g)
        m = s.geom == g
        d = np.sqrt(np.sum((v[:, None, :] - s.centers[m][None]) ** 2, axis=2))
        if not np.all(np.any(d <= s.radii[m][None], axis=1)):
            return None, f"its spheres do not contain the vertices of geom {g}"
    return s, ""


def _save(path: Path, key: str, s: RobotSpheres) -> None:
    """Write atomically (temp file in the same folder, then os.replace); warn if impossible."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            np.savez(
                f, format=np.array(_CACHE_FORMAT), key=np.array(key), checksum=np.array(_checksum(key, s)),
                links=np.array(s.links), centers=s.centers, radii=s.radii, link_index=s.link_index, geom=s.geom,
            )
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        warnings.warn(f"sphere cache {path.parent} is not writable ({exc}); continuing without caching", SphereCacheWarning, stacklevel=3)
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def robot_spheres(robot: Robot, *, max_spheres_per_geom: int = 12, cache_dir: Path | None = None) -> RobotSpheres:
    """Spheres whose union contains the convex hull of every collision geom of ``robot``.

    Loaded from memory, else from ``cache_dir`` (default :func:`default_cache_dir`),
    else fitted and written there. A cache file that does not check out is
    rebuilt with a :class:`SphereCacheWarning`; an unwritable folder only warns.

    Raises:
        InvalidParameterError: ``max_spheres_per_geom`` not an integer >= 1.
        SphereFitError: a link without geometry, or geometry that cannot be covered (names the link).
    """
    if isinstance(max_spheres_per_geom, bool) or not isinstance(max_spheres_per_geom, (int, np.integer)) or max_spheres_per_geom < 1:
        raise InvalidParameterError(f"max_spheres_per_geom must be an integer >= 1, got {max_spheres_per_geom!r}")
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return _memory_cache(robot, int(max_spheres_per_geom), str(folder))


@functools.lru_cache(maxsize=16)
def _memory_cache(robot, max_spheres: int, folder: str) -> RobotSpheres:
    model = robot.mj_spec().compile()
    geoms = _robot_geoms(robot, model)
    key = _geometry_key(robot, model, geoms, max_spheres)
    path = _cache_path(Path(folder), robot, key)
    if path.exists():
        s, why = _load(path, key, robot, model, geoms)
        if s is not None:
            return s
        warnings.warn(f"sphere cache {path} is not used: {why}; rebuilding it", SphereCacheWarning, stacklevel=3)
    s = _fit_robot(robot, model, geoms, max_spheres)
    _save(path, key, s)
    return s


@dataclass(frozen=True)
class Overshoot:
    """How far a sphere model reaches outside the hulls, over the boundary of each geom's sphere union.

    Attributes:
        per_geom: geom id -> (mean m, max m, boundary area m^2).
        mean: area-weighted mean over all geoms, m.
        max: largest over all geoms, m.
    """

    per_geom: dict[int, tuple[float, float, float]]
    mean: float
    max: float


def overshoot(spheres: RobotSpheres, model: mujoco.MjModel, *, directions: int = 2000) -> Overshoot:
    """Distance outside each geom's hull of points on the boundary of that geom's sphere union.

    Points are ``directions`` evenly spread directions on each sphere, kept if no
    other sphere of the geom contains them, weighted by the sphere's area; the
    distance is the largest facet-plane distance (a lower bound of the Euclidean one).
    """
    u = _fibonacci_directions(directions)
    per = {}
    for g in np.unique(spheres.geom).tolist():
        hull = _hull(geom_hull_vertices(model, g), str(g))
        m = spheres.geom == g
        pts, w = _boundary_points(spheres.centers[m], spheres.radii[m], u)
        d = _overshoot(hull.equations, pts)
        area = 4 * np.pi * float(np.sum(w)) / len(u)
        per[g] = (float(np.sum(w * d) / np.sum(w)), float(d.max()), area)
    total = sum(a for _, _, a in per.values())
    return Overshoot(per, sum(m * a for m, _, a in per.values()) / total, max(x for _, x, _ in per.values()))


__all__ = ["Overshoot", "RobotSpheres", "SphereCacheWarning", "SphereFitError", "default_cache_dir", "geom_hull_vertices", "overshoot", "robot_spheres"]
