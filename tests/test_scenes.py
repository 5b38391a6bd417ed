"""Arm scenes: the TOML format, the project's scenes, MotionBenchMaker problems, Python primitives."""

from __future__ import annotations

import json

import numpy as np
import pytest

from arm_support import MBM
from manip_planner.errors import InvalidParameterError, SceneFileError, UnknownNameError
from manip_planner.scene.scene import (
    Obstacle,
    Scene,
    available_scenes,
    load_mbm_problem,
    load_mbm_problems,
    load_scene,
)
from manip_planner.spaces.arm import ArmSpace

SCENES = ["empty", "table", "shelf", "cage"]


def test_the_arm_scenes_are_listed_and_the_maze_is_not():
    names = available_scenes()
    assert set(SCENES) <= set(names)
    assert "maze_2d" not in names


def test_unknown_scene_lists_valid_names():
    with pytest.raises(UnknownNameError) as info:
        load_scene("shelff")
    assert all(n in str(info.value) for n in SCENES)
    with pytest.raises(UnknownNameError):
        load_scene("maze_2d")  # a maze file is not an arm scene


@pytest.mark.parametrize("name", SCENES)
def test_scene_files_parse(name):
    scene = load_scene(name)
    assert scene.name == name
    if name != "empty":
        assert scene.obstacles
        assert {o.type for o in scene.obstacles} <= {"box", "cylinder", "sphere"}
    for ob in scene.obstacles:
        assert np.linalg.norm(ob.quat_wxyz) == pytest.approx(1.0)
    assert {"panda", "ur5", "xarm7"} <= set(scene.queries)


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("robot", ["panda", "ur5", "xarm7"])
def test_named_configurations_are_valid_and_queries_are_not_all_straight(name, robot):
    space = ArmSpace(robot, load_scene(name))
    for conf in space.scene.named_configurations(robot):
        q = space.configuration(conf)
        assert space.is_valid(q), f"{robot}/{name}: {conf} collides: {space.explain(q)}"
    queries = space.scene.queries[robot]
    assert len(queries) >= 3
    blocked = 0
    for a, b in queries:
        qa, qb = space.configuration(a), space.configuration(b)
        blocked += not space.is_motion_valid(qa, qb, space.resolution * 0.25)
    if name != "empty":
        assert blocked >= 2, f"{robot}/{name}: most queries are straight-line solvable"


def test_the_cage_has_cylinders_along_x_and_y():
    scene = load_scene("cage")
    bar = next(o for o in scene.obstacles if o.name == "bar_front_top")
    assert bar.type == "cylinder" and bar.length == pytest.approx(0.4)
    # local z rotated onto world y: quaternion (cos 45, sin 45, 0, 0)
    np.testing.assert_allclose(bar.quat_wxyz, [np.sqrt(0.5), np.sqrt(0.5), 0, 0], atol=1e-6)
    assert bar.mujoco_size()[1] == pytest.approx(0.2)  # MuJoCo takes the half length


_SCENE = """
kind = "arm"
[[obstacles]]
name = "a"
type = "box"
pos = [0.5, 0.0, 0.2]
half_extents = [0.1, 0.1, 0.1]
[[obstacles]]
type = "cylinder"
pos = [0.5, 0.3, 0.2]
radius = 0.05
length = 0.3
"""


@pytest.mark.parametrize(
    "old, new, field",
    [
        ("pos = [0.5, 0.0, 0.2]\n", "", "obstacles[0].pos"),
        ("half_extents = [0.1, 0.1, 0.1]", "half_extents = [0.1, -0.1, 0.1]", "obstacles[0].half_extents"),
        ("half_extents = [0.1, 0.1, 0.1]", "half_extents = [0.1, 0.1]", "obstacles[0].half_extents"),
        ("radius = 0.05", "radius = -0.05", "obstacles[1].radius"),
        ("length = 0.3\n", "", "obstacles[1].length"),
        ('type = "cylinder"', 'type = "cone"', "obstacles[1].type"),
        ("radius = 0.05", "radius = 0.05\nhalf_extents = [1, 1, 1]", "obstacles[1].half_extents"),
        ('kind = "arm"', 'kind = "maze2d"', "kind"),
        ("pos = [0.5, 0.3, 0.2]", 'pos = [0.5, "x", 0.2]', "obstacles[1].pos"),
    ],
)
def test_malformed_scene_files_name_the_field(tmp_path, old, new, field):
    path = tmp_path / "bad.toml"
    assert old in _SCENE
    path.write_text(_SCENE.replace(old, new))
    with pytest.raises(SceneFileError) as info:
        load_scene(path)
    assert info.value.field == field
    assert str(path) in str(info.value)


def test_a_good_scene_file_from_a_path(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text(_SCENE)
    scene = load_scene(path)
    assert [o.type for o in scene.obstacles] == ["box", "cylinder"]
    assert scene.obstacles[1].mujoco_size() == [0.05, 0.15, 0.0]


def test_scene_from_python_primitives():
    scene = Scene.from_primitives(
        [
            Obstacle.box((0.5, 0, 0.3), (0.1, 0.2, 0.3), name="b"),
            {"type": "sphere", "pos": [0.3, 0.3, 0.3], "radius": 0.1},
            {"type": "cylinder", "pos": [0.3, -0.3, 0.3], "radius": 0.05, "length": 0.4, "quat_wxyz": [2, 0, 0, 0]},
        ],
        name="mine",
        configurations={"panda": {"a": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]}},
    )
    assert scene.name == "mine" and len(scene.obstacles) == 3
    assert scene.obstacles[2].quat_wxyz == (1.0, 0.0, 0.0, 0.0)
    assert ArmSpace("panda", scene).is_valid(scene.configurations["panda"]["a"])
    with pytest.raises(SceneFileError) as info:
        Scene.from_primitives([{"type": "sphere", "pos": [0, 0, 1]}, {"type": "sphere", "pos": [0, 0, 1], "radius": 0}])
    assert info.value.field == "obstacles[0].radius"


def test_obstacle_objects_validate_themselves():
    with pytest.raises(InvalidParameterError):
        Obstacle.sphere((0, 0, 0), -1.0)
    with pytest.raises(InvalidParameterError):
        Obstacle.box((0, 0, 0), (1, 1))
    with pytest.raises(InvalidParameterError):
        Obstacle("box", (0, 0, 0), radius=1.0, half_extents=(1, 1, 1))
    with pytest.raises(InvalidParameterError):
        Obstacle.cylinder((0, 0, np.nan), 0.1, 0.2)


def test_every_mbm_problem_loads():
    files = sorted(MBM.glob("*.json"))
    assert len(files) == 7
    for f in files:
        problems = load_mbm_problems(f)
        assert len(problems) == 100
        assert [p.id for p in problems if p.split == "dev"] == list(range(1, 11))
        for p in problems:
            assert p.robot == "panda" and len(p.start) == 7 and p.scene.obstacles
            assert p.scene.configurations["panda"]["goal"] == p.goal


def test_mbm_fields_map_to_obstacles():
    raw = json.loads((MBM / "box.json").read_text())["problems"][0]
    p = load_mbm_problem(MBM / "box.json", raw["id"])
    for src, ob in zip(raw["obstacles"], p.scene.obstacles):
        assert ob.type == src["type"] and ob.name == src["name"]
        np.testing.assert_allclose(ob.pos, src["pos"])
        q = np.asarray(src["quat_wxyz"]) / np.linalg.norm(src["quat_wxyz"])
        np.testing.assert_allclose(ob.quat_wxyz, q)
        if ob.type == "cylinder":
            assert ob.length == src["length"] and ob.mujoco_size()[1] == pytest.approx(src["length"] / 2)
        if ob.type == "box":
            np.testing.assert_allclose(ob.half_extents, src["half_extents"])


def test_unknown_mbm_problem_and_malformed_files(tmp_path):
    with pytest.raises(UnknownNameError, match="problem id"):
        load_mbm_problem(MBM / "box.json", 1000)
    raw = json.loads((MBM / "box.json").read_text())
    raw["problems"] = raw["problems"][:1]
    del raw["problems"][0]["obstacles"][0]["pos"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(raw))
    with pytest.raises(SceneFileError) as info:
        load_mbm_problems(bad)
    assert info.value.field == "problems[0].obstacles[0].pos"
    bad.write_text("{not json")
    with pytest.raises(SceneFileError):
        load_mbm_problems(bad)
