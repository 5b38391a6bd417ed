"""Obstacle primitives (box, cylinder, sphere, capsule, convex mesh): :class:`Obstacle`, its fields and
their limits, in m and rad (world frame unless a holder says otherwise). Scenes
(:mod:`manip_planner.scene.scene`), held objects (:mod:`manip_planner.scene.cell`) and MJCF scenes all use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull, QhullError

from manip_planner.errors import InvalidParameterError, as_vec3, as_vec4, finite_vector

#: Obstacle shapes and the size fields each one needs.
SHAPES: dict[str, tuple[str, ...]] = {
    "box": ("half_extents",),
    "cylinder": ("radius", "length"),
    "sphere": ("radius",),
    "capsule": ("radius", "length"),
    "mesh": ("vertices",),
}
#: Size fields of the shapes, in file order.
SIZE_FIELDS = ("half_extents", "radius", "length", "vertices")
#: Most vertices of one mesh obstacle (only its convex hull's vertices are kept).
MAX_MESH_VERTICES = 100_000
#: Most obstacles in one scene.
MAX_OBSTACLES = 10_000
#: Largest obstacle coordinate (|x|, |y|, |z| of ``pos``) and size (half extent, radius, length), m.
#: Far beyond any robot cell; larger values make MuJoCo's bounding volumes overflow.
MAX_EXTENT_M = 1000.0


@dataclass(frozen=True)
class Obstacle:
    """One primitive obstacle in the world frame.

    Attributes:
        type: ``"box"``, ``"cylinder"`` or ``"sphere"``.
        pos: centre, m.
        quat_wxyz: unit orientation quaternion (w, x, y, z).
        half_extents: box half sizes along its local axes, m (box only).
        radius: m (cylinder, sphere and capsule).
        length: full length along the local z axis, m (cylinder; a capsule's cylinder part).
        vertices: mesh only: the vertices of its convex hull in the obstacle's frame, m
            (given points are reduced to their hull's vertices; the hull must have volume).
        name: a label (need not be unique).
    """

    type: str
    pos: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    half_extents: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None
    name: str = ""
    vertices: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        if self.type not in SHAPES:
            raise InvalidParameterError(f"obstacle type must be one of {', '.join(SHAPES)}, got {self.type!r}")
        pos = finite_vector("pos", self.pos, 3)
        quat = np.asarray(finite_vector("quat_wxyz", self.quat_wxyz, 4))
        n = float(np.linalg.norm(quat))
        if n < 1e-9:
            raise InvalidParameterError(f"quat_wxyz must not be zero, got {self.quat_wxyz}")
        if max(abs(v) for v in pos) > MAX_EXTENT_M:
            raise InvalidParameterError(f"pos must lie within {MAX_EXTENT_M:g} m of the origin on every axis, got {list(pos)}")
        object.__setattr__(self, "pos", pos)
        object.__setattr__(self, "quat_wxyz", tuple(float(v) for v in quat / n))
        needed = SHAPES[self.type]
        for key in SIZE_FIELDS:
            value = getattr(self, key)
            if key not in needed:
                if value is not None:
                    raise InvalidParameterError(f"a {self.type} has no {key} (it needs {', '.join(needed)})")
                continue
            if value is None:
                raise InvalidParameterError(f"a {self.type} needs {key}")
            if key == "vertices":
                object.__setattr__(self, key, hull_vertices(value))
            elif key == "half_extents":
                he = finite_vector(key, value, 3)
                if min(he) <= 0 or max(he) > MAX_EXTENT_M:
                    raise InvalidParameterError(f"half_extents must all be in (0, {MAX_EXTENT_M:g}] m, got {list(he)}")
                object.__setattr__(self, key, he)
            else:
                v = _finite_scalar(key, value)
                if not 0 < v <= MAX_EXTENT_M:
                    raise InvalidParameterError(f"{key} must be in (0, {MAX_EXTENT_M:g}] m, got {value!r}")
                object.__setattr__(self, key, v)

    @classmethod
    def box(cls, pos: npt.ArrayLike, half_extents: npt.ArrayLike, quat_wxyz: npt.ArrayLike = (1.0, 0.0, 0.0, 0.0),
            name: str = "") -> "Obstacle":
        return cls("box", _vec3("pos", pos), _quat(quat_wxyz), half_extents=_vec3("half_extents", half_extents),
                   name=name)

    @classmethod
    def cylinder(cls, pos: npt.ArrayLike, radius: float, length: float,
                 quat_wxyz: npt.ArrayLike = (1.0, 0.0, 0.0, 0.0), name: str = "") -> "Obstacle":
        return cls("cylinder", _vec3("pos", pos), _quat(quat_wxyz), radius=radius, length=length, name=name)

    @classmethod
    def sphere(cls, pos: npt.ArrayLike, radius: float, name: str = "") -> "Obstacle":
        return cls("sphere", _vec3("pos", pos), radius=radius, name=name)

    @classmethod
    def capsule(cls, pos: npt.ArrayLike, radius: float, length: float,
                quat_wxyz: npt.ArrayLike = (1.0, 0.0, 0.0, 0.0), name: str = "") -> "Obstacle":
        return cls("capsule", _vec3("pos", pos), _quat(quat_wxyz), radius=radius, length=length, name=name)

    @classmethod
    def mesh(cls, pos: npt.ArrayLike, vertices: object, quat_wxyz: npt.ArrayLike = (1.0, 0.0, 0.0, 0.0),
             name: str = "") -> "Obstacle":
        return cls("mesh", _vec3("pos", pos), _quat(quat_wxyz), vertices=hull_vertices(vertices), name=name)

    def mujoco_size(self) -> list[float]:
        """MuJoCo's ``size`` triple for this shape (half sizes; a cylinder's or capsule's half length; none for a mesh)."""
        if self.type == "box":
            return list(shape_size(self.half_extents))
        if self.type in ("cylinder", "capsule"):
            return [shape_size(self.radius), 0.5 * shape_size(self.length), 0.0]
        if self.type == "mesh":
            return [0.0, 0.0, 0.0]
        return [shape_size(self.radius), 0.0, 0.0]

    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre ``(3,)`` and half sizes ``(3,)`` of a box in the obstacle's frame that contains the shape, m."""
        if self.type == "mesh":
            v = np.asarray(self.vertices, dtype=float)
            lo, hi = v.min(axis=0), v.max(axis=0)
            return 0.5 * (lo + hi), 0.5 * (hi - lo)
        if self.type == "box":
            return np.zeros(3), np.asarray(self.half_extents, dtype=float)
        radius = shape_size(self.radius)
        if self.type == "sphere":
            return np.zeros(3), np.full(3, radius)
        cap = radius if self.type == "capsule" else 0.0
        return np.zeros(3), np.array([radius, radius, 0.5 * shape_size(self.length) + cap])

    def to_dict(self) -> dict[str, object]:
        """The obstacle in the file format's fields."""
        out: dict[str, object] = {"name": self.name, "type": self.type, "pos": list(self.pos), "quat_wxyz": list(self.quat_wxyz)}
        for key in SHAPES[self.type]:
            v = getattr(self, key)
            if key == "vertices":
                out[key] = [list(p) for p in v]
            else:
                out[key] = list(v) if isinstance(v, tuple) else v
        return out


def hull_vertices(value: object) -> tuple[tuple[float, float, float], ...]:
    """The vertices of the convex hull of ``value`` (points ``(V, 3)``, m), or :class:`InvalidParameterError`."""
    try:
        pts = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"vertices must be a list of [x, y, z] points, got {_short_repr(value)}") from None
    if pts.ndim != 2 or pts.shape[1] != 3 or not 4 <= len(pts) <= MAX_MESH_VERTICES:
        raise InvalidParameterError(f"vertices must be 4 to {MAX_MESH_VERTICES} [x, y, z] points, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)) or np.abs(pts).max() > MAX_EXTENT_M:
        raise InvalidParameterError(f"vertices must be finite and within {MAX_EXTENT_M:g} m of the obstacle's origin")
    try:
        hull = ConvexHull(pts)
    except QhullError:
        raise InvalidParameterError("vertices are flat or degenerate: their convex hull has no volume") from None
    if hull.volume <= 1e-15:
        raise InvalidParameterError("vertices are flat or degenerate: their convex hull has no volume")
    return tuple((float(pts[i, 0]), float(pts[i, 1]), float(pts[i, 2])) for i in sorted(hull.vertices))


def _short_repr(value: object, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _vec3(name: str, value: npt.ArrayLike) -> tuple[float, float, float]:
    return as_vec3(finite_vector(name, value, 3))


def _quat(value: npt.ArrayLike) -> tuple[float, float, float, float]:
    return as_vec4(finite_vector("quat_wxyz", value, 4))


_T = TypeVar("_T")


def shape_size(value: _T | None) -> _T:
    """A size field (``radius``, ``half_extents`` ...) of a shape that has it (an :class:`Obstacle`'s
    ``__post_init__`` checks that its shape's fields are set)."""
    assert value is not None, "a size field the shape needs is unset"
    return value


def _finite_scalar(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InvalidParameterError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InvalidParameterError(f"{name} must be finite, got {value!r}")
    return v


