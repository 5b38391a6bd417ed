"""Robot descriptions: Pinocchio model + MuJoCo model of the same robot, limits, filtering, names."""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from manip_planner.errors import (
    NonFiniteStateError,
    OutOfBoundsError,
    SceneFileError,
    StateDimensionError,
    UnknownNameError,
)
from manip_planner.robots import available_robots, load_robot, robots_folder


@pytest.fixture(scope="module", params=["panda", "ur5"])
def robot(request):
    return load_robot(request.param)


def test_both_robots_are_available():
    assert {"panda", "ur5"} <= set(available_robots())


def test_unknown_robot_lists_valid_names():
    with pytest.raises(UnknownNameError) as info:
        load_robot("pandaa")
    assert "panda" in str(info.value) and "ur5" in str(info.value)


def test_joints_and_limits_come_from_the_urdf(robot):
    if robot.name == "panda":
        assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
        np.testing.assert_allclose(robot.velocity_limits, [2.175] * 4 + [2.61] * 3)
        assert robot.upper[3] == pytest.approx(-0.0698)
        assert robot.ee_frame == "panda_hand_tcp"
    else:
        assert robot.dof == 6
        np.testing.assert_allclose(robot.velocity_limits, [3.15] * 3 + [3.2] * 3)
        np.testing.assert_allclose(robot.upper, np.pi, atol=1e-6)
    assert robot.model.nq == robot.dof
    assert np.all(robot.acceleration_limits > 0)
    assert "home" in robot.configurations


def _plain_model(robot):
    return robot.mj_spec().compile()


def test_pinocchio_and_mujoco_link_poses_agree(robot):
    m = _plain_model(robot)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)]
    assert set(robot.links) <= set(bodies)
    import pinocchio as pin

    data = robot.model.createData()
    worst = 0.0
    for _ in range(50):
        q = rng.uniform(robot.lower, robot.upper)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        pin.framesForwardKinematics(robot.model, data, q)
        for name in bodies:
            if not robot.model.existFrame(name):
                continue
            M = data.oMf[robot.model.getFrameId(name)]
            b = m.body(name).id
            worst = max(worst, np.abs(d.xpos[b] - M.translation).max(), np.abs(d.xmat[b].reshape(3, 3) - M.rotation).max())
    assert worst < 1e-9


def test_panda_fingers_are_held_open():
    robot = load_robot("panda")
    rng = np.random.default_rng(0)
    for _ in range(5):
        poses = robot.link_poses(rng.uniform(robot.lower, robot.upper))
        gap = np.linalg.norm(poses["panda_leftfinger"][0] - poses["panda_rightfinger"][0])
        assert gap == pytest.approx(0.08, abs=1e-9)


def test_self_collision_filtering_is_srdf_plus_adjacency(robot):
    desc = robot.description
    srdf = ET.parse(robots_folder() / desc.srdf).getroot()
    expected = {tuple(sorted((e.get("link1"), e.get("link2")))) for e in srdf.findall("disable_collisions")}
    assert robot.disabled_pairs == expected
    all_pairs = {tuple(sorted(p)) for p in itertools.combinations(robot.links, 2)}
    checked = set(robot.self_pairs)
    static = {p for p in all_pairs if p[0] in robot.static_links and p[1] in robot.static_links}
    assert checked == all_pairs - expected - set(robot.adjacent_pairs) - static
    # adjacency: every link with geometry (but the root) is adjacent to its nearest ancestor with geometry
    assert len(robot.adjacent_pairs) == len(robot.links) - 1


def test_panda_srdf_pairs_overlap_without_the_filter_but_are_ignored():
    """At the zero pose several Panda hulls overlap. The plain MuJoCo model reports SRDF-disabled pairs
    among them; the checker reports exactly the others."""
    from manip_planner.collision import CollisionChecker
    from manip_planner.scenes import Scene

    robot = load_robot("panda")
    m = _plain_model(robot)
    d = mujoco.MjData(m)
    q = np.clip(np.zeros(7), robot.lower, robot.upper)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    plain = {
        tuple(sorted((mujoco.mj_id2name(m, 1, m.geom_bodyid[c.geom1]), mujoco.mj_id2name(m, 1, m.geom_bodyid[c.geom2]))))
        for c in d.contact[: d.ncon]
    }
    assert plain & robot.disabled_pairs, "expected overlapping hulls of SRDF-disabled pairs at the zero pose"
    checker = CollisionChecker(robot, Scene("empty"))
    reported = {tuple(sorted((c.geom1, c.geom2))) for c in checker.contacts(q)}
    assert reported == plain - robot.disabled_pairs
    assert reported <= set(robot.self_pairs)


def test_configuration_errors_name_the_joints(robot):
    home = robot.configurations["home"]
    with pytest.raises(StateDimensionError, match=robot.joint_names[0]):
        robot.configuration(list(home) + [0.0])
    bad = home.copy()
    bad[1] = np.nan
    with pytest.raises(NonFiniteStateError):
        robot.configuration(bad)
    bad = home.copy()
    bad[2] = robot.upper[2] + 0.5
    with pytest.raises(OutOfBoundsError, match=robot.joint_names[2]):
        robot.configuration(bad)
    with pytest.raises(UnknownNameError, match="home"):
        robot.configuration("no_such_pose")


_GOOD = """
name = "{name}"
urdf = "panda_description/urdf/panda.urdf"
srdf = "panda_description/srdf/panda.srdf"
arm_joints = ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5", "panda_joint6", "panda_joint7"]
end_effector = "panda_hand_tcp"
acceleration_limits = [1, 1, 1, 1, 1, 1, 1]
[fixed_joints]
panda_finger_joint1 = 0.02
panda_finger_joint2 = 0.02
[configurations]
home = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
"""


def _write(tmp_path, text, name="myarm"):
    p = tmp_path / f"{name}.toml"
    p.write_text(text.format(name=name))
    return p


def test_a_custom_description_loads(tmp_path):
    robot = load_robot(_write(tmp_path, _GOOD))
    poses = robot.link_poses(robot.configurations["home"])
    gap = np.linalg.norm(poses["panda_leftfinger"][0] - poses["panda_rightfinger"][0])
    assert gap == pytest.approx(0.04, abs=1e-9)


@pytest.mark.parametrize(
    "edit, error, text",
    [
        (lambda s: s.replace('urdf = "panda_description/urdf/panda.urdf"\n', ""), SceneFileError, "urdf"),
        (lambda s: s.replace("panda_finger_joint2 = 0.02", ""), SceneFileError, "panda_finger_joint2"),
        (lambda s: s.replace("panda_finger_joint1 = 0.02", "panda_finger_joint1 = 0.5"), SceneFileError, "limits"),
        (lambda s: s.replace("panda_finger_joint2 = 0.02", "panda_finger_joint9 = 0.02"), UnknownNameError, "panda_finger_joint9"),
        (lambda s: s.replace("home = [0.0, -0.785,", "home = [-0.785,"), SceneFileError, "configurations.home"),
        (lambda s: s.replace("home = [0.0, -0.785, 0.0, -2.356", "home = [0.0, -0.785, 0.0, 2.356"), SceneFileError, "panda_joint4"),
        (lambda s: s.replace('end_effector = "panda_hand_tcp"', 'end_effector = "tip"'), UnknownNameError, "tip"),
        (lambda s: s.replace("acceleration_limits = [1, 1, 1, 1, 1, 1, 1]", "acceleration_limits = [1, 1]"), SceneFileError, "acceleration_limits"),
    ],
)
def test_malformed_descriptions_are_typed_errors(tmp_path, edit, error, text):
    with pytest.raises(error, match=text):
        load_robot(_write(tmp_path, edit(_GOOD)))
