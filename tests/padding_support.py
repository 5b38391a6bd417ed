"""An exact distance oracle independent of MuJoCo: coal's GJK on the convex hulls of the URDF's collision
meshes (the shapes MuJoCo collides) and on the scene's primitives, placed by Pinocchio."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin


class CoalDistance:
    """Smallest distance (m) between ``robot``'s moving links and ``scene``'s obstacles, by coal."""

    def __init__(self, robot, scene) -> None:
        self.robot = robot
        gm = pin.buildGeomFromUrdfString(robot.model, robot.urdf_xml, pin.COLLISION)
        self.geom_model = gm
        self.links = [robot.model.frames[g.parentFrame].name for g in gm.geometryObjects]
        self.moving = [i for i, link in enumerate(self.links) if link not in robot.static_links]
        self.shapes = []
        for g in gm.geometryObjects:
            shape = g.geometry
            if isinstance(shape, coal.BVHModelBase):
                shape.buildConvexRepresentation(False)
                shape = shape.convex
            self.shapes.append(shape)
        self.obstacles = []
        for ob in scene.obstacles:
            w, x, y, z = ob.quat_wxyz
            tf = coal.Transform3s(
                pin.Quaternion(w, x, y, z).normalized().toRotationMatrix(), np.array(ob.pos, dtype=float)
            )
            if ob.type == "box":
                shape = coal.Box(*(2.0 * np.array(ob.half_extents)))
            elif ob.type == "cylinder":
                shape = coal.Cylinder(ob.radius, ob.length)
            else:
                shape = coal.Sphere(ob.radius)
            self.obstacles.append((shape, tf))
        self.geom_data = pin.GeometryData(gm)
        self.data = robot.model.createData()

    def distance(self, q: np.ndarray) -> float:
        """Smallest moving-link / obstacle distance at ``q`` (m; negative: penetration)."""
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geom_model, self.geom_data, np.asarray(q, float))
        best = np.inf
        req = coal.DistanceRequest()
        for i in self.moving:
            M = self.geom_data.oMg[i]
            t1 = coal.Transform3s(M.rotation, M.translation)
            for shape, t2 in self.obstacles:
                res = coal.DistanceResult()
                best = min(best, coal.distance(self.shapes[i], t1, shape, t2, req, res))
        return float(best)

    def path_distance(self, path: np.ndarray, spacing: float) -> float:
        """Smallest distance over ``path`` sampled every ``spacing`` rad (waypoints included)."""
        path = np.asarray(path, dtype=float)
        best = self.distance(path[0])
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
            for t in np.arange(1, n + 1) / n:
                best = min(best, self.distance(a + t * (b - a)))
        return best
