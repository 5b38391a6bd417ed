"""Task-space APF on the arm: repulsion pushes links away from obstacles, attraction pulls the end
effector toward the target's pose, both mapped through Jacobians (tau = J^T F). Both field
implementations (compiled, python) run the behavioural tests; the compiled one's agreement with the
reference is in tests/test_arm_field_kernel.py."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manip_planner.collision.mujoco import ProximityModel
from manip_planner.scene.scene import Obstacle, Scene
from manip_planner.spaces.base import APFParams, unit
from manip_planner.spaces.arm import ArmAPF, ArmSpace

R = 0.08


def _box_beside_elbow(robot, q, gap):
    """A box whose face is ``gap`` m from the Panda's elbow (link4), along world y."""
    poses = robot.link_poses(q)
    elbow = poses["panda_link4"][0]

    def scene(y):
        return Scene.from_primitives([Obstacle.box(tuple(elbow + [0, y + 0.05, 0]), (0.05, 0.05, 0.05), name="box")])

    lo, hi = 0.0, 0.5
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        d = ProximityModel(robot, scene(mid), 1.0).query(q).dist.min()
        lo, hi = (mid, hi) if d < gap else (lo, mid)
    return scene(hi)


@pytest.fixture(scope="module")
def elbow_world():
    from manip_planner.robot.loader import load_robot

    robot = load_robot("panda")
    q = robot.configurations["home"].copy()
    q[0] = 0.3
    return robot, _box_beside_elbow(robot, q, 0.02), q


@pytest.fixture(scope="module", params=["compiled", "python"])
def elbow_case(request, elbow_world):
    robot, scene, q = elbow_world
    space = ArmSpace(robot, scene, apf_params=APFParams(1.0, 0.5, R), field=request.param)
    assert space.field.kind == request.param
    return space, q


@pytest.fixture(scope="module")
def elbow_python(elbow_world):
    robot, scene, q = elbow_world
    return ArmSpace(robot, scene, apf_params=APFParams(1.0, 0.5, R), field="python"), q


def _nearest(space, q):
    return float(space.proximity_model(R).query(q).dist.min())


def test_a_link_next_to_a_box_is_pushed_away(elbow_case):
    space, q = elbow_case
    prox = space.proximity_model(R).query(q)
    assert prox.size > 0 and space.robot.links[prox.links[np.argmin(prox.dist)]] in ("panda_link4", "panda_link3")
    rep = space.repulsion(q, R)
    assert np.linalg.norm(rep) > 0
    d0 = _nearest(space, q)
    eps = 0.01
    assert _nearest(space, q + eps * unit(rep)) > d0 + 1e-4  # moving along the repulsion clears the box
    assert _nearest(space, q - eps * unit(rep)) < d0 - 1e-4  # and against it comes closer
    # the box is at +y of the elbow: the elbow's own velocity along the repulsion points to -y
    data = space.robot.model.createData()
    pin.computeJointJacobians(space.robot.model, data, q)
    link_joint = space.robot.link_joint["panda_link4"]
    J = pin.getJointJacobian(space.robot.model, data, link_joint, pin.LOCAL_WORLD_ALIGNED)
    assert (J[:3] @ unit(rep))[1] < 0


def test_the_repulsion_is_the_transposed_jacobian_of_the_nearest_points(elbow_python):
    """For each pair, tau_i . dq = F_i . dp_i: compare with finite differences of the pair distances (the
    MuJoCo reference's pairs; the compiled field's sphere pairs: tests/test_arm_field_kernel.py)."""
    space, q = elbow_python
    prox = space.proximity_model(R).query(q)
    d = np.maximum(prox.dist, space.apf.min_distance)
    mag = (1 / d - 1 / R) / d**2
    rng = np.random.default_rng(0)
    rep = space.repulsion(q, R)
    for _ in range(3):
        dq = rng.normal(size=7) * 1e-4
        after = space.proximity_model(R).query(q + dq)
        # d(dist_i) = away_i . dp_i = (J_i^T away_i) . dq, so sum_i mag_i d(dist_i) ~ rep . dq
        change = 0.0
        for i in range(prox.size):
            j = np.flatnonzero((after.geoms == prox.geoms[i]) & (after.obstacles == prox.obstacles[i]))
            change += mag[i] * (after.dist[j[0]] - prox.dist[i])
        assert change == pytest.approx(float(rep @ dq), rel=0.05, abs=1e-6 * np.abs(mag).sum())


def test_no_repulsion_without_obstacles_in_range(elbow_case):
    space, q = elbow_case
    assert not space.repulsion(q, 0.005).any()
    far = ArmSpace("panda", Scene.from_primitives([Obstacle.sphere((-2.0, 0.0, 0.5), 0.1)]),
                   field=space.field.kind)
    assert not far.repulsion(q, R).any()


def test_repulsion_is_cached_per_state(elbow_python):
    space, q = elbow_python
    q = q + 1e-3
    before = space.apf_calls
    a = space.repulsion(q, R)
    b = space.repulsion(q.copy(), R)
    assert space.apf_calls == before + 1
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("field", ["compiled", "python"])
def test_ee_attraction_is_the_gradient_of_the_pose_error(field):
    space = ArmSpace("panda", Scene("empty"), apf=ArmAPF(task_weight=1.0, orientation_scale=1e-6), field=field)
    robot = space.robot
    rng = np.random.default_rng(2)
    q = robot.configurations["home"] + rng.normal(scale=0.2, size=7)
    target = robot.configurations["home"] + rng.normal(scale=0.3, size=7)
    pt = robot.ee_pose(target)[0]

    def cost(x):
        return 0.5 * float(np.sum((pt - robot.ee_pose(x)[0]) ** 2))

    grad = np.array([(cost(q + 1e-6 * e) - cost(q - 1e-6 * e)) / 2e-6 for e in np.eye(7)])
    np.testing.assert_allclose(space.ee_attraction(q, target), -grad, rtol=1e-4, atol=1e-8)


@pytest.mark.parametrize("field", ["compiled", "python"])
def test_attraction_is_a_unit_blend_that_approaches_the_target(field):
    space = ArmSpace("panda", Scene("empty"), apf=ArmAPF(task_weight=1.0, orientation_scale=0.1), field=field)
    robot = space.robot
    rng = np.random.default_rng(4)
    for _ in range(20):
        target = space.sample(rng)
        q = space.clip(target + rng.normal(scale=0.05, size=7))
        att = space.attraction(q, target)
        assert np.linalg.norm(att) == pytest.approx(1.0)
        step = q + 1e-3 * att
        assert np.linalg.norm(target - step) < np.linalg.norm(target - q)  # joint distance decreases
        assert np.linalg.norm(robot.ee_pose(target)[0] - robot.ee_pose(step)[0]) <= np.linalg.norm(
            robot.ee_pose(target)[0] - robot.ee_pose(q)[0]
        ) + 1e-6
    assert not space.attraction(target, target).any()
    joint_only = ArmSpace("panda", Scene("empty"), apf=ArmAPF(task_weight=0.0), field=field)
    np.testing.assert_allclose(joint_only.attraction(q, target), unit(target - q))


def test_apf_force_composes_the_unit_terms(elbow_case):
    space, q = elbow_case
    params = APFParams(2.0, 0.7, R)
    target = space.robot.configurations["ready"] + 0.3
    goal = space.robot.configurations["ready"] - 0.3
    f = space.apf_force(q, target, params, goal=goal, goal_weight=0.5)
    expected = 2.0 * space.attraction(q, target) + 1.0 * space.attraction(q, goal) + 0.7 * unit(space.repulsion(q, R))
    np.testing.assert_allclose(f, expected)
