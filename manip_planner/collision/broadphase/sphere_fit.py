"""Fitting spheres to one convex hull so that their union contains it.

MuJoCo collides a mesh through the convex hull of its vertices, so each geom is
treated as the convex polytope ``H`` of its body-frame hull vertices
(:func:`manip_planner.collision.broadphase.spheres.geom_hull_vertices`; primitives get a circumscribing polytope). Its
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from manip_planner.errors import InvalidParameterError, ManipPlannerError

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
SCORE_DIRECTIONS = 128


class SphereFitError(ManipPlannerError, ValueError):
    """A link's collision geometry cannot be covered by spheres. The message names the link and why."""


def fibonacci_directions(n: int) -> np.ndarray:
    """``n`` unit vectors spread evenly over the sphere (deterministic)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    phi = np.pi * (1 + 5**0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@dataclass(frozen=True)
class Hull:
    """A convex hull: its vertices and its facet halfspaces."""

    points: np.ndarray  # (V, 3) hull vertices
    equations: np.ndarray  # (F, 4): n·x + d <= 0 inside, |n| = 1
    thickened: bool


def convex_hull(vertices: np.ndarray, link: str) -> Hull:
    """The convex hull of ``vertices``; thin or flat point sets are first thickened by :data:`THICKEN`."""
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
    return Hull(points=v[h.vertices], equations=h.equations, thickened=bool(thin))


def sample_volume(hull: Hull, n: int, rng: np.random.Generator) -> np.ndarray:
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


def kmeans(points: np.ndarray, k: int, rng: np.random.Generator, iterations: int = 25) -> np.ndarray:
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
        labels = power_labels(points, C)
        new = np.array([points[labels == i].mean(axis=0) if np.any(labels == i) else C[i] for i in range(k)])
        if np.allclose(new, C, atol=1e-9):
            break
        C = new
    return C


def slabs(points: np.ndarray, k: int) -> np.ndarray:
    """Centres of ``k`` equal-count slabs of ``points`` across their principal axis (good for elongated hulls)."""
    mean = points.mean(axis=0)
    axis = np.linalg.svd(points - mean, full_matrices=False)[2][0]
    order = np.argsort((points - mean) @ axis)
    return np.array([points[part].mean(axis=0) for part in np.array_split(order, k)])


def power_labels(points: np.ndarray, centres: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Index of each point's power cell: argmin ``|x - c_i|^2 - w_i`` (Voronoi for zero weights)."""
    d = np.sum(centres**2, axis=1)[None] - 2.0 * points @ centres.T  # |x|^2 is the same for every centre
    if weights is not None:
        d = d - weights[None]
    return np.argmin(d, axis=1)


def bisectors(centres: np.ndarray, weights: np.ndarray, i: int) -> np.ndarray:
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


def chebyshev_centre(halfspaces: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The centre and radius of the largest ball inside ``{x : n·x + d <= 0}`` (unit normals), or None."""
    A = np.hstack([halfspaces[:, :3], np.ones((len(halfspaces), 1))])
    res = linprog(c=[0, 0, 0, -1], A_ub=A, b_ub=-halfspaces[:, 3], bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if not res.success:
        return None
    return res.x[:3], float(res.x[3])


def power_cells(
    hull: Hull, centres: np.ndarray, weights: np.ndarray, samples: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Centres and weights kept (those whose power cell ∩ hull has an interior) and each kept cell's vertices.

    Centres whose cell ∩ hull has no interior are dropped and the cells recomputed
    (the remaining cells then cover the hull on their own).
    """
    C, W = centres, weights
    while True:
        labels = power_labels(samples, C, W)
        cells: list[np.ndarray] = []
        bad = -1
        for i in range(len(C)):
            bis = bisectors(C, W, i)
            inner = samples[labels == i]
            point = inner.mean(axis=0) if len(inner) else C[i]
            hs = np.vstack([hull.equations, bis])
            slack = -(hs[:, :3] @ point + hs[:, 3]).max()
            if not slack > 1e-7:
                found = chebyshev_centre(hs)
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


def cell_radii(centres: np.ndarray, cells: list[np.ndarray]) -> np.ndarray:
    return np.array([np.sqrt(np.max(np.sum((v - c) ** 2, axis=1))) for c, v in zip(centres, cells)]) + RADIUS_EPSILON


def minimax_step(centres: np.ndarray, cells: list[np.ndarray], steps: int = 24) -> np.ndarray:
    """Move each centre towards the centre of the smallest ball around its cell (Badoiu-Clarkson steps)."""
    width = max(len(v) for v in cells)
    V = np.stack([np.vstack([v, np.repeat(v[:1], width - len(v), axis=0)]) for v in cells])  # (k, W, 3)
    c = centres.copy()
    for t in range(steps):
        far = V[np.arange(len(c)), np.argmax(np.sum((V - c[:, None]) ** 2, axis=2), axis=1)]
        c = c + (far - c) / (t + 2)
    return c


def boundary_points(centres: np.ndarray, radii: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points on the spheres' surfaces that no other sphere contains, and their area weights."""
    pts = (centres[:, None, :] + radii[:, None, None] * directions[None]).reshape(-1, 3)
    w = np.repeat(radii**2, len(directions))
    owner = np.repeat(np.arange(len(radii)), len(directions))
    d = np.sqrt(np.sum((pts[:, None, :] - centres[None]) ** 2, axis=2))  # (P, k)
    d[np.arange(len(pts)), owner] = np.inf
    outside = np.all(d >= radii[None], axis=1)
    return pts[outside], w[outside]


def outside_distance(hull_equations: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance of each point outside the hull, by its facet planes (a lower bound on the Euclidean one), m."""
    return np.maximum(0.0, (pts @ hull_equations[:, :3].T + hull_equations[:, 3]).max(axis=1))


def mean_overshoot(hull: Hull, centres: np.ndarray, radii: np.ndarray, directions: np.ndarray) -> float:
    """Area-weighted mean distance (m) outside the hull of the union's boundary, sampled along ``directions``."""
    pts, w = boundary_points(centres, radii, directions)
    if len(pts) == 0:
        return 0.0
    return float(np.sum(w * outside_distance(hull.equations, pts)) / np.sum(w))


def refine(
    hull: Hull, centres: np.ndarray, weights: np.ndarray, samples: np.ndarray, directions: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Power-cell radii, then rounds of (weights = radii^2, centres -> cell minimax centres); the best by mean overshoot.

    Every round is a valid cover by the radius rule, whatever the centres and weights.
    Returns ``(mean overshoot m, centres (k, 3), radii (k,))``.
    """
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    for _ in range(REFINE_ROUNDS):
        centres, weights, cells = power_cells(hull, centres, weights, samples)
        radii = cell_radii(centres, cells)
        score = mean_overshoot(hull, centres, radii, directions)
        if best is None or score < best[0] - 1e-12:
            best = (score, centres, radii)
        moved = minimax_step(centres, cells)
        keep = cell_radii(moved, cells) < radii
        centres = np.where(keep[:, None], moved, centres)
        weights = np.where(keep, cell_radii(centres, cells), radii) ** 2
    assert best is not None, "REFINE_ROUNDS >= 1: the first round sets best"
    return best


def fit_hull(hull: Hull, max_spheres: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(k, 3)`` and radii ``(k,)`` of spheres whose union contains the hull (k <= max_spheres).

    The sphere count grows until the mean overshoot is at most
    :data:`TARGET_MEAN_OVERSHOOT`, or until :data:`PATIENCE` counts in a row
    fail to lower the best score by :data:`MIN_RELATIVE_GAIN`. Each count starts
    from slab centres along the principal axis and from k-means centres.
    """
    if max_spheres < 1:
        raise InvalidParameterError(f"max_spheres must be >= 1, got {max_spheres}")
    samples = sample_volume(hull, VOLUME_SAMPLES, rng)
    directions = fibonacci_directions(SCORE_DIRECTIONS)
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    misses = 0
    for k in range(1, max_spheres + 1):
        starts = [slabs(samples, k)] + [kmeans(samples, k, rng) for _ in range(KMEANS_RESTARTS if k > 1 else 0)]
        for start in starts:
            cand = refine(hull, start, np.zeros(k), samples, directions)
            if best is None or cand[0] < (1 - MIN_RELATIVE_GAIN) * best[0]:
                best, misses = cand, -1
            elif cand[0] < best[0] and len(cand[2]) <= len(best[2]):
                best = cand
        assert best is not None, "every sphere count has a start (the slab centres)"
        misses += 1
        if best[0] <= TARGET_MEAN_OVERSHOOT or misses >= PATIENCE:
            break
    assert best is not None, "max_spheres >= 1: the loop ran"
    return best[1], best[2]


__all__ = ["Hull", "SphereFitError", "boundary_points", "convex_hull", "fit_hull", "outside_distance", "power_cells"]
