"""Playback: execute a trajectory in MuJoCo and report what happened.

Two modes, chosen by the settings object:

* :class:`PDPlayback` (default): physics. Position servos on the arm joints
  (gains from each joint's inertia at the start configuration, for a chosen
  natural frequency), gravity compensation, and feed-forward terms for the
  reference velocity and acceleration folded into the servo targets, so that
  the servo's whole command (PD plus feed-forward) is one actuator force, which
  MuJoCo clamps to the joint's actuator force range: MuJoCo's URDF import sets
  that range to the URDF's effort limit. Gravity compensation is not part of
  it: it is a passive force (MuJoCo's body ``gravcomp``) added on top, so the
  total joint torque can exceed the effort limit by the gravity torque. The
  obstacles are solid. The report gives the executed joint trajectory and the
  largest tracking error.
* :class:`KinematicPlayback`: the reference is written to ``qpos`` at every
  simulation step and only kinematics and collision run (tracking error 0).

In both, every contact MuJoCo finds at a step is recorded; contacts between
the robot and an obstacle must not happen for a collision-free trajectory,
except those the scene allows (``scene.allowed``, at the executed state: see
:class:`~manip_planner.collision.contacts.ContactRules`), which are recorded as
allowed and counted apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from manip_planner.collision.mujoco import GeomIndex, build_spec, qpos_addresses
from manip_planner.collision.contacts import ContactRules
from manip_planner.query.budget import CancelToken
from manip_planner.errors import check_positive
from manip_planner.robot.loader import Robot
from manip_planner.scene.scene import Scene
from manip_planner.execution.trajectory import Trajectory


#: Tracking error (rad) above which a playback is poor: ``plan`` warns, and suites fail a query by default.
MAX_TRACKING_ERROR = 0.02

#: Playback steps between two looks at the cancel token.
CANCEL_POLL_STEPS = 256


@dataclass(frozen=True)
class PDPlayback:
    """Physics playback with position servos.

    The servos stand for the robot's joint controllers, which compensate the joints' own friction and
    damping: the model's passive ``damping`` and ``frictionloss`` of the arm joints (the xArm7's URDF gives
    2 to 10 N m s/rad and 1 N m, more than a servo tuned to a 1.4e-4 kg m^2 wrist can overcome) are not simulated.

    Attributes:
        timestep: simulation step, s.
        natural_frequency: servo bandwidth, rad/s (kp = I w^2, kv = 2 zeta I w per joint).
        damping_ratio: zeta.
        settle_time: seconds simulated after the trajectory ends, holding its last position.
    """

    timestep: float = 0.002
    natural_frequency: float = 60.0
    damping_ratio: float = 1.0
    settle_time: float = 0.2

    def __post_init__(self) -> None:
        check_positive("timestep", self.timestep)
        check_positive("natural_frequency", self.natural_frequency)
        check_positive("damping_ratio", self.damping_ratio)
        check_positive("settle_time", self.settle_time, allow_zero=True)


@dataclass(frozen=True)
class KinematicPlayback:
    """Kinematic replay at the simulation step.

    Attributes:
        timestep: step, s.
    """

    timestep: float = 0.002

    def __post_init__(self) -> None:
        check_positive("timestep", self.timestep)


@dataclass(frozen=True)
class ContactEvent:
    """A contact seen during playback: time (s), the two names, signed distance (m); ``allowed``: a robot-obstacle
    contact the scene allows at that state (not a collision)."""

    time: float
    geom1: str
    geom2: str
    dist: float
    with_obstacle: bool
    allowed: bool = False


@dataclass(frozen=True)
class PlaybackReport:
    """What a playback produced.

    Attributes:
        mode: ``"pd"`` or ``"kinematic"``.
        times: ``(S,)`` simulation times, s.
        positions: ``(S, dof)`` executed joint positions, rad.
        reference: ``(S, dof)`` commanded positions, rad.
        max_tracking_error: largest ``|q - q_ref|`` over joints and time, rad.
        final_error: ``|q - q_goal|`` (max over joints) at the end, rad.
        contacts: every contact seen (first occurrence of each pair only), in time order.
        obstacle_contacts: number of steps with a robot-obstacle contact the scene does not allow.
        self_contacts: number of steps with a self contact.
        allowed_contacts: number of steps with a contact the scene allows (and no other obstacle contact counted).
        cancelled: the playback was stopped by a cancel token; the arrays end at that step.
    """

    mode: str
    times: np.ndarray
    positions: np.ndarray
    reference: np.ndarray
    max_tracking_error: float
    final_error: float
    contacts: tuple[ContactEvent, ...] = field(default=())
    obstacle_contacts: int = 0
    self_contacts: int = 0
    allowed_contacts: int = 0
    cancelled: bool = False

    @property
    def collision_free(self) -> bool:
        """True when the robot touched no obstacle."""
        return self.obstacle_contacts == 0

    def summary(self) -> dict[str, object]:
        """A JSON-ready summary (no per-step arrays)."""
        return {
            "mode": self.mode,
            "duration_s": float(self.times[-1]) if len(self.times) else 0.0,
            "steps": int(len(self.times)),
            "max_tracking_error": self.max_tracking_error,
            "final_error": self.final_error,
            "contacts": [
                {"time": c.time, "geom1": c.geom1, "geom2": c.geom2, "dist": c.dist, "with_obstacle": c.with_obstacle,
                 "allowed": c.allowed}
                for c in self.contacts
            ],
            "obstacle_contact_steps": self.obstacle_contacts,
            "self_contact_steps": self.self_contacts,
            "allowed_contact_steps": self.allowed_contacts,
        }


class Player:
    """A MuJoCo model of ``robot`` in ``scene`` for playback (build once, play many trajectories).

    The model is built from the same spec as the collision checker (same
    filtering, exact obstacle geometry), plus position actuators and gravity
    compensation for :class:`PDPlayback`.
    """

    def __init__(self, robot: Robot, scene: Scene, settings: PDPlayback | KinematicPlayback = PDPlayback()) -> None:
        self.robot, self.scene, self.settings = robot, scene, settings
        spec = build_spec(robot, scene, obstacle_margin=0.0, self_collision=True)
        spec.option.timestep = settings.timestep
        if isinstance(settings, PDPlayback):
            spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
            for body in spec.bodies:
                if body.name != "world":
                    body.gravcomp = 1.0
            for j in robot.joint_names:
                act = spec.add_actuator()
                act.name = f"servo:{j}"
                act.target = j
                act.trntype = mujoco.mjtTrn.mjTRN_JOINT
                act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
                act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        if isinstance(settings, PDPlayback):  # the joint controllers compensate friction and damping
            for j in robot.joint_names:
                dof = self.model.jnt_dofadr[self.model.joint(j).id]
                self.model.dof_damping[dof] = 0.0
                self.model.dof_frictionloss[dof] = 0.0
        self.index = GeomIndex(robot, scene, self.model)
        self.rules = ContactRules(robot, scene) if getattr(scene, "allowed", ()) else None
        self._adr = qpos_addresses(robot, self.model)
        self._dof_adr = np.array([self.model.jnt_dofadr[self.model.joint(n).id] for n in robot.joint_names])

    def _set_gains(self, q0: np.ndarray, s: PDPlayback) -> np.ndarray:
        """Servo gains of ``s`` for the inertia at ``q0``; returns the per-joint inertia (kg m^2)."""
        m, d = self.model, self.data
        d.qpos[self._adr] = q0
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        inertia = np.diag(M)[self._dof_adr] + m.dof_armature[self._dof_adr]
        w, z = s.natural_frequency, s.damping_ratio
        for i in range(len(self._adr)):
            kp = inertia[i] * w * w
            kv = 2.0 * z * inertia[i] * w
            m.actuator_gainprm[i, 0] = kp
            m.actuator_biasprm[i, :3] = (0.0, -kp, -kv)
        return inertia

    def play(self, trajectory: Trajectory, cancel: "CancelToken | None" = None) -> PlaybackReport:
        """Execute ``trajectory`` from its first position, at rest.

        ``cancel`` is polled every :data:`CANCEL_POLL_STEPS` steps; once it is set the playback
        stops and the report (``cancelled=True``) covers the steps done.
        """
        if trajectory.dof != self.robot.dof:
            raise ValueError(f"trajectory has {trajectory.dof} joints; {self.robot.name} has {self.robot.dof}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        dt = self.settings.timestep
        settings = self.settings
        pd = isinstance(settings, PDPlayback)
        settle = settings.settle_time if isinstance(settings, PDPlayback) else 0.0
        n = int(np.ceil((trajectory.duration + settle) / dt - 1e-9)) + 1
        times = np.arange(n) * dt
        ref = trajectory.sample(1.0 / dt) if trajectory.duration > 0 else trajectory
        def ref_at(k: int, order: int) -> np.ndarray:
            arr = (ref.positions, ref.velocities, ref.accelerations)[order]
            return arr[min(k, len(arr) - 1)] if order == 0 or k < len(arr) else np.zeros(self.robot.dof)

        q0 = trajectory.positions[0]
        if isinstance(settings, PDPlayback):
            self._set_gains(q0, settings)
        d.qpos[self._adr] = q0
        d.qvel[:] = 0.0
        positions = np.empty((n, self.robot.dof))
        reference = np.empty((n, self.robot.dof))
        contacts: dict[tuple[int, int], ContactEvent] = {}
        obstacle_steps = self_steps = allowed_steps = 0
        qacc = np.zeros(m.nv)
        ff = np.zeros(m.nv)
        if pd:
            kp = m.actuator_gainprm[: self.robot.dof, 0].copy()
            kv = -m.actuator_biasprm[: self.robot.dof, 2].copy()
        cancelled = False
        for k in range(n):
            if cancel is not None and k % CANCEL_POLL_STEPS == 0 and cancel.cancelled:
                cancelled, n = True, k
                positions, reference, times = positions[:k], reference[:k], times[:k]
                break
            qr = ref_at(k, 0)
            if pd:
                # the servo command, feed-forward included, goes through the joint's actuator force range
                # (the URDF effort limit); gravity compensation is a passive force outside it:
                # kp (q_r - q) + kv (v_r - v) + M a_r  ==  servo with target q_r + (kv v_r + M a_r) / kp
                vr, ar = ref_at(k, 1), ref_at(k, 2)
                qacc[self._dof_adr] = ar
                mujoco.mj_mulM(m, d, ff, qacc)
                d.ctrl[: self.robot.dof] = qr + (kv * vr + ff[self._dof_adr]) / kp
                mujoco.mj_step(m, d)
            else:
                d.qpos[self._adr] = qr
                mujoco.mj_kinematics(m, d)
                mujoco.mj_collision(m, d)
            positions[k] = d.qpos[self._adr]
            reference[k] = qr
            if d.ncon:
                hit_obstacle = hit_self = hit_allowed = False
                allowed = (self.index.allowed_contacts(d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon],
                                                       self.rules.mask(self.rules.key(positions[k])))
                           if self.rules is not None else np.zeros(d.ncon, dtype=bool))
                for i in range(d.ncon):
                    c = d.contact[i]
                    g1, g2 = int(c.geom1), int(c.geom2)
                    with_ob = self.index.obstacle_index[g1] >= 0 or self.index.obstacle_index[g2] >= 0
                    hit_obstacle |= with_ob and not allowed[i]
                    hit_allowed |= bool(allowed[i])
                    hit_self |= not with_ob
                    if (g1, g2) not in contacts:
                        contacts[(g1, g2)] = ContactEvent(float(times[k]), self.index.label(g1), self.index.label(g2),
                                                          float(c.dist), bool(with_ob), bool(allowed[i]))
                obstacle_steps += hit_obstacle
                self_steps += hit_self
                allowed_steps += hit_allowed and not hit_obstacle
        err = np.abs(positions - reference)
        goal = trajectory.positions[-1]
        return PlaybackReport(
            mode="pd" if pd else "kinematic",
            times=times,
            positions=positions,
            reference=reference,
            max_tracking_error=float(err.max()) if len(err) else 0.0,
            final_error=float(np.abs(positions[-1] - goal).max()) if len(positions) else float("nan"),
            contacts=tuple(sorted(contacts.values(), key=lambda c: c.time)),
            obstacle_contacts=int(obstacle_steps),
            self_contacts=int(self_steps),
            allowed_contacts=int(allowed_steps),
            cancelled=cancelled,
        )


def play(
    robot: Robot, scene: Scene, trajectory: Trajectory, settings: PDPlayback | KinematicPlayback = PDPlayback()
) -> PlaybackReport:
    """Execute ``trajectory`` of ``robot`` in ``scene`` (see :class:`Player`)."""
    return Player(robot, scene, settings).play(trajectory)


__all__ = ["ContactEvent", "KinematicPlayback", "PDPlayback", "PlaybackReport", "Player", "play"]
