"""The robot in an arm recording: its collision geometry and its link poses, both from Pinocchio.

The geometry is Pinocchio's collision :class:`pinocchio.GeometryModel` of the robot's prepared URDF
(the meshes the collision checker uses; rerun reads the STL files themselves). Link and end-effector
poses are Pinocchio's forward kinematics. Entities under ``root``::

    root/robot/<link>            Transform3D per motion step (time) + one at iteration 0; static for fixed links
    root/robot/<link>/geom<i>    collision mesh (Asset3D) or primitive, static, placed in the link frame
    root/motion/ee               end-effector position per motion step (m)
    root/joints                  joint angles per motion step (Scalars, rad)
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import rerun as rr

from manip_planner.errors import InvalidParameterError, RecordingError
from manip_planner.robot.loader import Robot
from manip_planner.rotations import matrices_to_quats_xyzw, quat_to_matrix
from manip_planner.scene.obstacle import shape_size
from manip_planner.viz.common import TIME_TIMELINE, entity_path, iteration_column, packed_colors

#: Colour of the robot's links (RGBA).
LINK_COLOR = (235, 235, 240, 255)
#: Colour of the end-effector trace of a motion (RGB).
EE_TRACE_COLOR = (120, 40, 160)


@dataclass(frozen=True)
class LinkGeometry:
    """One collision geometry of a link.

    Attributes:
        link: the link's name.
        position, rotation: its pose in the link frame, ``(3,)`` m and ``(3, 3)``.
        kind: ``"mesh"``, ``"trimesh"``, ``"box"``, ``"cylinder"``, ``"capsule"`` or ``"sphere"``.
        mesh, scale: the mesh file (absolute path) and its scale per axis (mesh only).
        vertices, faces: ``(V, 3)`` m and ``(F, 3)`` vertex indices (trimesh only: a mesh held in memory).
        half_extents: ``(3,)`` box half sizes, m (box only).
        radius, length: m (sphere and cylinder; length is the cylinder's full length along z).
    """

    link: str
    position: np.ndarray
    rotation: np.ndarray
    kind: str
    mesh: Path | None = None
    scale: np.ndarray | None = None
    half_extents: np.ndarray | None = None
    radius: float = 0.0
    length: float = 0.0
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


_GEOMETRY: weakref.WeakKeyDictionary[Robot, list[LinkGeometry]] = weakref.WeakKeyDictionary()


def robot_geometry(robot: Robot) -> list[LinkGeometry]:
    """The collision geometry of the links in ``robot.links``, in URDF order, from Pinocchio's GeometryModel.

    Raises:
        RecordingError: Pinocchio cannot read the geometry, or a shape is none of mesh, box, cylinder, sphere.
    """
    cached = _GEOMETRY.get(robot)
    if cached is not None:
        return cached
    if not robot.urdf_xml:  # a robot read from MJCF: its geometry as MuJoCo compiled it
        compiled = _mujoco_geometry(robot)
        _GEOMETRY[robot] = compiled
        return compiled
    model = robot.model
    try:
        geom_model = pin.buildGeomFromUrdfString(model, robot.urdf_xml, pin.GeometryType.COLLISION)
    except Exception as exc:  # Pinocchio raises RuntimeError/ValueError with its own message
        raise RecordingError(f"cannot read the collision geometry of {robot.name}: {exc}") from None
    wanted = set(robot.links)
    out: list[LinkGeometry] = []
    for obj in geom_model.geometryObjects:
        frame = model.frames[int(obj.parentFrame)]
        if frame.name not in wanted:
            continue
        in_link = frame.placement.inverse() * obj.placement  # obj.placement is relative to the parent joint
        pose = dict(link=frame.name, position=np.array(in_link.translation), rotation=np.array(in_link.rotation))
        shape = obj.geometry
        kind = type(shape).__name__  # coal's (formerly hpp-fcl's) class: BVHModel<BV> for a mesh, Box, ...
        if kind.startswith("BVHModel"):
            out.append(LinkGeometry(kind="mesh", mesh=Path(obj.meshPath), scale=np.array(obj.meshScale), **pose))
        elif kind == "Box":
            out.append(LinkGeometry(kind="box", half_extents=np.array(shape.halfSide), **pose))
        elif kind == "Cylinder":
            out.append(LinkGeometry(kind="cylinder", radius=float(shape.radius), length=2.0 * float(shape.halfLength),
                                    **pose))
        elif kind == "Sphere":
            out.append(LinkGeometry(kind="sphere", radius=float(shape.radius), **pose))
        else:
            raise RecordingError(f"link {frame.name!r} of {robot.name} has a {kind} collision shape; "
                                 "recordings draw meshes, boxes, cylinders and spheres")
    _GEOMETRY[robot] = out
    return out


def _mujoco_geometry(robot: Robot) -> list[LinkGeometry]:
    """The collision geometry of ``robot.links`` from its compiled MuJoCo model (robots read from MJCF).

    MuJoCo's bodies are the links, so each geom's ``geom_pos`` / ``geom_quat`` is its pose in
    the link frame; meshes are drawn from the compiled vertices and faces.
    """
    import mujoco  # only robots read from MJCF need it here

    m = robot.mj_spec().compile()
    wanted = set(robot.links)
    kinds = {int(mujoco.mjtGeom.mjGEOM_BOX): "box", int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
             int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere", int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
             int(mujoco.mjtGeom.mjGEOM_MESH): "trimesh"}
    out: list[LinkGeometry] = []
    for g in range(m.ngeom):
        link = m.body(int(m.geom_bodyid[g])).name
        if link not in wanted or not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        kind = kinds.get(int(m.geom_type[g]))
        if kind is None:
            raise RecordingError(f"link {link!r} of {robot.name} has a geom of MuJoCo type {int(m.geom_type[g])}; "
                                 "recordings draw meshes, boxes, cylinders, capsules and spheres")
        rot = quat_to_matrix(m.geom_quat[g])
        size = np.array(m.geom_size[g])
        pose = dict(link=link, position=np.array(m.geom_pos[g]), rotation=rot)
        if kind == "trimesh":
            k = int(m.geom_dataid[g])
            v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
            f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
            out.append(LinkGeometry(kind=kind, vertices=np.array(m.mesh_vert[v0:v0 + nv], dtype=float),
                                    faces=np.array(m.mesh_face[f0:f0 + nf], dtype=np.int64), **pose))
        elif kind == "box":
            out.append(LinkGeometry(kind=kind, half_extents=size.copy(), **pose))
        elif kind == "sphere":
            out.append(LinkGeometry(kind=kind, radius=float(size[0]), **pose))
        else:  # cylinder, capsule: radius and half-length (of the cylindrical part) along z
            out.append(LinkGeometry(kind=kind, radius=float(size[0]), length=2.0 * float(size[1]), **pose))
    return out


class ArmKinematics:
    """World poses of a robot's links and end effector over many configurations (Pinocchio's forward kinematics)."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.link_frames = [int(self.model.getFrameId(link, pin.BODY)) for link in robot.links]
        self.ee = int(robot.ee_frame_id)

    def frame_poses(self, qs: np.ndarray, frames: Sequence[int]) -> np.ndarray:
        """``(N, F, 4, 4)`` world placements of Pinocchio frames ``frames`` at ``(N, dof)`` configurations."""
        qs = np.asarray(qs, dtype=float).reshape(-1, self.model.nq)
        out = np.empty((len(qs), len(frames), 4, 4))
        m, d = self.model, self.data
        for i, q in enumerate(qs):
            pin.forwardKinematics(m, d, q)
            for k, f in enumerate(frames):
                out[i, k] = pin.updateFramePlacement(m, d, f).homogeneous
        return out

    def ee_positions(self, qs: np.ndarray) -> np.ndarray:
        """``(N, 3)`` end-effector positions (m) of ``(N, dof)`` configurations."""
        return self.frame_poses(qs, [self.ee])[:, 0, :3, 3].copy()

    def link_poses(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Translations ``(N, L, 3)`` m and rotations ``(N, L, 3, 3)`` of ``robot.links``, and EE positions
        ``(N, 3)``."""
        M = self.frame_poses(qs, [*self.link_frames, self.ee])
        return M[:, :-1, :3, 3].copy(), M[:, :-1, :3, :3].copy(), M[:, -1, :3, 3].copy()

    def ee_jacobian_linear(self, q: np.ndarray) -> np.ndarray:
        """``(3, dof)`` linear part of the end-effector Jacobian in the world-aligned frame (m/rad)."""
        J = pin.computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float), self.ee,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.asarray(J[:3])


def log_robot_geometry(rec: rr.RecordingStream, robot: Robot, root: str = "arm") -> list[str]:
    """Log the robot's collision meshes and primitives (static) under ``root/robot/<link>/geom<i>``.

    Each geometry entity has a static Transform3D (its pose in the link frame, and the mesh
    scale); the link entities get their poses from :func:`log_robot_motion`.

    Raises:
        RecordingError: a mesh file is missing.
    """
    out = []
    counter: dict[str, int] = {}
    for g in robot_geometry(robot):
        i = counter.get(g.link, 0)
        counter[g.link] = i + 1
        e = entity_path(root, "robot", g.link, f"geom{i}")
        quaternion = rr.Quaternion(xyzw=matrices_to_quats_xyzw(g.rotation))
        placement = rr.Transform3D(translation=g.position, quaternion=quaternion,
                                   scale=g.scale if g.kind == "mesh" else None)
        if g.kind == "mesh":
            if g.mesh is None or not g.mesh.is_file():
                raise RecordingError(f"robot mesh {g.mesh} of link {g.link!r} not found")
            shape: rr.AsComponents = rr.Asset3D(path=g.mesh, albedo_factor=LINK_COLOR)
        elif g.kind == "box":
            shape = rr.Boxes3D(half_sizes=[shape_size(g.half_extents)], colors=[LINK_COLOR], fill_mode="solid")
        elif g.kind == "trimesh":
            shape = rr.Mesh3D(vertex_positions=shape_size(g.vertices), triangle_indices=g.faces,
                              albedo_factor=LINK_COLOR)
        elif g.kind == "cylinder":
            shape = rr.Cylinders3D(lengths=[g.length], radii=[g.radius], colors=[LINK_COLOR], fill_mode="solid")
        elif g.kind == "capsule":
            shape = rr.Capsules3D(lengths=[g.length], radii=[g.radius], colors=[LINK_COLOR], fill_mode="solid")
        else:
            shape = rr.Ellipsoids3D(half_sizes=[[g.radius] * 3], colors=[LINK_COLOR], fill_mode="solid")
        rec.log(e, placement, shape, static=True)
        out.append(e)
    return out


def log_robot_motion(
    rec: rr.RecordingStream,
    robot: Robot,
    times: np.ndarray,
    positions: np.ndarray,
    *,
    root: str = "arm",
    iteration: int = 0,
    kin: ArmKinematics | None = None,
) -> list[str]:
    """Log an executed motion: link transforms, end-effector trace and joint angles per step, batched.

    Args:
        times: ``(T,)`` step times, s (the ``time`` timeline).
        positions: ``(T, dof)`` joint positions, rad (or m), one row per step.
        iteration: index of the motion rows on the ``iteration`` timeline (the search's last
            iteration + 1), so that the arm is drawn on that timeline too; an extra row at
            iteration 0 holds the first configuration.

    Entities: ``root/robot/<link>`` Transform3D (T + 1 rows), ``root/motion/ee`` Points3D
    (T rows, m), ``root/joints`` Scalars (T rows of ``dof`` values, rad).
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    qs = np.asarray(positions, dtype=float)
    if qs.ndim != 2 or qs.shape[1] != robot.dof or len(qs) != len(times):
        raise InvalidParameterError(
            f"motion needs (T,) times and (T, {robot.dof}) positions, got {times.shape} and {qs.shape}"
        )
    if len(qs) == 0:
        return []
    kin = kin or ArmKinematics(robot)
    p, R, ee = kin.link_poses(qs)
    quats = matrices_to_quats_xyzw(R)
    out = []
    t_col = rr.TimeColumn(TIME_TIMELINE, duration=np.concatenate([[times[0]], times]))
    it_col = iteration_column(np.concatenate([[0], np.full(len(times), iteration)]))
    for j, link in enumerate(robot.links):
        e = entity_path(root, "robot", link)
        if link in robot.static_links:
            rec.log(e, rr.Transform3D(translation=p[0, j], quaternion=quats[0, j]), static=True)
        else:
            tr = np.concatenate([p[:1, j], p[:, j]])
            qu = np.concatenate([quats[:1, j], quats[:, j]])
            rec.send_columns(e, indexes=[t_col, it_col],
                             columns=rr.Transform3D.columns(translation=tr, quaternion=qu))
        out.append(e)
    e = entity_path(root, "motion/ee")
    rec.send_columns(e, indexes=[rr.TimeColumn(TIME_TIMELINE, duration=times)],
                     columns=rr.Points3D.columns(positions=ee.astype(np.float32),
                                                 colors=packed_colors(EE_TRACE_COLOR, len(ee)),
                                                 radii=np.full(len(ee), 0.004, np.float32)))
    out.append(e)
    e = entity_path(root, "joints")
    rec.log(e, rr.SeriesLines(names=list(robot.joint_names)), static=True)
    rec.send_columns(e, indexes=[rr.TimeColumn(TIME_TIMELINE, duration=times)],
                     columns=rr.Scalars.columns(scalars=qs.reshape(-1)).partition(np.full(len(qs), qs.shape[1])))
    out.append(e)
    return out


__all__ = [
    "ArmKinematics",
    "LinkGeometry",
    "log_robot_geometry",
    "log_robot_motion",
    "robot_geometry",
]
