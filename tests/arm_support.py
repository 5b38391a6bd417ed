"""Helpers of the arm tests: an independent collision check (Pinocchio + coal, exact meshes) and shared paths.

The planner checks collisions with MuJoCo on the convex hulls of the URDF's
meshes. This check uses another library (coal, through Pinocchio's geometry
model) on the exact triangle meshes, with the same pair filtering (robot vs
obstacles for moving links, and the robot's checked self pairs). Hulls contain
the meshes, so anything MuJoCo calls free must be free here too.
"""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

SHARED = Path(__file__).resolve().parents[2] / "shared"
MBM = SHARED / "mbm" / "panda"


class CoalCheck:
    """Exact-mesh collision check of ``robot`` in ``scene`` (independent of MuJoCo)."""

    def __init__(self, robot, scene) -> None:
        self.robot = robot
        gm = pin.buildGeomFromUrdfString(robot.model, robot.urdf_xml, pin.COLLISION)
        n_robot = len(gm.geometryObjects)
        link_of = [robot.model.frames[g.parentFrame].name for g in gm.geometryObjects]
        for i, ob in enumerate(scene.obstacles):
            w, x, y, z = ob.quat_wxyz
            placement = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), np.array(ob.pos))
            if ob.type == "box":
                shape = coal.Box(*(2.0 * np.array(ob.half_extents)))
            elif ob.type == "cylinder":
                shape = coal.Cylinder(ob.radius, ob.length)
            else:
                shape = coal.Sphere(ob.radius)
            gm.addGeometryObject(pin.GeometryObject(f"obstacle:{i}", 0, 0, placement, shape))
        allowed = set(robot.self_pairs)
        for a in range(n_robot):
            for b in range(a + 1, len(gm.geometryObjects)):
                if b >= n_robot:
                    if link_of[a] not in robot.static_links:
                        gm.addCollisionPair(pin.CollisionPair(a, b))
                elif tuple(sorted((link_of[a], link_of[b]))) in allowed:
                    gm.addCollisionPair(pin.CollisionPair(a, b))
        self.geom_model = gm
        self.geom_data = pin.GeometryData(gm)
        self.data = robot.model.createData()
        self.static_collision = False
        if any(l in robot.static_links for l in link_of):
            # the base never moves: test it against the obstacles once
            base = [i for i, l in enumerate(link_of) if l in robot.static_links]
            q0 = np.clip(np.zeros(robot.dof), robot.lower, robot.upper)
            pin.updateGeometryPlacements(robot.model, self.data, gm, self.geom_data, q0)
            for a in base:
                for b in range(n_robot, len(gm.geometryObjects)):
                    req, res = coal.CollisionRequest(), coal.CollisionResult()
                    o1, o2 = gm.geometryObjects[a], gm.geometryObjects[b]
                    t1 = coal.Transform3s(self.geom_data.oMg[a].rotation, self.geom_data.oMg[a].translation)
                    t2 = coal.Transform3s(self.geom_data.oMg[b].rotation, self.geom_data.oMg[b].translation)
                    if coal.collide(o1.geometry, t1, o2.geometry, t2, req, res):
                        self.static_collision = True

    def state_free(self, q: np.ndarray) -> bool:
        q = np.asarray(q, dtype=float)
        if np.any(q < self.robot.lower - 1e-9) or np.any(q > self.robot.upper + 1e-9) or not np.all(np.isfinite(q)):
            return False
        if self.static_collision:
            return False
        return not pin.computeCollisions(self.robot.model, self.data, self.geom_model, self.geom_data, q, True)

    def first_bad_state(self, path: np.ndarray, spacing: float) -> int | None:
        """Index of the first segment with a colliding state when sampled every ``spacing`` rad; ``None`` if free."""
        path = np.asarray(path, dtype=float)
        if not self.state_free(path[0]):
            return -1
        for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
            for t in np.arange(1, n + 1) / n:
                if not self.state_free(a + t * (b - a)):
                    return i
        return None


def dense(path: np.ndarray, spacing: float) -> np.ndarray:
    """``path`` resampled so that no segment is longer than ``spacing``."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.append(a + (np.arange(1, n + 1) / n)[:, None] * (b - a))
    return np.concatenate(out)


class NearContacts:
    """A test oracle of "almost touching": MuJoCo with obstacle margin ``within`` (m) reports every
    robot-obstacle pair nearer than that, and every penetrating self pair, with its signed distance (m)."""

    def __init__(self, robot, scene, within: float) -> None:
        import mujoco

        from manip_planner.collision.mujoco import build_spec

        self._mujoco = mujoco
        self.model = build_spec(robot, scene, obstacle_margin=within).compile()
        self.data = mujoco.MjData(self.model)

    def distances(self, q: np.ndarray) -> list[float]:
        """Signed distances (m) of the pairs MuJoCo reports at ``q``."""
        self.data.qpos[:] = q
        self._mujoco.mj_kinematics(self.model, self.data)
        self._mujoco.mj_collision(self.model, self.data)
        return [float(d) for d in self.data.contact.dist[: self.data.ncon]]
