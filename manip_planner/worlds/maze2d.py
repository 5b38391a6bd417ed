"""A point robot in a 2D map of circles and axis-aligned rectangles.

The degenerate case of the planner, and the setting of Zhu et al.'s 2D study.
All checks are vectorised over obstacles and over the states of a motion.
"""

from __future__ import annotations

import math

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from manip_planner.errors import InvalidParameterError, check_positive
from manip_planner.space import SpaceBase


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


def _as_shape(kind: type, value: object, what: str, fields: str):
    """``value`` as a ``kind`` (a :class:`Circle` or :class:`Rectangle`, or a tuple of its fields), or a typed error."""
    if isinstance(value, kind):
        return value
    try:
        items = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        raise InvalidParameterError(f"each {what} must be a {kind.__name__} or {fields}, got {value!r}") from None
    n = len(kind.__dataclass_fields__)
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


#: Up to this many obstacles, single checks run as scalar loops; above it they are vectorised over the obstacles.
SCALAR_MAX_OBSTACLES = 48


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
        configurations: dict[str, Sequence[float]] | None = None,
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
        self._circle_rows = tuple((c.x, c.y, c.radius**2) for c in self.circles)
        self._circle_radii = tuple((c.x, c.y, c.radius) for c in self.circles)
        # Few obstacles: plain float loops beat numpy's per-call overhead; many: vectorise over them.
        self._vectorised = len(self.circles) + len(self.rectangles) > SCALAR_MAX_OBSTACLES
        self._rect_rows = tuple((r.x_min, r.y_min, r.x_max, r.y_max) for r in self.rectangles)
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
        if self._vectorised:
            return not bool(self._collides(np.asarray(q, dtype=float).reshape(1, 2))[0])
        x, y = float(q[0]), float(q[1])
        if not (0.0 <= x <= self.width and 0.0 <= y <= self.height):
            return False
        for cx, cy, r2 in self._circle_rows:
            if (x - cx) ** 2 + (y - cy) ** 2 <= r2:
                return False
        for x0, y0, x1, y1 in self._rect_rows:
            if x0 <= x <= x1 and y0 <= y <= y1:
                return False
        return True

    def _segment_free(self, ax: float, ay: float, bx: float, by: float) -> bool:
        """Exact test of one segment against every obstacle (scalar fast path)."""
        w, h = self.width, self.height
        if not (0.0 <= ax <= w and 0.0 <= bx <= w and 0.0 <= ay <= h and 0.0 <= by <= h):
            return False  # the map is convex: in-bounds endpoints keep the segment in bounds
        dx, dy = bx - ax, by - ay
        dd = dx * dx + dy * dy
        for cx, cy, r2 in self._circle_rows:
            t = ((cx - ax) * dx + (cy - ay) * dy) / dd if dd > 0.0 else 0.0
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            ex, ey = ax + t * dx - cx, ay + t * dy - cy
            if ex * ex + ey * ey <= r2:
                return False
        for x0, y0, x1, y1 in self._rect_rows:
            t_in, t_out = 0.0, 1.0
            for a, d, lo, hi in ((ax, dx, x0, x1), (ay, dy, y0, y1)):
                if d == 0.0:
                    if a < lo or a > hi:
                        t_in, t_out = 1.0, 0.0
                        break
                    continue
                t1, t2 = (lo - a) / d, (hi - a) / d
                if t1 > t2:
                    t1, t2 = t2, t1
                t_in = t1 if t1 > t_in else t_in
                t_out = t2 if t2 < t_out else t_out
                if t_in > t_out:
                    break
            if t_in <= t_out:
                return False
        return True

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
        """Exact continuous check of the segment ``q0 -> q1``.

        The point robot's segment is tested analytically against every
        obstacle, so the answer holds at any resolution (``resolution`` is
        accepted for the interface and ignored). Counts one motion check and one state check.
        """
        self._motion_checks += 1
        self._state_checks += 1
        if self._vectorised:
            a = np.asarray(q0, dtype=float).reshape(1, 2)
            return not bool(self._segments_collide(a, np.asarray(q1, dtype=float).reshape(1, 2))[0])
        return self._segment_free(float(q0[0]), float(q0[1]), float(q1[0]), float(q1[1]))

    def motions_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        """Exact validity of many segments at once (batched)."""
        q0s = np.asarray(q0s, dtype=float).reshape(-1, 2)
        q1s = np.asarray(q1s, dtype=float).reshape(-1, 2)
        self._motion_checks += len(q0s)
        self._state_checks += len(q0s)
        return ~self._segments_collide(q0s, q1s)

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
        """Khatib repulsion ``sum (1/d - 1/R) / d^2 * n`` over obstacles with ``d < R``.

        ``d`` is the distance to the obstacle's boundary and ``n`` the unit
        direction from its nearest point to ``q``.
        """
        if self._vectorised:
            return self._repulsion_vectorised(np.asarray(q, dtype=float), influence_radius)
        return np.array(self._repulsion_xy(float(q[0]), float(q[1]), influence_radius))

    def _repulsion_vectorised(self, q: np.ndarray, influence_radius: float) -> np.ndarray:
        d, n = self.obstacle_distances(q)
        near = (d < influence_radius) & (np.linalg.norm(n, axis=1) > 0.5)
        if not near.any():
            return np.zeros(2)
        d = np.maximum(d[near], 1e-6)
        return ((1.0 / d - 1.0 / influence_radius) / d**2) @ n[near]

    def _repulsion_xy(self, x: float, y: float, influence_radius: float) -> tuple[float, float]:
        fx = fy = 0.0
        inv_r = 1.0 / influence_radius
        for cx, cy, radius in self._circle_radii:
            vx, vy = x - cx, y - cy
            n = math.hypot(vx, vy)
            d = n - radius
            if d < influence_radius and n > 1e-9:  # no direction at (or next to) the centre
                d = d if d > 1e-6 else 1e-6
                mag = (1.0 / d - inv_r) / (d * d * n)
                fx += mag * vx
                fy += mag * vy
        for x0, y0, x1, y1 in self._rect_rows:
            vx = x - (x0 if x < x0 else (x1 if x > x1 else x))
            vy = y - (y0 if y < y0 else (y1 if y > y1 else y))
            n = math.hypot(vx, vy)
            if n < influence_radius and n > 1e-9:  # on the boundary: no direction
                d = n if n > 1e-6 else 1e-6
                mag = (1.0 / d - inv_r) / (d * d * n)
                fx += mag * vx
                fy += mag * vy
        return fx, fy

    def apf_force(self, q, target, params, goal=None, goal_weight=1.0):
        """Same force as :meth:`SpaceBase.apf_force`, in scalar arithmetic (the maze's hot path)."""
        if self._vectorised:
            return SpaceBase.apf_force(self, q, target, params, goal, goal_weight)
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
        rx, ry = self._repulsion_xy(x, y, params.influence_radius)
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
    from manip_planner.data import Fields, read_toml, resolve
    from manip_planner.errors import ManipPlannerError, SceneFileError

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
