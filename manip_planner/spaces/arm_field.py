"""The arm's artificial potential field: task-space attraction and obstacle repulsion, in joint space.

Repulsion: one ``mj_collision`` call on a second model with obstacle margins
equal to R returns every (link geom, obstacle) pair nearer than R, with its
nearest points; each pair pushes its robot point away from the obstacle with
Khatib's magnitude ``(1/d - 1/R) / d^2``, mapped to joint space by the
transpose of the point's Jacobian (Pinocchio). Attraction: the end effector
is pulled toward the target configuration's end-effector pose (``J_ee^T e``,
position and orientation), blended with the joint-space direction to the
target so that the tree still reaches the exact configuration. Both are unit
vectors; :meth:`ArmPotentialField.force` combines them with the gains C and K.

Two implementations of the same field (``kind``): ``"compiled"`` (the default) evaluates it in one numba
call on the broad phase's sphere model (:mod:`manip_planner.spaces.arm_field_kernel`: FK, Jacobians,
attraction and repulsion from sphere / primitive distances); ``"python"`` is the reference described above
(Pinocchio and a margin-R MuJoCo model). Their attractions agree to rounding; their repulsions differ by
the spheres' overshoot of the hulls (tests/test_arm_field_kernel.py).

The margin-R model only steers; validity is decided elsewhere
(:mod:`manip_planner.collision.arm_checker`). Held objects are repelled like the
link holding them; allowed contacts (:class:`~manip_planner.collision.contacts.ContactRules`,
the same rules as the checker's) do not repel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from manip_planner.collision.contacts import ContactRules, held_geometry
from manip_planner.collision.mujoco import ProximityModel
from manip_planner.errors import (
    InvalidParameterError,
    StateDimensionError,
    check_positive,
)
from manip_planner.robot.apf_defaults import FALLBACK as APF_FALLBACK
from manip_planner.robot.loader import Robot
from manip_planner.scene.scene import Scene
from manip_planner.spaces import arm_field_kernel as fk
from manip_planner.spaces.arm_compiled import FieldBuffers
from manip_planner.spaces.base import APFParams

#: The field implementations (:class:`ArmPotentialField`'s ``kind``).
FIELD_KINDS = ("compiled", "python")

#: Entries kept in the per-state APF caches before they are cleared.
_CACHE_LIMIT = 50_000


@dataclass(frozen=True)
class ArmAPF:
    """Arm-specific APF settings (the gains C, K and R are in :class:`APFParams`); the defaults are
    :data:`manip_planner.robot.apf_defaults.FALLBACK`'s (an :class:`ArmSpace` takes its robot's instead).

    Attributes:
        task_weight: weight of the end-effector attraction relative to the
            joint-space attraction (weight 1); 0 gives a pure joint-space attraction.
        orientation_scale: metres of end-effector position error worth one
            radian of orientation error, m/rad.
        links: links whose geometry is repelled (``None``: the robot's APF links).
        min_distance: distances below this (m) count as this in the repulsion magnitude.
    """

    task_weight: float = APF_FALLBACK.task_weight
    orientation_scale: float = APF_FALLBACK.orientation_scale
    links: tuple[str, ...] | None = None
    min_distance: float = 1e-3

    def __post_init__(self) -> None:
        check_positive("task_weight", self.task_weight, allow_zero=True)
        check_positive("orientation_scale", self.orientation_scale)
        check_positive("min_distance", self.min_distance)


class ArmPotentialField:
    """APF of ``robot`` among ``scene``'s obstacles (see the module docstring).

    Args:
        robot, scene: the world.
        params: default gains C, K and radius R (m).
        apf: arm-specific settings.

        kind: ``"compiled"`` (sphere model, numba) or ``"python"`` (the MuJoCo reference); a robot whose
            chain or scene the sphere model cannot pack falls back to ``"python"`` (:attr:`kind` says which runs).

    Holds Pinocchio data and small caches keyed by the exact state (pure caches:
    the same input always gives the same output). Use one field per thread.

    Raises:
        InvalidParameterError: an unknown ``kind`` (the message lists the valid ones).
    """

    def __init__(self, robot: Robot, scene: Scene, params: APFParams, apf: ArmAPF, kind: str = "compiled") -> None:
        if kind not in FIELD_KINDS:
            raise InvalidParameterError(f"field must be one of {', '.join(FIELD_KINDS)}; got {kind!r}")
        self.robot, self.scene = robot, scene
        self.params, self.apf = params, apf
        self.dof = robot.dof
        self._proximity: dict[float, ProximityModel] = {}
        self._pin_data = robot.model.createData()
        self._ee_data = robot.model.createData()
        self._target_data = robot.model.createData()
        self._jac_key: bytes | None = None
        self._jac = np.zeros((6, 0))  # placeholder until the first q (no key matches None)
        self._ee_key: bytes | None = None
        self._ee: tuple[np.ndarray, list[float], list[list[float]]] = (np.zeros((6, 0)), [], [])  # likewise
        self._target_cache: dict[bytes, tuple[list[float], list[list[float]]]] = {}
        self._rep_cache: dict[tuple[bytes, float], np.ndarray] = {}
        self._link_mask = self._support_masks()
        self.rules = ContactRules(robot, scene)
        self._rules_any = self.rules.any
        self._rho2 = self.apf.orientation_scale**2
        self.apf_calls = 0
        self._pack: fk.FieldPack | None = None
        if kind == "compiled":
            try:
                self._pack = field_pack(robot, scene, self._apf_links())
            except StateDimensionError:  # a joint or obstacle type the sphere model does not pack
                kind = "python"
        self.kind = kind
        if self._pack is not None:
            self._out = np.empty(self.dof)
            self._params = np.zeros(fk.N_PARAMS)
            self._no_contacts = np.zeros((self._pack.slots, self._pack.obstacles), dtype=np.int8)
            self._allowed_i8: dict[tuple[bool, ...], np.ndarray] = {}
            q0 = np.clip(np.zeros(self.dof), robot.lower, robot.upper)
            self._compiled(fk.MODE_FORCE, q0, q0, None, params, 1.0)  # compiled (or loaded) now, not in a query
        else:
            self.proximity_model(params.influence_radius)  # built now, not inside the first query

    def _apf_links(self) -> tuple[str, ...]:
        """The repelled links: the settings', else the robot's APF links, else every moving link."""
        return tuple(self.apf.links or self.robot.description.apf.links or self.robot.moving_links)

    def _allowed(self, q: np.ndarray) -> np.ndarray:
        """The int8 allowed-contact mask at ``q`` for the kernel."""
        if not self._rules_any:
            return self._no_contacts
        key = self.rules.key(q)
        m = self._allowed_i8.get(key)
        if m is None:
            m = self._allowed_i8[key] = np.ascontiguousarray(self.rules.mask(key), dtype=np.int8)
        return m

    def _compiled(self, mode: int, q: np.ndarray, target: np.ndarray, goal: np.ndarray | None, params: APFParams,
                  goal_weight: float) -> np.ndarray:
        """One :func:`~manip_planner.spaces.arm_field_kernel.field_eval` call; a new array."""
        pk = self._pack
        assert pk is not None
        pr = self._params
        pr[0], pr[1], pr[2] = params.attraction_gain, params.repulsion_gain, params.influence_radius
        pr[3], pr[4], pr[5] = self.apf.task_weight, self._rho2, self.apf.min_distance
        pr[6], pr[7] = goal_weight, 0.0 if goal is None else 1.0
        q = np.ascontiguousarray(q, dtype=float)
        target = np.ascontiguousarray(target, dtype=float)
        g = target if goal is None else np.ascontiguousarray(goal, dtype=float)
        out = self._out
        fk.field_eval(mode, q, target, g, pr, pk.ints, pk.floats, self._allowed(q), out)
        return out.copy()

    def compiled_buffers(self) -> FieldBuffers | None:
        """The compiled field's inputs for loops that steer in compiled code, or ``None`` (the MuJoCo reference
        field, or ``near`` scopes, whose allowed mask depends on the state)."""
        if self._pack is None or self.rules.scope_centres:
            return None
        allowed = self._allowed(np.clip(np.zeros(self.dof), self.robot.lower, self.robot.upper))
        return FieldBuffers(self._pack.ints, self._pack.floats, allowed, float(self.apf.task_weight), float(self._rho2),
                            float(self.apf.min_distance))

    def record_calls(self, calls: int) -> None:
        """Count ``calls`` field evaluations with repulsion made by a compiled loop on :meth:`compiled_buffers`."""
        self.apf_calls += int(calls)

    def _support_masks(self) -> np.ndarray:
        """``(n_links, dof)``: which joints move each link."""
        model = self.robot.model
        mask = np.zeros((len(self.robot.links), self.dof), dtype=bool)
        for i, link in enumerate(self.robot.links):
            for j in model.supports[self.robot.link_joint[link]]:
                if j > 0:
                    mask[i, model.idx_vs[j]] = True
        return mask

    def _joint_jacobians(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's joint Jacobians at ``q`` (WORLD convention, 6 x dof); cached for the last ``q``."""
        key = q.tobytes()
        if key != self._jac_key:
            pin.computeJointJacobians(self.robot.model, self._pin_data, q)
            self._jac = self._pin_data.J
            self._jac_key = key
        return self._jac

    def _ee_state(self, q: np.ndarray) -> tuple[np.ndarray, list[float], list[list[float]]]:
        """End-effector Jacobian (LOCAL_WORLD_ALIGNED, 6 x dof), position and rotation at ``q``; cached for the
        last ``q``."""
        key = q.tobytes()
        if key != self._ee_key:
            model, data, fid = self.robot.model, self._ee_data, self.robot.ee_frame_id
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            M = data.oMf[fid]
            self._ee = (J, M.translation.tolist(), M.rotation.tolist())
            self._ee_key = key
        return self._ee

    def _target_pose(self, target: np.ndarray) -> tuple[list[float], list[list[float]]]:
        """End-effector position and rotation of a target configuration; cached per target."""
        key = target.tobytes()
        pose = self._target_cache.get(key)
        if pose is None:
            model, data, fid = self.robot.model, self._target_data, self.robot.ee_frame_id
            pin.forwardKinematics(model, data, target)
            pin.updateFramePlacement(model, data, fid)
            M = data.oMf[fid]
            pose = (M.translation.tolist(), M.rotation.tolist())
            if len(self._target_cache) > _CACHE_LIMIT:
                self._target_cache.clear()
            self._target_cache[key] = pose
        return pose

    def ee_attraction(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """``J_ee(q)^T e``: the joint-space image of the end-effector pose error toward ``target``'s EE pose (raw).

        ``e`` stacks the position error (m) and ``orientation_scale^2`` times the
        orientation error ``vee(skew(Rt R^T))`` (``sin(angle) * axis``, world
        axes; it points like the rotation vector for angles below pi).
        """
        if self._pack is not None:
            return self._compiled(fk.MODE_EE_ATTRACTION, q, target, None, self.params, 1.0)
        q = np.asarray(q, dtype=float)
        J, p, R = self._ee_state(q)
        pt, Rt = self._target_pose(np.asarray(target, dtype=float))
        # E = Rt R^T, E_ij = sum_k Rt_ik R_jk; its skew part is sin(angle) [axis]x
        a0, a1, a2 = Rt
        b0, b1, b2 = R
        e21 = a2[0] * b1[0] + a2[1] * b1[1] + a2[2] * b1[2]
        e12 = a1[0] * b2[0] + a1[1] * b2[1] + a1[2] * b2[2]
        e02 = a0[0] * b2[0] + a0[1] * b2[1] + a0[2] * b2[2]
        e20 = a2[0] * b0[0] + a2[1] * b0[1] + a2[2] * b0[2]
        e10 = a1[0] * b0[0] + a1[1] * b0[1] + a1[2] * b0[2]
        e01 = a0[0] * b1[0] + a0[1] * b1[1] + a0[2] * b1[2]
        h = 0.5 * self._rho2
        wrench = np.array(
            [pt[0] - p[0], pt[1] - p[1], pt[2] - p[2], h * (e21 - e12), h * (e02 - e20), h * (e10 - e01)]
        )
        return J.T @ wrench

    def attraction(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Unit blend of the joint-space direction to ``target`` and the EE attraction (weight ``task_weight``)."""
        if self._pack is not None:
            return self._compiled(fk.MODE_ATTRACTION, q, target, None, self.params, 1.0)
        q = np.asarray(q, dtype=float)
        target = np.asarray(target, dtype=float)
        joint = target - q
        nj = math.sqrt(float(joint @ joint))
        if nj == 0.0:
            return joint
        w = self.apf.task_weight
        if w == 0.0:
            return joint / nj
        task = self.ee_attraction(q, target)
        nt = math.sqrt(float(task @ task))
        v = joint / nj + (w / nt) * task if nt > 0.0 else joint / nj
        return v / math.sqrt(float(v @ v))

    def force(
        self,
        q: np.ndarray,
        target: np.ndarray,
        params: APFParams,
        goal: np.ndarray | None = None,
        goal_weight: float = 1.0,
    ) -> np.ndarray:
        """Net force ``C * att(target) [+ C * w * att(goal)] + K * unit(rep)``; the caller normalises it."""
        if self._pack is not None:
            if params.repulsion_gain > 0.0:
                self.apf_calls += 1
            return self._compiled(fk.MODE_FORCE, q, target, goal, params, goal_weight)
        f = params.attraction_gain * self.attraction(q, target)
        if goal is not None:
            f = f + (params.attraction_gain * goal_weight) * self.attraction(q, goal)
        if params.repulsion_gain > 0.0:
            rep = self.repulsion(q, params.influence_radius)
            n = math.sqrt(float(rep @ rep))
            if n > 0.0:
                f = f + (params.repulsion_gain / n) * rep
        return f

    def proximity_model(self, radius: float) -> ProximityModel:
        """The margin-R model for ``radius`` (m), built on first use."""
        pm = self._proximity.get(radius)
        if pm is None:
            pm = self._proximity[radius] = ProximityModel(
                self.robot, self.scene, radius, self.apf.links or self.robot.description.apf.links
            )
        return pm

    def repulsion(self, q: np.ndarray, influence_radius: float) -> np.ndarray:
        """``sum_i J_i(q)^T F_i``: Khatib forces on the robot points within R of an obstacle, in joint space (raw)."""
        if self._pack is not None:
            self.apf_calls += 1
            r = APFParams(self.params.attraction_gain, self.params.repulsion_gain, float(influence_radius))
            return self._compiled(fk.MODE_REPULSION, q, q, None, r, 1.0)
        q = np.asarray(q, dtype=float)
        key = (q.tobytes(), float(influence_radius))
        cached = self._rep_cache.get(key)
        if cached is not None:
            return cached
        self.apf_calls += 1
        allowed = self.rules.mask(self.rules.key(q)) if self._rules_any else None
        prox = self.proximity_model(float(influence_radius)).query(q, allowed)
        if prox.size == 0:
            tau = np.zeros(self.dof)
        else:
            R = float(influence_radius)
            d = np.maximum(prox.dist, self.apf.min_distance)
            mag = np.maximum(1.0 / d - 1.0 / R, 0.0) / d**2
            F = mag[:, None] * prox.away
            J = self._joint_jacobians(q)
            Jv, Jw = J[:3], J[3:]
            # F . (v_k + w_k x p) = F . v_k + w_k . (p x F), for the joints k that move the point's link
            A = F @ Jv + _cross_rows(prox.points, F) @ Jw
            tau = (A * self._link_mask[prox.links]).sum(axis=0)
        if len(self._rep_cache) > _CACHE_LIMIT:
            self._rep_cache.clear()
        self._rep_cache[key] = tau
        return tau

    def clearance_pairs(self, q: np.ndarray, radius: float) -> int:
        """Number of (link geom, obstacle) pairs within ``radius`` m at ``q`` (for tests and reports)."""
        q = np.asarray(q, dtype=float)
        allowed = self.rules.mask(self.rules.key(q)) if self._rules_any else None
        return self.proximity_model(radius).query(q, allowed).size


def _joint_frame(robot: Robot, frame_id: int) -> tuple[int, np.ndarray, np.ndarray]:
    """Kernel joint index (``-1``: the world), rotation and translation of a Pinocchio frame in that joint's frame."""
    f = robot.model.frames[frame_id]
    return int(f.parentJoint) - 1, np.array(f.placement.rotation), np.array(f.placement.translation)


def field_pack(robot: Robot, scene: Scene, links: tuple[str, ...]) -> fk.FieldPack:
    """The compiled field's model of ``robot`` among ``scene``'s obstacles (see
    :mod:`manip_planner.spaces.arm_field_kernel`): the spheres of ``links``' geoms and of the held objects.

    Raises:
        StateDimensionError: a joint or obstacle type the sphere model does not cover.
    """
    from manip_planner.collision.broadphase.model import pack_chain
    from manip_planner.collision.broadphase.spheres import robot_spheres

    chain = pack_chain(robot)
    sp = robot_spheres(robot)
    geoms: list[tuple] = []
    for li, link in enumerate(sp.links):
        if link not in links:
            continue
        joint, R, p = _joint_frame(robot, robot.model.getFrameId(link, pin.BODY))
        on = sp.link_index == li
        for g in np.unique(sp.geom[on]):
            sel = on & (sp.geom == g)
            geoms.append((joint, li, sp.centers[sel] @ R.T + p, sp.radii[sel]))
    L = len(robot.links)
    for h, held in enumerate(getattr(scene, "held", ())):
        hg = held_geometry(robot, held)
        joint, R, p = _joint_frame(robot, robot.model.getFrameId(robot.links[hg.link_index], pin.BODY))
        geoms.append((joint, L + h, np.asarray(hg.centers) @ R.T + p, hg.radii))
    obstacles = []
    codes = {"box": fk.BOX, "cylinder": fk.CYLINDER, "sphere": fk.SPHERE, "capsule": fk.CAPSULE, "mesh": fk.BOX}
    for ob in scene.obstacles:
        if ob.type not in codes:
            raise StateDimensionError(f"obstacle type {ob.type!r} has no compiled field distance")
        w, x, y, z = ob.quat_wxyz
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        p = np.asarray(ob.pos, dtype=float)
        if ob.type == "mesh":  # the box of its vertices, in its frame
            centre, half = ob.local_bounds()
            p, size = p + R @ centre, np.asarray(half, dtype=float)
        else:
            size = np.asarray(ob.mujoco_size(), dtype=float)
        obstacles.append((codes[ob.type], R, p, size))
    ee_joint, ee_R, ee_p = _joint_frame(robot, robot.ee_frame_id)
    return fk.pack_field(chain, ee_joint, ee_R, ee_p, geoms, obstacles, L + len(getattr(scene, "held", ())),
                         robot.dof)


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of two ``(N, 3)`` arrays (cheaper than ``np.cross`` for small N)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


__all__ = ["FIELD_KINDS", "ArmAPF", "ArmPotentialField", "field_pack"]
