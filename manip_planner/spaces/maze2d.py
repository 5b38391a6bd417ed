"""A point robot in a 2D map of circles and axis-aligned rectangles.

The degenerate case of the planner, and the setting of Zhu et al.'s 2D study.
Single checks (a state, an exact segment test, the APF repulsion) run in compiled kernels
(:mod:`manip_planner.spaces.maze_kernel`); batches of states are vectorised with numpy.
"""

from __future__ import annotations

import math
import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from manip_planner.data import Fields, read_toml, resolve
from manip_planner.errors import InvalidParameterError, ManipPlannerError, SceneFileError, check_positive
from manip_planner.spaces.base import SpaceBase
from manip_planner.spaces import maze_kernel


@dataclass(frozen=True)
class Circle:
    """A disc obstacle: centre ``(x, y)`` and radius, in map units."""

    x: float
    y: float
    radius: float

    def __post_init__(self) -> None:
        _check_finite("circle centre", (self.x, self.y))
        check_positive("circle radius", self.radius)


@dataclass(frozen=True)
class Rectangle:
    """An axis-aligned rectangle obstacle from ``(x_min, y_min)`` to ``(x_max, y_max)``, in map units."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def __post_init__(self) -> None:
        _check_finite("rectangle corners", (self.x_min, self.y_min, self.x_max, self.y_max))
        if not (self.x_max > self.x_min and self.y_max > self.y_min):
            raise InvalidParameterError(
                f"rectangle needs x_max > x_min and y_max > y_min, got "
                f"({self.x_min}, {self.y_min}) .. ({self.x_max}, {self.y_max})"
            )


_Shape = TypeVar("_Shape", Circle, Rectangle)


def _as_shape(kind: type[_Shape], value: object, what: str, fields: str) -> _Shape:
    """``value`` as a ``kind`` (a :class:`Circle` or :class:`Rectangle`, or a tuple of its fields), or a typed error."""
    if isinstance(value, kind):
        return value
    if not isinstance(value, Iterable):
        raise InvalidParameterError(f"each {what} must be a {kind.__name__} or {fields}, got {value!r}")
    items = tuple(value)
    n = len(dataclasses.fields(kind))
    if len(items) != n:
        raise InvalidParameterError(f"a {what} needs {n} numbers {fields}, got {value!r}")
    if not all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in items):
        raise InvalidParameterError(f"a {what}'s fields {fields} must be real numbers, got {value!r}")
    return kind(*(float(v) for v in items))


def _check_finite(what: str, values: Sequence[float]) -> None:
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(f"{what} must be finite, got {list(values)}")


class ExactSegmentValidator:
    """The maze's motion validator: the point robot's straight segment tested analytically against every
    obstacle (segment-circle and slab tests), so its verdict holds at any resolution.

    The object OMPL gets for ``validator=ours`` on the maze; it counts in the maze's totals.
    """

    def __init__(self, maze: "Maze2D") -> None:
        self.maze = maze

    @property
    def motion_checks(self) -> int:
        return self.maze._motion_checks

    def is_valid(self, q0: np.ndarray, q1: np.ndarray) -> bool:
        return self.maze.is_motion_valid(q0, q1)

    def are_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        return self.maze.motions_valid(q0s, q1s)


class Maze2D(SpaceBase):
    """Planning space of a point robot in a ``width x height`` map.

    Args:
        width, height: map size in map units; states lie in ``[0, width] x [0, height]``.
        circles, rectangles: obstacles (any number, including none).
        resolution: motion-check step, map units.
        step_size: default planner step, map units.
        configurations: named states, e.g. ``{"start": (2, 2)}``.
    """

    name = "maze2d"

    def __init__(
        self,
        width: float = 50.0,
        height: float = 30.0,
        circles: Sequence[Circle] = (),
        rectangles: Sequence[Rectangle] = (),
        resolution: float = 0.1,
        step_size: float = 1.0,
        configurations: Mapping[str, Sequence[float]] | None = None,
    ) -> None:
        check_positive("width", width)
        check_positive("height", height)
        super().__init__(np.zeros(2), np.array([width, height], dtype=float), resolution, step_size)
        self.width, self.height = float(width), float(height)
        self.circles = tuple(_as_shape(Circle, c, "circle", "(x, y, radius)") for c in circles)
        self.rectangles = tuple(_as_shape(Rectangle, r, "rectangle", "(x_min, y_min, x_max, y_max)") for r in rectangles)
        self._centres = np.array([[c.x, c.y] for c in self.circles], dtype=float).reshape(-1, 2)
        self._radii = np.array([c.radius for c in self.circles], dtype=float)
        self._rmin = np.array([[r.x_min, r.y_min] for r in self.rectangles], dtype=float).reshape(-1, 2)
        self._rmax = np.array([[r.x_max, r.y_max] for r in self.rectangles], dtype=float).reshape(-1, 2)
        # the compiled kernels' obstacle tables
        self._circle_table = np.array([[c.x, c.y, c.radius] for c in self.circles], dtype=float).reshape(-1, 3)
        self._rect_table = np.array([[r.x_min, r.y_min, r.x_max, r.y_max] for r in self.rectangles],
                                    dtype=float).reshape(-1, 4)
        maze_kernel.warm_up()
        self.configurations = {k: self.validate_state(v, f"configuration {k!r}") for k, v in (configurations or {}).items()}
        self.motion_validator = ExactSegmentValidator(self)

    def coordinate_name(self, i: int) -> str:
        return "xy"[i]

    # -------------------------------------------------------------- validity
    def _collides(self, pts: np.ndarray) -> np.ndarray:
        """Boolean ``(M,)``: which of the ``(M, 2)`` points are inside an obstacle or off the map."""
        out = np.any((pts < self.lower) | (pts > self.upper), axis=1)
        if len(self._radii):
            d2 = ((pts[:, None, :] - self._centres[None, :, :]) ** 2).sum(axis=2)
            out |= np.any(d2 <= self._radii**2, axis=1)
        if len(self._rmin):
            inside = np.all((pts[:, None, :] >= self._rmin) & (pts[:, None, :] <= self._rmax), axis=2)
            out |= np.any(inside, axis=1)
        return out

    def _is_valid(self, q: np.ndarray) -> bool:
        return bool(maze_kernel.point_free(float(q[0]), float(q[1]), self.width, self.height, self._circle_table,
                                           self._rect_table))

    def _are_valid(self, qs: np.ndarray) -> bool:
        self._state_checks += len(qs)
        return not bool(self._collides(qs).any()) if len(qs) else True

    def _segments_collide(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Boolean ``(M,)``: which segments ``a[i] -> b[i]`` touch an obstacle (exact, continuous).

        Endpoints must be on the map; the map is convex, so the segment is too.
        """
        d = b - a
        hit = self._collides(a) | self._collides(b)
        if len(self._radii):
            dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
            t = np.clip(np.einsum("mkj,mj->mk", self._centres[None, :, :] - a[:, None, :], d) / dd[:, None], 0.0, 1.0)
            closest = a[:, None, :] + t[:, :, None] * d[:, None, :]
            d2 = ((closest - self._centres[None, :, :]) ** 2).sum(axis=2)
            hit |= np.any(d2 <= self._radii**2, axis=1)
        if len(self._rmin):
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                inv = 1.0 / d[:, None, :]
                t1 = (self._rmin[None] - a[:, None, :]) * inv
                t2 = (self._rmax[None] - a[:, None, :]) * inv
            parallel = d[:, None, :] == 0.0
            inside = (a[:, None, :] >= self._rmin[None]) & (a[:, None, :] <= self._rmax[None])
            lo = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
            hi = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
            t_in = lo.max(axis=2)
            t_out = hi.min(axis=2)
            hit |= np.any((t_in <= t_out) & (t_out >= 0.0) & (t_in <= 1.0), axis=1)
        return hit

    def is_motion_valid(self, q0: np.ndarray, q1: np.ndarray, resolution: float | None = None) -> bool:
        """Exact continuous check of the segment ``q0 -> q1`` (compiled).

        The point robot's segment is tested analytically against every
        obstacle, so the answer holds at any resolution (``resolution`` is
        accepted for the interface and ignored). Counts one motion check and one state check.
        """
        self._motion_checks += 1
        self._state_checks += 1
        return bool(maze_kernel.segment_free(float(q0[0]), float(q0[1]), float(q1[0]), float(q1[1]), self.width,
                                             self.height, self._circle_table, self._rect_table))

    def motions_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        """Exact validity of many segments at once (one compiled call)."""
        q0s = np.ascontiguousarray(q0s, dtype=float).reshape(-1, 2)
        q1s = np.ascontiguousarray(q1s, dtype=float).reshape(-1, 2)
        self._motion_checks += len(q0s)
        self._state_checks += len(q0s)
        out = np.empty(len(q0s), dtype=np.bool_)
        maze_kernel.segments_free(q0s, q1s, self.width, self.height, self._circle_table, self._rect_table, out)
        return out

    def are_valid(self, qs: np.ndarray) -> np.ndarray:
        """Per-state validity of ``(M, 2)`` states (not counted; for plots and tests)."""
        return ~self._collides(np.asarray(qs, dtype=float).reshape(-1, 2))

    # ------------------------------------------------------------------- APF
    def attraction(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        dx, dy = float(target[0] - q[0]), float(target[1] - q[1])
        n = math.hypot(dx, dy)
        return np.array([dx / n, dy / n]) if n > 0 else np.zeros(2)

    def distance(self, q0: np.ndarray, q1: np.ndarray) -> float:
        return math.hypot(float(q1[0] - q0[0]), float(q1[1] - q0[1]))

    def obstacle_distances(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance from ``q`` to every obstacle's boundary (0 inside) and the unit direction away from it."""
        dists, dirs = [], []
        if len(self._radii):
            v = q - self._centres
            n = np.linalg.norm(v, axis=1)
            dists.append(np.maximum(n - self._radii, 0.0))
            dirs.append(v / np.maximum(n, 1e-12)[:, None])
        if len(self._rmin):
            nearest = np.clip(q, self._rmin, self._rmax)
            v = q - nearest
            n = np.linalg.norm(v, axis=1)
            dists.append(n)
            dirs.append(v / np.maximum(n, 1e-12)[:, None])
        if not dists:
            return np.zeros(0), np.zeros((0, 2))
        return np.concatenate(dists), np.concatenate(dirs)

    def repulsion(self, q: np.ndarray, influence_radius: float) -> np.ndarray:
        """Khatib repulsion ``sum (1/d - 1/R) / d^2 * n`` over obstacles with ``d < R`` (compiled).

        ``d`` is the distance to the obstacle's boundary and ``n`` the unit
        direction from its nearest point to ``q``.
        """
        return np.array(maze_kernel.repulsion(float(q[0]), float(q[1]), float(influence_radius), self._circle_table,
                                              self._rect_table))

    def apf_force(self, q, target, params, goal=None, goal_weight=1.0):
        """Same force as :meth:`SpaceBase.apf_force`, in scalar arithmetic around the compiled repulsion."""
        x, y = float(q[0]), float(q[1])
        c = params.attraction_gain
        fx = fy = 0.0
        for t, w in ((target, 1.0), (goal, goal_weight)):
            if t is None:
                continue
            dx, dy = float(t[0]) - x, float(t[1]) - y
            n = math.hypot(dx, dy)
            if n > 0.0:
                fx += c * w * dx / n
                fy += c * w * dy / n
        rx, ry = maze_kernel.repulsion(x, y, float(params.influence_radius), self._circle_table, self._rect_table)
        rn = math.hypot(rx, ry)
        if rn > 0.0:
            fx += params.repulsion_gain * rx / rn
            fy += params.repulsion_gain * ry / rn
        return np.array([fx, fy])

    def clearance(self, q: np.ndarray) -> float:
        """Distance from ``q`` to the nearest obstacle (map units; 0 in collision)."""
        d, _ = self.obstacle_distances(np.asarray(q, dtype=float))
        return float(d.min()) if len(d) else float("inf")


def load_maze(name_or_path: str = "maze_2d") -> Maze2D:
    """Load a maze scene file by name (from ``scenes/``) or path. See ``scenes/maze_2d.toml`` for the format.

    Raises:
        UnknownNameError: no scene of that name (the message lists the valid names).
        SceneFileError: a malformed file; the message names the file and the field.
    """
    path = resolve("scenes", name_or_path)
    top = Fields(read_toml(path), path).only("kind", "map", "circles", "rectangles", "configurations")
    kind = top.text("kind", "maze2d")
    if kind != "maze2d":
        raise top.error("kind", f"is {kind!r}; a maze file has kind = 'maze2d'")
    m = top.sub("map").only("width", "height", "resolution", "step_size")
    circles, rects = [], []
    for c in top.tables("circles"):
        c.only("center", "radius")
        try:
            x, y = c.vector("center", 2)
            circles.append(Circle(x, y, c.number("radius", positive=True)))
        except InvalidParameterError as exc:
            raise c.error("", str(exc)) from None
    for r in top.tables("rectangles"):
        r.only("min", "max")
        lo, hi = r.vector("min", 2), r.vector("max", 2)
        try:
            rects.append(Rectangle(lo[0], lo[1], hi[0], hi[1]))
        except InvalidParameterError as exc:
            raise r.error("max", str(exc)) from None
    confs = top.sub("configurations")
    named = {k: confs.vector(k, 2) for k in confs.table}
    try:
        return Maze2D(
            width=m.number("width", positive=True),
            height=m.number("height", positive=True),
            circles=circles,
            rectangles=rects,
            resolution=m.number("resolution", 0.1, positive=True),
            step_size=m.number("step_size", 1.0, positive=True),
            configurations=named,
        )
    except ManipPlannerError as exc:
        if isinstance(exc, SceneFileError):
            raise
        raise SceneFileError(path, "configurations", str(exc)) from None
