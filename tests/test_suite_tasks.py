"""Suites holding Cartesian moves and tasks: parsed, run, checked, reported like planned queries."""

from __future__ import annotations

from pathlib import Path

import pytest

from manip_planner.cli import main as cli_main
from manip_planner.suite import load_suite
from manip_planner.suite.run import run_query, run_suite
from manip_planner.suite.schema import SuiteFileError

SUITE = Path(__file__).resolve().parents[1] / "scenes" / "suites" / "panda_tasks.toml"


def test_the_suite_parses_its_kinds():
    suite = load_suite(SUITE)
    assert [q.kind for q in suite.queries] == ["cartesian", "cartesian", "cartesian", "task"]
    assert suite.queries[2].cartesian_axes == "tool" and suite.queries[3].task.name == "pick_place.toml"


def test_the_suite_passes_and_writes_junit(tmp_path):
    junit = tmp_path / "report.xml"
    assert cli_main(["check", str(SUITE), "--junit", str(junit)]) == 0
    text = junit.read_text()
    assert "pick and place" in text and "down 10 cm from home" in text and "<failure" not in text


def _suite(tmp_path, queries: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(f'robot = "panda"\nscene = "pick_place"\n[playback]\nmode = "kinematic"\n{queries}')
    return p


def test_a_blocked_move_fails_with_its_reason(tmp_path):
    suite = load_suite(_suite(tmp_path, '[[queries]]\nname = "into the shelf"\nstart = "home"\ncartesian = "dx=0.5"\n'))
    out = run_query(suite, suite.queries[0])
    assert not out.passed and out.status == "collision"
    assert out.reasons[0].startswith("cartesian: collision at") and 0 < out.metrics["fraction"] < 1


def test_a_failed_task_stage_is_named(tmp_path):
    task = tmp_path / "t.toml"
    task.write_text(
        'robot = "panda"\nscene = "pick_place"\n[[stages]]\nkind = "cartesian"\nname = "shove"\nmove = "dx=0.5"\n'
    )
    suite = load_suite(_suite(tmp_path, '[[queries]]\ntask = "t.toml"\n'))
    report = run_suite(suite)
    (out,) = report.outcomes
    assert not out.passed and "stage 'shove' (cartesian) failed: collision" in out.reasons[0]


@pytest.mark.parametrize(
    "query, words",
    [
        ('start = "home"\ngoal = "home"\ncartesian = "dz=0.1"\n', "one of goal, cartesian, task"),
        ('start = "home"\n', "one of goal, cartesian, task"),
        ('start = "home"\ncartesian = "dq=1"\n', "dx, dy, dz"),
        ('start = "home"\ncartesian = "dz=0.1"\ncartesian_axes = "hand"\n', "world"),
        ('start = "home"\ngoal = "home"\ncartesian_axes = "tool"\n', "cartesian query only"),
        ('task = "nowhere.toml"\n', "task"),
        ('start = "home"\ntask = "pick_place"\n', "starts where its task file says"),
    ],
)
def test_bad_queries_name_the_field(tmp_path, query, words):
    with pytest.raises(SuiteFileError, match=words):
        load_suite(_suite(tmp_path, "[[queries]]\n" + query))
