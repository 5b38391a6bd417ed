"""Scenes from MJCF files: a MuJoCo user's cell plans without conversion (``load_scene("cell.xml")``).

MuJoCo compiles the file (defaults, frames, ``<include>``, mesh files: all MuJoCo's own rules) and
every *static collision geom* becomes an :class:`~manip_planner.scene.scene.Obstacle` at its world pose
(MuJoCo's forward kinematics at ``qpos0``):

* static: its body is welded to the world (no joint between them) and carries no moving bodies,
  so a robot in the same file (its base and everything above it) is not read as an obstacle;
* collision: ``contype`` or ``conaffinity`` is not zero (visual-only geoms are skipped).

Shapes: ``box``, ``sphere``, ``cylinder``, ``capsule`` as they are; ``mesh`` as its convex hull
(MuJoCo collides meshes through their hulls); ``ellipsoid`` as its bounding box (it contains the
ellipsoid, so the planner is at worst conservative there); ``plane`` as the half-space MuJoCo collides,
whatever its drawn size: a box behind the plane, :data:`PLANE_HALF_SIZE_M` wide and
:data:`PLANE_HALF_THICKNESS_M` deep each way from the point of the plane nearest the world origin, so it holds
every point behind the plane within 100 m of the origin (the robot's whole reach). Height fields and SDFs are
refused, naming the geom.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np

from manip_planner.data import check_input_file
from manip_planner.errors import InvalidParameterError, SceneFileError
from manip_planner.rotations import matrix_to_quat
from manip_planner.scene.obstacle import MAX_OBSTACLES, Obstacle

#: Largest MJCF file read, bytes.
MAX_MJCF_BYTES = 16 * 1024 * 1024
#: Half thickness of the box that stands for a plane's half-space, m.
PLANE_HALF_THICKNESS_M = 100.0
#: Half width of that box, m (a plane's drawn size is ignored: MuJoCo collides it as infinite).
PLANE_HALF_SIZE_M = 100.0


class MJCFWarning(UserWarning):
    """A warning MuJoCo gave while reading an MJCF scene (for example a ``NaN`` in the XML)."""


@contextlib.contextmanager
def _mujoco_warnings(path: Path) -> Iterator[list[str]]:
    """Collect MuJoCo's warnings in a list instead of letting MuJoCo append them to ``MUJOCO_LOG.TXT``
    in the working folder (its default handler); each becomes an :class:`MJCFWarning` naming ``path``."""
    seen: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: seen.append(str(msg).strip()))
    try:
        yield seen
    finally:
        mujoco.set_mju_user_warning(previous)
        for text in dict.fromkeys(seen):
            warnings.warn(f"{path}: MuJoCo: {text}", MJCFWarning, stacklevel=4)


def compile_mjcf(path: str | Path, field: str = "(mjcf)"):
    """``mujoco.MjModel`` of an MJCF file, or :class:`SceneFileError` naming the file and MuJoCo's complaint.

    MuJoCo's warnings become :class:`MJCFWarning` (no ``MUJOCO_LOG.TXT`` is written)."""
    path = check_input_file(path)
    size = path.stat().st_size
    if size > MAX_MJCF_BYTES:
        raise SceneFileError(path, field, f"is {size} bytes; the limit is {MAX_MJCF_BYTES}")
    with _mujoco_warnings(path):
        try:
            return mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:  # MuJoCo's parse and compile errors
            raise SceneFileError(path, field, f"MuJoCo cannot load it: {str(exc).strip()[:400]}") from None


def static_bodies(model) -> np.ndarray:
    """``(nbody,)`` bool: bodies welded to the world that carry no moving body (the world body included)."""
    moving_below = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody - 1, 0, -1):  # children come after their parents
        if model.body_jntnum[b] > 0 or moving_below[b]:
            moving_below[model.body_parentid[b]] = True
    static = (model.body_weldid == 0) & ~moving_below
    static[0] = True  # the world body's own geoms are scenery, whatever hangs below it
    return static


def plane_box(pos: np.ndarray, rot: np.ndarray, quat: np.ndarray, name: str) -> Obstacle:
    """The box that stands for the half-space behind a plane at ``pos`` (m) with frame ``rot`` (its normal is
    ``rot[:, 2]``): it spans :data:`PLANE_HALF_SIZE_M` along the plane and :data:`PLANE_HALF_THICKNESS_M` below it,
    centred under the plane's point nearest the world origin, whatever the size the plane is drawn at."""
    normal = rot[:, 2]
    foot = normal * float(normal @ pos)  # the point of the plane nearest the origin
    centre = foot - normal * PLANE_HALF_THICKNESS_M
    return Obstacle.box(centre, (PLANE_HALF_SIZE_M, PLANE_HALF_SIZE_M, PLANE_HALF_THICKNESS_M), quat, name=name)


def mjcf_obstacles(path: str | Path) -> tuple[tuple[Obstacle, ...], str]:
    """The static collision geoms of an MJCF file as obstacles, and a description of them (see the module's
    docstring; :func:`manip_planner.scene.scene.load_scene` makes the :class:`~manip_planner.scene.scene.Scene`).

    Raises:
        SceneFileError: the file is missing, not MJCF, malformed, or holds a geom that cannot be an obstacle
            (the message names the file and the geom).
    """
    path = Path(path)
    model = compile_mjcf(path)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    static = static_bodies(model)
    obstacles: list[Obstacle] = []
    skipped_moving = 0
    G = mujoco.mjtGeom
    for g in range(model.ngeom):
        if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue
        if not static[model.geom_bodyid[g]]:
            skipped_moving += 1
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        field = f"geom {name!r}"
        pos = data.geom_xpos[g].copy()
        rot = data.geom_xmat[g].reshape(3, 3).copy()
        quat = np.array(matrix_to_quat(rot))
        size = model.geom_size[g]
        kind = int(model.geom_type[g])
        try:
            if kind == G.mjGEOM_BOX or kind == G.mjGEOM_ELLIPSOID:
                ob = Obstacle.box(pos, size, quat, name=name)
            elif kind == G.mjGEOM_SPHERE:
                ob = Obstacle.sphere(pos, size[0], name=name)
            elif kind == G.mjGEOM_CYLINDER:
                ob = Obstacle.cylinder(pos, size[0], 2 * size[1], quat, name=name)
            elif kind == G.mjGEOM_CAPSULE:
                ob = Obstacle.capsule(pos, size[0], 2 * size[1], quat, name=name)
            elif kind == G.mjGEOM_MESH:
                m = model.geom_dataid[g]
                a, n = model.mesh_vertadr[m], model.mesh_vertnum[m]
                ob = Obstacle.mesh(pos, np.asarray(model.mesh_vert[a : a + n], dtype=float), quat, name=name)
            elif kind == G.mjGEOM_PLANE:
                ob = plane_box(pos, rot, quat, name)
            else:
                kinds = {int(v): k for k, v in G.__members__.items()}
                raise SceneFileError(path, field, f"is a {kinds.get(kind, kind)}; obstacles can be boxes, spheres, "
                                                  "cylinders, capsules, ellipsoids, meshes and planes")
        except InvalidParameterError as exc:
            raise SceneFileError(path, field, str(exc)) from None
        obstacles.append(ob)
        if len(obstacles) > MAX_OBSTACLES:
            raise SceneFileError(path, "(mjcf)", f"has more than {MAX_OBSTACLES} static geoms")
    note = (
        f"; {skipped_moving} geoms of moving bodies (or of the bodies that carry them) not read"
        if skipped_moving
        else ""
    )
    return tuple(obstacles), f"static geoms of {path.name}{note}"


__all__ = [
    "PLANE_HALF_SIZE_M",
    "PLANE_HALF_THICKNESS_M",
    "compile_mjcf",
    "mjcf_obstacles",
    "plane_box",
    "static_bodies",
]
