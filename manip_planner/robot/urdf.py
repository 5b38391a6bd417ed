"""A URDF robot: the URDF text prepared once for Pinocchio and MuJoCo, the SRDF's disabled pairs, and
:func:`load_urdf_robot`.

* ``<visual>`` blocks are dropped (their ``.dae`` meshes are not needed and MuJoCo cannot read them);
* every joint of ``[fixed_joints]`` becomes a ``fixed`` joint whose origin includes its value, so
  Pinocchio and MuJoCo both get exactly the arm joints as their configuration;
* the description's ``package_prefix`` becomes its ``package_dir`` (by default
  ``package://example-robot-data/robots/`` becomes example-robot-data's robots folder).

Pinocchio builds its model from that text; MuJoCo gets the same text with a
``<mujoco><compiler .../></mujoco>`` block and imports the URDF's collision geometry itself (STL
meshes, used through their convex hulls, and URDF primitives). There is no hand-written copy of the robot.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from manip_planner.rotations import axis_angle_matrix, matrix_to_rpy, rpy_to_matrix
from manip_planner.errors import SceneFileError, UnknownNameError
from manip_planner.robot.description import ERD_PREFIX, RobotDescription, robots_folder
from manip_planner.robot.model import Robot, _pair, assemble_robot

#: Joint types that move (URDF names).
_MOVABLE = ("revolute", "continuous", "prismatic", "planar", "floating")
#: Largest URDF / SRDF read, in bytes.
_MAX_XML_BYTES = 8 * 1024 * 1024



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
    R = rpy_to_matrix(_floats(origin.get("rpy"), 3))
    axis_el = joint.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, 0.0)
    if axis_el is None:
        axis = np.array([1.0, 0.0, 0.0])
    if kind == "prismatic":
        xyz = xyz + R @ (axis / np.linalg.norm(axis) * value)
    else:
        R = R @ axis_angle_matrix(axis, value)
    origin.set("xyz", _fmt(xyz))
    origin.set("rpy", _fmt(matrix_to_rpy(R)))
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


def _attr(el: ET.Element | None, key: str, src: str, field: str, what: str) -> str:
    """Attribute ``key`` of ``el`` (a child element ``what``); a missing element or attribute is a typed error."""
    value = None if el is None else el.get(key)
    if value is None:
        raise SceneFileError(src, field, f"an element <{what}> lacks its {key!r} attribute")
    return value


def _prepare_urdf(desc: RobotDescription) -> _UrdfInfo:
    src = desc.source
    if desc.urdf_path is None:
        raise SceneFileError(src, "urdf", "is not set: a URDF robot needs its URDF file")
    root = _read_xml(desc.urdf_path, src, "urdf")
    if root.tag != "robot":
        raise SceneFileError(src, "urdf", f"{desc.urdf} is not a URDF (top element <{root.tag}>)")
    for link in root.findall("link"):
        for el in link.findall("visual"):
            link.remove(el)
    for el in root.findall("mujoco"):
        root.remove(el)
    joints = {_attr(j, "name", src, "urdf", "joint"): j for j in root.findall("joint")}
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
    def child(j: ET.Element) -> str:
        return _attr(j.find("child"), "link", src, "urdf", "child")

    parent_link = {child(j): _attr(j.find("parent"), "link", src, "urdf", "parent") for j in joints.values()}
    fixed_child = {child(j) for j in joints.values() if j.get("type") == "fixed"}
    link_els = root.findall("link")
    link_names = [_attr(l, "name", src, "urdf", "link") for l in link_els]
    geometry = tuple(n for n, l in zip(link_names, link_els, strict=True) if l.find("collision") is not None)
    static = set()
    for link_name in link_names:
        cur = link_name
        while cur in fixed_child:
            cur = parent_link[cur]
        if cur not in parent_link:  # reached the root through fixed joints only
            static.add(link_name)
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
        a, b = (_attr(el, k, desc.source, "srdf", "disable_collisions") for k in ("link1", "link2"))
        for n in (a, b):
            if n not in links:
                raise SceneFileError(desc.source, "srdf", f"{desc.srdf} disables link {n!r}, which is not in the URDF")
        pairs.add(_pair(a, b))
    return frozenset(pairs)




def load_urdf_robot(desc: RobotDescription) -> Robot:
    """The :class:`Robot` of a URDF description (Pinocchio's model; MuJoCo's import checked once).

    Raises:
        SceneFileError: Pinocchio or MuJoCo cannot read the prepared URDF, or the SRDF is malformed.
    """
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
