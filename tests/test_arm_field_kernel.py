"""The compiled potential field (spaces/arm_field_kernel.py) against independent references.

* attraction and end-effector attraction: the Python reference field (Pinocchio), to rounding;
* sphere repulsion: a numpy oracle written separately here (Pinocchio link poses and joint Jacobians,
  obstacle distances by the formulas below, outward directions by finite differences of those distances);
* the MuJoCo reference's repulsion: every state it repels is repelled (spheres contain the hulls), mostly
  in nearly the same direction;
* inside obstacles: the outward direction of the nearest face;
* allowed contacts do not repel; held objects do.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from planning_support import SHARED

from manip_planner.collision.broadphase.spheres import robot_spheres
from manip_planner.robot.loader import load_robot
from manip_planner.scene.cell import AllowedContact
from manip_planner.scene.scene import Obstacle, Scene, load_mbm_problems
from manip_planner.spaces import arm_field_kernel as fk
from manip_planner.spaces.arm import ArmSpace

MBM = SHARED / "mbm" / "panda"
R = 0.06


def _rotation(quat_wxyz) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def _distance(c: np.ndarray, ob: Obstacle) -> float:
    """Distance (m) from the point ``c`` to the primitive ``ob`` (0 inside a box, cylinder or capsule's core)."""
    Rm = _rotation(ob.quat_wxyz)
    local = Rm.T @ (c - np.asarray(ob.pos, dtype=float))
    if ob.type == "sphere":
        return float(np.linalg.norm(local)) - ob.radius
    if ob.type == "box":
        return float(np.linalg.norm(np.maximum(np.abs(local) - np.asarray(ob.half_extents), 0.0)))
    if ob.type == "capsule":
        h = 0.5 * ob.length
        return float(np.linalg.norm(local - [0.0, 0.0, np.clip(local[2], -h, h)])) - ob.radius
    assert ob.type == "cylinder"
    radial = max(math.hypot(local[0], local[1]) - ob.radius, 0.0)
    axial = max(abs(local[2]) - 0.5 * ob.length, 0.0)
    return math.hypot(radial, axial)


def _oracle_repulsion(space: ArmSpace, q: np.ndarray, radius: float) -> tuple[np.ndarray, float]:
    """``sum J^T F`` over the (geom, obstacle) pairs nearer than ``radius`` by spheres, and the smallest centre
    distance of a repelling sphere (the finite differences need it clearly positive)."""
    robot, scene = space.robot, space.scene
    sp = robot_spheres(robot)
    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    poses = robot.link_poses(q)
    links = space.field._apf_links()
    tau = np.zeros(robot.dof)
    closest = math.inf
    h = 1e-7
    for li, link in enumerate(sp.links):
        if link not in links:
            continue
        p_link, R_link = poses[link]
        J = pin.getJointJacobian(model, data, robot.link_joint[link], pin.WORLD)
        for g in np.unique(sp.geom[sp.link_index == li]):
            sel = (sp.link_index == li) & (sp.geom == g)
            centres = sp.centers[sel] @ R_link.T + p_link
            radii = sp.radii[sel]
            for ob in scene.obstacles:
                d = [_distance(c, ob) - r for c, r in zip(centres, radii, strict=True)]
                k = int(np.argmin(d))
                if d[k] >= radius:
                    continue
                c = centres[k]
                closest = min(closest, d[k] + radii[k])
                away = np.array([(_distance(c + h * e, ob) - _distance(c - h * e, ob)) / (2 * h) for e in np.eye(3)])
                point = c - radii[k] * away
                dd = max(d[k], space.apf.min_distance)
                F = (1.0 / dd - 1.0 / radius) / dd**2 * away
                tau += F @ J[:3] + np.cross(point, F) @ J[3:]
    return tau, closest


@pytest.fixture(scope="module")
def shelf():
    p = next(p for p in load_mbm_problems(MBM / "bookshelf_small.json") if p.split == "dev")
    return ArmSpace(p.robot, p.scene, field="compiled"), ArmSpace(p.robot, p.scene, field="python")


def _near_states(space: ArmSpace, n: int, seed: int, tries: int = 5000) -> list[np.ndarray]:
    """Up to ``n`` random states (of ``tries``) with some compiled repulsion."""
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    for _ in range(tries):
        q = space.sample(rng)
        if space.field.repulsion(q, R).any():
            out.append(q)
            if len(out) == n:
                break
    return out


def test_the_attractions_are_the_reference_ones(shelf):
    compiled, python = shelf
    rng = np.random.default_rng(1)
    for _ in range(200):
        q, target = compiled.sample(rng), compiled.sample(rng)
        np.testing.assert_allclose(compiled.field.ee_attraction(q, target), python.field.ee_attraction(q, target),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(compiled.field.attraction(q, target), python.field.attraction(q, target),
                                   rtol=0, atol=1e-12)
    assert not compiled.field.attraction(q, q).any()


def test_the_sphere_repulsion_is_the_oracle_one(shelf):
    compiled, _ = shelf
    checked = 0
    for q in _near_states(compiled, 80, seed=2):
        want, closest = _oracle_repulsion(compiled, q, R)
        if closest < 1e-4:  # a centre on or inside an obstacle: no finite difference there
            continue
        got = compiled.field.repulsion(q, R)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6 * np.abs(want).max())
        checked += 1
    assert checked >= 30


def test_every_primitive_type_repels_as_the_oracle_says():
    robot = load_robot("panda")
    q = robot.configurations["home"].copy()
    elbow = robot.link_poses(q)["panda_link4"][0]
    tilt = (math.cos(0.3), math.sin(0.3), 0.0, 0.0)
    for ob in (Obstacle.box(tuple(elbow + [0, 0.1, 0]), (0.04, 0.03, 0.05), quat_wxyz=tilt),
               Obstacle.sphere(tuple(elbow + [0, 0.1, 0.02]), 0.03),
               Obstacle.cylinder(tuple(elbow + [0.02, 0.11, 0]), 0.03, 0.1, quat_wxyz=tilt),
               Obstacle.capsule(tuple(elbow + [0, 0.1, -0.02]), 0.025, 0.08, quat_wxyz=tilt)):
        space = ArmSpace(robot, Scene.from_primitives([ob]), field="compiled")
        want, closest = _oracle_repulsion(space, q, 0.1)
        assert closest > 1e-4 and np.abs(want).max() > 0, ob.type
        np.testing.assert_allclose(space.field.repulsion(q, 0.1), want, rtol=1e-5, atol=1e-6 * np.abs(want).max(),
                                   err_msg=ob.type)


def test_inside_an_obstacle_the_push_is_out_through_the_nearest_face():
    o_type = np.array([fk.BOX, fk.CYLINDER, fk.CAPSULE, fk.SPHERE], dtype=np.int64)
    c, s = math.cos(0.4), math.sin(0.4)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    o_R = np.stack([rot] * 4)
    o_p = np.zeros((4, 3))
    o_size = np.array([[0.1, 0.2, 0.3], [0.1, 0.3, 0.0], [0.1, 0.3, 0.0], [0.2, 0.0, 0.0]])
    # 0.02 m inside the box's +x face
    d, *u = fk._surface(*(rot @ [0.08, 0.0, 0.0]), 0, o_type, o_R, o_p, o_size)
    assert d == pytest.approx(-0.02) and np.allclose(u, rot @ [1.0, 0.0, 0.0])
    # inside the cylinder near its -z cap, and near its side
    d, *u = fk._surface(*(rot @ [0.0, 0.0, -0.29]), 1, o_type, o_R, o_p, o_size)
    assert d == pytest.approx(-0.01) and np.allclose(u, [0.0, 0.0, -1.0])
    d, *u = fk._surface(*(rot @ [0.0, 0.07, 0.0]), 1, o_type, o_R, o_p, o_size)
    assert d == pytest.approx(-0.03) and np.allclose(u, rot @ [0.0, 1.0, 0.0])
    # outside a capsule's end cap: along the axis
    d, *u = fk._surface(*(rot @ [0.0, 0.0, 0.45]), 2, o_type, o_R, o_p, o_size)
    assert d == pytest.approx(0.05) and np.allclose(u, [0.0, 0.0, 1.0])
    d, *u = fk._surface(0.0, 0.0, 0.1, 3, o_type, o_R, o_p, o_size)
    assert d == pytest.approx(-0.1) and np.allclose(u, [0.0, 0.0, 1.0])


def test_the_mujoco_reference_repels_only_where_the_spheres_do():
    """The spheres contain the hulls, so a pair within R for MuJoCo is within R by spheres; at valid states
    (the planner steers from those only) the two pushes point mostly the same way (the spheres overshoot the
    hulls by ~13 mm, so they are not equal)."""
    p = next(p for p in load_mbm_problems(MBM / "cage.json") if p.split == "dev")
    compiled, python = ArmSpace(p.robot, p.scene, field="compiled"), ArmSpace(p.robot, p.scene, field="python")
    rng = np.random.default_rng(3)
    cosines = []
    for _ in range(1500):
        q = compiled.sample(rng)
        if not compiled.is_valid(q):
            continue
        a, b = compiled.field.repulsion(q, R), python.field.repulsion(q, R)
        if b.any():
            assert a.any()
            cosines.append(float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b))))
    cosines = np.array(cosines)
    assert len(cosines) >= 50
    # measured (cage, bookshelf_small, table_pick, box dev scenes): median 0.996-0.997, 91-97% above 0.9,
    # 98-100% positive
    assert np.median(cosines) > 0.98 and (cosines > 0.9).mean() > 0.85 and (cosines > 0.0).mean() > 0.95


def test_allowed_contacts_do_not_repel_and_held_objects_do():
    robot = load_robot("panda")
    q = robot.configurations["home"].copy()
    hand = robot.link_poses(q)["panda_hand"][0]
    box = Obstacle.box(tuple(hand + [0.0, 0.0, -0.12]), (0.1, 0.1, 0.01), name="plate")
    scene = Scene.from_primitives([box])
    assert ArmSpace(robot, scene, field="compiled").field.repulsion(q, 0.1).any()
    allowed = dataclasses.replace(scene, allowed=(AllowedContact("arm", "plate"),))
    assert not ArmSpace(robot, allowed, field="compiled").field.repulsion(q, 0.1).any()
    # a held rod below the hand, an obstacle near the rod's tip only
    rod = Obstacle.box((0.0, 0.0, 0.25), (0.01, 0.01, 0.08))
    tip = robot.link_poses(q)["panda_hand"]
    tip_world = tip[0] + tip[1] @ np.array([0.0, 0.0, 0.33])
    near_tip = Scene.from_primitives([Obstacle.sphere(tuple(tip_world + [0.0, 0.0, -0.04]), 0.02)])
    bare = ArmSpace(robot, near_tip, field="compiled")
    holding = bare.attach(rod, "panda_hand")
    assert not bare.field.repulsion(q, 0.05).any()
    assert holding.field.repulsion(q, 0.05).any()
    ref = holding.field.repulsion(q, 0.05)
    held_ref = ArmSpace(robot, near_tip, field="python").attach(rod, "panda_hand").field.repulsion(q, 0.05)
    assert held_ref.any() and ref @ held_ref > 0


def test_an_unknown_field_kind_is_refused_with_the_valid_ones():
    from manip_planner.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="compiled, python"):
        ArmSpace("panda", Scene("empty"), field="fast")
