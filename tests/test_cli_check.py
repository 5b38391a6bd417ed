"""``manip-planner check``: the example suites, an impossible query with --junit and --rrd, --update-golden
round trips, and bad input (exit 2 with the file, the line and the valid names)."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
from test_suite import BASE, EXAMPLES, write_box_suite

from manip_planner.cli import main
from manip_planner.commands import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK
from manip_planner.suite import load_suite


def _check(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["check", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_ur5_example_passes(capsys):
    code, out, _ = _check(capsys, EXAMPLES["ur5_table"])
    assert code == EXIT_OK, out
    lines = out.splitlines()
    assert lines[0].startswith("suite ur5_table (") and "3 of 3 queries" in lines[0]
    names = ["home_to_front_low", "front_low_to_beside_ball", "beside_ball_to_home_values"]
    assert [line.split()[1] for line in lines[1:4]] == names
    assert all(line.split()[0] == "PASS" and " rad " in line for line in lines[1:4])
    assert lines[4].startswith("ur5_table: 3 passed, 0 failed (3 queries) in ")


def test_panda_example_passes_with_junit(capsys, tmp_path):
    report = tmp_path / "report.xml"
    code, out, _ = _check(capsys, EXAMPLES["panda_shelf"], "--junit", report)
    assert code == EXIT_OK, out
    assert "panda_shelf: 4 passed, 0 failed (4 queries)" in out
    suite = ET.parse(report).getroot().find("testsuite")
    assert suite.get("tests") == "4" and suite.get("failures") == "0"
    assert len(suite.findall("testcase")) == 4


def test_impossible_query_fails_with_junit_and_recording(capsys, tmp_path):
    suite = write_box_suite(tmp_path)
    report, rrd = tmp_path / "report.xml", tmp_path / "failures"
    code, out, _ = _check(capsys, suite, "--junit", report, "--rrd", rrd)
    assert code == EXIT_FAILED
    lines = {line.split()[1]: line for line in out.splitlines() if line.startswith("  ") and len(line.split()) > 1}
    assert lines["home_to_side"].split()[0] == "PASS"
    fail = lines["into_the_box"]
    assert fail.split()[0] == "FAIL" and "invalid_goal: goal is in collision" in fail and "bin_box" in fail
    assert "box_cell: 1 passed, 1 failed (2 queries)" in out

    root = ET.parse(report).getroot()  # the JUnit file parses; one test case per query
    cases = root.iter("testcase")
    assert [c.get("name") for c in cases] == ["home_to_side", "into_the_box"]
    assert root.find("testsuite").get("tests") == "2" and root.find("testsuite").get("failures") == "1"

    assert sorted(p.name for p in rrd.iterdir()) == ["01_into_the_box.rrd"]  # only the failed query
    assert (rrd / "01_into_the_box.rrd").stat().st_size > 0


def test_update_golden_round_trips(capsys, tmp_path):
    original = EXAMPLES["ur5_table"].read_text()
    lines = original.split("\n")
    goldens = [i for i, line in enumerate(lines) if line.startswith("golden_length = ")]
    assert len(goldens) == 3
    edited = list(lines)
    edited[goldens[0]] = "golden_length = 9.8765"  # a stale value
    del edited[goldens[1]]  # a missing value: added back right after the query's goal line
    path = tmp_path / "ur5_table.toml"
    path.write_text("\n".join(edited))

    code, out, _ = _check(capsys, path, "--update-golden")
    assert code == EXIT_OK, out
    assert "golden home_to_front_low: 9.8765 -> " in out
    assert "golden front_low_to_beside_ball: (none) -> " in out
    updated = path.read_text()
    after = updated.split("\n")
    # every line but the golden values is the example's, in place: comments, order, blank lines
    assert len(after) == len(lines)
    assert [a for i, a in enumerate(after) if i not in goldens] == [b for i, b in enumerate(lines) if i not in goldens]
    new = [float(after[i].split("=")[1]) for i in goldens]
    for value, q in zip(new, load_suite(EXAMPLES["ur5_table"]).queries, strict=True):
        assert after[goldens[q.index]] == f"golden_length = {value:.4f}"
        e = q.expect
        assert abs(value - e.golden_length) <= e.golden_tolerance * e.golden_length  # the same planner's lengths
    assert [q.expect.golden_length for q in load_suite(path).queries] == new

    code, out, _ = _check(capsys, path, "--update-golden")  # deterministic: a second update changes nothing
    assert code == EXIT_OK and "golden values unchanged" in out
    assert path.read_text() == updated


def test_update_golden_keeps_values_of_failed_queries(capsys, tmp_path):
    suite = write_box_suite(tmp_path)
    before = suite.read_text()
    code, out, _ = _check(capsys, suite, "--update-golden")
    assert code == EXIT_FAILED
    assert "golden values kept (the query failed): into_the_box" in out
    after = suite.read_text().split("\n")
    # the passing query got a golden value (and a tolerance: the suite has none) after its goal line
    i = after.index('goal = "side"')
    assert after[i + 1].startswith("golden_length = ") and after[i + 2] == "golden_tolerance = 0.05"
    assert after[: i + 1] + after[i + 3:] == before.split("\n")


@pytest.mark.parametrize(
    "old, new, needles",
    [
        ('robot = "panda"', 'robot = "pandas"', [":2: field 'robot'", "panda, ur5"]),
        ('goal = "low_left"', 'goal = "slot_9"', [":11: field 'queries[0].goal'", "low_left, low_right"]),
        ("budget = 1.0", "budget = 0", [":6: field 'defaults.budget'", "must be > 0"]),
        ('goal = "low_left"', 'goal = "low_left"\ngolden_length = 3.0', [":12:", "has no tolerance"]),
    ],
)
def test_bad_input_exits_2(capsys, tmp_path, old, new, needles):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace(old, new))
    code, out, err = _check(capsys, path)
    assert code == EXIT_BAD_INPUT
    assert err.startswith(f"manip-planner check: error: {path}:")
    for needle in needles:
        assert needle in err


def test_bad_arguments_fail_before_planning(capsys, tmp_path):
    suite = write_box_suite(tmp_path)
    code, _, err = _check(capsys, suite, "--junit", tmp_path / "missing" / "r.xml")
    assert code == EXIT_BAD_INPUT and "does not exist" in err
    code, _, err = _check(capsys, suite, "--query", "nope")
    assert code == EXIT_BAD_INPUT and "home_to_side, into_the_box" in err
    code, _, err = _check(capsys, tmp_path / "no_such_suite.toml")
    assert code == EXIT_BAD_INPUT and "cannot be read" in err


def test_entry_point_runs_headless(tmp_path):
    """The real command in a fresh process, without a display: a query selection that passes."""
    suite = write_box_suite(tmp_path)
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    proc = subprocess.run([sys.executable, "-m", "manip_planner.cli", "check", str(suite), "--query", "home_to_side"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == EXIT_OK, proc.stdout + proc.stderr
    assert "box_cell: 1 passed, 0 failed (1 queries)" in proc.stdout
