"""Tasks: the pick-and-place example from its task file, stage by stage, played back and recorded; failures and
bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from manip_planner.cli import main as cli_main
from manip_planner.errors import SceneFileError, UnknownNameError
from manip_planner.execution.playback import PDPlayback
from manip_planner.paths import densify
from manip_planner.tasks import CartesianStage, MoveStage, Task, load_task, pick_and_place, run_task
from manip_planner.viz.reading import read_recording
from manip_planner.viz.targets import RecordingTarget
from manip_planner.viz.task import record_task

STAGES = ["pre-grasp", "approach", "grasp", "lift", "retreat", "transport", "place", "release", "withdraw"]


@pytest.fixture(scope="module")
def picked():
    return run_task(load_task("pick_place"), playback=PDPlayback())


def test_the_file_is_the_pick_and_place_builder():
    task = load_task("pick_place")
    built = pick_and_place("panda", "pick_place", "home", "parcel", "pre_grasp", "pre_place")
    assert [s.name for s in task.stages] == STAGES
    assert task.stages == built.stages


def test_pick_place_every_stage_from_where_the_last_ended(picked):
    assert picked.solved and picked.failed is None
    assert [s.name for s in picked.stages] == STAGES
    for a, b in zip(picked.stages[:-1], picked.stages[1:], strict=False):
        assert np.array_equal(a.end, b.start)
    for s in picked.stages:
        if s.path is not None:
            assert np.allclose(s.path[0], s.start) and np.allclose(s.path[-1], s.end)
    assert picked.stage("transport").held == ("parcel",) and picked.stage("withdraw").held == ()
    # the parcel ends on the table, 4 mm above its top (as it stood above the shelf board), upright
    parcel = next(o for o in picked.space.scene.obstacles if o.name == "parcel")
    table = next(o for o in picked.space.scene.obstacles if o.name == "table")
    bottom = parcel.pos[2] - parcel.half_extents[2]
    top = table.pos[2] + table.half_extents[2]
    assert bottom - top == pytest.approx(0.004, abs=1e-3)
    assert (
        abs(parcel.pos[0] - table.pos[0]) < table.half_extents[0]
        and abs(parcel.pos[1] - table.pos[1]) < table.half_extents[1]
    )


def test_pick_place_motion_is_free_in_each_stage_scene(picked):
    # independent of the certification: MuJoCo at zero padding on the timed motion, 0.005 rad apart,
    # in each stage's scene (the parcel held from grasp to release, allowed contacts as the stage allows)
    from manip_planner.api import build_space

    for s in picked.stages:
        if s.trajectory is None:
            continue
        space = build_space(picked.space.robot, s.scene).with_padding(0.0)
        assert space.states_valid(densify(s.trajectory.sample(1000.0).positions, 0.005)), s.name


def test_pick_place_playback_touches_only_what_is_allowed(picked):
    pb = picked.playback
    assert pb is not None and pb.collision_free and pb.obstacle_contacts == 0
    assert all(c.allowed or not c.with_obstacle for c in pb.contacts)
    assert pb.self_contacts == 0
    assert [name for name, _ in picked.playbacks] == [s.name for s in picked.stages if s.trajectory is not None]
    assert picked.trajectory.duration == pytest.approx(
        sum(s.trajectory.duration for s in picked.stages if s.trajectory is not None), abs=1e-6
    )


def test_pick_place_recording_shows_the_parcel_where_it_is(picked, tmp_path):
    out = tmp_path / "task.rrd"
    record_task(picked, target=RecordingTarget(path=out))
    rec = read_recording(out)
    parcel = rec["arm/objects/parcel"]
    xyz = np.array([np.asarray(v).reshape(3) for v in parcel.column("Transform3D:translation")])
    times = np.array(parcel.column("time"))
    order = np.argsort(times, kind="stable")
    xyz = xyz[order]
    assert np.allclose(xyz[0], [0.56, -0.2, 0.464], atol=1e-4)  # on the shelf
    final = next(o for o in picked.space.scene.obstacles if o.name == "parcel")
    assert np.allclose(xyz[-1], final.pos, atol=1e-3)  # on the table
    assert np.ptp(xyz[:, 1]) > 0.6  # carried across
    assert "parcel" not in str(rec["arm/world/boxes"].column("Boxes3D:labels"))  # not drawn as a still obstacle


def test_a_failed_stage_names_itself_and_keeps_the_earlier_ones():
    task = Task(
        "panda",
        "pick_place",
        "home",
        (MoveStage("pre-grasp", "pre_grasp"), CartesianStage("approach", "dz=0.3", axes="tool")),
    )  # no grasp contact
    res = run_task(task, playback=None)
    assert not res.solved and res.failed == "approach"
    assert [s.solved for s in res.stages] == [True, False]
    assert res.stages[0].path is not None and res.trajectory is not None
    assert "collision" in res.stages[1].message and "parcel" in res.stages[1].message
    assert res.trajectory.duration == pytest.approx(res.stages[0].trajectory.duration)


def _write(tmp_path, text: str):
    p = tmp_path / "t.toml"
    p.write_text(text)
    return p


def test_bad_task_files_are_refused_before_work(tmp_path):
    head = 'robot = "panda"\nscene = "pick_place"\n'
    with pytest.raises(SceneFileError, match=r"stages\[0\].kind"):
        load_task(_write(tmp_path, head + '[[stages]]\nkind = "fly"\nname = "a"\n'))
    with pytest.raises(SceneFileError, match=r"stages\[0\].speed.*valid keys"):
        load_task(_write(tmp_path, head + '[[stages]]\nkind = "cartesian"\nname = "a"\nmove = "dz=0.1"\nspeed = 1\n'))
    with pytest.raises(SceneFileError, match="unique"):
        load_task(_write(tmp_path, head + '[[stages]]\nkind = "detach"\nname = "a"\nobject = "x"\n' * 2))
    with pytest.raises(SceneFileError, match="stages"):
        load_task(_write(tmp_path, head))
    bad = [
        (head + '[[stages]]\nkind = "detach"\nname = "a"\nobject = "parcel"\n', "held object"),  # never attached
        (head + '[[stages]]\nkind = "attach"\nname = "a"\nobject = "crate"\n', "obstacle to attach"),
        (head + '[[stages]]\nkind = "move"\nname = "a"\ngoal = "nowhere"\n', "configuration or pose"),
        (head + '[[stages]]\nkind = "cartesian"\nname = "a"\nmove = "dz=0.1"\nallow = ["ghost"]\n', "allow"),
    ]
    for text, words in bad:
        with pytest.raises(UnknownNameError, match=words):
            run_task(load_task(_write(tmp_path, text)), playback=None)


def test_cli_task(tmp_path, capsys):
    out = tmp_path / "task.json"
    assert cli_main(["task", "pick_place", "--playback", "kinematic", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["solved"] and [s["name"] for s in data["stages"]] == STAGES
    assert data["playback"]["obstacle_contact_steps"] == 0
    assert "withdraw (cartesian): ok" in capsys.readouterr().out
    assert cli_main(["task", str(_write(tmp_path, 'robot = "panda"\n'))]) == 2
