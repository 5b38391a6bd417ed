"""The MuJoCo spec of a robot read from MJCF: the file's mechanism alone, with its collision geoms, fixed
joints baked in and everything else the planner must not inherit removed (see :mod:`manip_planner.robot.mjcf`).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from manip_planner.rotations import axis_angle_matrix, matrix_to_quat, quat_multiply, quat_to_matrix
from manip_planner.errors import SceneFileError, UnknownNameError
from manip_planner.robot.description import RobotDescription
from manip_planner.scene.mjcf import compile_mjcf, static_bodies


def _error(desc: RobotDescription, problem: str, field: str = "mjcf") -> SceneFileError:
    return SceneFileError(desc.source, field, f"{desc.mjcf_path}: {problem}")


def _mjcf_path(desc: RobotDescription) -> Path:
    """The description's MJCF file (a URDF description has none: a typed error)."""
    if desc.mjcf_path is None:
        raise SceneFileError(desc.source, "mjcf", "is not set: only an MJCF robot has a spec of its file")
    return desc.mjcf_path


def _robot_bodies(model) -> np.ndarray:
    """``(nbody,)`` bool: the mechanism's bodies (not the world, not static scenery)."""
    out = ~static_bodies(model)
    out[0] = False
    return out


def _check_joints(desc: RobotDescription, model) -> None:
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}" for j in range(model.njnt)]
    if not names:
        raise _error(desc, "has no joints; an arm needs its arm joints (hinge or slide)")
    kinds = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide"}
    for j, n in enumerate(names):
        if int(model.jnt_type[j]) not in kinds:
            raise _error(desc, f"joint {n!r} is a free or ball joint; only hinge and slide joints are supported")
    for n in list(desc.arm_joints) + list(desc.fixed_joints):
        if n not in names:
            raise UnknownNameError(f"joint of {_mjcf_path(desc).name}", n, names)
    extra = [n for n in names if n not in desc.arm_joints and n not in desc.fixed_joints]
    if extra:
        raise _error(desc, f"joints {extra} are neither arm joints nor fixed", "fixed_joints")
    arm_order = [n for n in names if n in desc.arm_joints]
    if arm_order != list(desc.arm_joints):
        raise _error(desc, f"arm_joints must be listed in the file's order: {arm_order}", "arm_joints")


def _bake_fixed_joints(desc: RobotDescription, spec, model) -> None:
    """Remove each fixed joint and move its body to the joint's value (MuJoCo's joint transform)."""
    for name, value in desc.fixed_joints.items():
        jid = model.joint(name).id
        lo, hi = model.jnt_range[jid]
        if model.jnt_limited[jid] and not lo - 1e-9 <= value <= hi + 1e-9:
            raise _error(desc, f"value {value} is outside the joint's range [{lo}, {hi}]", f"fixed_joints.{name}")
        b = int(model.jnt_bodyid[jid])
        if model.body_jntnum[b] != 1:
            raise _error(desc, f"body {model.body(b).name!r} has {model.body_jntnum[b]} joints; a fixed joint "
                               "must be its body's only joint", f"fixed_joints.{name}")
        body = spec.body(model.body(b).name)
        if body.frame is not None:
            raise _error(desc, f"body {body.name!r} is inside a <frame>; fixed joints there are not supported",
                         f"fixed_joints.{name}")
        p0, q0 = model.body_pos[b].copy(), model.body_quat[b].copy()  # compiled pose in the parent's frame
        anchor, axis = model.jnt_pos[jid].copy(), model.jnt_axis[jid].copy()
        delta = value - float(model.qpos0[model.jnt_qposadr[jid]])
        if int(model.jnt_type[jid]) == int(mujoco.mjtJoint.mjJNT_HINGE):
            R = axis_angle_matrix(axis, delta)
            rq = np.array(matrix_to_quat(R))
            local = anchor - R @ anchor  # rotation about the anchor: x -> anchor + R (x - anchor)
        else:
            rq, local = np.array([1.0, 0.0, 0.0, 0.0]), axis * delta
        body.pos = (p0 + quat_to_matrix(q0) @ local).tolist()
        body.quat = quat_multiply(q0, rq).tolist()
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        spec.delete(spec.joint(name))


def robot_spec(desc: RobotDescription) -> mujoco.MjSpec:
    """A new :class:`mujoco.MjSpec` of the robot alone: the mechanism's collision geoms, fixed joints baked,
    the file's actuators, tendons, equalities, sensors, keyframes, pairs and excludes removed, flags reset."""
    path = _mjcf_path(desc)
    model = compile_mjcf(path, "mjcf")
    _check_joints(desc, model)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:  # pragma: no cover - the file compiled above
        raise _error(desc, f"MuJoCo cannot load it: {exc}") from None
    for group in (spec.actuators, spec.sensors, spec.tendons, spec.equalities, spec.keys, spec.pairs, spec.excludes):
        for el in list(group):
            spec.delete(el)
    robot = _robot_bodies(model)
    geoms = list(spec.geoms)  # compiled geom order
    if len(geoms) != model.ngeom:  # pragma: no cover
        raise _error(desc, "its geoms do not compile one to one")
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        visual = model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
        if visual or not robot[b]:
            spec.delete(geoms[g])
    used = {g.meshname for g in spec.geoms}
    for mesh in list(spec.meshes):  # the scenery's meshes go with its geoms
        if mesh.name not in used:
            spec.delete(mesh)
    _bake_fixed_joints(desc, spec, model)
    spec.option.disableflags = 0
    spec.option.enableflags = 0
    return spec


