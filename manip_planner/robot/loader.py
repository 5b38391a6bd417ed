"""Robots: :func:`load_robot` reads a description (``robots/*.toml``) and builds a :class:`Robot`, one
Pinocchio model and one MuJoCo spec, from a URDF (+ SRDF) or an MJCF file.

The pieces: :mod:`manip_planner.robot.description` (the description file),
:mod:`manip_planner.robot.urdf` (the URDF prepared once for both libraries),
:mod:`manip_planner.robot.mjcf` (robots from MJCF), :mod:`manip_planner.robot.model` (the
:class:`Robot` record and its collision filtering). This module is their public face.
"""

from __future__ import annotations

import functools
from pathlib import Path

from manip_planner.robot.apf_defaults import APFDefaults
from manip_planner.data import resolve
from manip_planner.robot.description import (
    ERD_PREFIX,
    RobotDescription,
    available_robots,
    load_description,
    robots_folder,
)
from manip_planner.robot.model import Robot, assemble_robot
from manip_planner.robot.urdf import load_urdf_robot
from manip_planner.robot.mjcf import load_mjcf_robot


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
    desc = load_description(path)
    if desc.mjcf_path is not None:
        return load_mjcf_robot(desc)
    return load_urdf_robot(desc)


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
