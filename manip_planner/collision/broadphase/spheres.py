"""Sphere models of a robot's collision geometry: :func:`robot_spheres`, cached on disk and in memory.

Every collision geom of every link gets spheres (in the link's body frame)
whose union contains the geom's convex hull, the shape MuJoCo collides; the
construction and why it contains the hull are in
:mod:`manip_planner.collision.broadphase.sphere_fit`. :func:`geom_hull_vertices` gives
the hull's body-frame vertices (primitives: a circumscribing polytope).

Results are cached on disk (``.npz`` written atomically, named by a sha256 of
the geometry and of the fitting parameters) and in memory per robot. A cache
file is checked before use (key, checksum, shapes, finite values, and every
geom vertex inside its spheres) and rebuilt with a :class:`SphereCacheWarning`
if any check fails.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from scipy.spatial import HalfspaceIntersection

from manip_planner.atomic import atomic_open
from manip_planner.collision.broadphase import sphere_fit as fit
from manip_planner.collision.broadphase.sphere_fit import SphereFitError
from manip_planner.errors import InvalidParameterError, OutputError, UnknownNameError
from manip_planner.rotations import quat_to_matrix

#: Bump when the fitting rule or the cache layout changes (part of the cache key).
ALGORITHM_VERSION = 1
_CACHE_FORMAT = "manip_planner.spheres"

if TYPE_CHECKING:
    from manip_planner.robot.loader import Robot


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
def _unit_sphere_polytope(n: int = 32) -> np.ndarray:
    """Vertices of a polytope that contains the unit ball: the intersection of ``n`` tangent halfspaces."""
    u = fit.fibonacci_directions(n)
    halfspaces = np.hstack([u, -np.ones((n, 1))])  # u·x - 1 <= 0: tangent planes of the unit sphere
    return HalfspaceIntersection(halfspaces, np.zeros(3)).intersections


def _geom_local_vertices(model, geom_id: int) -> np.ndarray:
    """Vertices, in the geom's own frame, of a polytope containing the geom's collision shape."""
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
    R = quat_to_matrix(model.geom_quat[geom_id])
    return local @ R.T + np.asarray(model.geom_pos[geom_id], dtype=float)


# ----------------------------------------------------------------------------- the robot's spheres
def _robot_geoms(robot, model) -> list[tuple[int, int]]:
    """``(geom id, link index)`` of every geom of the robot's links; each link must have one."""
    index: dict[str, list[int]] = {}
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
    out: list[tuple[int, int]] = []
    for li, link in enumerate(robot.links):
        if link not in index:
            raise SphereFitError(f"link {link!r} has no collision geom in the MuJoCo model; nothing to cover")
        out.extend((g, li) for g in index[link])
    return out


def _geometry_key(robot, model, geoms: list[tuple[int, int]], max_spheres: int) -> str:
    """sha256 of the geometry (types, sizes, poses, vertices), the links and every fitting parameter."""
    h = hashlib.sha256()
    params = (
        ALGORITHM_VERSION, fit.RADIUS_EPSILON, fit.TARGET_MEAN_OVERSHOOT, fit.MIN_RELATIVE_GAIN, fit.THICKEN,
        fit.VOLUME_SAMPLES, fit.REFINE_ROUNDS, fit.KMEANS_RESTARTS, fit.PATIENCE, fit.SEED, fit.SCORE_DIRECTIONS, max_spheres,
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
        hull = fit.convex_hull(vertices, link)
        try:
            c, r = fit.fit_hull(hull, max_spheres, np.random.default_rng([fit.SEED, g]))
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
    """Write atomically (:func:`manip_planner.atomic.atomic_open`); warn if impossible."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_open(path, "wb") as f:
            np.savez(
                f, format=np.array(_CACHE_FORMAT), key=np.array(key), checksum=np.array(_checksum(key, s)),
                links=np.array(s.links), centers=s.centers, radii=s.radii, link_index=s.link_index, geom=s.geom,
            )
    except (OSError, OutputError) as exc:
        warnings.warn(f"sphere cache {path.parent} is not writable ({exc}); continuing without caching", SphereCacheWarning, stacklevel=4)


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
    u = fit.fibonacci_directions(directions)
    per = {}
    for g in np.unique(spheres.geom).tolist():
        hull = fit.convex_hull(geom_hull_vertices(model, g), str(g))
        m = spheres.geom == g
        pts, w = fit.boundary_points(spheres.centers[m], spheres.radii[m], u)
        d = fit.outside_distance(hull.equations, pts)
        area = 4 * np.pi * float(np.sum(w)) / len(u)
        per[g] = (float(np.sum(w * d) / np.sum(w)), float(d.max()), area)
    total = sum(a for _, _, a in per.values())
    return Overshoot(per, sum(m * a for m, _, a in per.values()) / total, max(x for _, x, _ in per.values()))


__all__ = ["Overshoot", "RobotSpheres", "SphereCacheWarning", "SphereFitError", "default_cache_dir", "geom_hull_vertices", "overshoot", "robot_spheres"]
