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
    first collision. Every coarse interval that ends at a state nearer than
    the margin to an obstacle is then certified by conservative advancement:
    no point of the arm moves faster than ``speed_bound(q1 - q0)`` metres per
    radian (a bound from the kinematic chain, :func:`joint_radii`), so a state
    with clearance ``c`` proves the motion free for ``c / speed`` rad on each
    side; new states are checked at the frontier until the interval is
    covered (steps of at least ``resolution * MIN_STEP_FACTOR``). Intervals
    between two states farther than the margin are trusted, as in any
    discretised check: the arm would have to move more than the margin within
    half a coarse step to hit something. With ``certified=True`` the coarse
    step shrinks to ``2 * margin / speed`` so that those intervals are
    certified too. A motion check with an explicit ``resolution`` finer than
    the space's (the independent check) checks exactly that grid. Self-collision
    pairs are checked at the sampled states only.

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

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from manip_planner.collision import CollisionChecker, ProximityModel
from manip_planner.errors import StateDimensionError, check_positive
from manip_planner.robots import Robot, load_robot
from manip_planner.scenes import Scene, load_scene
from manip_planner.space import APFParams, SpaceBase

#: Smallest conservative-advancement step near obstacles, as a fraction of the space's resolution.
MIN_STEP_FACTOR = 1.0 / 64.0
_KIN, _COLL = mujoco.mj_kinematics, mujoco.mj_collision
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

    task_weight: float = 1.0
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
        certified: certify every motion against the obstacles by conservative
            advancement (slower), not only the parts near obstacles.

    A space owns MuJoCo and Pinocchio data that every check reuses: use one
    space per thread (or process).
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
        certified: bool = False,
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
        self._lo, self._hi = (self.lower - 1e-9).tolist(), (self.upper + 1e-9).tolist()
        self._custom_is_valid = type(self)._is_valid is not ArmSpace._is_valid
        self._near_grid: list[tuple[int, float]] = []
        self._proximity: dict[float, ProximityModel] = {}
        self._pin_data = robot.model.createData()
        self._ee_data = robot.model.createData()
        self._target_data = robot.model.createData()
        self._jac_key: bytes | None = None
        self._jac: np.ndarray | None = None
        self._ee_key: bytes | None = None
        self._ee: tuple | None = None
        self._target_cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._rep_cache: dict[tuple[bytes, float], np.ndarray] = {}
        self._clearances: dict[bytes, float] = {}
        self.certified = bool(certified)
        self.joint_radii = joint_radii(robot)
        self._link_mask = self._support_masks()
        self._rho2 = self.apf.orientation_scale**2
        self.apf_calls = 0
        self.proximity_model(self._apf_params.influence_radius)  # built now, not inside the first query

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
                raise UnknownNameError(f"{self.robot.name} configuration", value, names)
            return self.robot.configurations[value].copy()
        return self.validate_state(value, what)

    def named_configurations(self) -> dict[str, np.ndarray]:
        """Every named configuration usable here (robot's, overridden by the scene's)."""
        out = {k: v.copy() for k, v in self.robot.configurations.items()}
        out.update({k: np.asarray(v, dtype=float) for k, v in self.scene.named_configurations(self.robot.name).items()})
        return out

    # --------------------------------------------------------------- validity
    def _clearance(self, q: np.ndarray) -> float:
        """Lower bound of the distance (m) from the arm to the obstacles at ``q``, capped at the margin;
        negative when ``q`` collides (with an obstacle, itself, or when the base is inside an obstacle). Not counted."""
        self._qpos[:] = q
        m, d = self._m, self._d
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        if not self._static_ok:
            return -1.0
        if d.ncon == 0:
            return self.safety_margin
        return float(d.contact.dist.min())

    def _remember(self, q: np.ndarray, clearance: float) -> None:
        cache = self._clearances
        if len(cache) > _CACHE_LIMIT:
            cache.clear()
        cache[np.asarray(q, dtype=float).tobytes()] = clearance

    def _in_bounds(self, q: np.ndarray) -> bool:
        # plain Python on 6-7 floats is faster than NumPy's ufunc dispatch here
        for x, lo, hi in zip(q.tolist(), self._lo, self._hi):
            if not lo <= x <= hi:
                return False
        return True

    def _is_valid(self, q: np.ndarray) -> bool:
        if not isinstance(q, np.ndarray):
            q = np.asarray(q, dtype=float)
        if not self._in_bounds(q):
            return False
        c = self._clearance(q)
        if c >= 0.0:
            self._remember(q, c)
        return c >= 0.0

    def is_valid(self, q: np.ndarray) -> bool:
        """True when ``q`` is inside the joint limits and collision-free (counted); the inlined
        equivalent of ``SpaceBase.is_valid`` -> ``_is_valid``, one state being the unit of cost."""
        if self._custom_is_valid:  # a subclass refines _is_valid: keep the documented route
            return SpaceBase.is_valid(self, q)
        self._state_checks += 1
        if not isinstance(q, np.ndarray):
            q = np.asarray(q, dtype=float)
        for x, lo, hi in zip(q.tolist(), self._lo, self._hi):
            if not lo <= x <= hi:
                return False
        d = self._d
        self._qpos[:] = q
        _KIN(self._m, d)
        _COLL(self._m, d)
        if not self._static_ok:
            return False
        if d.ncon == 0:
            c = self.safety_margin
        else:
            c = float(d.contact.dist.min())
            if c < 0.0:
                return False
        cache = self._clearances
        if len(cache) > _CACHE_LIMIT:
            cache.clear()
        cache[q.tobytes()] = c
        return True

    def _are_valid(self, qs: np.ndarray) -> bool:
        """Check rows in order and stop at the first collision.

        Appends ``(row, clearance)`` of each near row (closer than the margin) to ``_near_grid``.
        """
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
                c = d.contact.dist.min()
                if c < 0.0:
                    self._state_checks += n
                    return False
                self._near_grid.append((n - 1, float(c)))
        self._state_checks += n
        return True

    def states_valid(self, qs: np.ndarray) -> bool:
        """True when every row of ``qs`` (``(N, dof)``, within the bounds) is collision-free; rows are
        checked in order and counted, stopping at the first collision."""
        qs = np.asarray(qs, dtype=float)
        if qs.ndim != 2 or qs.shape[1] != self.dof:
            raise StateDimensionError(f"states must be an (N, {self.dof}) array, got shape {qs.shape}")
        if np.any(qs < self.lower - 1e-9) or np.any(qs > self.upper + 1e-9):
            return False
        self._near_grid.clear()
        ok = self._are_valid(qs)
        self._near_grid.clear()
        return ok

    def speed_bound(self, direction: np.ndarray) -> float:
        """Largest speed (m per rad of joint-space motion) of any point of the arm's geometry along ``direction``.

        ``sum_i r_i |u_i|`` for the unit direction ``u``, where ``r_i`` bounds the
        distance from joint ``i``'s axis of every geometry it moves (:attr:`joint_radii`).
        """
        u = np.abs(direction)
        n = math.sqrt(float(u @ u))
        return float(self.joint_radii @ u) / n if n > 0 else 0.0

    def is_motion_valid(self, q0: np.ndarray, q1: np.ndarray, resolution: float | None = None) -> bool:
        """True when ``q0 -> q1`` is free; ``q0`` is assumed valid.

        With ``resolution=None`` (planning) the motion is checked at the space's
        resolution, and every coarse interval next to a state nearer than the
        safety margin to an obstacle is certified by conservative advancement (see
        the module docstring). An explicit ``resolution`` finer than the space's
        checks exactly that grid (the independent check).
        """
        self._motion_checks += 1
        q0 = np.asarray(q0, dtype=float)
        q1 = np.asarray(q1, dtype=float)
        near = self._near_grid
        near.clear()
        if not self._in_bounds(q1) or not self._are_valid(q1[None, :]):
            return False
        margin = self.safety_margin
        c1 = near[0][1] if near else margin
        self._remember(q1, c1)
        near.clear()
        explicit = resolution is not None and resolution < self.resolution
        res = self.resolution if resolution is None else resolution
        diff = q1 - q0
        length = math.sqrt(float(diff @ diff))
        if length == 0.0:
            return True
        speed = self.speed_bound(diff)
        if self.certified and not explicit and speed > 0:
            res = min(res, 2.0 * margin / speed)
        states = self.motion_states(q0, q1, res)
        if not self._are_valid(states):
            return False
        if explicit:
            return True
        c0 = self._clearances.get(q0.tobytes())
        if c0 is None:
            self._state_checks += 1
            c0 = self._clearance(q0)
            if c0 < 0.0:
                return False
            self._remember(q0, c0)
        if not near and c0 >= margin and c1 >= margin:
            return True
        # certify the coarse intervals next to near states by conservative advancement
        n = len(states) + 1
        clear = np.full(n + 1, margin)
        clear[0], clear[n] = c0, c1
        order = self._orders[n]
        for i, c in near:
            clear[order[i]] = c
        h = length / n  # arc length of one coarse interval, rad
        min_step = self.resolution * MIN_STEP_FACTOR
        for k in np.flatnonzero((clear[:-1] < margin) | (clear[1:] < margin)):
            frontier = k * h + clear[k] / speed
            end = (k + 1) * h - clear[k + 1] / speed
            while frontier < end:
                c = self._clearance(q0 + (frontier / length) * diff)
                self._state_checks += 1
                if c < 0.0:
                    return False
                frontier += max(c / speed, min_step)
        return True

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

    def apf_force(
        self,
        q: np.ndarray,
        target: np.ndarray,
        params: APFParams,
        goal: np.ndarray | None = None,
        goal_weight: float = 1.0,
    ) -> np.ndarray:
        """``C * att(target) [+ C * w * att(goal)] + K * unit(rep)``, as :meth:`SpaceBase.apf_force` (fewer array operations)."""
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
        prox = self.proximity_model(float(influence_radius)).query(q)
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

    # ------------------------------------------------------------------ misc
    def clearance_pairs(self, q: np.ndarray, radius: float) -> int:
        """Number of (link geom, obstacle) pairs within ``radius`` m at ``q`` (for tests and reports)."""
        return self.proximity_model(radius).query(np.asarray(q, dtype=float)).size


def joint_radii(robot: Robot) -> np.ndarray:
    """Per arm joint, a bound (m) on the distance from its axis of any collision geometry it moves (cached per robot)."""
    return _joint_radii(robot).copy()


@functools.lru_cache(maxsize=32)
def _joint_radii(robot: Robot) -> np.ndarray:
    """Per arm joint, a bound (m) on the distance from its axis of any collision geometry it moves.

    By the triangle inequality along the chain: the distances between
    consecutive joint anchors (constant), plus the distance from the last
    joint's anchor to the geom's centre, plus the geom's bounding radius.
    """
    m = robot.mj_spec().compile()
    d = mujoco.MjData(m)
    d.qpos[:] = robot.configurations.get("home", np.clip(np.zeros(robot.dof), robot.lower, robot.upper))
    mujoco.mj_kinematics(m, d)
    joint_of_body: dict[int, list[int]] = {}
    for j in range(m.njnt):
        joint_of_body.setdefault(int(m.jnt_bodyid[j]), []).append(j)
    radii = np.zeros(m.njnt)
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
            radii[j] = 1.0  # every point moves 1 m per m
    for g in range(m.ngeom):
        chain, b = [], int(m.geom_bodyid[g])
        while b > 0:
            chain.extend(joint_of_body.get(b, []))
            b = int(m.body_parentid[b])
        chain.sort()
        if not chain:
            continue
        tail = float(np.linalg.norm(d.geom_xpos[g] - d.xanchor[chain[-1]]) + m.geom_rbound[g])
        links = [float(np.linalg.norm(d.xanchor[chain[k + 1]] - d.xanchor[chain[k]])) for k in range(len(chain) - 1)]
        for idx, j in enumerate(chain):
            if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_SLIDE:
                radii[j] = max(radii[j], sum(links[idx:]) + tail)
    adr = [m.joint(n).id for n in robot.joint_names]
    return radii[adr]


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of two ``(N, 3)`` arrays (cheaper than ``np.cross`` for small N)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


__all__ = ["ArmAPF", "ArmSpace", "MIN_STEP_FACTOR", "joint_radii"]
