"""Obstacle primitives (:class:`manip_planner.scene.scene.Obstacle`) as rerun shapes: the scene's, and shapes held
by a link.

Entities under ``root``::

    root/world/{boxes,cylinders,capsules,spheres,meshes}   the scene's obstacles (static, world frame, m), one entity
                                                           per type
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
from scipy.spatial import ConvexHull

from manip_planner.errors import InvalidParameterError
from manip_planner.rotations import quat_to_matrix, wxyz_to_xyzw
from manip_planner.scene.obstacle import shape_size
from manip_planner.scene.scene import Obstacle, Scene
from manip_planner.viz.common import entity_path

#: Colour of scene obstacles (RGBA).
SCENE_COLOR = (150, 150, 160, 255)
#: Entity name of each obstacle type under ``root/world``.
WORLD_ENTITIES = {"box": "boxes", "cylinder": "cylinders", "capsule": "capsules", "sphere": "spheres",
                  "mesh": "meshes"}


def obstacle_shapes(obstacles: Sequence[Obstacle], color: Sequence[int] = SCENE_COLOR) -> rr.AsComponents:
    """One rerun archetype holding ``obstacles``, all of one type, each at its ``pos`` / ``quat_wxyz`` (m).

    Boxes become Boxes3D, cylinders Cylinders3D and capsules Capsules3D (along their local z),
    spheres Ellipsoids3D, solid, labelled with the obstacles' names (labels hidden); meshes become
    one Mesh3D of their convex hulls' triangles, in the world frame.

    Raises:
        InvalidParameterError: no obstacles, or obstacles of more than one type.
    """
    kinds = {o.type for o in obstacles}
    if len(kinds) != 1:
        raise InvalidParameterError(f"obstacle_shapes needs obstacles of one type, got {sorted(kinds) or 'none'}")
    kind = kinds.pop()
    centers = [o.pos for o in obstacles]
    colors = [tuple(color)]
    labels = [o.name for o in obstacles]
    quaternions = [wxyz_to_xyzw(o.quat_wxyz).tolist() for o in obstacles]
    if kind == "box":
        return rr.Boxes3D(half_sizes=[shape_size(o.half_extents) for o in obstacles], quaternions=quaternions,
                          centers=centers, colors=colors, fill_mode="solid", labels=labels, show_labels=False)
    if kind == "cylinder":
        return rr.Cylinders3D(radii=[shape_size(o.radius) for o in obstacles],
                              lengths=[shape_size(o.length) for o in obstacles], quaternions=quaternions,
                              centers=centers, colors=colors, fill_mode="solid", labels=labels, show_labels=False)
    if kind == "capsule":
        return rr.Capsules3D(radii=[shape_size(o.radius) for o in obstacles],
                             lengths=[shape_size(o.length) for o in obstacles], translations=centers,
                             quaternions=quaternions, colors=colors, fill_mode="solid", labels=labels,
                             show_labels=False)
    if kind == "mesh":
        return _hull_meshes(obstacles, color)
    return rr.Ellipsoids3D(half_sizes=[[shape_size(o.radius)] * 3 for o in obstacles], centers=centers, colors=colors,
                           fill_mode="solid", labels=labels, show_labels=False)


def _hull_meshes(obstacles: Sequence[Obstacle], color: Sequence[int]) -> rr.Mesh3D:
    """One Mesh3D holding the convex hulls of mesh obstacles, placed in the world frame (m)."""
    verts, faces, offset = [], [], 0
    for o in obstacles:
        local = np.asarray(o.vertices, dtype=float)
        hull = ConvexHull(local)
        rot = quat_to_matrix(o.quat_wxyz)
        verts.append(local @ rot.T + np.asarray(o.pos))
        faces.append(hull.simplices + offset)
        offset += len(local)
    return rr.Mesh3D(vertex_positions=np.concatenate(verts), triangle_indices=np.concatenate(faces),
                     albedo_factor=tuple(color))


def log_scene(rec: rr.RecordingStream, scene: Scene, root: str = "arm") -> list[str]:
    """Log a scene's obstacles (static, world frame, m) under ``root/world/<type>``. Returns the entities logged."""
    out = []
    for kind, name in WORLD_ENTITIES.items():
        group = [o for o in scene.obstacles if o.type == kind]
        if group:
            e = entity_path(root, "world", name)
            rec.log(e, obstacle_shapes(group), static=True)
            out.append(e)
    return out


__all__ = ["SCENE_COLOR", "WORLD_ENTITIES", "log_scene", "obstacle_shapes"]
