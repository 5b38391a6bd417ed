"""The dense oracle: a proven lower bound of every pair's distance along a whole path, independent of the planner.

Distances are coal's (GJK on the convex hulls of the URDF's collision meshes, the shapes MuJoCo collides, and on
the scene's primitives; an MJCF scene's planes as coal half-spaces read from the file itself), placed by
Pinocchio. Between two states ``s0 < s1`` of a straight segment, a pair's distance is at least
``(d0 + d1 - V (s1 - s0)) / 2``, where ``V`` bounds how fast the pair's points close in (m per rad of motion):
for each geometry, ``sum_k |u_k| R_k`` over the joints ``k`` that carry it, ``R_k`` a bound of its points'
distance from joint ``k``'s origin over every configuration (joint offsets along the chain, a prismatic joint's
travel, the farthest vertex), computed here from the geometry itself. An interval whose bound is below the
threshold is halved until it is proven or shorter than ``min_step`` rad; a sampled state below the threshold is a
violation. So ``ok`` means every state of the path keeps the threshold (less :data:`ORACLE_TOL`), not just the
sampled ones.

Pairs and thresholds: moving links and held objects against obstacles keep the padding (allowed contacts aside,
with their ``near`` scopes); the robot's checked self pairs, held objects against the links they may not touch and
two held objects on links that move apart keep a positive distance. Units: m, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal  # type: ignore[import-untyped]
import numpy as np
import pinocchio as pin

from manip_planner.errors import InvalidParameterError

#: coal and MuJoCo compute distances of the same convex shapes; they agree to well under this (m).
ORACLE_TOL = 2e-6
#: Intervals shorter than this (rad) are not split further; an unproven one is reported as undecided.
MIN_STEP = 1e-7
#: Pairs whose bounding spheres are farther apart than this (m) take that sphere distance (a lower bound) instead
#: of coal's exact one.
FAR_M = 0.05


@dataclass(frozen=True)
class DenseReport:
    """What the dense oracle found along a path.

    Attributes:
        ok: every state keeps its pair's threshold (less :data:`ORACLE_TOL`), proven between samples.
        lower_bound: a proven lower bound of the smallest obstacle distance less nothing (m) over the checked
            part: the path's true obstacle clearance is at least this (``inf`` with no obstacle pair).
        violation: ``""`` or where and which pair failed (a sampled state below its threshold, or an interval
            that could not be proven down to ``MIN_STEP``).
        states: distance evaluations (states placed).
    """

    ok: bool
    lower_bound: float
    violation: str
    states: int


def _hull(points: np.ndarray):
    v = coal.StdVec_Vec3s()
    v.extend([np.asarray(p, dtype=float) for p in points])
    return coal.Convex.convexHull(v, False, "")


def _radius(shape) -> float:
    """Farthest point of a coal shape from its frame's origin, m."""
    if isinstance(shape, coal.Box):
        return float(np.linalg.norm(shape.halfSide))
    if isinstance(shape, coal.Sphere):
        return float(shape.radius)
    if isinstance(shape, coal.Cylinder):
        return math.hypot(shape.radius, shape.halfLength)
    if isinstance(shape, coal.Capsule):
        return float(shape.radius + shape.halfLength)
    pts = np.asarray(shape.points(), dtype=float).reshape(-1, 3)
    return float(np.linalg.norm(pts, axis=1).max())


def _primitive(ob):
    """A coal shape of an obstacle or held primitive, in its own frame."""
    if ob.type == "box":
        return coal.Box(*(2.0 * np.asarray(ob.half_extents, dtype=float)))
    if ob.type == "cylinder":
        return coal.Cylinder(ob.radius, ob.length)
    if ob.type == "sphere":
        return coal.Sphere(ob.radius)
    if ob.type == "capsule":
        return coal.Capsule(ob.radius, ob.length)
    if ob.type == "mesh":
        return _hull(np.asarray(ob.vertices, dtype=float))
    raise InvalidParameterError(f"the dense oracle has no shape for a {ob.type}")


def _rotation(quat_wxyz) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def _mjcf_planes(scene) -> dict[str, tuple[np.ndarray, float]]:
    """Planes of the MJCF file a scene was read from, by geom name: ``(unit normal, offset)``, ``n . x <= offset``
    behind the plane (MuJoCo's half-space), read by MuJoCo from the file itself."""
    source = getattr(scene, "source", None)
    if source is None or not str(source).endswith(".xml") or not Path(source).is_file():
        return {}
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(source))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    out = {}
    for g in range(model.ngeom):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            n = data.geom_xmat[g].reshape(3, 3)[:, 2].copy()
            out[name] = (n, float(n @ data.geom_xpos[g]))
    return out


class DenseOracle:
    """The dense oracle of one arm space (see the module's docstring): its robot (a URDF robot), scene, held
    objects, allowed contacts and padding.

    Args:
        space: an :class:`~manip_planner.spaces.arm.ArmSpace` (or anything with ``robot``, ``scene``, ``padding``).
        padding: the threshold of obstacle pairs, m (default: the space's padding).
    """

    def __init__(self, space, padding: float | None = None) -> None:
        robot, scene = space.robot, space.scene
        if not getattr(robot, "urdf_xml", None):
            raise InvalidParameterError("the dense oracle needs a URDF robot")
        self.robot, self.scene = robot, scene
        self.padding = float(space.padding if padding is None else padding)
        model = robot.model
        self.model, self.data = model, model.createData()
        for j in range(1, model.njoints):
            if model.joints[j].nq != 1:
                raise InvalidParameterError("the dense oracle handles one-variable joints only")
        gm = pin.buildGeomFromUrdfString(model, robot.urdf_xml, pin.COLLISION)
        # geometries: (shape, joint id, placement in the joint's frame, slot name)
        self.shapes: list[Any] = []
        self.joint: list[int] = []
        self.local: list[pin.SE3] = []
        self.slot: list[str] = []
        for g in gm.geometryObjects:
            shape = g.geometry
            if isinstance(shape, coal.BVHModelBase):
                shape.buildConvexRepresentation(False)
                shape = shape.convex
            link = model.frames[g.parentFrame].name
            self._add(shape, int(g.parentJoint), g.placement, link)
        n_robot = len(self.shapes)
        held = tuple(getattr(scene, "held", ()))
        for h in held:
            f = model.frames[model.getFrameId(h.link, pin.BODY)]
            M = f.placement * pin.SE3(_rotation(h.shape.quat_wxyz), np.asarray(h.shape.pos, dtype=float))
            self._add(_primitive(h.shape), int(f.parentJoint), M, h.name)
        static = set(robot.static_links)
        self._radii = self._chain_radii()
        # obstacles
        planes = _mjcf_planes(scene)
        self.obstacles = []
        for ob in scene.obstacles:
            if ob.name in planes:
                n, off = planes[ob.name]
                self.obstacles.append((coal.Halfspace(n, off), coal.Transform3s()))
            else:
                self.obstacles.append((_primitive(ob), coal.Transform3s(_rotation(ob.quat_wxyz),
                                                                        np.asarray(ob.pos, dtype=float))))
        # allowed contacts: slot name -> list of (obstacle index, centre or None, within)
        from manip_planner.collision.contacts import GROUPS, default_touch, link_group, welded_links

        named = {**{k: np.asarray(v, dtype=float) for k, v in robot.configurations.items()},
                 **{k: np.asarray(v, dtype=float) for k, v in scene.named_configurations(robot.name).items()}}
        self.allowed: dict[tuple[int, int], list[tuple[np.ndarray | None, float]]] = {}
        for a in getattr(scene, "allowed", ()):
            names = link_group(robot, a.link) if a.link in GROUPS else (a.link,)
            centre = None if a.near is None else named[a.near]
            for i, slot in enumerate(self.slot):
                if slot in names:
                    for o, ob in enumerate(scene.obstacles):
                        if ob.name == a.obstacle:
                            self.allowed.setdefault((i, o), []).append((centre, float(a.within or 0.0)))
        # pairs: (geometry a, geometry b or obstacle, kind 0 obstacle / 1 self, threshold)
        pairs = []
        for i in range(len(self.shapes)):
            if i < n_robot and self.slot[i] in static:
                continue
            for o in range(len(self.obstacles)):
                pairs.append((i, o, 0, self.padding))
        checked = set(robot.self_pairs) | {(b, a) for a, b in robot.self_pairs}
        for i in range(n_robot):
            for k in range(i + 1, n_robot):
                if (self.slot[i], self.slot[k]) in checked:
                    pairs.append((i, k, 1, 0.0))
        for h, obj in enumerate(held):
            i = n_robot + h
            touch = default_touch(robot, obj.link) if obj.touch is None else obj.touch
            welded = welded_links(robot, obj.link)
            for k in range(n_robot):
                if self.slot[k] not in touch and self.slot[k] not in welded:
                    pairs.append((i, k, 1, 0.0))
            for h2 in range(h + 1, len(held)):
                if robot.link_joint[held[h2].link] != robot.link_joint[obj.link]:
                    pairs.append((i, n_robot + h2, 1, 0.0))
        self.pairs = pairs
        self._shape_radii = [_radius(sh) for sh in self.shapes]
        self._obstacle_radii = [math.inf if isinstance(sh, coal.Halfspace) else _radius(sh) for sh, _ in self.obstacles]
        G = len(self.shapes)
        # bounding spheres: geometries first, then obstacles (a half-space has none: its radius is inf)
        self._radii_all = np.array(self._shape_radii + self._obstacle_radii)
        self._obstacle_centres = np.array([tf.getTranslation() for _, tf in self.obstacles]).reshape(-1, 3)
        self._joints = np.array(self.joint, dtype=np.int64)
        self._local_t = np.array([M.translation for M in self.local]).reshape(-1, 3)
        self._local_R = [M.rotation.copy() for M in self.local]
        self._pa = np.array([a for a, _, _, _ in pairs], dtype=np.int64)
        self._pb = np.array([b + (G if kind == 0 else 0) for _, b, kind, _ in pairs], dtype=np.int64)
        self._req = coal.DistanceRequest()
        self.states = 0
        #: after a failed segment: (arc length proven up to, arc length of the state found below its threshold or
        #: nan when the failure was an unproven interval), rad from the segment's start
        self.failure: tuple[float, float] = (math.nan, math.nan)

    def _add(self, shape, joint: int, placement: pin.SE3, slot: str) -> None:
        self.shapes.append(shape)
        self.joint.append(joint)
        self.local.append(placement)
        self.slot.append(slot)

    def _chain_radii(self) -> np.ndarray:
        """``(G, nq)``: per geometry and joint variable, a bound of the distance of the geometry's points from the
        joint's origin over every configuration (0 where the joint does not carry it; 1 for a prismatic joint,
        whose motion moves every point 1 m per m)."""
        model = self.model
        travel = np.maximum(np.abs(model.lowerPositionLimit), np.abs(model.upperPositionLimit))
        out = np.zeros((len(self.shapes), model.nq))
        for g, shape in enumerate(self.shapes):
            acc = float(np.linalg.norm(self.local[g].translation)) + _radius(shape)
            j = self.joint[g]
            while j > 0:
                idx = model.joints[j].idx_q
                prismatic = model.joints[j].shortname().startswith("JointModelP")
                out[g, idx] = 1.0 if prismatic else max(out[g, idx], acc)
                acc += float(np.linalg.norm(model.jointPlacements[j].translation))
                if prismatic:
                    acc += float(travel[idx])
                j = model.parents[j]
        return out

    # ------------------------------------------------------------------ distances
    def _place(self, q: np.ndarray) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
        """The joint frames at ``q``, the centres of every bounding sphere (geometries, then obstacles), and room for
        the geometries' coal placements (made when first asked for, :meth:`_tf`)."""
        self.states += 1
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        oMi = self.data.oMi
        R = np.array([oMi[j].rotation for j in range(self.model.njoints)])
        p = np.array([oMi[j].translation for j in range(self.model.njoints)])
        js = self._joints
        centres = np.einsum("gij,gj->gi", R[js], self._local_t) + p[js]
        return [None] * len(self.shapes), np.concatenate([centres, self._obstacle_centres]), R, p

    def _tf(self, placed: tuple, g: int):
        """coal placement of geometry ``g`` in the state ``placed``."""
        tfs, centres, R, _ = placed
        if tfs[g] is None:
            j = self._joints[g]
            tfs[g] = coal.Transform3s(R[j] @ self._local_R[g], centres[g])
        return tfs[g]

    def _distances(self, placed: tuple[list, np.ndarray], which: list[int]) -> list[float]:
        """Lower bounds of the distances of pairs ``which`` (m): exact (coal) where their bounding spheres come within
        :data:`FAR_M`, the bounding spheres' distance beyond."""
        centres = placed[1]
        idx = np.asarray(which, dtype=np.int64)
        a, b = self._pa[idx], self._pb[idx]
        with np.errstate(invalid="ignore"):
            sphere = np.linalg.norm(centres[a] - centres[b], axis=1) - self._radii_all[a] - self._radii_all[b]
        out = sphere.tolist()
        for i in np.flatnonzero(~(sphere > FAR_M)).tolist():
            out[i] = self._distance(placed, self.pairs[which[i]])
        return out

    def _distance(self, placed: tuple, pair: tuple) -> float:
        """coal's distance of one pair, m (negative: penetration)."""
        a, b, kind, _ = pair
        shape, tf = self.obstacles[b] if kind == 0 else (self.shapes[b], self._tf(placed, b))
        return float(coal.distance(self.shapes[a], self._tf(placed, a), shape, tf, self._req, coal.DistanceResult()))

    def _allowed(self, pair: tuple, q: np.ndarray) -> bool:
        """Whether an obstacle pair's contact is allowed at ``q``."""
        rules = self.allowed.get((pair[0], pair[1])) if pair[2] == 0 else None
        if not rules:
            return False
        return any(c is None or float(np.linalg.norm(q - c)) <= w for c, w in rules)

    def distance(self, q: np.ndarray) -> float:
        """Smallest obstacle-pair distance at ``q`` (allowed pairs aside), m (``inf`` with none)."""
        placed = self._place(q)
        return min((self._distance(placed, p) for p in self.pairs if p[2] == 0 and not self._allowed(p, q)),
                   default=math.inf)

    # ------------------------------------------------------------------ paths
    def check(self, path: np.ndarray, padding: float | None = None, *, skip_segments: tuple[int, ...] = (),
              min_step: float = MIN_STEP, tight: float | None = None,
              segment_padding: dict[int, float] | None = None) -> DenseReport:
        """Prove every state of ``path`` (its straight segments) keeps the thresholds; ``padding`` (m) overrides
        the obstacle threshold. ``skip_segments`` are checked at zero obstacle padding only, and the segments of
        ``segment_padding`` at their own padding (departures, see :func:`departure_paddings`). With
        ``tight`` (m), obstacle intervals are also split until their bound is within ``tight`` of the smallest
        sampled distance, so that ``lower_bound`` is that close to the path's true minimum."""
        path = np.asarray(path, dtype=float)
        pad = self.padding if padding is None else float(padding)
        lower = math.inf
        for i in range(len(path) - 1):
            seg_pad = 0.0 if i in skip_segments else pad
            if segment_padding and i in segment_padding:
                seg_pad = float(segment_padding[i])
            ok, lb, where = self._segment(path[i], path[i + 1], seg_pad, min_step, tight)
            lower = min(lower, lb)
            if not ok:
                return DenseReport(False, lower, f"segment {i}: {where}", self.states)
        if len(path) == 1:
            d = self.distance(path[0])
            return DenseReport(d >= pad - ORACLE_TOL, d, "" if d >= pad - ORACLE_TOL else "waypoint 0", self.states)
        return DenseReport(True, lower, "", self.states)

    def _segment(self, q0: np.ndarray, q1: np.ndarray, pad: float, min_step: float,
                 tight: float | None = None) -> tuple[bool, float, str]:
        """``(ok, obstacle lower bound, violation)`` of one straight segment."""
        dq = q1 - q0
        length = float(np.linalg.norm(dq))
        u = np.abs(dq) / length if length > 0 else np.zeros_like(dq)
        V = self._radii @ u  # per geometry: m per rad along this segment
        speed = [V[a] + (V[b] if kind == 1 else 0.0) for a, b, kind, _ in self.pairs]
        thresholds = [(pad if kind == 0 else 0.0) - ORACLE_TOL for _, _, kind, _ in self.pairs]
        scoped = [bool(self.allowed.get((a, b))) and kind == 0 for a, b, kind, _ in self.pairs]
        cache: dict[float, tuple[np.ndarray, tuple, dict[int, float]]] = {}

        def state(s: float) -> np.ndarray:
            return q1 if s == length else (q0 + (s / length) * dq if length > 0 else q0)

        def at(s: float, which: list[int]) -> dict[int, float]:
            entry = cache.get(s)
            if entry is None:
                q = state(s)
                entry = cache[s] = (q, self._place(q), {})
            q, placed, known = entry
            missing = [k for k in which if k not in known]
            if missing:
                known.update(zip(missing, self._distances(placed, missing), strict=True))
            return known

        def bad(k: int, s: float, d: float) -> bool:
            return d < thresholds[k] and not (scoped[k] and self._allowed(self.pairs[k], state(s)))

        def describe(k: int, s: float, d: float) -> str:
            return f"{self._label(k)} at {d:.6g} m at {s:.9g} rad (threshold {thresholds[k] + ORACLE_TOL:g})"

        everything = list(range(len(self.pairs)))
        lower = math.inf
        sampled = math.inf  # the smallest sampled obstacle distance (allowed pairs aside)
        for s in (0.0, length):
            ds = at(s, everything)
            for k in everything:
                if bad(k, s, ds[k]):
                    self.failure = (0.0, s)
                    return False, min(lower, ds[k]), describe(k, s, ds[k])
                if self.pairs[k][2] == 0 and not (scoped[k] and self._allowed(self.pairs[k], state(s))):
                    sampled = min(sampled, ds[k])
        stack = [(0.0, length, everything)]
        while stack:
            a, b, which = stack.pop()
            da, db = at(a, which), at(b, which)
            rest = []
            for k in which:
                if scoped[k] and self._scope_covers(k, state(a), state(b)):
                    continue  # allowed on all of [a, b]
                lb = 0.5 * (da[k] + db[k] - speed[k] * (b - a))
                if lb < thresholds[k]:
                    rest.append(k)
                elif self.pairs[k][2] == 0:
                    if tight is not None and lb < sampled - tight and b - a >= min_step:
                        rest.append(k)  # proven, but split on for a tighter bound
                    else:
                        lower = min(lower, lb)
            if not rest:
                continue
            if b - a < min_step:
                self.failure = (a, math.nan)
                return False, lower, f"{self._label(rest[0])} unproven on [{a:.9g}, {b:.9g}] rad"
            m = 0.5 * (a + b)
            dm = at(m, rest)
            for k in rest:
                if bad(k, m, dm[k]):
                    self.failure = (a, m)
                    return False, min(lower, dm[k]), describe(k, m, dm[k])
                if self.pairs[k][2] == 0 and not (scoped[k] and self._allowed(self.pairs[k], state(m))):
                    sampled = min(sampled, dm[k])
            stack.append((m, b, rest))
            stack.append((a, m, rest))  # the earlier half first: a failure leaves everything before it proven
        return True, lower, ""

    def first_contact(self, q0: np.ndarray, q1: np.ndarray, tol: float = 1e-6,
                      padding: float = 0.0) -> tuple[float, float]:
        """Where the first state below ``padding`` (m, less :data:`ORACLE_TOL`) lies on ``q0 -> q1``, bracketed:
        ``(lo, hi)`` rad from ``q0`` with every state before ``lo`` proven to keep it and the state at ``hi``
        found below it, ``hi - lo <= tol`` (or, at a graze the bisection cannot settle, ``hi = lo + MIN_STEP``: some
        state before it comes within ``V * MIN_STEP`` m of the threshold); ``(length, inf)`` when the whole segment
        is proven."""
        q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
        d = q1 - q0
        length = float(np.linalg.norm(d))
        u = d / length
        lo, hi = 0.0, math.nan
        end = length
        while True:
            ok, _, _ = self._segment(q0 + lo * u, q0 + end * u, padding, MIN_STEP)
            if ok:
                if math.isnan(hi):
                    return length, math.inf
                lo = end
            else:
                proven, bad = self.failure
                if math.isnan(bad):  # a graze: within MIN_STEP of it some state is within V * MIN_STEP m of it
                    return lo + proven, lo + proven + MIN_STEP
                lo, hi = lo + proven, lo + bad
            if hi - lo <= tol:
                return lo, hi
            end = 0.5 * (lo + hi)

    def _scope_covers(self, k: int, qa: np.ndarray, qb: np.ndarray) -> bool:
        """Whether pair ``k``'s contact is allowed at every state between ``qa`` and ``qb``: one rule holds at both
        ends (a scope is a ball, so it holds in between)."""
        for c, w in self.allowed.get((self.pairs[k][0], self.pairs[k][1]), ()):
            if c is None or (np.linalg.norm(qa - c) <= w and np.linalg.norm(qb - c) <= w):
                return True
        return False

    def _label(self, k: int) -> str:
        a, b, kind, _ = self.pairs[k]
        other = self.slot[b] if kind == 1 else (self.scene.obstacles[b].name or f"obstacle {b}")
        return f"{self.slot[a]} / {other}"


def departure_segments(space, path: np.ndarray) -> tuple[int, ...]:
    """Segments of ``path`` that are departures: the first when the start is within the space's padding, the last
    when the goal is (they are checked at zero padding)."""
    path = np.asarray(path, dtype=float)
    out = []
    if len(path) > 1 and not space.is_valid(path[0]):
        out.append(0)
    if len(path) > 1 and not space.is_valid(path[-1]):
        out.append(len(path) - 2)
    return tuple(out)


def departure_paddings(space, oracle: DenseOracle, path: np.ndarray, slack: float = 1e-3) -> dict[int, float]:
    """The padding each departure of ``path`` must keep (m): ``max(0, d - slack)``, ``d`` the oracle's own distance
    at the start or goal it leaves (the departure rule: along it the robot comes at most ``slack`` nearer any
    obstacle than it started), by segment index (see :func:`departure_segments`)."""
    path = np.asarray(path, dtype=float)
    out: dict[int, float] = {}
    if len(path) < 2:
        return out
    for k, end in ((0, path[0]), (len(path) - 2, path[-1])):
        if not space.is_valid(end):
            floor = max(0.0, oracle.distance(end) - slack)
            out[k] = min(out.get(k, floor), floor)
    return out


__all__ = ["FAR_M", "MIN_STEP", "ORACLE_TOL", "DenseOracle", "DenseReport", "departure_paddings", "departure_segments"]
