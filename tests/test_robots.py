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
from manip_planner.robot.loader import available_robots, load_robot, robots_folder


#: The shipped robots; every contract test below runs on each.
ROBOTS = ["panda", "ur5", "xarm7"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


def test_every_robot_is_available():
    assert set(ROBOTS) <= set(available_robots())


def test_unknown_robot_lists_valid_names():
    with pytest.raises(UnknownNameError) as info:
        load_robot("pandaa")
    assert all(n in str(info.value) for n in ROBOTS)


def test_joints_and_limits_come_from_the_urdf(robot):
    if robot.name == "panda":
        assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
        np.testing.assert_allclose(robot.velocity_limits, [2.175] * 4 + [2.61] * 3)
        assert robot.upper[3] == pytest.approx(-0.0698)
        assert robot.ee_frame == "panda_hand_tcp"
    elif robot.name == "ur5":
        assert robot.dof == 6
        np.testing.assert_allclose(robot.velocity_limits, [3.15] * 3 + [3.2] * 3)
        np.testing.assert_allclose(robot.upper, np.pi, atol=1e-6)
    else:
        assert robot.joint_names == tuple(f"joint{i}" for i in range(1, 8))
        np.testing.assert_allclose(robot.velocity_limits, [3.14] * 7)
        assert (robot.lower[3], robot.upper[3]) == pytest.approx((-0.19198, 3.927))
        assert robot.static_links == {"link_base"}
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
    srdf = ET.parse(desc.srdf_path).getroot()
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
    from manip_planner.collision.mujoco import CollisionChecker
    from manip_planner.scene.scene import Scene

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
urdf = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
srdf = "package://example-robot-data/robots/panda_description/srdf/panda.srdf"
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
        (lambda s: s.replace('urdf = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"\n', ""),
         SceneFileError, "urdf"),
        (lambda s: s.replace("panda.urdf", "nothing.urdf"), SceneFileError, r"field 'urdf'.*nothing\.urdf.* does not exist"),
        (lambda s: s.replace("srdf/panda.srdf", "srdf/no.srdf"), SceneFileError, r"field 'srdf'.*no\.srdf.* does not exist"),
        (lambda s: s.replace("package://example-robot-data/robots/panda_description/urdf", "panda_description/urdf"),
         SceneFileError, "package://example-robot-data/robots/panda_description/urdf/panda.urdf"),
        (lambda s: s.replace("[fixed_joints]", 'package_prefix = "package://mine/"\n[fixed_joints]'), SceneFileError,
         "package_dir"),
        (lambda s: s.replace("[fixed_joints]", 'package_dir = "no/such/folder"\n[fixed_joints]'), SceneFileError,
         "package_dir.*does not exist"),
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


def test_a_urdf_anywhere_on_disk_with_its_own_package_prefix(tmp_path):
    """A user's copy of the Panda's URDF and SRDF in their own folder, meshes named ``package://mine/...``:
    paths relative to the description, the prefix resolved against ``package_dir``. Same robot as the stock one."""
    stock = load_robot("panda")
    (tmp_path / "model" / "urdf").mkdir(parents=True)
    urdf = stock.description.urdf_path.read_text().replace("package://example-robot-data/robots/", "package://mine/")
    assert "package://mine/panda_description/meshes" in urdf
    (tmp_path / "model" / "urdf" / "arm.urdf").write_text(urdf)
    (tmp_path / "model" / "arm.srdf").write_text(stock.description.srdf_path.read_text())
    text = (_GOOD.replace("package://example-robot-data/robots/panda_description/urdf/panda.urdf", "model/urdf/arm.urdf")
            .replace("package://example-robot-data/robots/panda_description/srdf/panda.srdf", "model/arm.srdf")
            .replace("[fixed_joints]", f'package_prefix = "package://mine/"\npackage_dir = "{robots_folder()}"\n'
                     "[fixed_joints]")
            .replace("0.02", "0.04"))
    mine = load_robot(_write(tmp_path, text))
    assert mine.description.model_source == str(tmp_path / "model" / "urdf" / "arm.urdf")
    assert stock.description.model_source == "example-robot-data"
    assert mine.links == stock.links and mine.self_pairs == stock.self_pairs
    m1, m2 = _plain_model(mine), _plain_model(stock)
    assert m1.ngeom == m2.ngeom and m1.nmeshvert == m2.nmeshvert > 0
    q = stock.configurations["home"]
    for link, (p, R) in stock.link_poses(q).items():
        np.testing.assert_allclose(mine.link_poses(q)[link][0], p, atol=1e-12)


def test_robots_command_lists_every_description(capsys):
    from manip_planner.cli import main

    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split() == ["name", "dof", "source", "end_effector"]
    rows = {l.split()[0]: l.split() for l in lines[1:]}
    assert set(rows) == set(available_robots())
    assert rows["xarm7"][1:] == ["7", "example-robot-data", "(urdf)", "link_eef"]
    assert rows["ur5"][1] == "6" and rows["panda"][-1] == "panda_hand_tcp"


def test_mesh_paths_the_prefix_does_not_cover_and_missing_meshes_are_typed_errors(tmp_path):
    stock = load_robot("panda")
    urdf = stock.description.urdf_path.read_text()
    (tmp_path / "other.urdf").write_text(urdf.replace("package://example-robot-data/robots/", "package://other/"))
    (tmp_path / "gone.urdf").write_text(urdf.replace("link3.stl", "link3_missing.stl"))
    base = _GOOD.replace("package://example-robot-data/robots/panda_description/urdf/panda.urdf", "{urdf}")
    with pytest.raises(SceneFileError, match=r"package_prefix.*package://other/panda_description"):
        load_robot(_write(tmp_path, base.replace("{urdf}", "other.urdf").replace("{name}", "{name}"), "a1"))
    with pytest.raises(SceneFileError, match=r"field 'urdf'.*MuJoCo cannot import"):
        load_robot(_write(tmp_path, base.replace("{urdf}", "gone.urdf"), "a2"))
