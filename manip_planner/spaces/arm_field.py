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

from manip_planner.robot.apf_defaults import FALLBACK as APF_FALLBACK
from manip_planner.collision.mujoco import ProximityModel
from manip_planner.errors import check_positive
from manip_planner.robot.loader import Robot
from manip_planner.scene.scene import Scene
from manip_planner.spaces.base import APFParams
from manip_planner.collision.contacts import ContactRules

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

    Holds Pinocchio data and small caches keyed by the exact state (pure caches:
    the same input always gives the same output). Use one field per thread.
    """

    def __init__(self, robot: Robot, scene: Scene, params: APFParams, apf: ArmAPF) -> None:
        self.robot, self.scene = robot, scene
        self.params, self.apf = params, apf
        self.dof = robot.dof
        self._proximity: dict[float, ProximityModel] = {}
        self._pin_data = robot.model.createData()
        self._ee_data = robot.model.createData()
        self._target_data = robot.model.createData()
        self._jac_key: bytes | None = None
        self._jac: np.ndarray | None = None
        self._ee_key: bytes | None = None
        self._ee: tuple | None = None
        self._target_cache: dict[bytes, tuple[list[float], list[list[float]]]] = {}
        self._rep_cache: dict[tuple[bytes, float], np.ndarray] = {}
        self._link_mask = self._support_masks()
        self.rules = ContactRules(robot, scene)
        self._rules_any = self.rules.any
        self._rho2 = self.apf.orientation_scale**2
        self.apf_calls = 0
        self.proximity_model(params.influence_radius)  # built now, not inside the first query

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
        """End-effector Jacobian (LOCAL_WORLD_ALIGNED, 6 x dof), position and rotation at ``q``; cached for the last ``q``."""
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



def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of two ``(N, 3)`` arrays (cheaper than ``np.cross`` for small N)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


__all__ = ["ArmAPF", "ArmPotentialField"]
