"""Robot descriptions (``robots/*.toml``) -> :class:`Robot`: one Pinocchio model and one MuJoCo spec.

A description names the URDF and SRDF to use (example-robot-data's, through
``package://example-robot-data/robots/...``, or any file on disk), or an MJCF file
(:mod:`manip_planner.robots_mjcf`), the arm
joints, the end-effector frame, joints held at fixed values, planning and APF
defaults and named configurations (the format is documented at the top of
``robots/panda.toml``).

:func:`load_robot` reads the URDF once and prepares it for both libraries:

* ``<visual>`` blocks are dropped (their ``.dae`` meshes are not needed and
  MuJoCo cannot read them);
* every joint of ``[fixed_joints]`` becomes a ``fixed`` joint whose origin
  includes its value, so Pinocchio and MuJoCo both get exactly the arm joints
  as their configuration;
* the description's ``package_prefix`` becomes its ``package_dir`` (by default
  ``package://example-robot-data/robots/`` becomes example-robot-data's robots folder).

Pinocchio builds its model from that text; MuJoCo gets the same text with a
``<mujoco><compiler .../></mujoco>`` block and imports the URDF's collision
geometry itself (STL meshes, used through their convex hulls, and URDF
primitives). There is no hand-written copy of the robot.

Self-collision is filtered by the SRDF's ``disable_collisions`` pairs and by
adjacent links (two links with collision geometry joined by a joint, possibly
through links without geometry), and by nothing else.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from manip_planner.apf_defaults import FALLBACK as APF_FALLBACK
from manip_planner.apf_defaults import APFDefaults
from manip_planner.data import Fields, available, read_toml, resolve
from manip_planner.errors import (
    NonFiniteStateError,
    OutOfBoundsError,
    SceneFileError,
    StateDimensionError,
    UnknownNameError,
)

#: Joint types that move (URDF names).
_MOVABLE = ("revolute", "continuous", "prismatic", "planar", "floating")
#: Largest URDF / SRDF read, in bytes.
_MAX_XML_BYTES = 8 * 1024 * 1024


def available_robots() -> list[str]:
    """Names of the robot description files in ``robots/``."""
    return available("robots")


#: The ``package://`` prefix that stands for example-robot-data's robots folder.
ERD_PREFIX = "package://example-robot-data/robots/"


@dataclass(frozen=True)
class RobotDescription:
    """The parsed contents of one ``robots/*.toml`` file (units: m, rad, s).

    ``urdf``, ``srdf`` and ``mjcf`` are the values as written; ``urdf_path``, ``srdf_path`` and
    ``mjcf_path`` the absolute files they name (``None`` when absent). ``package_dir`` is the
    folder that ``package_prefix`` stands for in the URDF's mesh paths.
    """

    name: str
    urdf: str
    srdf: str
    package_prefix: str
    arm_joints: tuple[str, ...]
    end_effector: str
    acceleration_limits: tuple[float, ...]
    fixed_joints: dict[str, float]
    resolution: float
    step_size: float
    apf: APFDefaults
    configurations: dict[str, tuple[float, ...]]
    source: str = ""
    mjcf: str = ""
    urdf_path: Path | None = None
    srdf_path: Path | None = None
    mjcf_path: Path | None = None
    package_dir: Path | None = None
    velocity_limits: tuple[float, ...] | None = None

    @property
    def model_file(self) -> Path:
        """The URDF or MJCF file the robot is built from."""
        return self.mjcf_path if self.mjcf_path is not None else self.urdf_path  # type: ignore[return-value]

    @property
    def model_source(self) -> str:
        """``"example-robot-data"`` for a model inside it, else the model file's path."""
        try:
            self.model_file.relative_to(robots_folder())
            return "example-robot-data"
        except ValueError:
            return str(self.model_file)


def load_description(name_or_path: str | Path) -> RobotDescription:
    """Read a robot description by name (``"panda"``) or by path.

    Raises:
        UnknownNameError: no robot of that name (the message lists the valid names).
        SceneFileError: a malformed file (the message names the file and the field).
    """
    path = resolve("robots", name_or_path)
    top = Fields(read_toml(path), path)
    joints = _names(top, "arm_joints")
    dof = len(joints)
    acc = top.vector("acceleration_limits", dof)
    if any(a <= 0 for a in acc):
        raise top.error("acceleration_limits", f"must all be > 0, got {acc}")
    fixed_t = top.sub("fixed_joints")
    fixed = {k: fixed_t.number(k) for k in fixed_t.table}
    plan = top.sub("planning").only("resolution", "step_size")
    apf_t = top.sub("apf")
    links = tuple(_names(apf_t, "links")) if apf_t.has("links") else ()
    fb = APF_FALLBACK  # keys the file leaves out
    apf = APFDefaults(
        links=links,
        influence_radius=apf_t.number("influence_radius", fb.influence_radius, positive=True),
        attraction_gain=apf_t.number("attraction_gain", fb.attraction_gain, positive=True),
        repulsion_gain=apf_t.number("repulsion_gain", fb.repulsion_gain),
        task_weight=apf_t.number("task_weight", fb.task_weight),
        orientation_scale=apf_t.number("orientation_scale", fb.orientation_scale, positive=True),
    )
    for key in ("repulsion_gain", "task_weight"):
        if getattr(apf, key) < 0:
            raise apf_t.error(key, f"must be >= 0, got {getattr(apf, key)}")
    confs_t = top.sub("configurations")
    confs = {k: tuple(confs_t.vector(k, dof)) for k in confs_t.table}
    name = top.text("name")
    if name != path.stem:
        raise top.error("name", f"is {name!r} but the file is {path.name}; they must agree")
    prefix = top.text("package_prefix", ERD_PREFIX)
    package_dir = _package_dir(top, path, prefix)
    if top.has("mjcf") == top.has("urdf"):
        raise top.error("urdf", "give exactly one of urdf (a URDF file) and mjcf (an MJCF file)")
    urdf_path = _model_path(top, "urdf", path, prefix, package_dir) if top.has("urdf") else None
    mjcf_path = _model_path(top, "mjcf", path, prefix, package_dir) if top.has("mjcf") else None
    srdf_path = _model_path(top, "srdf", path, prefix, package_dir) if top.has("srdf") else None
    if urdf_path is not None and srdf_path is None:
        raise top.error("srdf", "is missing; a URDF robot needs its SRDF (the self-collision pairs it disables)")
    vel = None
    if top.has("velocity_limits"):
        vel = tuple(top.vector("velocity_limits", dof))
        if any(v <= 0 for v in vel):
            raise top.error("velocity_limits", f"must all be > 0, got {list(vel)}")
    elif mjcf_path is not None:
        raise top.error("velocity_limits", "is missing; an MJCF file states no joint velocity limits, so give them (rad/s)")
    return RobotDescription(
        name=name,
        urdf=top.text("urdf", ""),
        srdf=top.text("srdf", ""),
        package_prefix=prefix,
        arm_joints=tuple(joints),
        end_effector=top.text("end_effector"),
        acceleration_limits=tuple(acc),
        fixed_joints=fixed,
        resolution=plan.number("resolution", 0.05, positive=True),
        step_size=plan.number("step_size", 0.4, positive=True),
        apf=apf,
        configurations=confs,
        source=str(path),
        mjcf=top.text("mjcf", ""),
        urdf_path=urdf_path,
        srdf_path=srdf_path,
        mjcf_path=mjcf_path,
        package_dir=package_dir,
        velocity_limits=vel,
    )


def _package_dir(top: Fields, path: Path, prefix: str) -> Path:
    """The folder ``prefix`` stands for: ``package_dir`` (absolute or relative to the TOML's folder), or
    example-robot-data's robots folder for its own prefix."""
    if top.has("package_dir"):
        folder = Path(top.text("package_dir")).expanduser()
        folder = folder if folder.is_absolute() else path.parent / folder
        if not folder.is_dir():
            raise top.error("package_dir", f"folder {folder} does not exist")
        return folder.resolve()
    if prefix != ERD_PREFIX and prefix.startswith("package://"):
        raise top.error("package_dir", f"is missing; it names the folder that {prefix!r} stands for")
    return robots_folder()


def _model_path(top: Fields, key: str, path: Path, prefix: str, package_dir: Path) -> Path:
    """The file named by ``key``: ``package_prefix...`` under ``package_dir``, an absolute path,
    or a path relative to the description's folder. It must exist."""
    value = top.text(key)
    if value.startswith(prefix):
        file = package_dir / value[len(prefix) :]
    elif value.startswith(ERD_PREFIX):
        file = robots_folder() / value[len(ERD_PREFIX) :]
    else:
        file = Path(value).expanduser()
        file = file if file.is_absolute() else path.parent / file
    if not file.is_file():
        hint = ""
        if not Path(value).is_absolute() and not value.startswith("package://") and (robots_folder() / value).is_file():
            hint = f"; for example-robot-data's file write {ERD_PREFIX + value!r}"
        raise top.error(key, f"file {file} does not exist (relative paths are read from {path.parent}){hint}")
    return file.resolve()


def _names(f: Fields, key: str) -> list[str]:
    value = f.get(key)
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise f.error(key, f"must be a non-empty list of names, got {value!r}")
    if len(set(value)) != len(value):
        raise f.error(key, f"has repeated names: {value}")
    return list(value)


@functools.cache
def robots_folder() -> Path:
    """example-robot-data's ``robots`` folder (found through example-robot-data-loaders)."""
    import example_robot_data

    return Path(os.path.realpath(example_robot_data.getModelPath("panda_description/urdf/panda.urdf")))


# ----------------------------------------------------------------------------- URDF text
def _read_xml(path: Path, source: str, field_name: str) -> ET.Element:
    try:
        size = path.stat().st_size
    except OSError:
        raise SceneFileError(source, field_name, f"file {path} does not exist") from None
    if size > _MAX_XML_BYTES:
        raise SceneFileError(source, field_name, f"{path} is {size} bytes; the limit is {_MAX_XML_BYTES}")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise SceneFileError(source, field_name, f"{path} is not valid XML: {exc}") from None


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    return np.array([float(v) for v in text.split()], dtype=float)


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) as a rotation matrix."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _matrix_rpy(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_rpy_matrix`."""
    p = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(p)) < 1e-9:  # gimbal lock: put everything in yaw
        return np.array([0.0, p, math.atan2(-R[0, 1], R[1, 1])])
    return np.array([math.atan2(R[2, 1], R[2, 2]), p, math.atan2(R[1, 0], R[0, 0])])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _fmt(v: np.ndarray) -> str:
    return " ".join(repr(float(x)) for x in v)


def _bake_fixed_joint(joint: ET.Element, value: float, source: str) -> None:
    """Turn a movable URDF joint into a fixed one whose origin includes ``value``."""
    name = joint.get("name")
    kind = joint.get("type")
    field_name = f"fixed_joints.{name}"
    if kind not in ("revolute", "continuous", "prismatic"):
        raise SceneFileError(source, field_name, f"joint type {kind!r} cannot be fixed at a value")
    limit = joint.find("limit")
    if limit is not None and kind != "continuous":
        lo, hi = float(limit.get("lower", "-inf")), float(limit.get("upper", "inf"))
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise SceneFileError(source, field_name, f"value {value} is outside the joint's limits [{lo}, {hi}]")
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = _floats(origin.get("xyz"), 3)
    R = _rpy_matrix(_floats(origin.get("rpy"), 3))
    axis_el = joint.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, 0.0)
    if axis_el is None:
        axis = np.array([1.0, 0.0, 0.0])
    if kind == "prismatic":
        xyz = xyz + R @ (axis / np.linalg.norm(axis) * value)
    else:
        R = R @ _axis_angle(axis, value)
    origin.set("xyz", _fmt(xyz))
    origin.set("rpy", _fmt(_matrix_rpy(R)))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "mimic", "dynamics", "safety_controller", "calibration"):
        for el in joint.findall(tag):
            joint.remove(el)


@dataclass(frozen=True)
class _UrdfInfo:
    xml: str
    links_with_geometry: tuple[str, ...]
    parent_link: dict[str, str]  # child link -> parent link
    static_links: frozenset[str]  # links welded to the root


def _prepare_urdf(desc: RobotDescription) -> _UrdfInfo:
    src = desc.source
    root = _read_xml(desc.urdf_path, src, "urdf")
    if root.tag != "robot":
        raise SceneFileError(src, "urdf", f"{desc.urdf} is not a URDF (top element <{root.tag}>)")
    for link in root.findall("link"):
        for el in link.findall("visual"):
            link.remove(el)
    for el in root.findall("mujoco"):
        root.remove(el)
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, value in desc.fixed_joints.items():
        if name not in joints:
            raise UnknownNameError("joint", name, joints)
        _bake_fixed_joint(joints[name], value, src)
    for name, j in joints.items():
        mimic = j.find("mimic")
        if mimic is not None and j.get("type") in _MOVABLE:
            raise SceneFileError(
                src, "fixed_joints", f"joint {name!r} mimics {mimic.get('joint')!r}; fix it (or its leader) too"
            )
    movable = [n for n, j in joints.items() if j.get("type") in _MOVABLE]
    extra = [n for n in movable if n not in desc.arm_joints]
    if extra:
        raise SceneFileError(src, "fixed_joints", f"movable joints {extra} are neither arm joints nor fixed")
    for n in desc.arm_joints:
        if n not in joints:
            raise UnknownNameError("joint", n, joints)
        if joints[n].get("type") not in ("revolute", "prismatic"):
            raise SceneFileError(
                src, "arm_joints", f"joint {n!r} is {joints[n].get('type')!r}; only revolute and prismatic are supported"
            )
    if movable != list(desc.arm_joints):
        raise SceneFileError(src, "arm_joints", f"must list the joints in the URDF's order: {movable}")
    parent_link = {j.find("child").get("link"): j.find("parent").get("link") for j in joints.values()}
    fixed_child = {j.find("child").get("link") for j in joints.values() if j.get("type") == "fixed"}
    geometry = tuple(l.get("name") for l in root.findall("link") if l.find("collision") is not None)
    static = set()
    for link in (l.get("name") for l in root.findall("link")):
        cur = link
        while cur in fixed_child:
            cur = parent_link[cur]
        if cur not in parent_link:  # reached the root through fixed joints only
            static.add(link)
    text = ET.tostring(root, encoding="unicode")
    text = text.replace(desc.package_prefix, str(desc.package_dir) + "/")
    if desc.package_prefix != ERD_PREFIX:  # a user's URDF may still use example-robot-data's meshes
        text = text.replace(ERD_PREFIX, str(robots_folder()) + "/")
    if "package://" in text:
        at = text.index("package://")
        example = text[at : text.find('"', at)]
        raise SceneFileError(src, "package_prefix", f"{desc.urdf_path} refers to {example}, which package_prefix "
                                                    f"{desc.package_prefix!r} (package_dir {desc.package_dir}) does not cover")
    return _UrdfInfo(text, geometry, parent_link, frozenset(static))


def _srdf_disabled_pairs(desc: RobotDescription, links: set[str]) -> frozenset[tuple[str, str]]:
    if desc.srdf_path is None:
        return frozenset()
    root = _read_xml(desc.srdf_path, desc.source, "srdf")
    pairs = set()
    for el in root.findall("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        for n in (a, b):
            if n not in links:
                raise SceneFileError(desc.source, "srdf", f"{desc.srdf} disables link {n!r}, which is not in the URDF")
        pairs.add(_pair(a, b))
    return frozenset(pairs)


def _pair(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


# ----------------------------------------------------------------------------- the robot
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
    model: object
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
    configurations: dict[str, np.ndarray]
    link_joint: dict[str, int] = field(repr=False)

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

    def mj_spec(self):
        """A new :class:`mujoco.MjSpec` of the robot alone (bodies named like the URDF links / MJCF bodies)."""
        import mujoco

        if self.description.mjcf_path is not None:
            from manip_planner.robots_mjcf import robot_spec

            return robot_spec(self.description)
        return mujoco.MjSpec.from_string(self.mujoco_urdf())

    def link_poses(self, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World pose ``(position (3,), rotation (3, 3))`` of every link with geometry at ``q``, from Pinocchio."""
        import pinocchio as pin

        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        out = {}
        for link in self.links:
            M = data.oMf[self.model.getFrameId(link, pin.BODY)]
            out[link] = (np.array(M.translation), np.array(M.rotation))
        return out

    def ee_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (m) and rotation matrix at ``q``."""
        import pinocchio as pin

        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        M = data.oMf[self.ee_frame_id]
        return np.array(M.translation), np.array(M.rotation)


def load_robot(name_or_path: str | Path = "panda") -> Robot:
    """Build a :class:`Robot` from its description (``"panda"``, ``"ur5"`` or a path to a ``.toml``).

    Robots are cached per file; the returned object is immutable.

    Raises:
        UnknownNameError: no robot of that name; the message lists the valid names.
        SceneFileError: a malformed description, URDF or SRDF.
    """
    path = resolve("robots", name_or_path)
    stat = path.stat()
    return _load_robot_cached(str(path.resolve()), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=16)
def _load_robot_cached(path: str, _mtime: int, _size: int) -> Robot:
    import pinocchio as pin

    desc = load_description(path)
    if desc.mjcf_path is not None:
        from manip_planner.robots_mjcf import load_mjcf_robot

        return load_mjcf_robot(desc)
    info = _prepare_urdf(desc)
    try:
        model = pin.buildModelFromXML(info.xml)
    except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
        raise SceneFileError(desc.source, "urdf", f"Pinocchio cannot build {desc.urdf}: {exc}") from None
    all_links = set(info.parent_link) | set(info.parent_link.values())
    disabled = _srdf_disabled_pairs(desc, all_links)
    robot = assemble_robot(desc, model, info.xml, info.links_with_geometry, info.parent_link, info.static_links,
                          disabled, "urdf")
    try:  # MuJoCo's import of the same text (meshes found and readable)
        robot.mj_spec().compile()
    except ValueError as exc:
        raise SceneFileError(desc.source, "urdf", f"MuJoCo cannot import {desc.urdf_path}: {str(exc).strip()[:300]}") from None
    return robot


def assemble_robot(
    desc: RobotDescription,
    model: object,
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
    import pinocchio as pin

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
    for k, v in desc.configurations.items():
        try:
            robot.configurations[k] = robot.check_configuration(v, f"configuration {k!r}")
        except (OutOfBoundsError, NonFiniteStateError, StateDimensionError) as exc:
            raise SceneFileError(desc.source, f"configurations.{k}", str(exc)) from None
    return robot


__all__ = [
    "APFDefaults",
    "ERD_PREFIX",
    "Robot",
    "RobotDescription",
    "assemble_robot",
    "available_robots",
    "load_description",
    "load_robot",
    "robots_folder",
]
