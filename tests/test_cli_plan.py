"""The ``plan`` sub-command: arguments, the printed summary, the JSON file and exit codes."""

from __future__ import annotations

import argparse
import json

import pytest

from arm_support import MBM
from manip_planner.cli import main as _main  # the command line as users run it
from manip_planner.commands import plan as plan_command
from manip_planner.errors import OutputError, UnknownNameError




def test_plan_a_scene_query_and_write_json(tmp_path, capsys):
    out = tmp_path / "out.json"
    code = _main(["plan", "--robot", "panda", "--scene", "shelf", "--start", "home", "--goal", "low_left", "--seed", "0", "--json", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "solved" in text and "playback" in text
    data = json.loads(out.read_text())
    assert data["status"] == "solved"
    assert len(data["path"]) >= 2 and len(data["path"][0]) == 7
    assert {"plan", "time_parameterize", "playback"} <= set(data["timings"])
    assert data["playback"]["max_tracking_error"] < 0.02 and data["playback"]["contacts"] == []


def test_plan_an_mbm_problem(tmp_path):
    out = tmp_path / "mbm.json"
    assert _main(["plan", "--mbm", str(MBM / "box.json"), "--problem", "3", "--json", str(out), "--playback", "kinematic"]) == 0
    data = json.loads(out.read_text())
    assert data["status"] == "solved" and data["scene"] == "box#3"


def test_goal_values_and_exit_codes(tmp_path):
    goal = "0.5, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8"
    assert _main(["plan", "--robot", "panda", "--scene", "empty", "--goal", goal, "--playback", "none"]) == 0
    assert _main(["plan", "--mbm", str(MBM / "cage.json"), "--problem", "1"]) == 3  # goal in collision
    assert _main(["plan", "--scene", "kitchen", "--goal", "home"]) == 2
    assert _main(["plan", "--goal", "0, 0, 0"]) == 2
    assert _main(["plan", "--mbm", str(MBM / "box.json")]) == 2  # --problem missing


def test_typed_errors_reach_the_caller():
    parser = argparse.ArgumentParser()
    plan_command.add_parser(parser.add_subparsers(dest="command"))
    with pytest.raises(UnknownNameError, match="low_left"):
        args = parser.parse_args(["plan", "--scene", "shelf", "--goal", "top"])
        args.run(args)
    with pytest.raises(OutputError, match="does not exist"):
        args = parser.parse_args(["plan", "--goal", "home", "--json", "/no/such/dir/out.json"])
        args.run(args)


@pytest.mark.parametrize(
    "text, value",
    [("home", "home"), ("0, 1, 2", [0.0, 1.0, 2.0]), ("[0 1 2]", [0.0, 1.0, 2.0]), ("-1e-1,2", [-0.1, 2.0])],
)
def test_parse_configuration(text, value):
    assert plan_command.parse_configuration(text) == value


def test_timing_is_a_stated_choice(tmp_path, capsys):
    """Blends by default (proven free, said in the summary); stop-and-go only when asked for; a wrong
    choice is refused with the valid ones listed."""
    blend, stop = tmp_path / "blend.json", tmp_path / "stop.json"
    assert _main(["plan", "--scene", "shelf", "--goal", "mid_right", "--playback", "none", "--json", str(blend)]) == 0
    assert "corners blended, proven free)" in capsys.readouterr().out
    assert _main(["plan", "--scene", "shelf", "--goal", "mid_right", "--playback", "none", "--timing", "stop-and-go",
                  "--json", str(stop)]) == 0
    b, s = json.loads(blend.read_text())["trajectory"], json.loads(stop.read_text())["trajectory"]
    assert b["method"] == "blend" and b["corners_blended"] == b["corners"] > 0 and b["collision_free"] is True
    assert s["method"] == "stop-and-go" and s["corners_blended"] == 0 and s["collision_free"] is True
    assert s["duration_s"] > 1.5 * b["duration_s"]
    with pytest.raises(SystemExit) as info:
        _main(["plan", "--scene", "shelf", "--goal", "mid_right", "--timing", "spline"])
    assert info.value.code == 2 and "blend" in capsys.readouterr().err
