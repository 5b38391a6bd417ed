"""Rerun recordings of arm results (Panda, MuJoCo scene), read back with rerun's own reader (headless)."""

from __future__ import annotations

import numpy as np
import pytest

from manip_planner.query.budget import Budget
from manip_planner.query.solve import solve
from manip_planner.scene.scene import Obstacle, Scene
from manip_planner.paths import densify
from manip_planner.viz.arm import record_arm_result
from manip_planner.viz.common import GOAL_TREE_COLOR, START_TREE_COLOR
from manip_planner.viz.reading import read_recording
from manip_planner.viz.robot import robot_geometry
from manip_planner.viz.targets import RecordingTarget
from manip_planner.spaces.arm import ArmSpace

F32 = dict(rtol=0, atol=2e-5)  # m, float32 storage


def _packed(rgb) -> int:
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 255


@pytest.fixture(scope="module")
def space():
    scene = Scene.from_primitives(
        [
            Obstacle.box((0.5, 0.0, 0.4), (0.03, 0.5, 0.4), name="wall"),
            Obstacle.cylinder((0.3, 0.4, 0.3), 0.05, 0.6, name="post"),
            Obstacle.sphere((0.3, -0.35, 0.7), 0.08, name="ball"),
        ],
        name="wall",
    )
    return ArmSpace("panda", scene)


@pytest.fixture(scope="module")
def result(space):
    start = np.array([-1.2, 0.5, 0.0, -1.8, 0.0, 2.0, 0.785])
    goal = np.array([1.2, 0.5, 0.0, -1.8, 0.0, 2.0, 0.785])
    r = solve(space, start, goal, "apf-rrt-connect", seed=1, budget=Budget(time_limit=10))
    assert r.solved
    return r


@pytest.fixture(scope="module")
def playback(space, result):
    """The final path, time-parameterised (TOPP-RA) and executed in MuJoCo with PD servos at 500 Hz."""
    from manip_planner.execution.playback import play
    from manip_planner.execution.trajectory import time_parameterize

    traj = time_parameterize(result.path, space.robot.velocity_limits, space.robot.acceleration_limits)
    return play(space.robot, space.scene, traj)


@pytest.fixture(scope="module")
def motion(playback):
    return playback.times, playback.positions


def _ee(space, qs) -> np.ndarray:
    return np.array([space.robot.ee_pose(q)[0] for q in np.atleast_2d(qs)])


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, space, result, playback):
    path = tmp_path_factory.mktemp("rrd") / "arm.rrd"
    info = record_arm_result(result, space.robot, space.scene, target=RecordingTarget.file(path), playback=playback,
                             space=space, force_nodes=6)
    return info, read_recording(path)


def test_entities(recorded, space) -> None:
    info, data = recorded
    robot = space.robot
    expected = {"arm", "arm/world/boxes", "arm/world/cylinders", "arm/world/spheres", "arm/start", "arm/goal",
                "arm/tree/start", "arm/tree/goal", "arm/path/raw", "arm/path/shortened", "arm/path/smoothed",
                "arm/motion/ee", "arm/joints", "arm/apf/force", "arm/summary", "arm/playback/tracking_error"}
    expected |= {f"arm/robot/{l}" for l in robot.links}
    expected |= {f"arm/robot/{l}/geom0" for l in robot.links}
    assert expected <= set(data)
    assert set(info.entities) <= set(data)


def test_scene_obstacles(recorded, space) -> None:
    _, data = recorded
    boxes = data["arm/world/boxes"]
    assert np.allclose(boxes.column("Boxes3D:centers")[0], [[0.5, 0.0, 0.4]], **F32)
    assert np.allclose(boxes.column("Boxes3D:half_sizes")[0], [[0.03, 0.5, 0.4]], **F32)
    cyl = data["arm/world/cylinders"]
    assert np.allclose(cyl.column("Cylinders3D:lengths")[0], [0.6], **F32)
    assert np.allclose(data["arm/world/spheres"].column("Ellipsoids3D:half_sizes")[0], [[0.08] * 3], **F32)


def test_robot_meshes_from_model_files(recorded, space) -> None:
    _, data = recorded
    geoms = robot_geometry(space.robot)
    meshes = [g for g in geoms if g.kind == "mesh"]
    assert meshes, "the Panda has STL collision meshes"
    counter: dict[str, int] = {}
    for g in geoms:
        i = counter.get(g.link, 0)
        counter[g.link] = i + 1
        if g.kind != "mesh":
            continue
        ent = data[f"arm/robot/{g.link}/geom{i}"]
        blob = ent.column("Asset3D:blob")[0][0]
        assert bytes(blob) == g.mesh.read_bytes()
        assert ent.column("Asset3D:media_type")[0] == ["model/stl"]


def test_trees_in_task_space(recorded, space, result) -> None:
    _, data = recorded
    for name, tree, color in zip(("start", "goal"), result.trees, (START_TREE_COLOR, GOAL_TREE_COLOR)):
        ent = data[f"arm/tree/{name}"]
        assert ent.num_rows == tree.size
        assert ent.column("iteration") == tree.iterations.tolist()
        pos = np.array([p[0] for p in ent.column("Points3D:positions")])
        assert np.allclose(pos, _ee(space, tree.nodes), **F32)
        par = np.where(tree.parents < 0, np.arange(tree.size), tree.parents)
        strips = ent.column("LineStrips3D:strips")
        assert np.allclose([s[0][0] for s in strips], pos[par], **F32)
        assert {c[0] for c in ent.column("LineStrips3D:colors")} == {_packed(color)}


def test_paths_as_end_effector_traces(recorded, space, result) -> None:
    _, data = recorded
    for stage, arr in result.paths.items():
        ent = data[f"arm/path/{stage}"]
        assert np.allclose(ent.column("Points3D:positions")[0], _ee(space, arr), **F32)
        trace = np.array(ent.column("LineStrips3D:strips")[0][0])
        assert np.allclose(trace[0], _ee(space, arr[0]), **F32) and np.allclose(trace[-1], _ee(space, arr[-1]), **F32)
        assert len(trace) >= len(arr)


def test_executed_motion(recorded, space, motion) -> None:
    _, data = recorded
    times, qs = motion
    joints = data["arm/joints"]
    assert joints.rows_with("Scalars:scalars") == len(times)  # as many steps as the motion has
    vals = np.array([v for v in joints.column("Scalars:scalars") if v is not None])
    assert np.allclose(vals, qs)
    t = [v for v in joints.column("time") if v is not None]
    assert np.allclose(t, times, atol=1e-8)  # s (stored as ns)
    names = next(v for v in joints.column("SeriesLines:names") if v is not None)
    assert names == list(space.robot.joint_names)
    assert data["arm/motion/ee"].num_rows == len(times)
    assert np.allclose([p[0] for p in data["arm/motion/ee"].column("Points3D:positions")], _ee(space, qs), **F32)
    moving = [l for l in space.robot.links if l not in space.robot.static_links]
    poses = space.robot.link_poses(qs[-1])
    for link in moving:
        ent = data[f"arm/robot/{link}"]
        assert ent.num_rows == len(times) + 1  # + the start configuration at iteration 0
        assert np.allclose(ent.column("Transform3D:translation")[-1][0], poses[link][0], atol=1e-5)


def test_apf_force_arrows(recorded) -> None:
    _, data = recorded
    ent = data["arm/apf/force"]
    assert ent.num_rows >= 2
    v = np.array([a[0] for a in ent.column("Arrows3D:vectors")])
    assert np.all(np.isfinite(v)) and np.max(np.linalg.norm(v, axis=1)) == pytest.approx(0.08, rel=1e-3)


def test_robot_at_start_without_motion(tmp_path, space, result) -> None:
    info = record_arm_result(result, space.robot, space.scene, target=RecordingTarget.file(tmp_path / "still.rrd"))
    data = read_recording(info.path)
    assert data["arm/joints"].rows_with("Scalars:scalars") == 1
    poses = space.robot.link_poses(result.start)
    assert np.allclose(data["arm/robot/panda_link4"].column("Transform3D:translation")[-1][0], poses["panda_link4"][0],
                       atol=1e-5)


def test_tracking_error_from_the_playback(recorded, playback) -> None:
    _, data = recorded
    ent = data["arm/playback/tracking_error"]
    vals = np.array([v[0] for v in ent.column("Scalars:scalars") if v is not None])
    assert len(vals) == len(playback.times)
    assert vals.max() == pytest.approx(playback.max_tracking_error)


def test_densify_keeps_waypoints_and_bounds_steps() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.5], [1.0, 0.5], [0.0, 2.0]])
    d = densify(path, 0.1)
    assert np.max(np.abs(np.diff(d, axis=0))) <= 0.1 + 1e-12
    for w in path:
        assert np.min(np.linalg.norm(d - w, axis=1)) < 1e-12


# ------------------------------------------------------------------ link poses, geometry placements and carried shapes
def _pose(ent, row: int = -1) -> np.ndarray:
    """The ``(4, 4)`` pose in one row of an entity's Transform3D (float32 storage)."""
    from scipy.spatial.transform import Rotation

    M = np.eye(4)
    M[:3, 3] = ent.column("Transform3D:translation")[row][0]
    M[:3, :3] = Rotation.from_quat(ent.column("Transform3D:quaternion")[row][0]).as_matrix()
    return M


def _record_motion(path, robot, qs, attached=()):
    from manip_planner.viz.arm import log_attached_shape
    from manip_planner.viz.robot import log_robot_geometry, log_robot_motion
    from manip_planner.viz.targets import open_recording

    with open_recording(RecordingTarget.file(path)) as rec:
        log_robot_geometry(rec, robot)
        for i, (link, pose, obstacle) in enumerate(attached):
            log_attached_shape(rec, robot, link, pose, obstacle, name=f"shape{i}")
        log_robot_motion(rec, robot, 0.1 * np.arange(len(qs)), qs)
    return read_recording(path)


@pytest.mark.parametrize("robot_name", ["panda", "ur5"])
def test_link_poses_match_pinocchio_fk_at_random_states(tmp_path, robot_name) -> None:
    """Every link's recorded transform at random states is Robot.link_poses (Pinocchio FK), rotation included."""
    import pinocchio as pin

    from manip_planner.robot.loader import load_robot

    robot = load_robot(robot_name)
    qs = np.random.default_rng(11).uniform(robot.lower, robot.upper, size=(4, robot.dof))
    data = _record_motion(tmp_path / "fk.rrd", robot, qs)
    for step, q in enumerate(qs):
        expected = robot.link_poses(q)
        for link in robot.moving_links:
            M = _pose(data[f"arm/robot/{link}"], step + 1)  # row 0: the first state at iteration 0
            assert np.allclose(M[:3, 3], expected[link][0], rtol=0, atol=1e-5), (link, step)
            assert np.allclose(M[:3, :3], expected[link][1], rtol=0, atol=1e-5), (link, step)
        ee = data["arm/motion/ee"].column("Points3D:positions")[step][0]
        assert np.allclose(ee, robot.ee_pose(q)[0], rtol=0, atol=1e-5)
    for link in robot.static_links:
        M, (at, R) = _pose(data[f"arm/robot/{link}"]), robot.link_poses(qs[0])[link]
        assert np.allclose(M[:3, 3], at, rtol=0, atol=1e-5) and np.allclose(M[:3, :3], R, rtol=0, atol=1e-5)
    # each geometry, placed in its link by the recording, is where Pinocchio puts it (oMg at the last state)
    geom_model = pin.buildGeomFromUrdfString(robot.model, robot.urdf_xml, pin.GeometryType.COLLISION)
    geom_data = geom_model.createData()
    pin.updateGeometryPlacements(robot.model, robot.model.createData(), geom_model, geom_data, qs[-1])
    seen: dict[str, int] = {}
    for obj, oMg in zip(geom_model.geometryObjects, geom_data.oMg):
        link = robot.model.frames[obj.parentFrame].name
        i = seen.get(link, 0)
        seen[link] = i + 1
        world = _pose(data[f"arm/robot/{link}"]) @ _pose(data[f"arm/robot/{link}/geom{i}"])
        assert np.allclose(world, oMg.homogeneous, rtol=0, atol=1e-5), (link, i)
    assert sum(seen.values()) == len(robot_geometry(robot))


def test_a_shape_carried_by_a_link_moves_with_it(tmp_path, space) -> None:
    robot = space.robot
    box = Obstacle.box((0.0, 0.0, 0.05), (0.02, 0.03, 0.05), name="held")
    ball = Obstacle.sphere((0.0, 0.0, 0.0), 0.03, name="tcp ball")
    quarter = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))  # 90 deg about z (w, x, y, z)
    attached = [("panda_hand", ((0.01, 0.0, 0.1), quarter), box),
                (robot.ee_frame, np.eye(4), ball)]  # a frame without geometry: carried by its link
    qs = np.random.default_rng(5).uniform(robot.lower, robot.upper, size=(3, robot.dof))
    data = _record_motion(tmp_path / "held.rrd", robot, qs, attached)
    ent = data["arm/robot/panda_hand/attached/shape0"]
    assert np.allclose(ent.column("Boxes3D:half_sizes")[0], [[0.02, 0.03, 0.05]], **F32)
    assert np.allclose(ent.column("Boxes3D:centers")[0], [[0.0, 0.0, 0.05]], **F32)
    hand_at, hand_R = robot.link_poses(qs[-1])["panda_hand"]
    centre = _pose(data["arm/robot/panda_hand"]) @ _pose(ent) @ np.array([0.0, 0.0, 0.05, 1.0])
    R_z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    expected = hand_at + hand_R @ (np.array([0.01, 0.0, 0.1]) + R_z @ np.array([0.0, 0.0, 0.05]))
    assert np.allclose(centre[:3], expected, rtol=0, atol=1e-5)
    (ball_path,) = [e for e in data if e.endswith("/attached/shape1")]  # under the link that carries the frame
    host = ball_path.split("/")[2]
    assert host in robot.moving_links
    ball_ent = data[ball_path]
    ball_world = _pose(data[f"arm/robot/{host}"]) @ _pose(ball_ent)
    assert np.allclose(ball_world[:3, 3], robot.ee_pose(qs[-1])[0], rtol=0, atol=1e-5)  # at the end effector


def test_record_arm_result_draws_attached_shapes(tmp_path, space, result) -> None:
    ball = Obstacle.sphere((0.0, 0.0, 0.02), 0.03, name="held ball")
    info = record_arm_result(result, space.robot, space.scene, target=RecordingTarget.file(tmp_path / "held.rrd"),
                             attached=[("panda_hand", np.eye(4), ball)])
    data = read_recording(info.path)
    assert "arm/robot/panda_hand/attached/shape0" in info.entities
    ent = data["arm/robot/panda_hand/attached/shape0"]
    assert np.allclose(ent.column("Ellipsoids3D:half_sizes")[0], [[0.03] * 3], **F32)
    assert np.allclose(ent.column("Ellipsoids3D:centers")[0], [[0.0, 0.0, 0.02]], **F32)
    assert ent.column("Ellipsoids3D:labels")[0] == ["held ball"]


def test_carried_shape_errors(tmp_path, space) -> None:
    from manip_planner.errors import InvalidParameterError, UnknownNameError

    ball = Obstacle.sphere((0.0, 0.0, 0.0), 0.03)
    with pytest.raises(UnknownNameError, match="no_such_link"):
        _record_motion(tmp_path / "a.rrd", space.robot, space.robot.lower[None], [("no_such_link", np.eye(4), ball)])
    for bad in (np.ones((4, 4)), ((0.0, 0.0), (1.0, 0.0, 0.0, 0.0)), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))):
        with pytest.raises(InvalidParameterError, match="pose"):
            _record_motion(tmp_path / "b.rrd", space.robot, space.robot.lower[None], [("panda_hand", bad, ball)])


# ------------------------------------------------------------------ through the arm API and the command layer
@pytest.fixture(scope="module")
def arm_plan(space):
    from manip_planner import api

    start = np.array([-1.2, 0.5, 0.0, -1.8, 0.0, 2.0, 0.785])
    goal = np.array([1.2, 0.5, 0.0, -1.8, 0.0, 2.0, 0.785])
    p = api.plan(space.robot, space.scene, start, goal, seed=2, time_limit=10.0, space=space)
    assert p.solved and p.playback is not None
    return p


def test_write_arm_recording_of_an_api_plan(tmp_path, arm_plan, space) -> None:
    import io

    from manip_planner.commands.recording import write_arm_recording

    buf = io.StringIO()
    info = write_arm_recording(arm_plan, tmp_path / "plan.rrd", spawn=False, out=buf, force_nodes=4)
    assert f"wrote {info.path}" in buf.getvalue()
    data = read_recording(info.path)
    res, pb = arm_plan.result, arm_plan.playback
    assert data["arm/joints"].rows_with("Scalars:scalars") == len(pb.times)  # as many steps as the playback
    assert data["arm/robot/panda_hand"].num_rows == len(pb.times) + 1
    assert [data[f"arm/tree/{n}"].num_rows for n in ("start", "goal")] == list(res.tree_sizes)
    for stage, arr in res.paths.items():
        assert np.allclose(data[f"arm/path/{stage}"].column("Points3D:positions")[0], _ee(space, arr), **F32)
    assert "arm/apf/force" in data


def test_arm_recording_without_playback_uses_the_trajectory(tmp_path, arm_plan) -> None:
    from dataclasses import replace

    from manip_planner.viz.arm import record_arm

    no_pb = replace(arm_plan, playback=None)
    info = record_arm(no_pb, target=RecordingTarget.file(tmp_path / "traj.rrd"))
    data = read_recording(info.path)
    assert data["arm/joints"].rows_with("Scalars:scalars") == len(arm_plan.trajectory.times)
    assert "arm/playback/tracking_error" not in data


def _plan_command(argv: list[str]) -> int:
    """Run ``manip-planner plan`` through the CLI if it is registered there, else through its own parser."""
    import argparse
    import sys

    from manip_planner.cli import COMMANDS, main
    from manip_planner.commands import plan as plan_cmd
    from manip_planner.errors import ManipPlannerError

    if "plan" in COMMANDS:
        return main(["plan", *argv])
    parser = argparse.ArgumentParser(prog="manip-planner")
    plan_cmd.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["plan", *argv])
    try:
        return args.run(args)
    except ManipPlannerError as exc:
        print(f"manip-planner plan: error: {exc}", file=sys.stderr)
        return 2


def test_cli_plan_rrd_and_spawn(tmp_path, monkeypatch, capsys) -> None:
    goal = "0.9, 0.3, 0.0, -1.8, 0.0, 2.0, 0.785"
    out = tmp_path / "cli_plan.rrd"
    assert _plan_command(["--scene", "empty", "--goal", goal, "--rrd", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    data = read_recording(out)
    assert {"arm/joints", "arm/tree/start", "arm/path/smoothed", "arm/robot/panda_link0/geom0"} <= set(data)

    assert _plan_command(["--scene", "empty", "--goal", goal, "--rrd", str(tmp_path / "nope" / "x.rrd")]) == 2
    captured = capsys.readouterr()
    assert "does not exist" in captured.err and "solved" not in captured.out  # checked before planning

    for var in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.chdir(tmp_path)
    assert _plan_command(["--scene", "empty", "--goal", goal, "--playback", "none", "--spawn"]) == 0
    assert "no display" in capsys.readouterr().out
    data = read_recording(tmp_path / "plan.rrd")
    assert data["arm/joints"].rows_with("Scalars:scalars") > 1  # the trajectory stands in for the playback


def test_summary_headline_is_the_first_failed_stage(result) -> None:
    """A plan whose trajectory stage failed is not summarised as solved, though its planning result is."""
    from manip_planner.query.result import Status
    from manip_planner.viz.common import summary_markdown

    assert result.status is Status.SOLVED
    text = summary_markdown(result, "t", {"trajectory": Status.TIMEOUT, "playback": None})
    assert "* status: **timeout**" in text and "* trajectory stage: timeout" in text and "playback" not in text
    assert "* status: **solved**" in summary_markdown(result, "t")


def test_the_typed_record_options_are_exactly_log_arm_results_options():
    """record_arm_result's keyword options are typed by ArmLogOptions; its run-time check uses the signature."""
    from manip_planner.viz.arm import _LOG_OPTIONS, ArmLogOptions

    assert set(ArmLogOptions.__annotations__) == set(_LOG_OPTIONS)
