"""Joint-space planning space of an arm: MuJoCo collision checks and task-space APF through Pinocchio.

Validity
    A state is valid when it is inside the joint limits and no allowed pair
    (robot-obstacle, or a self pair not filtered by the SRDF / adjacency)
    penetrates. One check is ``mj_kinematics`` + ``mj_collision`` on a model
    whose obstacle geoms carry a small ``safety_margin`` (m), so the same call
    also says whether the robot is *near* an obstacle (closer than the margin).

Motions
    ``q0 -> q1`` is checked at the space's joint-space ``resolution`` (rad),
    end state first, then the interior in bisection order, stopping at the
    first collision. Where a checked state is near an obstacle, the states of
    the finer grid used by the independent check (``resolution *
    REFINE_FACTOR``) within one coarse step of it are checked as well.
    Between two states that are both farther than the margin from every
    obstacle, the robot would have to move more than the margin within half a
    coarse step to hit something, so planned motions pass the finer check
    essentially always (the rate is measured in the benchmarks). A motion
    check with an explicit ``resolution`` finer than the space's (the
    independent check) checks exactly that grid.

APF
    Repulsion: one ``mj_collision`` call on a second model with obstacle
    margins equal to R returns every (link geom, obstacle) pair nearer than R,
    with its nearest points; each pair pushes its robot point away from the
    obstacle with Khatib's magnitude ``(1/d - 1/R) / d^2``, mapped to joint
    space by the transpose of the point's Jacobian (Pinocchio). Attraction:
    the end effector is pulled toward the target configuration's end-effector
    pose (``J_ee^T e``, position and orientation), blended with the
    joint-space direction to the target so that the tree still reaches the
    exact configuration. Both are unit vectors; ``SpaceBase.apf_force``
    combines them with the gains C and K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from manip_planner.collision import COLLIDING, NEAR, CollisionChecker, ProximityModel
from manip_planner.errors import check_positive
from manip_planner.query import VERIFY_RESOLUTION_FACTOR
from manip_planner.robots import Robot, load_robot
from manip_planner.scenes import Scene, load_scene
from manip_planner.space import APFParams, SpaceBase, unit

#: Refinement grid near obstacles, as a fraction of the space's resolution (the independent check's grid).
REFINE_FACTOR = VERIFY_RESOLUTION_FACTOR
#: Entries kept in the per-state APF caches before they are cleared.
_CACHE_LIMIT = 50_000


@dataclass(frozen=True)
class ArmAPF:
    """Arm-specific APF settings (the gains C, K and R are in :class:`APFParams`).

    Attributes:
        task_weight: weight of the end-effector attraction relative to the
            joint-space attraction (weight 1); 0 gives a pure joint-space attraction.
        orientation_scale: metres of end-effector position error worth one
            radian of orientation error, m/rad.
        links: links whose geometry is repelled (``None``: the robot's APF links).
        min_distance: distances below this (m) count as this in the repulsion magnitude.
    """

    task_weight: float = 0.5
    orientation_scale: float = 0.1
    links: tuple[str, ...] | None = None
    min_distance: float = 1e-3

    def __post_init__(self) -> None:
        check_positive("task_weight", self.task_weight, allow_zero=True)
        check_positive("orientation_scale", self.orientation_scale)
        check_positive("min_distance", self.min_distance)


class ArmSpace(SpaceBase):
    """Joint space of ``robot`` among ``scene``'s obstacles.

    Args:
        robot, scene: a :class:`Robot` / :class:`Scene` or their names.
        resolution: joint-space motion-check step, rad (default: the robot's).
        step_size: default planner step, rad (default: the robot's).
        safety_margin: distance to an obstacle below which motions are refined, m (default: the robot's).
        apf_params: default gains C, K and radius R (m) (default: the robot's).
        apf: arm APF settings (default: the robot's).
    """

    def __init__(
        self,
        robot: Robot | str,
        scene: Scene | str,
        *,
        resolution: float | None = None,
        step_size: float | None = None,
        safety_margin: float | None = None,
        apf_params: APFParams | None = None,
        apf: ArmAPF | None = None,
    ) -> None:
        robot = load_robot(robot) if isinstance(robot, str) else robot
        scene = load_scene(scene) if isinstance(scene, str) else scene
        desc = robot.description
        super().__init__(
            robot.lower,
            robot.upper,
            desc.resolution if resolution is None else resolution,
            desc.step_size if step_size is None else step_size,
        )
        self.robot, self.scene = robot, scene
        self.name = f"{robot.name}/{scene.name}"
        self.safety_margin = check_positive("safety_margin", desc.safety_margin if safety_margin is None else safety_margin)
        d = desc.apf
        self._apf_params = apf_params or APFParams(d.attraction_gain, d.repulsion_gain, d.influence_radius)
        self.apf = apf or ArmAPF(d.task_weight, d.orientation_scale, d.links)
        self.checker = CollisionChecker(robot, scene, margin=self.safety_margin)
        self._m, self._d, self._qpos = self.checker.model, self.checker.data, self.checker._qpos
        self._static_ok = not self.checker.static_contacts
        self._near = False
        self._near_grid: list[float] = []
        self._proximity: dict[float, ProximityModel] = {}
        self._pin_data = robot.model.createData()
        self._target_data = robot.model.createData()
        self._kin_key: bytes | None = None
        self._kin: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._target_cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._rep_cache: dict[tuple[bytes, float], np.ndarray] = {}
        self._near_states: set[bytes] = set()
        self._link_mask = self._support_masks()
        self._rho2 = self.apf.orientation_scale**2
        self.apf_calls = 0

    # ----------------------------------------------------------------- naming
    def coordinate_name(self, i: int) -> str:
        return self.robot.joint_names[i]

    def default_apf_params(self) -> APFParams:
        return self._apf_params

    @property
    def dof_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    def configuration(self, value: object, what: str = "configuration") -> np.ndarray:
        """A named configuration (scene's for this robot, then the robot's) or checked joint values.

        Raises:
            UnknownNameError: unknown name; the message lists the valid names.
            InvalidStateError: wrong length, NaN, or outside the joint limits.
        """
        if isinstance(value, str):
            scene_named = self.scene.named_configurations(self.robot.name)
            if value in scene_named:
                return self.validate_state(scene_named[value], f"{what} {value!r}")
            if value not in self.robot.configurations:
                from manip_planner.errors import UnknownNameError

                names = set(scene_named) | set(self.robot.configurations)
                raise UnknownNameError(f"{self.robot.name} configuration in scene {self.scene.name!r}", value, names)
            return self.robot.configurations[value].copy()
        return self.validate_state(value, what)

    def named_configurations(self) -> dict[str, np.ndarray]:
        """Every named configuration usable here (robot's, overridden by the scene's)."""
        out = {k: v.copy() for k, v in self.robot.configurations.items()}
        out.update({k: np.asarray(v, dtype=float) for k, v in self.scene.named_configurations(self.robot.name).items()})
        return out

    # --------------------------------------------------------------- validity
    def _classify(self, q: np.ndarray) -> int:
        """FREE / NEAR / COLLIDING of one state (not counted)."""
        self._qpos[:] = q
        m, d = self._m, self._d
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        if d.ncon == 0:
            return COLLIDING if not self._static_ok else 0
        if not self._static_ok or d.contact.dist.min() < 0.0:
            return COLLIDING
        return NEAR

    def _is_valid(self, q: np.ndarray) -> bool:
        c = self._classify(q)
        if c == NEAR:
            self._remember_near(q)
        return c != COLLIDING

    def _remember_near(self, q: np.ndarray) -> None:
        if len(self._near_states) > _CACHE_LIMIT:
            self._near_states.clear()
        self._near_states.add(np.asarray(q, dtype=float).tobytes())

    def _are_valid(self, qs: np.ndarray) -> bool:
        """Check rows in order and stop at the first collision; appends the indices of near rows to ``_near_grid``."""
        if not self._static_ok:
            if len(qs):
                self._state_checks += 1
                return False
            return True
        m, d, qpos = self._m, self._d, self._qpos
        kin, coll = mujoco.mj_kinematics, mujoco.mj_collision
        n = 0
        for q in qs:
            qpos[:] = q
            kin(m, d)
            coll(m, d)
            n += 1
            if d.ncon:
                if d.contact.dist.min() < 0.0:
                    self._state_checks += n
                    return False
                self._near_grid.append(n - 1)
        self._state_checks += n
        return True

    def is_motion_valid(self, q0: np.ndarray, q1: np.ndarray, resolution: float | None = None) -> bool:
        """True when ``q0 -> q1`` is free; ``q0`` is assumed valid.

        With ``resolution=None`` (planning) the motion is checked at the space's
        resolution and refined near obstacles (see the module docstring); an
        explicit ``resolution`` finer than the space's checks exactly that grid.
        """
        self._motion_checks += 1
        q0 = np.asarray(q0, dtype=float)
        q1 = np.asarray(q1, dtype=float)
        near = self._near_grid
        near.clear()
        if not self._are_valid(q1[None, :]):
            return False
        end_near = bool(near)
        if end_near:
            self._remember_near(q1)
        near.clear()
        res = self.resolution if resolution is None else resolution
        states = self.motion_states(q0, q1, res)
        if not self._are_valid(states):
            return False
        if res < self.resolution:
            return True
        start_near = q0.tobytes() in self._near_states
        if not (near or end_near or start_near):
            return True
        # refine on the finer grid within one coarse step of each near state
        n = len(states) + 1
        t_near = [float(self._orders[n][i]) / n for i in near] if n > 1 else []
        if end_near:
            t_near.append(1.0)
        if start_near:
            t_near.append(0.0)
        fine = self.motion_states(q0, q1, res * REFINE_FACTOR)
        nf = len(fine) + 1
        if nf <= 1:
            return True
        tf = self._orders[nf] / nf
        t_near_arr = np.asarray(t_near)
        close = np.abs(tf[:, None] - t_near_arr[None, :]).min(axis=1) < 1.0 / n + 1e-12
        return self._are_valid(fine[close])

    def explain(self, q: np.ndarray) -> str:
        """Names of the pairs in collision at ``q`` ("" when free); for messages."""
        return self.checker.explain(np.asarray(q, dtype=float))

    # --------------------------------------------------------------------- APF
    def _support_masks(self) -> np.ndarray:
        """``(n_links, dof)``: which joints move each link."""
        model = self.robot.model
        mask = np.zeros((len(self.robot.links), self.dof), dtype=bool)
        for i, link in enumerate(self.robot.links):
            for j in model.supports[self.robot.link_joint[link]]:
                if j > 0:
                    mask[i, model.idx_vs[j]] = True
        return mask

    def _kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio at ``q``: joint Jacobians (WORLD, 6 x dof), EE position, EE rotation; cached for the last q."""
        key = q.tobytes()
        if key != self._kin_key:
            model, data = self.robot.model, self._pin_data
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacement(model, data, self.robot.ee_frame_id)
            M = data.oMf[self.robot.ee_frame_id]
            self._kin = (data.J, M.translation, M.rotation)
            self._kin_key = key
        return self._kin

    def _target_pose(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = target.tobytes()
        pose = self._target_cache.get(key)
        if pose is None:
            model, data = self.robot.model, self._target_data
            pin.forwardKinematics(model, data, target)
            pin.updateFramePlacement(model, data, self.robot.ee_frame_id)
            M = data.oMf[self.robot.ee_frame_id]
            pose = (np.array(M.translation), np.array(M.rotation))
            if len(self._target_cache) > _CACHE_LIMIT:
                self._target_cache.clear()
            self._target_cache[key] = pose
        return pose

    def ee_attraction(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """``J_ee(q)^T e``: the joint-space image of the end-effector pose error toward ``target``'s EE pose (raw).

        ``e`` stacks the position error (m) and ``orientation_scale^2`` times the
        rotation error (rad, world axes).
        """
        q = np.asarray(q, dtype=float)
        J, p, R = self._kinematics(q)
        pt, Rt = self._target_pose(np.asarray(target, dtype=float))
        dp = pt - p
        rot_err = pin.log3(Rt @ R.T)
        # Pinocchio's WORLD Jacobian gives the velocity of the point at the world origin:
        # v_ee = v_o + w x p, so (v_ee . dp) = v_o . dp + w . (p x dp)
        wrench = np.empty(6)
        wrench[:3] = dp
        wrench[3:] = _cross3(p, dp) + self._rho2 * rot_err
        return J.T @ wrench

    def attraction(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Unit blend of the joint-space direction to ``target`` and the EE attraction (weight ``task_weight``)."""
        q = np.asarray(q, dtype=float)
        target = np.asarray(target, dtype=float)
        joint = _unit(target - q)
        if self.apf.task_weight == 0.0 or not joint.any():
            return joint
        return _unit(joint + self.apf.task_weight * _unit(self.ee_attraction(q, target)))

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
        prox = self.proximity_model(float(influence_radius)).query(q)
        if prox.size == 0:
            tau = np.zeros(self.dof)
        else:
            R = float(influence_radius)
            d = np.maximum(prox.dist, self.apf.min_distance)
            mag = np.maximum(1.0 / d - 1.0 / R, 0.0) / d**2
            F = mag[:, None] * prox.away
            J, _, _ = self._kinematics(q)
            Jv, Jw = J[:3], J[3:]
            # F . (v_k + w_k x p) = F . v_k + w_k . (p x F), for the joints k that move the point's link
            A = F @ Jv + _cross_rows(prox.points, F) @ Jw
            tau = (A * self._link_mask[prox.links]).sum(axis=0)
        if len(self._rep_cache) > _CACHE_LIMIT:
            self._rep_cache.clear()
        self._rep_cache[key] = tau
        return tau

    # ------------------------------------------------------------------ misc
    def clearance_pairs(self, q: np.ndarray, radius: float) -> int:
        """Number of (link geom, obstacle) pairs within ``radius`` m at ``q`` (for tests and reports)."""
        return self.proximity_model(radius).query(np.asarray(q, dtype=float)).size


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (cheaper than ``np.cross`` for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of two ``(N, 3)`` arrays."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    n = math.sqrt(float(v @ v))
    return v / n if n > 0.0 else v * 0.0


__all__ = ["ArmAPF", "ArmSpace", "REFINE_FACTOR"]
