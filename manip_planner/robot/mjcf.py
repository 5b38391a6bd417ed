"""Robots from MJCF files: a description with ``mjcf = "arm.xml"`` instead of ``urdf``.

MuJoCo reads the file natively and Pinocchio through ``pinocchio.buildModelFromMJCF``; the two models
are checked to place every link alike before the robot is used. What comes from the file:

* **links**: the bodies of the mechanism (every body with a joint or below one, and the bodies welded
  to the world that carry it, such as the base); bodies welded to the world that carry nothing that
  moves are scenery (read them as obstacles with ``load_scene("file.xml")``) and are left out;
* **collision geometry**: the links' geoms with ``contype`` or ``conaffinity`` not zero (visual-only
  geoms are dropped), as MuJoCo collides them (meshes through their convex hulls);
* **self-collision exclusions**: the file's ``<contact><exclude body1 body2>`` pairs, plus the SRDF's
  disabled pairs if the description names one, plus adjacent links (as for a URDF); the file's
  ``<pair>`` elements, actuators, tendons, equalities, sensors and keyframes are not used, and its
  ``<option><flag>`` settings are reset (a file that disables contacts must not disable our checks);
* **limits**: joint ``range`` as MuJoCo compiles it (every arm joint needs one); velocity limits from the description's
  ``velocity_limits`` (MJCF has none); ``[fixed_joints]`` values are in the file's ``qpos`` convention
  (hinge and slide joints; the joint is removed and its body placed at that value).

Every joint of the file must be an arm joint or a fixed joint: an MJCF without arm joints, with joints
the description does not name, or naming joints the file does not have is a typed error.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from manip_planner.robot.description import RobotDescription
from manip_planner.robot.mjcf_spec import _error, robot_spec
from manip_planner.robot.model import Robot, assemble_robot
from manip_planner.robot.urdf import _srdf_disabled_pairs

#: Largest disagreement between Pinocchio's and MuJoCo's placement of a link accepted, m.
FK_AGREEMENT_M = 1e-6


def load_mjcf_robot(desc: RobotDescription) -> Robot:
    """The :class:`Robot` of an MJCF description (see the module's docstring).

    Raises:
        SceneFileError: a malformed or unsuitable MJCF file (naming it and the field); UnknownNameError: a
            joint or body the file does not have.
    """
    spec = robot_spec(desc)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise _error(desc, f"MuJoCo cannot compile the robot alone: {exc}") from None
    if model.nq != len(desc.arm_joints):
        raise _error(desc, f"the robot has {model.nq} coordinates for {len(desc.arm_joints)} arm joints")
    try:
        full = pin.buildModelFromMJCF(str(desc.mjcf_path))
    except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
        raise _error(desc, f"Pinocchio cannot build it: {exc}") from None
    if desc.fixed_joints:
        q_ref = pin.neutral(full)
        for name, value in desc.fixed_joints.items():
            q_ref[full.joints[full.getJointId(name)].idx_q] = value
        lock = [full.getJointId(n) for n in desc.fixed_joints]
        full = pin.buildReducedModel(full, lock, q_ref)
    _limits_from_mujoco(desc, full, model)
    body_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(model.nbody)]
    if any(not n for n in body_names[1:]):
        raise _error(desc, "every body of the robot needs a name (links are named after bodies)")
    has_geom = np.zeros(model.nbody, dtype=bool)
    has_geom[model.geom_bodyid] = True
    links = tuple(body_names[b] for b in range(1, model.nbody) if has_geom[b])
    parent_link = {body_names[b]: body_names[model.body_parentid[b]] for b in range(1, model.nbody)}
    static = frozenset(body_names[b] for b in range(1, model.nbody) if model.body_weldid[b] == 0)
    disabled = _excludes(desc, set(body_names[1:]))
    if desc.srdf_path is not None:
        disabled = disabled | _srdf_disabled_pairs(desc, set(body_names[1:]))
    robot = assemble_robot(desc, full, "", links, parent_link, static, disabled, "mjcf")
    _check_agreement(desc, robot, model)
    return robot


def _limits_from_mujoco(desc: RobotDescription, pin_model, model) -> None:
    """Set the Pinocchio model's position limits to MuJoCo's compiled joint ranges (MuJoCo applies the file's
    ``<compiler angle>`` and defaults); every arm joint needs a range."""
    lower = np.array(pin_model.lowerPositionLimit, dtype=float)
    upper = np.array(pin_model.upperPositionLimit, dtype=float)
    for name in desc.arm_joints:
        jid = model.joint(name).id
        if not model.jnt_limited[jid]:
            raise _error(desc, f"joint {name!r} has no range; every arm joint needs its limits", "arm_joints")
        i = pin_model.joints[pin_model.getJointId(name)].idx_q
        lower[i], upper[i] = model.jnt_range[jid]
    pin_model.lowerPositionLimit = lower
    pin_model.upperPositionLimit = upper


def _excludes(desc: RobotDescription, bodies: set[str]) -> frozenset[tuple[str, str]]:
    """The file's ``<contact><exclude>`` body pairs (of the robot's bodies)."""
    spec = mujoco.MjSpec.from_file(str(desc.mjcf_path))
    pairs = set()
    for e in spec.excludes:
        a, b = e.bodyname1, e.bodyname2
        if a in bodies and b in bodies:
            pairs.add((a, b) if a <= b else (b, a))
    return frozenset(pairs)


def _check_agreement(desc: RobotDescription, robot: Robot, model) -> None:
    """Pinocchio's and MuJoCo's link placements agree at a few states, or :class:`SceneFileError`."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for q in (np.clip(np.zeros(robot.dof), robot.lower, robot.upper), *rng.uniform(robot.lower, robot.upper, (3, robot.dof))):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for link, (p, R) in robot.link_poses(q).items():
            b = model.body(link).id
            err = max(float(np.abs(data.xpos[b] - p).max()), float(np.abs(data.xmat[b].reshape(3, 3) - R).max()))
            if err > FK_AGREEMENT_M:
                raise _error(desc, f"Pinocchio and MuJoCo place link {link!r} {err:.3g} apart at q = {np.round(q, 4).tolist()}; "
                                   "the file uses something one of them reads differently (joint ref, frames ...)")


__all__ = ["load_mjcf_robot", "robot_spec"]
