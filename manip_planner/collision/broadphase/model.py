"""The sphere broad phase: a robot's covering spheres and a scene's primitives, packed for the kernels.

:class:`SphereBroadPhase` answers, for one state or a batch, a lower bound of
the distance between the robot's moving links and the obstacles and of the
distance within each checked self pair (m). A positive bound proves the state
free; a bound at or below zero leaves it to the exact (narrow-phase) check.

Forward kinematics follows Pinocchio's model of the robot (joint placements and
axes), so sphere centres are placed exactly as Pinocchio places the links.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from manip_planner.collision.broadphase import kernel, packed
from manip_planner.collision.broadphase.layout import Chain, Links, Obstacles, Spheres
from manip_planner.collision.broadphase.spheres import RobotSpheres, robot_spheres
from manip_planner.collision.contacts import held_geometry
from manip_planner.errors import StateDimensionError, as_vec3
from manip_planner.robot.loader import Robot
from manip_planner.scene.obstacle import shape_size
from manip_planner.scene.scene import Scene

#: Kernel shape of each obstacle type (a capsule is bounded by a cylinder and a mesh by a box, see pack_scene).
_OBSTACLE_CODES = {"box": kernel.BOX, "cylinder": kernel.CYLINDER, "sphere": kernel.SPHERE,
                   "capsule": kernel.CYLINDER, "mesh": kernel.BOX}
#: Growth of a mesh obstacle's bounding box, m: covers MuJoCo's float32 rounding of its vertices.
MESH_BOX_PAD_M = 1e-6
#: Growth of it relative to the size of the mesh's coordinates: MuJoCo rounds vertices, taken about the
#: mesh's centre of mass, to single precision (relative error 2**-24 per coordinate, below 2**-21 of the
#: largest vertex norm as a vector, since the centre lies within the hull).
MESH_BOX_PAD_REL = 2.0**-21
_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_axis(joint: pin.JointModel) -> tuple[int, tuple[float, float, float]]:
    """Kernel joint type and unit axis (joint frame) of a Pinocchio joint model."""
    short = joint.shortname()
    for prefix, code in (("JointModelR", kernel.REVOLUTE), ("JointModelP", kernel.PRISMATIC)):
        if short.startswith(prefix):
            rest = short[len(prefix) :]
            if rest in _AXES:
                return code, _AXES[rest]
            if rest in ("evoluteUnaligned", "rismaticUnaligned"):
                a = np.asarray(joint.axis, dtype=float)
                return code, as_vec3((a / np.linalg.norm(a)).tolist())
    raise StateDimensionError(f"joint type {short} is not supported by the sphere broad phase")


def pack_chain(robot: Robot) -> Chain:
    """The kinematic chain of ``robot`` as kernel arrays (joints in Pinocchio's topological order)."""
    model = robot.model
    J = model.njoints - 1
    parent = np.empty(J, dtype=np.int64)
    qidx = np.empty(J, dtype=np.int64)
    jtype = np.empty(J, dtype=np.int64)
    R = np.empty((J, 3, 3))
    p = np.empty((J, 3))
    axis = np.empty((J, 3))
    for j in range(1, model.njoints):
        code, ax = _joint_axis(model.joints[j])
        parent[j - 1] = model.parents[j] - 1
        qidx[j - 1] = model.joints[j].idx_q
        jtype[j - 1] = code
        M = model.jointPlacements[j]
        R[j - 1], p[j - 1], axis[j - 1] = M.rotation, M.translation, ax
    return Chain(parent, qidx, jtype, R, p, axis, np.eye(3), np.zeros(3))


def _link_frames(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per link: kernel joint index (``-1`` = base), rotation and translation of the link in that joint's frame."""
    model = robot.model
    L = len(robot.links)
    joint = np.empty(L, dtype=np.int64)
    R = np.empty((L, 3, 3))
    p = np.empty((L, 3))
    for i, link in enumerate(robot.links):
        f = model.frames[model.getFrameId(link, pin.BODY)]
        joint[i] = int(f.parentJoint) - 1
        R[i], p[i] = f.placement.rotation, f.placement.translation
    return joint, R, p


def pack_scene(scene: Scene, allowed: np.ndarray | None = None, n_slots: int = 0, padding: float = 0.0) -> Obstacles:
    """The scene's primitives as kernel arrays (type code, world rotation, position, MuJoCo size triple), and the
    ``(n_slots, n_obs)`` mask of allowed slot / obstacle contacts (1: skipped; default none).

    Shapes without a kernel distance get a shape that contains them, so a bound on the distance to it
    is a bound on the distance to them: a capsule its bounding cylinder (radius r, half length
    l/2 + r), a mesh the box of its vertices' extents in its own frame (which contains their convex
    hull, the geometry MuJoCo collides), grown by :data:`MESH_BOX_PAD_M` plus :data:`MESH_BOX_PAD_REL`
    times twice its largest vertex norm, because MuJoCo stores mesh vertices in single precision.

    With ``padding`` (m) > 0 every kernel shape is then grown by it (a box's half extents, a cylinder's
    radius and half length, a sphere's radius), so the grown shape contains the set of points within
    ``padding`` of the original: a sphere's distance to it is a lower bound of its distance to the
    original less ``padding``.
    """
    n_obs = len(scene.obstacles)
    code = np.empty(n_obs, dtype=np.int64)
    R = np.empty((n_obs, 3, 3))
    p = np.empty((n_obs, 3))
    size = np.zeros((n_obs, 3))
    for i, ob in enumerate(scene.obstacles):
        if ob.type not in _OBSTACLE_CODES:
            raise StateDimensionError(f"obstacle type {ob.type!r} has no broad-phase distance")
        code[i] = _OBSTACLE_CODES[ob.type]
        w, x, y, z = ob.quat_wxyz
        R[i] = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        p[i] = ob.pos
        if ob.type == "capsule":
            size[i] = (shape_size(ob.radius), 0.5 * shape_size(ob.length) + shape_size(ob.radius), 0.0)
        elif ob.type == "mesh":
            centre, half = ob.local_bounds()
            p[i] = np.asarray(ob.pos) + R[i] @ centre
            reach = 2.0 * float(np.linalg.norm(np.asarray(ob.vertices, dtype=float), axis=1).max())
            size[i] = half + MESH_BOX_PAD_M + MESH_BOX_PAD_REL * reach
        else:
            size[i] = ob.mujoco_size()
    _grow(code, size, padding)
    skip = np.zeros((n_slots, n_obs), dtype=np.int64)
    if allowed is not None:
        if allowed.shape != (n_slots, n_obs):
            raise StateDimensionError(f"allowed-contact mask has shape {allowed.shape}, expected {(n_slots, n_obs)}")
        skip[:] = allowed
    return Obstacles(code, R, p, size, skip)


def _grow(code: np.ndarray, size: np.ndarray, padding: float) -> None:
    """Grow each kernel shape by ``padding`` m in place: a box's three half extents, a cylinder's radius and
    half length, a sphere's radius (the grown shape contains every point within ``padding`` of the shape)."""
    for i, c in enumerate(code.tolist()):
        size[i, : 3 if c == kernel.BOX else 2 if c == kernel.CYLINDER else 1] += padding


def held_pairs(robot: Robot, held: list, first_slot: int) -> list[tuple[int, int]]:
    """Slot pairs of two held objects that MuJoCo collides: carried by links that move relative to each other
    (two objects on one link, or on links welded together, never move apart, so MuJoCo skips them too)."""
    joint = [robot.link_joint[robot.links[hg.link_index]] for hg in held]
    return [(first_slot + h, first_slot + k) for h in range(len(held)) for k in range(h + 1, len(held))
            if joint[h] != joint[k]]


class SphereBroadPhase:
    """Lower bounds of a robot's clearance among a scene's primitives, from covering spheres.

    Args:
        robot, scene: what to check; ``scene.held`` objects become extra slots (after the robot's links),
            covered by :func:`~manip_planner.collision.contacts.cover_primitive`'s spheres and carried by their link.
        spheres: the robot's covering spheres (default: :func:`robot_spheres`, fitted once and cached).
        allowed: ``(L + H, O)`` mask of allowed slot / obstacle contacts, skipped by every bound (default: none).
        padding: obstacle padding, m: every robot-obstacle bound is a lower bound of the distance less
            ``padding`` (the obstacles are grown by it, see :func:`pack_scene`); self bounds are unchanged.

    Attributes:
        spheres: the sphere model; ``n_spheres`` their number.
        sphere_geom: ``(S,)`` index of the robot geom each sphere covers (order of :attr:`RobotSpheres.geom`).
        calls, states: kernel calls and states bounded so far.
    """

    def __init__(
        self, robot: Robot, scene: Scene, spheres: RobotSpheres | None = None, allowed: np.ndarray | None = None,
        padding: float = 0.0,
    ) -> None:
        self.robot, self.scene = robot, scene
        self.padding = float(padding)
        self.spheres = robot_spheres(robot) if spheres is None else spheres
        sp = self.spheres
        if tuple(sp.links) != tuple(robot.links):
            raise StateDimensionError(f"sphere model links {sp.links} do not match {robot.name}'s links {robot.links}")
        self.chain = pack_chain(robot)
        joint, fR, fp = _link_frames(robot)
        order = np.lexsort((sp.geom, sp.link_index))  # by link, then by geom: each link's geoms are contiguous
        li = sp.link_index[order]
        centers_link = sp.centers[order]
        radii = sp.radii[order]
        geom_ids = sp.geom[order]
        # held objects: slot L + h, carried by their link's joint, a geom id after the robot's
        L0 = len(robot.links)
        held = [held_geometry(robot, h) for h in getattr(scene, "held", ())]
        self.n_held = len(held)
        next_geom = int(sp.geom.max()) + 1 if len(sp.geom) else 0
        for h, hg in enumerate(held):
            li = np.concatenate([li, np.full(len(hg.radii), L0 + h, dtype=li.dtype)])
            centers_link = np.concatenate([centers_link, hg.centers])
            radii = np.concatenate([radii, hg.radii])
            geom_ids = np.concatenate([geom_ids, np.full(len(hg.radii), next_geom + h, dtype=geom_ids.dtype)])
            joint = np.concatenate([joint, joint[hg.link_index : hg.link_index + 1]])
            fR = np.concatenate([fR, fR[hg.link_index : hg.link_index + 1]])
            fp = np.concatenate([fp, fp[hg.link_index : hg.link_index + 1]])
        s_joint = joint[li]
        s_c = np.einsum("sij,sj->si", fR[li], centers_link) + fp[li]
        L = L0 + len(held)
        starts = np.searchsorted(li, np.arange(L), side="left").astype(np.int64)
        ends = np.searchsorted(li, np.arange(L), side="right").astype(np.int64)
        l_c = np.zeros((L, 3))
        l_r = np.full(L, -1.0)
        for link_i in range(L):
            if ends[link_i] > starts[link_i]:
                c, r = s_c[starts[link_i] : ends[link_i]], radii[starts[link_i] : ends[link_i]]
                centre = 0.5 * (c.min(axis=0) + c.max(axis=0))
                l_c[link_i] = centre
                l_r[link_i] = float((np.linalg.norm(c - centre, axis=1) + r).max())
        moving = np.array([name not in robot.static_links for name in robot.links] + [True] * len(held), dtype=np.bool_)
        self.spheres_packed = Spheres(s_joint, s_c, radii)
        self.links_packed = Links(starts, ends, joint.copy(), l_c, l_r, moving)
        index = {name: i for i, name in enumerate(robot.links)}
        pairs = [(index[a], index[b]) for a, b in robot.self_pairs if a in index and b in index]
        for h, hg in enumerate(held):
            pairs += [(L0 + h, link_i) for link_i in hg.checked_links if ends[link_i] > starts[link_i]]
        pairs += held_pairs(robot, held, L0)
        self.pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        self.scene_packed = pack_scene(scene, allowed, L, self.padding)
        S = len(radii)
        self.n_spheres = S
        self.sphere_geom = geom_ids
        self._geoms = np.unique(self.sphere_geom)
        self._geom_slot = {int(g): i for i, g in enumerate(self._geoms)}
        self._s_slot = np.array([self._geom_slot[int(g)] for g in self.sphere_geom], dtype=np.int64)
        self._speed_radii = self._link_speed_radii()
        moving_u8 = moving.astype(np.int64)
        self._ints, self._floats = packed.pack(
            self.chain, self.spheres_packed, Links(starts, ends, joint.copy(), l_c, l_r, moving_u8), self.pairs,
            self.scene_packed, self._s_slot,
        )
        self._scratch = np.empty(packed.scratch_size(self._ints))
        self._pair_rows = np.empty((64, 6))
        self.link_of_geom = {int(g): int(link_i) for g, link_i in zip(self.sphere_geom, li, strict=False)}
        self._geom_link = np.array([self.link_of_geom[int(g)] for g in self._geoms], dtype=np.int64)
        if np.any(np.diff(self._s_slot) < 0):  # pragma: no cover - geoms of one body are numbered together
            raise StateDimensionError(f"{robot.name}: a link's collision geoms are not numbered contiguously")
        self.calls = 0
        self.states = 0
        self._warm_up()

    def _warm_up(self) -> None:
        """Run every kernel once, so that compilation (or loading numba's on-disk cache) happens here,
        not inside the first query's budget."""
        q = np.clip(np.zeros(self.robot.dof), self.robot.lower, self.robot.upper)
        self.clearance(q)
        self.clearances(q[None, :])
        self.geom_bounds(q)
        v = self.speed_profile(np.ones(self.robot.dof))
        self.reach(q, v)
        self.near_pairs(q, v, 0.01)
        self.calls = self.states = 0

    @property
    def geoms(self) -> np.ndarray:
        """Robot geom ids (of the robot-alone MuJoCo model) with spheres, then one id per held object (after the
        robot's ids, in ``scene.held`` order); the rows of :meth:`geom_bounds`."""
        return self._geoms

    def clearance(self, q: np.ndarray, stop_at: float = -math.inf) -> tuple[float, float]:
        """``(obstacle, self)`` lower bounds (m) at one state; the search may stop once a bound is ``<= stop_at``."""
        self.calls += 1
        self.states += 1
        return packed.p_state_clearance(np.asarray(q, dtype=float), self._ints, self._floats, self._scratch, stop_at)

    def clearances(self, Q: np.ndarray, stop_at: float = -math.inf) -> tuple[np.ndarray, np.ndarray]:
        """``(obstacle (N,), self (N,))`` lower bounds (m) for the rows of ``Q`` ``(N, dof)``."""
        Q = np.ascontiguousarray(Q, dtype=float)
        n = Q.shape[0]
        a, b = np.empty(n), np.empty(n)
        self.calls += 1
        self.states += n
        packed.p_batch_clearance(Q, self._ints, self._floats, self._scratch, stop_at, a, b)
        return a, b

    def geom_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-pair bounds at ``q``: ``(G, n_obs)`` robot geom x obstacle and ``(G, G)`` self, rows in
        :attr:`geoms` order."""
        G, n_obs = len(self._geoms), len(self.scene.obstacles)
        a, b = np.empty((G, n_obs)), np.empty((G, G))
        self.calls += 1
        self.states += 1
        packed.p_geom_pair_bounds(np.asarray(q, dtype=float), self._ints, self._floats, self._scratch, a, b)
        return a, b

    # ------------------------------------------------------------------ reach
    def _link_speed_radii(self) -> np.ndarray:
        """``(L, dof)``: per link and joint, a bound (m) on the distance of the link's spheres from the joint's axis.

        Triangle inequality along the chain: the distances between consecutive
        joint origins (constant; for a prismatic joint plus its largest travel
        ``max(|lower|, |upper|)``), plus the largest ``|centre - origin| + radius``
        of the link's spheres about the origin of the joint that carries them
        (constant too). Zero where the joint does not move the link; 1 for a
        prismatic joint (every point moves 1 m per m).
        """
        ch, sp, lk = self.chain, self.spheres_packed, self.links_packed
        parent, qidx, jtype, p = ch.parent, ch.q_index, ch.kind, ch.p
        s_c, s_r = sp.centre, sp.radius
        starts, ends, l_joint = lk.start, lk.end, lk.joint
        L, dof = len(starts), self.robot.dof
        travel = np.maximum(np.abs(self.robot.lower), np.abs(self.robot.upper))
        out = np.zeros((L, dof))
        for link_i in range(L):
            j = int(l_joint[link_i])
            if j < 0 or ends[link_i] == starts[link_i]:
                continue
            tail = float(
                (np.linalg.norm(s_c[starts[link_i] : ends[link_i]], axis=1) + s_r[starts[link_i] : ends[link_i]]).max()
            )
            acc, k = tail, j
            while k >= 0:
                prismatic = jtype[k] == kernel.PRISMATIC
                out[link_i, qidx[k]] = 1.0 if prismatic else max(out[link_i, qidx[k]], acc)
                acc += float(np.linalg.norm(p[k]))  # this joint's origin in its parent's frame
                if prismatic:  # ... moved along its axis by the joint's travel
                    acc += float(travel[qidx[k]])
                k = int(parent[k])
        return out

    @property
    def speed_radii(self) -> np.ndarray:
        """``(L, dof)``: per slot and joint, the chain bound of the slot's speed (m per rad of that joint); the
        matrix of :meth:`chain_speeds` (read-only)."""
        out = self._speed_radii.view()
        out.flags.writeable = False
        return out

    def chain_speeds(self, w_abs: np.ndarray) -> np.ndarray:
        """``(L,)``: per link, the chain bound (m per unit of motion) of its points' speed along any motion whose
        coordinates are at most ``w_abs`` in absolute value (linear in ``w_abs``)."""
        return self._speed_radii @ np.asarray(w_abs, dtype=float)

    def speed_profile(self, direction: np.ndarray) -> np.ndarray:
        """``(L + dof,)``: per link, a bound (m per unit of motion) of the speed of every point of the link along
        ``direction`` over any motion (the chain bound), then the unit direction's absolute coordinates."""
        u = np.abs(np.asarray(direction, dtype=float))
        n = math.sqrt(float(u @ u))
        if n == 0.0:
            return np.zeros(len(self._speed_radii) + len(u))
        u = u / n
        return np.concatenate([self._speed_radii @ u, u])

    def reach(self, q: np.ndarray, v_link: np.ndarray, floor: float = 0.0, cap: float = math.inf) -> float:
        """Provable free motion (state units, at most ``cap``) from ``q`` at link speeds ``v_link``;
        ``-1`` when spheres touch."""
        self.calls += 1
        self.states += 1
        return packed.p_state_reach(
            np.asarray(q, dtype=float), v_link, self._ints, self._floats, self._scratch, floor, cap
        )

    def near_pairs(self, q: np.ndarray, v_link: np.ndarray, threshold: float) -> tuple[float, np.ndarray]:
        """Reach from ``q`` allowed by the pairs at least ``threshold`` m apart (by spheres), and the nearer pairs
        as rows ``(kind 0 obstacle / 1 self, geom slot, obstacle or geom slot, sphere distance m, A, B)``
        (see :func:`packed.near_pairs`)."""
        self.calls += 1
        self.states += 1
        out = self._pair_rows
        reach, count = packed.near_pairs(np.asarray(q, dtype=float), v_link, self._ints, self._floats, self._scratch,
                                         float(threshold), self._geom_link, out)
        if count > len(out):  # more near pairs than rows: grow and ask again
            self._pair_rows = out = np.empty((2 * count, 6))
            reach, count = packed.near_pairs(np.asarray(q, dtype=float), v_link, self._ints, self._floats,
                                             self._scratch, float(threshold), self._geom_link, out)
        return reach, out[:count]

    def packed_model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(ints, floats, scratch, slot_links)``: the packed model of the kernels (:func:`packed.unpack`), its
        scratch buffer, and the link of each geom slot (rows of :meth:`geom_bounds`), for compiled callers."""
        return self._ints, self._floats, self._scratch, self._geom_link

    @property
    def slot_frames(self) -> np.ndarray:
        """``(G,)`` the kernel joint that carries each geom slot (``-1``: the chain's base)."""
        return self.links_packed.joint[self._geom_link]

    def sphere_centres(self, q: np.ndarray) -> np.ndarray:
        """World centres ``(S, 3)`` of the spheres at ``q`` (order of :attr:`sphere_geom`), m."""
        ch = self.chain
        parent, qidx, jtype, R, p, axis = ch.parent, ch.q_index, ch.kind, ch.R, ch.p, ch.axis
        bR, bp = ch.base_R, ch.base_p
        oR, op = np.empty_like(R), np.empty_like(p)
        kernel.forward_kinematics(np.asarray(q, dtype=float), parent, qidx, jtype, R, p, axis, oR, op)
        s_joint, s_c = self.spheres_packed.joint, self.spheres_packed.centre
        out = np.empty_like(s_c)
        for s in range(len(s_c)):
            j = s_joint[s]
            out[s] = (bp + bR @ s_c[s]) if j < 0 else op[j] + oR[j] @ s_c[s]
        return out


__all__ = ["SphereBroadPhase", "held_pairs", "pack_chain", "pack_scene"]
