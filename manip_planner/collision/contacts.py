"""A scene's allowed contacts and held objects, resolved against a robot (see :mod:`manip_planner.scene.cell`).

Collision *slots* are the robot's links with geometry (``robot.links``, indices
``0 .. L-1``) followed by the held objects (``L .. L+H-1``). :class:`ContactRules`
turns the scene's :class:`~manip_planner.scene.cell.AllowedContact` entries into
``(L+H, O)`` boolean masks (``True``: contact of that slot with that obstacle is
allowed), one per *active set*: the set of ``near`` scopes a state lies in
(``||q - centre||_2 <= within``, rad). Every consumer (MuJoCo check, sphere broad
phase, certification, APF) asks the same object, so they agree.

:func:`cover_primitive` covers a held primitive with spheres (provably: each
sphere circumscribes a cell of a grid over the primitive's bounding box, and the
kept cells cover the primitive), and :func:`held_world_pose` places a held object
at a configuration (the pose computation drawing code uses).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from manip_planner.scene.cell import GROUPS, HeldObject
from manip_planner.errors import InvalidParameterError, UnknownNameError, as_vec3
from manip_planner.robot.loader import Robot
from manip_planner.scene.obstacle import shape_size
from manip_planner.scene.scene import Obstacle, Scene

#: Largest radius of a held object's covering spheres, m (finer grids for larger objects).
COVER_RADIUS = 0.02
#: Most covering spheres of one held object.
MAX_COVER_SPHERES = 512


def link_group(robot: Robot, name: str) -> tuple[str, ...]:
    """Links of a group: ``"gripper"`` (the end effector's link and the links below it), ``"arm"`` (moving links)."""
    if name == "arm":
        return robot.moving_links
    if name != "gripper":
        raise UnknownNameError("link group", name, GROUPS)
    model = robot.model
    f = model.frames[robot.ee_frame_id]
    body_ids = {model.getFrameId(l, pin.BODY): l for l in robot.links}
    fid = robot.ee_frame_id
    root = None
    while fid != 0:  # up to the first link with geometry
        if fid in body_ids:
            root = fid
            break
        fid = model.frames[fid].parentFrame
    if root is None:  # pragma: no cover - the end effector hangs below some link with geometry
        return ()
    del f
    out = []
    for fid, link in body_ids.items():
        k = fid
        while k != 0:
            if k == root:
                out.append(link)
                break
            k = model.frames[k].parentFrame
    return tuple(l for l in robot.links if l in out)


def welded_links(robot: Robot, link: str) -> tuple[str, ...]:
    """Links that never move relative to ``link`` (carried by the same joint, ``link`` included)."""
    j = robot.link_joint[link]
    return tuple(l for l in robot.links if robot.link_joint[l] == j)


def default_touch(robot: Robot, link: str) -> tuple[str, ...]:
    """Links a held object may touch by default: the carrying link and the links adjacent to it."""
    out = {link}
    for a, b in robot.adjacent_pairs:
        if a == link:
            out.add(b)
        elif b == link:
            out.add(a)
    return tuple(l for l in robot.links if l in out)


@dataclass(frozen=True)
class HeldGeometry:
    """A held object as the broad phase sees it: a slot carried by a link, with covering spheres.

    Attributes:
        link_index: index of the carrying link in ``robot.links``.
        centers: ``(n, 3)`` sphere centres in the carrying link's body frame, m; ``radii`` ``(n,)`` m.
        checked_links: indices of the links it is checked against (all but those it may touch).
    """

    link_index: int
    centers: np.ndarray
    radii: np.ndarray
    checked_links: tuple[int, ...]


def _rotation(quat_wxyz) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def cover_primitive(shape: Obstacle, max_radius: float = COVER_RADIUS) -> tuple[np.ndarray, np.ndarray]:
    """Spheres whose union contains ``shape``, in the frame ``shape.pos`` / ``shape.quat_wxyz`` are given in (m)."""
    if shape.type not in ("box", "cylinder", "sphere"):
        raise InvalidParameterError(f"no covering spheres for a held {shape.type}")
    if shape.type == "sphere":
        centers, radii = np.zeros((1, 3)), np.array([shape_size(shape.radius)])
    else:
        if shape.type == "box":
            half = np.asarray(shape.half_extents, dtype=float)
        else:
            half = np.array([shape_size(shape.radius), shape_size(shape.radius), 0.5 * shape_size(shape.length)])
        step = max_radius / math.sqrt(3.0)  # cell half size
        while True:
            n = np.maximum(1, np.ceil(half / step)).astype(int)
            if int(np.prod(n)) <= MAX_COVER_SPHERES:
                break
            step *= 1.25
        h = half / n  # cell half sizes
        axes = [(-half[i] + h[i] * (2 * np.arange(n[i]) + 1)) for i in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        if shape.type == "cylinder":  # keep the cells that meet the cylinder's disc
            rho = np.hypot(grid[:, 0], grid[:, 1])
            grid = grid[rho - math.hypot(h[0], h[1]) <= shape.radius]
        centers, radii = grid, np.full(len(grid), float(np.linalg.norm(h)) * (1.0 + 1e-9))
    R = _rotation(shape.quat_wxyz)
    return centers @ R.T + np.asarray(shape.pos), radii


def held_geometry(robot: Robot, held: HeldObject) -> HeldGeometry:
    """The broad-phase form of ``held`` (its link is checked to exist)."""
    if held.link not in robot.links:
        raise UnknownNameError(f"{robot.name} link to attach to", held.link, robot.links)
    if held.link in robot.static_links:
        raise InvalidParameterError(f"{held.link} does not move; attach objects to a moving link "
                                    f"({', '.join(robot.moving_links)})")
    touch = default_touch(robot, held.link) if held.touch is None else held.touch
    for t in touch:
        if t not in robot.links:
            raise UnknownNameError(f"{robot.name} link a held object may touch", t, robot.links)
    centers, radii = cover_primitive(held.shape)
    welded = welded_links(robot, held.link)  # no relative motion: checked once, when attached
    checked = tuple(i for i, l in enumerate(robot.links) if l not in touch and l not in welded)
    return HeldGeometry(robot.links.index(held.link), centers, radii, checked)


def held_world_pose(robot: Robot, q: np.ndarray, held: HeldObject) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and rotation (3, 3) of ``held``'s primitive at ``q`` (m), from Pinocchio."""
    p_link, R_link = robot.link_poses(q)[held.link]
    R = R_link @ _rotation(held.shape.quat_wxyz)
    return p_link + R_link @ np.asarray(held.shape.pos), R


def relative_shape(robot: Robot, q: np.ndarray, obstacle: Obstacle, link: str) -> Obstacle:
    """``obstacle`` (world frame) re-expressed in ``link``'s body frame at configuration ``q``."""
    p_link, R_link = robot.link_poses(q)[link]
    pos = R_link.T @ (np.asarray(obstacle.pos) - p_link)
    R = R_link.T @ _rotation(obstacle.quat_wxyz)
    qt = pin.Quaternion(R)
    return dataclasses.replace(obstacle, pos=as_vec3(pos.tolist()), quat_wxyz=(qt.w, qt.x, qt.y, qt.z))


class ContactRules:
    """The scene's allowed contacts for one robot, as masks over (slot, obstacle).

    Raises:
        UnknownNameError: an allowed contact names a link, group, held object, obstacle or configuration that
            does not exist (the message lists the valid names).
    """

    def __init__(self, robot: Robot, scene: Scene) -> None:
        held = tuple(getattr(scene, "held", ()))
        self.slots = tuple(robot.links) + tuple(h.name for h in held)
        S, O = len(self.slots), len(scene.obstacles)
        self.n_obstacles = O
        by_name: dict[str, list[int]] = {}
        for i, ob in enumerate(scene.obstacles):
            if ob.name:
                by_name.setdefault(ob.name, []).append(i)
        named = {**{k: np.asarray(v, dtype=float) for k, v in robot.configurations.items()},
                 **{k: np.asarray(v, dtype=float) for k, v in scene.named_configurations(robot.name).items()}}
        self.global_mask = np.zeros((S, O), dtype=bool)
        scopes: dict[tuple[bytes, float], np.ndarray] = {}
        centres: dict[tuple[bytes, float], np.ndarray] = {}
        for a in getattr(scene, "allowed", ()):
            if a.link in self.slots:
                slots = [self.slots.index(a.link)]
            elif a.link in GROUPS:
                slots = [robot.links.index(l) for l in link_group(robot, a.link)]
            else:
                raise UnknownNameError(f"link, group or held object of an allowed contact ({robot.name})", a.link,
                                       list(self.slots) + list(GROUPS))
            if a.obstacle not in by_name:
                raise UnknownNameError("obstacle of an allowed contact", a.obstacle, by_name)
            if a.near is None:
                mask = self.global_mask
            else:
                if a.near not in named:
                    raise UnknownNameError(f"{robot.name} configuration of an allowed contact's `near`", a.near,
                                           named)
                c = named[a.near]
                if c.shape != (robot.dof,):
                    raise InvalidParameterError(f"configuration {a.near!r} has {c.size} values; {robot.name} "
                                                f"has {robot.dof} joints")
                key = (c.tobytes(), float(a.within))
                if key not in scopes:
                    scopes[key] = np.zeros((S, O), dtype=bool)
                    centres[key] = c
                mask = scopes[key]
            for s in slots:
                mask[s, by_name[a.obstacle]] = True
        self.scope_centres = tuple(centres[k] for k in scopes)
        self.scope_radii = tuple(k[1] for k in scopes)
        self.scope_masks = tuple(scopes[k] for k in scopes)
        self._masks: dict[tuple[bool, ...], np.ndarray] = {}

    @property
    def any(self) -> bool:
        """True when some contact is allowed somewhere."""
        return bool(self.global_mask.any()) or bool(self.scope_masks)

    def key(self, q: np.ndarray, shrink: float = 0.0) -> tuple[bool, ...]:
        """The active set at ``q``: per scope, whether ``||q - centre|| <= within - shrink`` (rad)."""
        out = []
        for c, r in zip(self.scope_centres, self.scope_radii):
            d = q - c
            out.append(math.sqrt(float(d @ d)) <= r - shrink)
        return tuple(out)

    def mask(self, key: tuple[bool, ...]) -> np.ndarray:
        """``(slots, obstacles)`` allowed mask of an active set (cached; do not modify)."""
        m = self._masks.get(key)
        if m is None:
            m = self.global_mask.copy()
            for on, sm in zip(key, self.scope_masks):
                if on:
                    m |= sm
            m.setflags(write=False)
            self._masks[key] = m
        return m

    def pieces(self, q0: np.ndarray, q1: np.ndarray, shrink: float) -> list[tuple[float, float, tuple[bool, ...]]]:
        """``q0 -> q1`` cut where it crosses a scope's boundary: ``(t0, t1, key)`` with ``t`` in [0, 1].

        A piece's key has a scope on only if the whole closed piece lies within ``within - shrink`` of its
        centre; the pieces cover ``[0, 1]`` and neighbours share their end points.
        """
        if not self.scope_centres:
            return [(0.0, 1.0, ())]
        d = q1 - q0
        dd = float(d @ d)
        cuts = {0.0, 1.0}
        for c, r in zip(self.scope_centres, self.scope_radii):
            # |q0 - c + t d|^2 = (r - shrink)^2
            e = q0 - c
            rr = r - shrink
            if rr <= 0.0 or dd == 0.0:
                continue
            b = float(e @ d)
            disc = b * b - dd * (float(e @ e) - rr * rr)
            if disc <= 0.0:
                continue
            sq = math.sqrt(disc)
            for t in ((-b - sq) / dd, (-b + sq) / dd):
                if 0.0 < t < 1.0:
                    cuts.add(t)
        ts = sorted(cuts)
        out = []
        for t0, t1 in zip(ts[:-1], ts[1:]):
            # a scope counts on a piece only if both ends lie within `within - shrink / 2` (a cut lies at
            # `within - shrink` up to rounding) and its middle within `within - shrink`: the closed piece is then
            # inside the ball (a ball is convex); otherwise the stricter set holds over the whole piece
            ka, kb = self.key(q0 + t0 * d, 0.5 * shrink), self.key(q0 + t1 * d, 0.5 * shrink)
            km = self.key(q0 + 0.5 * (t0 + t1) * d, shrink)
            out.append((t0, t1, tuple(x and y and z for x, y, z in zip(ka, kb, km))))
        return out


__all__ = ["ContactRules", "HeldGeometry", "cover_primitive", "default_touch", "welded_links", "held_geometry", "held_world_pose",
           "link_group", "relative_shape"]
