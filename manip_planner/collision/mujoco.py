"""MuJoCo collision checking for an arm in a scene, and the proximity query of the APF.

Models are built from the robot's MuJoCo spec (its URDF collision geometry)
plus the scene's primitives, with collision filtering done by MuJoCo itself:

* robot geoms have ``contype = 1``; obstacle geoms have ``contype = 0,
  conaffinity = 1``, so obstacle-obstacle pairs are never tested;
* robot geoms have ``conaffinity = 1`` when self-collision is checked, and
  ``<exclude>`` body pairs remove the SRDF's disabled pairs and adjacent
  links; MuJoCo's parent filter is switched off, so those are the only
  self-collision filter (bodies welded together, which never move relative
  to each other, are adjacent or disabled anyway); ``conaffinity = 0``
  removes every self pair (proximity model);
* MuJoCo never tests two bodies welded to the world, so the robot's static
  links (its base) are tested against the obstacles once, when the checker
  is built (:attr:`CollisionChecker.static_contacts`). Neither side of such a
  pair can move, so it is no planning constraint: it is reported (and warned
  about by :class:`~manip_planner.collision.arm_checker.ArmValidityChecker`), never a collision;
* held objects (``scene.held``) are bodies welded to their link, named
  ``held:<i>``, with ``<exclude>`` pairs for the links they may touch;
* allowed contacts (``scene.allowed``) are filtered after ``mj_collision``: a
  contact between a slot (link or held object) and an obstacle whose entry in
  the ``allowed`` mask (:class:`~manip_planner.collision.contacts.ContactRules`) is
  set is no collision.

A check is ``mj_kinematics`` + ``mj_collision`` (no full forward pass), with
preallocated data; the number of checks is counted.

Obstacle geoms may carry a margin ``m``: MuJoCo then also reports robot-obstacle
pairs nearer than ``m``, with their signed distance. :class:`CollisionChecker`
decides validity at zero margin; :class:`ProximityModel` uses margin = R, so that a
single call returns every pair within the APF's radius of influence with its
distance, normal and position.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from manip_planner.collision.contacts import default_touch
from manip_planner.collision.distance_bound import FIELD_CCD_ITERATIONS, FIELD_CCD_TOLERANCE, set_ccd
from manip_planner.errors import check_positive
from manip_planner.robot.loader import Robot
from manip_planner.scene.scene import Scene

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}

#: Result codes of :meth:`CollisionChecker.classify`.


def obstacle_geom_name(i: int) -> str:
    """MuJoCo name of the geom of obstacle ``i`` (scene names need not be unique)."""
    return f"obstacle:{i}"


def add_obstacles(spec: mujoco.MjSpec, scene: Scene, margin: float = 0.0, rgba=(0.6, 0.6, 0.65, 1.0)) -> None:
    """Add the scene's obstacles to ``spec``'s world body (``contype 0, conaffinity 1``, given margin in m)."""
    for i, ob in enumerate(scene.obstacles):
        g = spec.worldbody.add_geom()
        g.name = obstacle_geom_name(i)
        g.type = _GEOM_TYPES[ob.type]
        if ob.type == "mesh":  # MuJoCo collides a mesh through its convex hull, which is what the obstacle is
            mesh = spec.add_mesh()
            mesh.name = f"obstacle_mesh:{i}"
            mesh.uservert = np.asarray(ob.vertices, dtype=float).ravel().tolist()
            g.meshname = mesh.name
        else:
            g.size = ob.mujoco_size()
        g.pos = list(ob.pos)
        g.quat = list(ob.quat_wxyz)
        g.contype = 0
        g.conaffinity = 1
        g.margin = float(margin)
        g.gap = 0.0
        g.rgba = list(rgba)


def exclude_pairs(robot: Robot) -> list[tuple[str, str]]:
    """Body pairs excluded from self-collision: the SRDF's disabled pairs and adjacent links."""
    return sorted(robot.disabled_pairs | robot.adjacent_pairs)


def build_spec(
    robot: Robot,
    scene: Scene,
    *,
    obstacle_margin: float = 0.0,
    self_collision: bool = True,
    robot_links: tuple[str, ...] | None = None,
) -> mujoco.MjSpec:
    """The spec of ``robot`` among ``scene``'s obstacles, with collision filtering set up.

    Args:
        obstacle_margin: margin of the obstacle geoms, m (robot-obstacle pairs nearer than this are reported).
        self_collision: test the checked self pairs (``robot.self_pairs``).
        robot_links: only these links' geoms take part (default: all links with geometry).
    """
    spec = robot.mj_spec()
    keep = set(robot.links if robot_links is None else robot_links)
    for g in spec.geoms:
        body = g.parent.name
        active = body in keep
        g.contype = 1 if active else 0
        g.conaffinity = 1 if (active and self_collision) else 0
        g.margin = 0.0
        g.gap = 0.0
    if self_collision:
        # MuJoCo's parent filter would also drop pairs with the parent of a welded group
        # (e.g. the UR5's ee_link with wrist_2_link); the explicit excludes are the only filter
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
        for a, b in exclude_pairs(robot):
            e = spec.add_exclude()
            e.bodyname1, e.bodyname2 = a, b
    add_held(spec, robot, scene, self_collision)
    add_obstacles(spec, scene, obstacle_margin)
    return spec


def held_geom_name(i: int) -> str:
    """MuJoCo name of the geom (and body) of held object ``i``."""
    return f"held:{i}"


def add_held(spec: mujoco.MjSpec, robot: Robot, scene: Scene, self_collision: bool = True,
             rgba=(0.85, 0.55, 0.2, 1.0)) -> None:
    """Add ``scene.held`` to ``spec``: one body welded to each carrying link, excluded from the links it may touch."""
    for i, h in enumerate(getattr(scene, "held", ())):
        parent = spec.body(h.link)
        if parent is None:
            from manip_planner.errors import UnknownNameError

            raise UnknownNameError(f"{robot.name} link to attach to", h.link, robot.links)
        b = parent.add_body()
        b.name = held_geom_name(i)
        b.pos = list(h.shape.pos)
        b.quat = list(h.shape.quat_wxyz)
        g = b.add_geom()
        g.name = held_geom_name(i)
        g.type = _GEOM_TYPES[h.shape.type]
        g.size = h.shape.mujoco_size()
        g.contype = 1
        g.conaffinity = 1 if self_collision else 0
        g.margin = 0.0
        g.gap = 0.0
        g.rgba = list(rgba)
        touch = default_touch(robot, h.link) if h.touch is None else h.touch
        for link in touch:
            if link not in robot.links:
                from manip_planner.errors import UnknownNameError

                raise UnknownNameError(f"{robot.name} link a held object may touch", link, robot.links)
        if self_collision:
            for link in touch:
                e = spec.add_exclude()
                e.bodyname1, e.bodyname2 = b.name, link


@dataclass(frozen=True)
class Contact:
    """One reported pair: names, signed distance (m, negative = penetration) and position (m)."""

    geom1: str
    geom2: str
    dist: float
    pos: tuple[float, float, float]


class GeomIndex:
    """Per-geom lookups shared by the checker and the proximity model."""

    def __init__(self, robot: Robot, scene: Scene, model: mujoco.MjModel) -> None:
        self.link_index = np.full(model.ngeom, -1, dtype=np.int64)
        self.obstacle_index = np.full(model.ngeom, -1, dtype=np.int64)
        self.held_index = np.full(model.ngeom, -1, dtype=np.int64)
        link_pos = {name: i for i, name in enumerate(robot.links)}
        held = getattr(scene, "held", ())
        #: per geom: its collision slot (link index, or L + held index; -1 for obstacles) and the link carrying it
        self.slot_index = np.full(model.ngeom, -1, dtype=np.int64)
        self.carrier_index = np.full(model.ngeom, -1, dtype=np.int64)
        for g in range(model.ngeom):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if name.startswith("obstacle:"):
                self.obstacle_index[g] = int(name.split(":", 1)[1])
            elif name.startswith("held:"):
                h = int(name.split(":", 1)[1])
                self.held_index[g] = h
                self.slot_index[g] = len(robot.links) + h
                self.carrier_index[g] = link_pos[held[h].link]
            else:
                body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])
                self.link_index[g] = link_pos.get(body, -1)
                self.slot_index[g] = self.carrier_index[g] = self.link_index[g]
        self.robot, self.scene = robot, scene

    def allowed_contacts(self, g1: np.ndarray, g2: np.ndarray, allowed: np.ndarray) -> np.ndarray:
        """Per contact ``(g1[k], g2[k])``: True when it is a slot / obstacle pair set in ``allowed`` (slots, O)."""
        s = np.maximum(self.slot_index[g1], self.slot_index[g2])  # a robot-obstacle pair has one slot, one -1
        o = np.maximum(self.obstacle_index[g1], self.obstacle_index[g2])
        ok = (s >= 0) & (o >= 0) & (np.minimum(self.slot_index[g1], self.slot_index[g2]) < 0)
        out = np.zeros(len(s), dtype=bool)
        out[ok] = allowed[s[ok], o[ok]]
        return out

    def label(self, g: int) -> str:
        if self.held_index[g] >= 0:
            h = int(self.held_index[g])
            return f"held object {h} ({self.scene.held[h].name})"
        if self.obstacle_index[g] >= 0:
            i = int(self.obstacle_index[g])
            name = self.scene.obstacles[i].name
            return f"obstacle {i}" + (f" ({name})" if name else "")
        return self.robot.links[int(self.link_index[g])]


def qpos_addresses(robot: Robot, model: mujoco.MjModel) -> np.ndarray:
    """``qpos`` address of each arm joint in ``model`` (state order)."""
    return np.array([model.jnt_qposadr[model.joint(n).id] for n in robot.joint_names], dtype=np.int64)


class CollisionChecker:
    """Collision-free test of configurations of ``robot`` in ``scene``.

    Args:
        robot, scene: what to check.
        self_collision: test the checked self pairs.

    Validity is decided at zero margin (MuJoCo can misreport a penetrating pair as separated on a model
    whose geoms carry a margin); the margin-R model of the APF is :class:`ProximityModel`.

    Attributes:
        model, data: the MuJoCo model and its (reused) data.
        checks: number of states checked so far.
        static_contacts: static-link / obstacle pairs in contact (no constraint: nothing can move them apart).

    ``allowed`` (``(slots, obstacles)`` bool, see :class:`~manip_planner.collision.contacts.ContactRules`) given
    to :meth:`is_free` and :meth:`contacts` drops the contacts it allows.
    """

    def __init__(self, robot: Robot, scene: Scene, self_collision: bool = True) -> None:
        self.robot, self.scene = robot, scene
        self.spec = build_spec(robot, scene, obstacle_margin=0.0, self_collision=self_collision)
        self.model = self.spec.compile()
        set_ccd(self.model)
        self.data = mujoco.MjData(self.model)
        self.index = GeomIndex(robot, scene, self.model)
        adr = qpos_addresses(robot, self.model)
        if self.model.nq != robot.dof or not np.array_equal(adr, np.arange(robot.dof)):
            raise RuntimeError(f"MuJoCo's joints of {robot.name} do not match the arm joints")  # pragma: no cover
        self._qpos = self.data.qpos
        self.checks = 0
        self.static_contacts = self._static_contacts()

    def _static_contacts(self) -> tuple[Contact, ...]:
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        static_geoms = [
            g for g in range(m.ngeom) if self.index.link_index[g] >= 0 and m.body_weldid[m.geom_bodyid[g]] == 0
        ]
        obstacles = np.flatnonzero(self.index.obstacle_index >= 0)
        out = []
        fromto = np.zeros(6)
        for g in static_geoms:
            for o in obstacles:
                dist = mujoco.mj_geomDistance(m, d, g, int(o), 1.0, fromto)
                if dist < 0:
                    mid = 0.5 * (fromto[:3] + fromto[3:])
                    out.append(Contact(self.index.label(g), self.index.label(int(o)), float(dist), tuple(mid)))
        return tuple(out)

    # ------------------------------------------------------------------ hot path
    def is_free(self, q: np.ndarray, allowed: np.ndarray | None = None) -> bool:
        """True when ``q`` is collision-free (counted); contacts set in ``allowed`` do not count."""
        self.checks += 1
        self._qpos[:] = q
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        if d.ncon == 0:
            return True
        dist = d.contact.dist
        if allowed is not None:
            keep = ~self.index.allowed_contacts(d.contact.geom1, d.contact.geom2, allowed)
            if not keep.any():
                return True
            dist = dist[keep]
        return bool(dist.min() >= 0.0)

    # ------------------------------------------------------------------ reports
    def contacts(self, q: np.ndarray, allowed: np.ndarray | None = None) -> list[Contact]:
        """Pairs in collision at ``q``, with names; not counted. Static contacts are not collisions (see
        :attr:`static_contacts`), nor are the pairs ``allowed`` sets."""
        self._qpos[:] = q
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        seen: dict[tuple[int, int], Contact] = {}
        skip = (self.index.allowed_contacts(d.contact.geom1, d.contact.geom2, allowed)
                if allowed is not None and d.ncon else np.zeros(d.ncon, dtype=bool))
        for i in range(d.ncon):
            c = d.contact[i]
            if c.dist >= 0 or skip[i]:
                continue
            key = (int(c.geom1), int(c.geom2))
            if key not in seen or c.dist < seen[key].dist:
                seen[key] = Contact(self.index.label(key[0]), self.index.label(key[1]), float(c.dist), tuple(c.pos))
        return sorted(seen.values(), key=lambda c: c.dist)

    def explain(self, q: np.ndarray, limit: int = 4, allowed: np.ndarray | None = None) -> str:
        """A short text naming the pairs in collision at ``q`` ("" when free)."""
        cs = self.contacts(q, allowed=allowed)
        if not cs:
            return ""
        parts = [f"{c.geom1} - {c.geom2} ({-1000 * c.dist:.1f} mm deep)" for c in cs[:limit]]
        more = f" and {len(cs) - limit} more" if len(cs) > limit else ""
        return "; ".join(parts) + more


@dataclass(frozen=True)
class Proximity:
    """Robot-obstacle pairs within the radius of influence at one configuration.

    One row per (robot geom, obstacle geom) pair: the nearest reported point pair.

    Attributes:
        dist: ``(P,)`` signed distances, m.
        points: ``(P, 3)`` nearest points on the robot, world frame, m.
        away: ``(P, 3)`` unit vectors from the obstacle toward the robot.
        links: ``(P,)`` index into ``robot.links`` of each robot geom.
        obstacles: ``(P,)`` obstacle index.
        geoms: ``(P,)`` MuJoCo geom id of each robot geom, in the proximity model.
    """

    dist: np.ndarray
    points: np.ndarray
    away: np.ndarray
    links: np.ndarray
    obstacles: np.ndarray
    geoms: np.ndarray

    @property
    def size(self) -> int:
        return int(self.dist.shape[0])


class ProximityModel:
    """Every robot-obstacle pair nearer than ``radius`` from one ``mj_collision`` call.

    A second MuJoCo model of the same robot and scene in which the obstacle
    geoms have ``margin = radius`` and self pairs are off, so the call returns
    exactly the pairs the APF repulsion needs, with distance, normal and position.

    Args:
        radius: R, m.
        links: links whose geometry takes part (default: all moving links).
    """

    def __init__(self, robot: Robot, scene: Scene, radius: float, links: tuple[str, ...] | None = None) -> None:
        self.radius = check_positive("radius", radius)
        self.robot, self.scene = robot, scene
        self.links = tuple(robot.moving_links if links is None else links)
        spec = build_spec(robot, scene, obstacle_margin=radius, self_collision=False, robot_links=self.links)
        self.model = spec.compile()
        set_ccd(self.model, FIELD_CCD_TOLERANCE, FIELD_CCD_ITERATIONS)  # no verdict rests on this model
        self.data = mujoco.MjData(self.model)
        self.index = GeomIndex(robot, scene, self.model)
        self._qpos = self.data.qpos
        self._is_robot = self.index.slot_index >= 0
        self.queries = 0

    def query(self, q: np.ndarray, allowed: np.ndarray | None = None) -> Proximity:
        """Pairs within R at ``q`` (counted in :attr:`queries`), less the slot / obstacle pairs set in ``allowed``.

        A held object's rows carry the index of the link holding it."""
        self.queries += 1
        m, d = self.model, self.data
        self._qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        n = d.ncon
        if n == 0:
            return _EMPTY
        con = d.contact
        g1, g2 = con.geom1, con.geom2
        dist = con.dist
        normal = con.frame[:, :3]
        pos = con.pos
        robot_first = self._is_robot[g1]
        rg = np.where(robot_first, g1, g2)
        og = np.where(robot_first, g2, g1)
        sign = np.where(robot_first, -1.0, 1.0)[:, None]  # the normal points from geom1 to geom2
        away = sign * normal
        points = pos + (0.5 * dist)[:, None] * away  # robot point: the midpoint moved toward the robot
        if allowed is not None:
            keep = ~self.index.allowed_contacts(rg, og, allowed)
            if not keep.all():
                if not keep.any():
                    return _EMPTY
                dist, points, away, rg, og = dist[keep], points[keep], away[keep], rg[keep], og[keep]
                n = len(dist)
        if n > 1:  # keep the nearest contact of each geom pair
            key = rg * m.ngeom + og
            order = np.lexsort((dist, key))
            first = np.ones(n, dtype=bool)
            first[1:] = key[order][1:] != key[order][:-1]
            sel = order[first]
            dist, points, away, rg, og = dist[sel], points[sel], away[sel], rg[sel], og[sel]
        return Proximity(
            dist=np.asarray(dist, dtype=float),
            points=np.asarray(points, dtype=float),
            away=np.asarray(away, dtype=float),
            links=self.index.carrier_index[rg],
            obstacles=self.index.obstacle_index[og],
            geoms=np.asarray(rg, dtype=np.int64),
        )


_EMPTY = Proximity(
    np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
    np.zeros(0, dtype=np.int64),
)


__all__ = [
    "CollisionChecker",
    "Contact",
    "GeomIndex",
    "Proximity",
    "ProximityModel",
    "add_held",
    "add_obstacles",
    "build_spec",
    "exclude_pairs",
    "held_geom_name",
    "obstacle_geom_name",
    "qpos_addresses",
]
