"""MJCF scenes and robots: static geoms as obstacles (checked against MuJoCo loading the same file), the
sphere broad phase on capsules and meshes, the MJCF robot, the URDF + TOML / MJCF round trip, bad input."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from arm_support import NearContacts

from manip_planner.api import build_space
from manip_planner.collision.broadphase.model import SphereBroadPhase
from manip_planner.collision.mujoco import CollisionChecker, add_obstacles
from manip_planner.errors import SceneFileError, UnknownNameError
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import Obstacle, Scene, load_scene

SRDF = "package://example-robot-data/robots/panda_description/srdf/panda.srdf"
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
DESCRIPTION = f"""
name = "{{name}}"
mjcf = "{{mjcf}}"
srdf = "{SRDF}"
arm_joints = {JOINTS}
end_effector = "panda_hand_tcp"
acceleration_limits = [7.5, 3.75, 5.0, 6.25, 7.5, 10.0, 10.0]
velocity_limits = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
[fixed_joints]
{{fixed}}
[configurations]
home = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
"""

#: Primitives whose numbers MuJoCo's writer (6 significant digits) reproduces exactly.
PRIMITIVES = [
    Obstacle.box((0.55, 0.0, 0.25), (0.12, 0.2, 0.02), (0.6, 0.0, 0.0, 0.8), name="plate"),
    Obstacle.cylinder((0.1, 0.5, 0.4), 0.05, 0.6, name="post"),
    Obstacle.sphere((0.35, -0.35, 0.6), 0.08, name="ball"),
    Obstacle.capsule((0.3, 0.3, 0.7), 0.04, 0.5, (0.6, 0.8, 0.0, 0.0), name="bar"),
    Obstacle.mesh((0.45, -0.3, 0.25),
                  [[0.1, 0, 0], [-0.08, 0.02, 0], [0, 0.12, 0.01], [0, -0.1, 0], [0.01, 0, 0.15], [0, 0.02, -0.09]],
                  (0.8, 0.0, 0.6, 0.0), name="rock"),
]

HAND_WRITTEN = """<mujoco model="cell">
  <include file="panda.xml"/>
  <asset>
    <mesh name="wedge" vertex="0 0 0  0.2 0 0  0 0.15 0  0 0 0.1  0.2 0.15 0"/>
  </asset>
  <default>
    <geom rgba="0.5 0.5 0.5 1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" pos="0 0 -0.05"/>
    <geom name="plate" type="box" size="0.12 0.2 0.02" pos="0.55 0 0.25" euler="0 0 0.4"/>
    <geom name="bar" type="capsule" fromto="0.2 0.3 0.5  0.5 0.35 0.8" size="0.04"/>
    <geom name="ball" type="sphere" size="0.08" pos="0.35 -0.35 0.6"/>
    <geom name="egg" type="ellipsoid" size="0.05 0.08 0.12" pos="-0.3 0.3 0.5" euler="0.3 0 0"/>
    <geom name="ghost" type="box" size="0.3 0.3 0.3" pos="0.4 0 0.5" contype="0" conaffinity="0"/>
    <body name="shelf" pos="-0.1 -0.5 0.3" euler="0 0 0.5">
      <geom name="board" type="box" size="0.2 0.1 0.01" pos="0 0 0.1"/>
      <geom name="pillar" type="cylinder" size="0.03 0.15" pos="0.15 0 0"/>
      <geom name="stone" type="mesh" mesh="wedge" pos="0 0 0.2" euler="0.2 0.1 0"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """panda.xml (MuJoCo's own MJCF of the prepared Panda URDF), saved.xml (MuJoCo's MJCF of the Panda plus
    PRIMITIVES), hand.xml (hand-written, including panda.xml), scene.toml (PRIMITIVES as a scene file)."""
    folder = tmp_path_factory.mktemp("mjcf")
    panda = load_robot("panda")
    mujoco.MjModel.from_xml_string(panda.mujoco_urdf())
    mujoco.mj_saveLastXML(str(folder / "panda.xml"), mujoco.MjModel.from_xml_string(panda.mujoco_urdf()))
    spec = mujoco.MjSpec.from_file(str(folder / "panda.xml"))
    add_obstacles(spec, Scene.from_primitives(PRIMITIVES))
    spec.compile()
    (folder / "saved.xml").write_text(spec.to_xml())
    (folder / "hand.xml").write_text(HAND_WRITTEN)
    lines = ['kind = "arm"']
    for ob in PRIMITIVES:
        lines.append("[[obstacles]]")
        lines += [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in ob.to_dict().items()]
    (folder / "scene.toml").write_text("\n".join(lines).replace("(", "[").replace(")", "]") + "\n")
    return folder


def _description(folder, mjcf, name="pandamj", fixed=""):
    path = folder / f"{name}.toml"
    path.write_text(DESCRIPTION.format(name=name, mjcf=mjcf, fixed=fixed))
    return path


class Oracle:
    """MuJoCo loading an MJCF file with the robot in it: which static geoms the robot touches at ``q``."""

    def __init__(self, path, robot):
        self.model = mujoco.MjModel.from_xml_path(str(path))
        self.data = mujoco.MjData(self.model)
        m = self.model
        links = set(robot.links)
        self.names = {}
        for g in range(m.ngeom):
            body = m.body(m.geom_bodyid[g]).name
            visual = m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
            if body in links:
                m.geom_contype[g], m.geom_conaffinity[g] = 1, 0
            elif not visual and m.body_weldid[m.geom_bodyid[g]] == 0:
                m.geom_contype[g], m.geom_conaffinity[g] = 0, 1
                self.names[g] = m.geom(g).name
            else:
                m.geom_contype[g], m.geom_conaffinity[g] = 0, 0
        m.opt.disableflags = 0
        self.adr = np.array([m.jnt_qposadr[m.joint(n).id] for n in robot.joint_names])

    def hits(self, q):
        self.data.qpos[self.adr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_collision(self.model, self.data)
        c = self.data.contact[: self.data.ncon]
        return {
            self.names.get(int(g1), self.names.get(int(g2)))
            for g1, g2, d in zip(c.geom1, c.geom2, c.dist, strict=True)
            if d < 0
        }


def _our_hits(checker, q):
    return {c.geom2.split("(")[-1].rstrip(")") if "obstacle" in c.geom2 else c.geom1.split("(")[-1].rstrip(")")
            for c in checker.contacts(q) if "obstacle" in c.geom1 + c.geom2}


# ----------------------------------------------------------------------------- scenes
def test_hand_written_scene_reads_every_static_collision_geom(files):
    scene = load_scene(files / "hand.xml")
    by_name = {o.name: o for o in scene.obstacles}
    assert sorted(by_name) == sorted(["floor", "plate", "bar", "ball", "egg", "board", "pillar", "stone"])
    assert by_name["bar"].type == "capsule" and by_name["bar"].radius == pytest.approx(0.04)
    assert by_name["bar"].length == pytest.approx(np.linalg.norm([0.3, 0.05, 0.3]))
    np.testing.assert_allclose(by_name["bar"].pos, [0.35, 0.325, 0.65], atol=1e-12)
    assert by_name["egg"].type == "box" and by_name["egg"].half_extents == pytest.approx((0.05, 0.08, 0.12))
    assert by_name["floor"].type == "box" and by_name["floor"].pos[2] == pytest.approx(-0.05 - 100.0)
    assert by_name["stone"].type == "mesh" and len(by_name["stone"].vertices) == 5
    # the board: body at (-0.1, -0.5, 0.3) turned 0.5 rad about z, geom 0.1 above the body origin
    np.testing.assert_allclose(by_name["board"].pos, [-0.1, -0.5, 0.4], atol=1e-12)
    np.testing.assert_allclose(by_name["pillar"].pos, [-0.1 + 0.15 * np.cos(0.5), -0.5 + 0.15 * np.sin(0.5), 0.3],
                               atol=1e-12)
    assert "geoms of moving bodies" in scene.description and "ghost" not in by_name


@pytest.mark.parametrize("which", ["hand.xml", "saved.xml"])
def test_scene_verdicts_match_mujoco_loading_the_same_file(files, which):
    """2,000 random Panda states: the obstacles our checker finds touched are exactly those MuJoCo finds
    with the file loaded natively, but for the ellipsoid, read as its bounding box (touched whenever MuJoCo
    touches it, and sometimes when not), and states within 10 um of touching (the mesh is rebuilt from
    MuJoCo's single-precision vertices)."""
    robot = load_robot("panda")
    scene = load_scene(files / which)
    ours, near = CollisionChecker(robot, scene), NearContacts(robot, scene, within=1e-5)
    oracle = Oracle(files / which, robot)
    rng = np.random.default_rng(3)
    touched, boxed, mismatched = 0, 0, 0
    for q in rng.uniform(robot.lower, robot.upper, (2000, robot.dof)):
        a, b = _our_hits(ours, q), oracle.hits(q)
        assert b <= a, (q, a, b)
        extra = a - b
        if "egg" in extra:
            boxed += 1
            extra.discard("egg")
        if extra:
            close = [d for d in near.distances(q) if abs(d) < 1e-5]
            assert close, (q, extra)
            mismatched += 1
        touched += bool(b)
    assert touched > 300 and mismatched <= 2, (touched, mismatched)
    if which == "hand.xml":
        assert boxed > 0


def test_broad_phase_on_capsules_meshes_and_planes_is_sound(files):
    """Spheres clear of every obstacle (bounding cylinder for the capsule, padded box for meshes) only where
    MuJoCo loading the file finds no obstacle touched; and they do clear most untouched states."""
    robot = load_robot("panda")
    scene = load_scene(files / "hand.xml")
    bp, oracle = SphereBroadPhase(robot, scene), Oracle(files / "hand.xml", robot)
    Q = np.random.default_rng(4).uniform(robot.lower, robot.upper, (3000, robot.dof))
    obstacle, _ = bp.clearances(Q)
    hit = np.array([bool(oracle.hits(q)) for q in Q])
    assert not np.any((obstacle > 0) & hit)
    assert hit.sum() > 300 and (obstacle > 0).sum() > 0.5 * (~hit).sum(), (hit.sum(), (obstacle > 0).sum())


def test_mesh_and_capsule_obstacles_in_a_toml_scene(files):
    scene = load_scene(files / "scene.toml")
    assert [o.type for o in scene.obstacles] == ["box", "cylinder", "sphere", "capsule", "mesh"]
    assert scene.obstacles == tuple(PRIMITIVES)


@pytest.mark.parametrize("text, field", [
    ("<mujoco><worldbody><geom type='box' size='1 1'</worldbody></mujoco>", "(mjcf)"),
    ("<mujoco><worldbody><geom type='sphere'/></worldbody><bogus/></mujoco>", "(mjcf)"),
    ("<mujoco><asset><hfield name='h' nrow='2' ncol='2' size='1 1 1 1'/></asset>"
     "<worldbody><geom name='ground' type='hfield' hfield='h'/></worldbody></mujoco>", "geom 'ground'"),
])
def test_malformed_mjcf_scenes_are_typed_errors(tmp_path, text, field):
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(SceneFileError, match="bad.xml") as info:
        load_scene(path)
    assert field in str(info.value)


def test_a_missing_mjcf_scene_names_the_file(tmp_path):
    with pytest.raises(SceneFileError, match="nothing.xml.*does not exist"):
        load_scene(tmp_path / "nothing.xml")


# ----------------------------------------------------------------------------- robots
def test_mjcf_robot_is_the_urdf_robot(files):
    urdf = load_robot("panda")
    mj = load_robot(_description(files, "saved.xml"))
    assert mj.description.model_source.endswith("saved.xml")
    assert mj.links == urdf.links and mj.self_pairs == urdf.self_pairs and mj.static_links == urdf.static_links
    np.testing.assert_allclose(mj.lower, urdf.lower, atol=1e-4)
    np.testing.assert_allclose(mj.velocity_limits, urdf.velocity_limits)
    assert mj.mj_spec().compile().ngeom == urdf.mj_spec().compile().ngeom  # the obstacles are not links
    rng = np.random.default_rng(0)
    for q in rng.uniform(urdf.lower, urdf.upper, (20, 7)):
        for link, (p, _) in urdf.link_poses(q).items():
            np.testing.assert_allclose(mj.link_poses(q)[link][0], p, atol=1e-5)


def test_mjcf_robot_with_fixed_joints(tmp_path):
    """The raw Panda URDF (fingers movable) through MuJoCo's writer; the fingers fixed by the description."""
    panda = load_robot("panda")
    text = panda.description.urdf_path.read_text().replace("package://example-robot-data/robots/",
                                                           str(panda.description.package_dir) + "/")
    head, sep, tail = text.partition("<robot")
    text = head + sep + tail.replace(">", '><mujoco><compiler discardvisual="true" fusestatic="false"/></mujoco>', 1)
    mujoco.mj_saveLastXML(str(tmp_path / "raw.xml"), mujoco.MjModel.from_xml_string(text))
    fixed = "panda_finger_joint1 = 0.04\npanda_finger_joint2 = 0.04"
    mj = load_robot(_description(tmp_path, "raw.xml", "rawpanda", fixed))
    assert mj.dof == 7 and mj.mj_spec().compile().nq == 7
    q = panda.configurations["home"]
    for link, (p, _) in panda.link_poses(q).items():
        np.testing.assert_allclose(mj.link_poses(q)[link][0], p, atol=1e-5)
    with pytest.raises(SceneFileError, match="neither arm joints nor fixed"):
        load_robot(_description(tmp_path, "raw.xml", "rawpanda2", "panda_finger_joint1 = 0.04"))


def test_round_trip_same_verdicts_from_urdf_and_toml_and_from_mjcf(files):
    """The same cell, once as the Panda's URDF + a TOML scene and once as one MJCF file (robot and scene):
    the planning spaces (broad phase + MuJoCo) agree on 3,000 random states but where a state is within
    10 um of touching (MuJoCo writes 6 significant digits)."""
    a = build_space(load_robot("panda"), load_scene(files / "scene.toml"))
    b = build_space(load_robot(_description(files, "saved.xml")), load_scene(files / "saved.xml"))
    near = NearContacts(a.robot, a.scene, within=1e-5)
    rng = np.random.default_rng(8)
    Q = rng.uniform(a.robot.lower, a.robot.upper, (3000, 7))
    va, vb = np.array([a.is_valid(q) for q in Q]), np.array([b.is_valid(q) for q in Q])
    differ = np.flatnonzero(va != vb)
    for i in differ:
        assert any(abs(d) < 1e-5 for d in near.distances(Q[i])), Q[i]
    assert len(differ) <= 2 and 0.2 < va.mean() < 0.9, (len(differ), va.mean())


@pytest.mark.parametrize("edit, error, text", [
    (lambda s: s.replace("'panda_joint7']", "'panda_joint8']"), UnknownNameError, "panda_joint8"),
    (lambda s: s.replace(", 'panda_joint7']", "]").replace("10.0, 10.0]", "10.0]").replace("2.61, 2.61]", "2.61]")
     .replace(", 0.785]", "]"), SceneFileError, r"panda_joint7.*neither arm joints nor fixed"),
    (lambda s: s.replace("velocity_limits", "# velocity_limits"), SceneFileError, "velocity_limits"),
    (lambda s: s.replace('mjcf = "saved.xml"', 'mjcf = "none.xml"'), SceneFileError, r"field 'mjcf'.*none\.xml"),
    (lambda s: s.replace('mjcf = "saved.xml"', 'mjcf = "static.xml"'), SceneFileError, "has no joints"),
    (lambda s: s.replace('mjcf = "saved.xml"', 'mjcf = "broken.xml"'), SceneFileError, "MuJoCo cannot load"),
    (lambda s: s.replace('mjcf = "saved.xml"', 'mjcf = "free.xml"'), SceneFileError, "free or ball joint"),
    (lambda s: s.replace('mjcf = "saved.xml"', 'mjcf = "norange.xml"'), SceneFileError, "'panda_joint2' has no range"),
    (lambda s: s.replace("'panda_joint1', 'panda_joint2'", "'panda_joint2', 'panda_joint1'"), SceneFileError,
     "in the file's order"),
])
def test_bad_mjcf_robots_are_typed_errors(files, edit, error, text):
    (files / "static.xml").write_text("<mujoco><worldbody><geom type='box' size='1 1 1'/></worldbody></mujoco>")
    (files / "broken.xml").write_text("<mujoco><worldbody><body><joint/></worldbody></mujoco>")
    (files / "free.xml").write_text('<mujoco><include file="panda.xml"/><worldbody><body name="cube"><freejoint/>'
                                    '<geom type="box" size="0.1 0.1 0.1"/></body></worldbody></mujoco>')
    saved = (files / "saved.xml").read_text()
    (files / "norange.xml").write_text(saved.replace('<joint name="panda_joint2" range="-1.7628 1.7628"',
                                                     '<joint name="panda_joint2"'))
    path = files / "bad.toml"
    path.write_text(edit(DESCRIPTION.format(name="bad", mjcf="saved.xml", fixed="")))
    with pytest.raises(error, match=text):
        load_robot(path)


@pytest.mark.parametrize("fields, text", [
    ('type = "mesh"\nvertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]', "no volume"),
    ('type = "mesh"\nvertices = [[0, 0, 0], [1, 0, 0]]', "4 to"),
    ('type = "mesh"\nvertices = "cube.stl"', "vertices"),
    ('type = "capsule"\nradius = 0.1', "length"),
    ('type = "capsule"\nradius = 0.1\nlength = 0.2\nvertices = [[0, 0, 0]]', "does not apply"),
])
def test_bad_capsule_and_mesh_obstacles_name_the_field(tmp_path, fields, text):
    path = tmp_path / "bad.toml"
    path.write_text(f'kind = "arm"\n[[obstacles]]\npos = [0, 0, 0]\n{fields}\n')
    with pytest.raises(SceneFileError, match=text) as info:
        load_scene(path)
    assert "obstacles[0]" in str(info.value)


def test_planning_with_an_mjcf_robot_in_an_mjcf_scene(files, capsys):
    """plan() and the command line take the MJCF files as they are."""
    import manip_planner as mp
    from manip_planner.cli import main

    robot = load_robot(_description(files, "saved.xml"))
    checker = CollisionChecker(robot, load_scene(files / "hand.xml"))
    rng = np.random.default_rng(2)
    home = robot.configurations["home"]
    goal = next(q for q in rng.uniform(robot.lower, robot.upper, (5000, 7))
                if checker.is_free(q) and np.linalg.norm(q - home) > 2.5).round(4).tolist()
    out = mp.plan(robot, str(files / "hand.xml"), "home", goal, seed=0, time_limit=3.0, playback=None)
    assert out.result.status is mp.Status.SOLVED, out.result.message
    dense = [a + t * (b - a) for a, b in zip(out.path[:-1], out.path[1:], strict=True) for t in np.linspace(0, 1, 30)]
    assert all(checker.is_free(q) for q in dense)
    code = main(["plan", "--robot", str(files / "pandamj.toml"), "--scene", str(files / "hand.xml"),
                 "--goal", ",".join(map(str, goal)), "--playback", "none", "--time-limit", "3"])
    assert code == 0, capsys.readouterr()


HAND_ARM = """<mujoco model="arm3">
  <compiler angle="degree"/>
  <worldbody>
    <geom name="table" type="box" size="0.5 0.5 0.02" pos="0.4 0 -0.03"/>
    <body name="base" pos="0 0 0">
      <geom name="base_geom" type="cylinder" size="0.06 0.04" pos="0 0 0.04"/>
      <body name="upper" pos="0 0 0.08" euler="0 0 30">
        <joint name="j1" axis="0 0 1" range="-170 170"/>
        <geom name="upper_geom" type="capsule" fromto="0 0 0 0 0 0.3" size="0.04"/>
        <geom name="upper_skin" type="sphere" size="0.2" contype="0" conaffinity="0"/>
        <body name="fore" pos="0 0 0.3">
          <joint name="j2" axis="0 1 0" range="-120 120"/>
          <geom name="fore_geom" type="capsule" fromto="0 0 0 0.3 0 0" size="0.035"/>
          <body name="hand" pos="0.3 0 0">
            <joint name="j3" axis="0 1 0" range="-90 90"/>
            <geom name="hand_geom" type="box" size="0.05 0.03 0.03" pos="0.05 0 0"/>
            <site name="tip" pos="0.1 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact><exclude body1="base" body2="fore"/></contact>
  <actuator><motor joint="j1"/></actuator>
</mujoco>
"""


def test_a_hand_written_mjcf_arm(tmp_path):
    """Degrees, euler angles, fromto capsules, a visual-only geom, an exclude, an actuator and scenery in the
    same file: links, geometry, exclusions and limits come out as MuJoCo reads them, and it plans."""
    import manip_planner as mp

    (tmp_path / "arm3.xml").write_text(HAND_ARM)
    (tmp_path / "arm3.toml").write_text("""name = "arm3"
mjcf = "arm3.xml"
arm_joints = ["j1", "j2", "j3"]
end_effector = "hand"
acceleration_limits = [3, 3, 3]
velocity_limits = [1.5, 1.5, 2.0]
[configurations]
home = [0.0, 0.5, 0.5]
""")
    robot = load_robot(tmp_path / "arm3.toml")
    assert robot.links == ("base", "upper", "fore", "hand") and robot.static_links == {"base"}
    np.testing.assert_allclose(robot.upper, np.radians([170, 120, 90]))
    np.testing.assert_allclose(robot.velocity_limits, [1.5, 1.5, 2.0])
    assert robot.disabled_pairs == {("base", "fore")}
    assert set(robot.self_pairs) == {("base", "hand"), ("hand", "upper")}  # the rest: adjacent or excluded
    spec_model = robot.mj_spec().compile()
    assert spec_model.ngeom == 4 and spec_model.nu == 0  # the skin and the table are gone, so is the motor
    scene = load_scene(tmp_path / "arm3.xml")
    assert [o.name for o in scene.obstacles] == ["table"]
    out = mp.plan(robot, scene, "home", [2.0, -0.8, 1.0], seed=0, time_limit=2.0, playback=None)
    assert out.result.status is mp.Status.SOLVED, out.result.message


def test_recording_an_mjcf_robot_in_a_scene_with_capsules_and_meshes(tmp_path):
    """A robot read from MJCF is drawn from MuJoCo's compiled geoms, placed where Pinocchio puts its links;
    capsule and mesh obstacles are drawn as capsules and as their hulls' triangles."""
    from scipy.spatial.transform import Rotation

    from manip_planner.viz.obstacles import log_scene
    from manip_planner.viz.reading import read_recording
    from manip_planner.viz.robot import log_robot_geometry, log_robot_motion, robot_geometry
    from manip_planner.viz.targets import RecordingTarget, open_recording

    (tmp_path / "arm3.xml").write_text(HAND_ARM)
    (tmp_path / "arm3.toml").write_text('name = "arm3"\nmjcf = "arm3.xml"\narm_joints = ["j1", "j2", "j3"]\n'
                                        'end_effector = "hand"\nacceleration_limits = [3, 3, 3]\n'
                                        'velocity_limits = [1.5, 1.5, 2.0]\n[configurations]\nhome = [0.0, 0.5, 0.5]\n')
    robot = load_robot(tmp_path / "arm3.toml")
    geoms = robot_geometry(robot)
    assert sorted(g.kind for g in geoms) == ["box", "capsule", "capsule", "cylinder"]  # the skin is visual only
    scene = Scene.from_primitives(PRIMITIVES)
    qs = np.random.default_rng(3).uniform(robot.lower, robot.upper, (3, 3))
    path = tmp_path / "arm3.rrd"
    with open_recording(RecordingTarget.file(path)) as rec:
        log_robot_geometry(rec, robot)
        log_scene(rec, scene)
        log_robot_motion(rec, robot, 0.1 * np.arange(len(qs)), qs)
    data = read_recording(path)
    caps = data["arm/world/capsules"]
    assert np.allclose(caps.column("Capsules3D:radii")[0], [0.04], atol=1e-6)
    assert np.allclose(caps.column("Capsules3D:lengths")[0], [0.5], atol=1e-6)
    mesh = data["arm/world/meshes"]
    verts = np.asarray(mesh.column("Mesh3D:vertex_positions")[0])
    rock = PRIMITIVES[-1]
    R = Rotation.from_quat([*rock.quat_wxyz[1:], rock.quat_wxyz[0]]).as_matrix()
    assert np.allclose(verts, np.asarray(rock.vertices) @ R.T + rock.pos, atol=1e-6)
    # the fore link's capsule, placed by the recording, lies where MuJoCo puts that geom at the last state
    m = robot.mj_spec().compile()
    d = mujoco.MjData(m)
    d.qpos[:] = qs[-1]
    mujoco.mj_kinematics(m, d)
    g = next(i for i in range(m.ngeom) if m.geom(i).name == "fore_geom")
    T = np.eye(4)
    tr = data["arm/robot/fore"]
    T[:3, 3] = tr.column("Transform3D:translation")[-1][0]
    T[:3, :3] = Rotation.from_quat(tr.column("Transform3D:quaternion")[-1][0]).as_matrix()
    k = [x.link for x in geoms].index("fore")
    local = data["arm/robot/fore/geom0"]
    L = np.eye(4)
    L[:3, 3] = local.column("Transform3D:translation")[0][0]
    L[:3, :3] = Rotation.from_quat(local.column("Transform3D:quaternion")[0][0]).as_matrix()
    world = T @ L
    assert geoms[k].kind == "capsule"
    assert np.allclose(world[:3, 3], d.geom_xpos[g], atol=1e-5)
    assert np.allclose(world[:3, :3], d.geom_xmat[g].reshape(3, 3), atol=1e-5)
