"""Robot description files (``robots/*.toml``) -> :class:`RobotDescription` (the format is documented at
the top of ``robots/panda.toml``): which model file (URDF + SRDF, or MJCF), the arm joints, the end
effector, fixed joints, planning and APF settings and named configurations. Paths may name
example-robot-data's files (``package://example-robot-data/robots/...``) or any file on disk.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

from manip_planner.robot.apf_defaults import FALLBACK as APF_FALLBACK
from manip_planner.robot.apf_defaults import APFDefaults
from manip_planner.data import Fields, available, read_toml, resolve

def available_robots() -> list[str]:
    """Names of the robot description files in ``robots/``."""
    return available("robots")


#: ``[planning] padding`` of a robot file without one, m (see the benchmark notes on choosing it).
DEFAULT_PADDING = 0.003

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
    padding: float = 0.0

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
    plan = top.sub("planning").only("resolution", "step_size", "padding")
    padding = plan.number("padding", DEFAULT_PADDING)
    if not 0.0 <= padding <= 0.2:
        raise plan.error("padding", f"must be between 0 and 0.2 (m), got {padding}")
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
        padding=padding,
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


