"""The :class:`Robot` record (a Pinocchio model, a MuJoCo spec builder, limits, collision filtering)
and :func:`assemble_robot`, shared by the URDF and MJCF loaders.

Self-collision is filtered by the SRDF's ``disable_collisions`` pairs (or the MJCF's excludes) and by
adjacent links (two links with collision geometry joined by a joint, possibly through links without
geometry), and by nothing else.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping
from types import MappingProxyType
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from manip_planner.robot.apf_defaults import APFDefaults
from manip_planner.errors import (
    NonFiniteStateError,
    OutOfBoundsError,
    SceneFileError,
    StateDimensionError,
    UnknownNameError,
)
from manip_planner.robot.description import RobotDescription
from manip_planner.robot.mjcf_spec import robot_spec


def _pair(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)



@dataclass(frozen=True, eq=False)
class Robot:
    """A robot ready for planning: Pinocchio model, MuJoCo spec builder, limits and collision filtering.

    Attributes:
        description: the parsed description file.
        urdf_xml: the prepared URDF text (visuals dropped, fixed joints baked, absolute mesh paths).
        model: the Pinocchio model (``nq == dof``, joints in state order).
        joint_names: the arm joints, in state order.
        lower, upper: joint limits, rad (or m), ``(dof,)``.
        velocity_limits: from the URDF, rad/s, ``(dof,)``.
        acceleration_limits: from the description, rad/s^2, ``(dof,)``.
        ee_frame: end-effector frame name; ``ee_frame_id`` its Pinocchio frame index.
        links: links with collision geometry (URDF order).
        static_links: links welded to the base; they never move.
        disabled_pairs: self-collision pairs disabled by the SRDF.
        adjacent_pairs: pairs of links with geometry joined by a joint.
        self_pairs: the self-collision pairs that are checked (all others are filtered).
        configurations: named configurations, ``name -> (dof,)`` array.
        link_joint: Pinocchio joint index that moves each link.
    """

    description: RobotDescription
    urdf_xml: str
    model: pin.Model
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limits: np.ndarray
    acceleration_limits: np.ndarray
    ee_frame: str
    ee_frame_id: int
    links: tuple[str, ...]
    static_links: frozenset[str]
    disabled_pairs: frozenset[tuple[str, str]]
    adjacent_pairs: frozenset[tuple[str, str]]
    self_pairs: tuple[tuple[str, str], ...]
    configurations: Mapping[str, np.ndarray]
    link_joint: Mapping[str, int] = field(repr=False)

    @property
    def name(self) -> str:
        return self.description.name

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def moving_links(self) -> tuple[str, ...]:
        """Links with collision geometry that move with the arm joints."""
        return tuple(l for l in self.links if l not in self.static_links)

    def configuration(self, value: object, what: str = "configuration") -> np.ndarray:
        """A named configuration, or ``value`` checked as ``dof`` finite numbers within the joint limits.

        Raises:
            UnknownNameError: an unknown name (the message lists the valid names).
            StateDimensionError, NonFiniteStateError, OutOfBoundsError: bad values (joint names in the message).
        """
        if isinstance(value, str):
            if value not in self.configurations:
                raise UnknownNameError(f"{self.name} configuration", value, self.configurations)
            return self.configurations[value].copy()
        return self.check_configuration(value, what)

    def check_configuration(self, value: object, what: str = "configuration") -> np.ndarray:
        """``value`` as a ``(dof,)`` float array, or a typed error naming ``what`` and the joints."""
        try:
            q = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise StateDimensionError(f"{what} must be {self.dof} numbers, got {value!r}") from None
        if q.shape != (self.dof,):
            raise StateDimensionError(
                f"{what} must have {self.dof} joint values ({', '.join(self.joint_names)}), got shape {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            raise NonFiniteStateError(f"{what} holds NaN or infinity: {q.tolist()}")
        bad = np.flatnonzero((q < self.lower - 1e-9) | (q > self.upper + 1e-9))
        if bad.size:
            parts = [f"{self.joint_names[i]}={q[i]:.6g} not in [{self.lower[i]:.6g}, {self.upper[i]:.6g}]" for i in bad]
            raise OutOfBoundsError(f"{what} outside the joint limits of {self.name}: " + "; ".join(parts))
        return q

    def mujoco_urdf(self) -> str:
        """The URDF text with the ``<mujoco><compiler/></mujoco>`` block MuJoCo's importer needs."""
        tag = '<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="true"/></mujoco>'
        head, sep, tail = self.urdf_xml.partition(">")
        return head + sep + tag + tail

    def mj_spec(self) -> mujoco.MjSpec:
        """A new :class:`mujoco.MjSpec` of the robot alone (bodies named like the URDF links / MJCF bodies)."""
        if self.description.mjcf_path is not None:
            return robot_spec(self.description)
        return mujoco.MjSpec.from_string(self.mujoco_urdf())

    def link_poses(self, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World pose ``(position (3,), rotation (3, 3))`` of every link with geometry at ``q``, from Pinocchio."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        out = {}
        for link in self.links:
            M = data.oMf[self.model.getFrameId(link, pin.BODY)]
            out[link] = (np.array(M.translation), np.array(M.rotation))
        return out

    def ee_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (m) and rotation matrix at ``q``."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        M = data.oMf[self.ee_frame_id]
        return np.array(M.translation), np.array(M.rotation)



def assemble_robot(
    desc: RobotDescription,
    model: pin.Model,
    urdf_xml: str,
    links: tuple[str, ...],
    parent_link: dict[str, str],
    static: frozenset[str],
    disabled: frozenset[tuple[str, str]],
    model_field: str,
) -> Robot:
    """The :class:`Robot` of a Pinocchio ``model`` and its link tree (shared by the URDF and MJCF loaders).

    Args:
        links: links (bodies) with collision geometry, in model order.
        parent_link: child link -> parent link, for every link.
        static: links welded to the root.
        disabled: self pairs disabled by the SRDF (or the MJCF's ``<exclude>``).
        model_field: the description field that named the model file (for messages).
    """
    names = tuple(model.names[1:])
    if names != desc.arm_joints or model.nq != len(names):
        raise SceneFileError(desc.source, "arm_joints", f"Pinocchio's joints are {list(names)} (nq={model.nq})")
    frames = {f.name for f in model.frames}
    if desc.end_effector not in frames:
        raise UnknownNameError("frame", desc.end_effector, frames)
    ee_id = model.getFrameId(desc.end_effector)
    link_set = set(links)
    adjacent = set()
    for link in links:
        cur = parent_link.get(link)
        while cur is not None and cur not in link_set:
            cur = parent_link.get(cur)
        if cur is not None:
            adjacent.add(_pair(cur, link))
    self_pairs = tuple(
        p
        for p in (_pair(a, b) for a, b in itertools.combinations(links, 2))
        if p not in disabled and p not in adjacent and not (p[0] in static and p[1] in static)
    )
    link_joint = {l: int(model.frames[model.getFrameId(l, pin.BODY)].parentJoint) for l in links}
    apf_links = desc.apf.links or tuple(l for l in links if l not in static)
    for l in apf_links:
        if l not in link_set:
            raise SceneFileError(desc.source, "apf.links", f"link {l!r} has no collision geometry; links with geometry: {list(links)}")
    if apf_links != desc.apf.links:
        desc = RobotDescription(**{**desc.__dict__, "apf": APFDefaults(**{**desc.apf.__dict__, "links": apf_links})})
    velocity = np.array(model.velocityLimit, dtype=float)
    if desc.velocity_limits is not None:
        velocity = np.array(desc.velocity_limits, dtype=float)
    robot = Robot(
        description=desc,
        urdf_xml=urdf_xml,
        model=model,
        joint_names=names,
        lower=np.array(model.lowerPositionLimit, dtype=float),
        upper=np.array(model.upperPositionLimit, dtype=float),
        velocity_limits=velocity,
        acceleration_limits=np.array(desc.acceleration_limits, dtype=float),
        ee_frame=desc.end_effector,
        ee_frame_id=int(ee_id),
        links=links,
        static_links=frozenset(l for l in links if l in static),
        disabled_pairs=disabled,
        adjacent_pairs=frozenset(adjacent),
        self_pairs=self_pairs,
        configurations={},
        link_joint=link_joint,
    )
    if not np.all(robot.velocity_limits > 0):
        raise SceneFileError(desc.source, model_field,
                             f"every arm joint needs a velocity limit > 0, got {robot.velocity_limits}")
    if not (np.all(np.isfinite(robot.lower)) and np.all(np.isfinite(robot.upper)) and np.all(robot.lower < robot.upper)):
        raise SceneFileError(desc.source, model_field,
                             f"every arm joint needs finite limits lower < upper, got {robot.lower} and {robot.upper}")
    checked: dict[str, np.ndarray] = {}
    for k, v in desc.configurations.items():
        try:
            checked[k] = _read_only(robot.check_configuration(v, f"configuration {k!r}"))
        except (OutOfBoundsError, NonFiniteStateError, StateDimensionError) as exc:
            raise SceneFileError(desc.source, f"configurations.{k}", str(exc)) from None
    # the record is built once, complete: limits and named configurations are read-only from here on
    return dataclasses.replace(
        robot, configurations=MappingProxyType(checked), link_joint=MappingProxyType(link_joint),
        lower=_read_only(robot.lower), upper=_read_only(robot.upper),
        velocity_limits=_read_only(robot.velocity_limits), acceleration_limits=_read_only(robot.acceleration_limits))


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a`` (a fresh array owned by the record) with its write flag cleared."""
    a.setflags(write=False)
    return a


