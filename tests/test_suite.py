"""Regression suites through the API (manip_planner.suite): the example suites, an impossible query,
bad input (file, line, field and valid names in the message), JUnit XML, and the golden-value rewrite."""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from manip_planner.query.budget import CancelToken
from manip_planner.data import data_dir
from manip_planner.errors import ManipPlannerError, SceneFileError, UnknownNameError
from manip_planner.robot.loader import load_robot
from manip_planner.suite import (
    Expectations,
    FieldLines,
    SuiteFileError,
    evaluate_plan,
    junit_xml,
    load_suite,
    rewrite_golden,
    run_query,
    run_suite,
)

SUITES = data_dir("scenes") / "suites"
EXAMPLES = {"panda_shelf": SUITES / "panda_shelf.toml", "ur5_table": SUITES / "ur5_table.toml"}

#: A Panda configuration whose hand is put inside a box by :func:`write_box_suite`.
IN_BOX = [0.0, -0.285, 0.0, -2.056, 0.0, 1.571, 0.785]


def write_box_suite(folder: Path) -> Path:
    """A user's cell (its own scene file, next to the suite) with a box around the hand at ``in_box``, and a
    suite of two queries: ``home_to_side`` (easy) and ``into_the_box`` (goal ``in_box``: impossible)."""
    hand, _ = load_robot("panda").ee_pose(np.array(IN_BOX))
    side = [1.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    (folder / "cell.toml").write_text(
        'kind = "arm"\n'
        "[[obstacles]]\n"
        'name = "bin_box"\n'
        'type = "box"\n'
        f"pos = [{hand[0]:.4f}, {hand[1]:.4f}, {hand[2]:.4f}]\n"
        "half_extents = [0.06, 0.06, 0.06]\n"
        "[configurations.panda]\n"
        f"in_box = {IN_BOX}\n"
        f"side = {side}\n"
    )
    suite = folder / "box_suite.toml"
    suite.write_text(
        "# a deliberately impossible query\n"
        'name = "box_cell"\n'
        'robot = "panda"\n'
        'scene = "cell.toml"\n'
        "[playback]\n"
        'mode = "kinematic"\n'
        "[defaults]\n"
        "budget = 1.0\n"
        "[[queries]]\n"
        'name = "home_to_side"\n'
        'start = "home"\n'
        'goal = "side"\n'
        "[[queries]]\n"
        'name = "into_the_box"\n'
        'start = "home"\n'
        'goal = "in_box"\n'
    )
    return suite


@pytest.fixture(scope="module")
def panda_report():
    """The Panda example suite, run once through the API (plans kept)."""
    return run_suite(load_suite(EXAMPLES["panda_shelf"]), keep_plans="all")


@pytest.fixture(scope="module")
def box_report(tmp_path_factory):
    return run_suite(load_suite(write_box_suite(tmp_path_factory.mktemp("box"))))


# ------------------------------------------------------------------------------------------ examples
def test_example_suites_load_and_are_documented():
    for name, path in EXAMPLES.items():
        suite = load_suite(path)
        assert suite.name == name
        assert 3 <= len(suite.queries) <= 5
        assert all(q.expect.golden_length is not None and q.expect.golden_tolerance for q in suite.queries)
        text = path.read_text()
        assert text.startswith("# Regression suite")
        assert "docs/suites.md" in text and "golden_tolerance" in text.split("\nname =")[0]
    assert (Path(__file__).resolve().parents[1] / "docs" / "suites.md").is_file()


def test_panda_example_passes_via_api(panda_report):
    assert panda_report.passed, [(o.name, o.reasons) for o in panda_report.outcomes]
    for o in panda_report.outcomes:
        e = o.query.expect
        assert abs(o.length - e.golden_length) <= e.golden_tolerance * e.golden_length
        assert o.metrics["planning_time"] < e.budget
        assert o.metrics["max_tracking_error"] <= e.max_tracking_error


def test_ur5_example_passes_via_api():
    report = run_suite(load_suite(EXAMPLES["ur5_table"]), keep_plans="none")
    assert report.passed, [(o.name, o.reasons) for o in report.outcomes]
    assert report.counts() == {"queries": 3, "passed": 3, "failed": 0, "errors": 0, "not_run": 0}
    assert all(o.plan is None for o in report.outcomes)


def test_query_outcome_is_deterministic_and_independent_of_order(panda_report):
    suite = panda_report.suite
    last = suite.queries[-1]
    alone = run_query(suite, last, keep_plan=True)  # first run of this query in a new space
    in_suite = panda_report.outcomes[-1]
    assert alone.passed
    assert alone.length == in_suite.length
    np.testing.assert_array_equal(alone.plan.path, in_suite.plan.path)


def test_golden_deviation_is_reported(panda_report, monkeypatch):
    o = panda_report.outcomes[0]
    loose = Expectations(limit_tolerance=1.0, max_tracking_error=1.0)  # only the check under test can fail
    reasons = evaluate_plan(o.plan, replace(loose, golden_length=o.length * 1.2, golden_tolerance=0.05))
    assert len(reasons) == 1 and reasons[0].startswith("golden: path length")
    assert "tolerance 5.0 %" in reasons[0]
    assert evaluate_plan(o.plan, replace(loose, golden_length=o.length * 1.01, golden_tolerance=0.05)) == []
    strict = evaluate_plan(o.plan, replace(loose, min_clearance=0.5, max_tracking_error=1e-6))
    assert [r.split(":")[0] for r in strict] == ["clearance", "playback (pd)"]
    assert "mm <" in strict[0] and "tracking error" in strict[1]
    over = evaluate_plan(o.plan, replace(loose, limit_tolerance=0.0))
    assert all(r.startswith("limits: ") for r in over)  # whatever TOPP-RA's overshoot is, it is reported as limits
    # and the limits check can fail: against velocity limits half as large the same trajectory is reported
    robot = o.plan.space.robot
    monkeypatch.setattr(o.plan.space, "robot", replace(robot, velocity_limits=0.5 * robot.velocity_limits))
    halved = evaluate_plan(o.plan, replace(loose, limit_tolerance=0.0))
    assert any(r.startswith("limits: ") and "velocity" in r for r in halved), halved


# ---------------------------------------------------------------------------------- impossible query
def test_goal_inside_a_box_fails_with_the_reason(box_report):
    assert not box_report.passed
    ok, box = box_report.outcomes
    assert ok.passed, ok.reasons
    assert box.status == "invalid_goal" and not box.error
    assert len(box.reasons) == 1
    assert box.reasons[0].startswith("invalid_goal: goal is in collision:")
    assert "bin_box" in box.reasons[0] and "panda_hand" in box.reasons[0]
    assert [o.name for o in box_report.failed] == ["into_the_box"]


def test_junit_parses_with_one_case_per_query(box_report):
    root = ET.fromstring(ET.tostring(junit_xml(box_report).getroot()))
    suites = root.findall("testsuite")
    assert root.tag == "testsuites" and len(suites) == 1
    cases = suites[0].findall("testcase")
    assert len(cases) == len(box_report.suite.queries) == int(suites[0].get("tests"))
    assert [c.get("name") for c in cases] == ["home_to_side", "into_the_box"]
    assert suites[0].get("failures") == "1" and suites[0].get("errors") == "0"
    assert cases[0].find("failure") is None
    failure = cases[1].find("failure")
    assert failure is not None and "goal is in collision" in failure.get("message")
    assert failure.get("type") == "invalid_goal"
    assert "status: invalid_goal" in cases[1].find("system-out").text


def test_timeout_reason_names_the_budget(panda_report):
    suite = panda_report.suite
    hard = suite.query("mid_left_to_mid_right")
    tiny = replace(hard, expect=replace(hard.expect, budget=1e-4))
    out = run_query(suite, tiny)
    assert out.status == "timeout" and not out.passed
    assert out.reasons[0].startswith("timeout: not solved within the budget of 0.0001 s")


def test_cancelled_suite_reports_queries_not_run(tmp_path):
    token = CancelToken()
    token.cancel()
    report = run_suite(load_suite(write_box_suite(tmp_path)), cancel=token)
    assert report.cancelled and not report.passed
    assert [o.status for o in report.outcomes] == ["not_run", "not_run"]
    assert report.counts()["not_run"] == 2
    cases = junit_xml(report).getroot().find("testsuite").findall("testcase")
    assert [c.find("skipped") is not None for c in cases] == [True, True]


def test_run_suite_selects_queries_by_name(tmp_path):
    suite = load_suite(write_box_suite(tmp_path))
    report = run_suite(suite, only=["into_the_box"])
    assert [o.name for o in report.outcomes] == ["into_the_box"]
    with pytest.raises(UnknownNameError, match="home_to_side, into_the_box"):
        run_suite(suite, only=["nope"])


# ----------------------------------------------------------------------------------------- bad input
BASE = """\
# a suite
robot = "panda"
scene = "shelf"

[defaults]
budget = 1.0

[[queries]]
name = "q0"
start = "home"
goal = "low_left"
"""


def _error(tmp_path: Path, text: str) -> SuiteFileError:
    path = tmp_path / "cell_suite.toml"
    path.write_text(text)
    with pytest.raises(SuiteFileError) as info:
        load_suite(path)
    err = info.value
    assert isinstance(err, SceneFileError) and isinstance(err, ManipPlannerError)
    assert str(path) in str(err)
    return err


@pytest.mark.parametrize(
    "old, new, line, field, needles",
    [
        ('robot = "panda"', 'robot = "pandas"', 2, "robot", ["unknown robot 'pandas'", "panda, ur5"]),
        ('scene = "shelf"', 'scene = "shelves"', 3, "scene", ["unknown scene 'shelves'", "empty", "shelf", "table"]),
        ('goal = "low_left"', 'goal = "slot_9"', 11, "queries[0].goal",
         ["unknown configuration 'slot_9'", "high_left, home, low_left, low_right, mid_left, mid_right, ready"]),
        ('goal = "low_left"', 'goal = "low_left"\ncolour = "red"', 12, "queries[0].colour",
         ["unknown key", "valid keys: name, start, goal, seed, budget"]),
        ("budget = 1.0", "budget = 1.0\nbudgt = 2", 7, "defaults.budgt", ["unknown key", "budget"]),
        ('scene = "shelf"', 'scene = "shelf"\ncolor = 1', 4, "color", ["unknown key", "robot, scene"]),
        ('goal = "low_left"', 'goal = "low_left"\ngolden_length = 3.2', 12, "queries[0].golden_length",
         ["has no tolerance", "golden_tolerance"]),
        ("budget = 1.0", "budget = 0", 6, "defaults.budget", ["must be > 0 (s), got 0"]),
        ('goal = "low_left"', 'goal = "low_left"\nbudget = -1.5', 12, "queries[0].budget", ["must be > 0 (s), got -1.5"]),
        ('goal = "low_left"', 'goal = [0.0, 0.1]', 11, "queries[0].goal", ["must have 7 joint values", "panda_joint1"]),
        ('goal = "low_left"', 'goal = "low_left"\n[planner]\nname = "prm"', 13, "planner.name",
         ["unknown planner 'prm'", "apf-rrt-connect, rrt-connect"]),
        ("budget = 1.0", "golden_length = 1.0", 6, "defaults.golden_length", ["belongs to each query"]),
        ('name = "q0"', 'name = "q0"\nseed = -1', 10, "queries[0].seed", ["must be an integer"]),
    ],
)
def test_bad_input_names_file_line_field_and_valid_names(tmp_path, old, new, line, field, needles):
    assert old in BASE
    err = _error(tmp_path, BASE.replace(old, new, 1))
    assert err.field == field and err.line == line, str(err)
    assert f"cell_suite.toml:{line}: field {field!r}" in str(err)
    for needle in needles:
        assert needle in str(err)


def test_unknown_names_carry_the_valid_names(tmp_path):
    err = _error(tmp_path, BASE.replace('goal = "low_left"', 'goal = "nowhere"'))
    assert err.valid == ["high_left", "home", "low_left", "low_right", "mid_left", "mid_right", "ready"]
    err = _error(tmp_path, BASE.replace('robot = "panda"', 'robot = "kuka"'))
    assert err.valid == ["panda", "ur5", "xarm7"]


def test_golden_tolerance_from_defaults_is_enough(tmp_path):
    text = BASE.replace("budget = 1.0", "budget = 1.0\ngolden_tolerance = 0.1").replace(
        'goal = "low_left"', 'goal = "low_left"\ngolden_length = 3.2')
    path = tmp_path / "ok.toml"
    path.write_text(text)
    q = load_suite(path).queries[0]
    assert q.expect.golden_length == 3.2 and q.expect.golden_tolerance == 0.1 and q.expect.budget == 1.0


def test_other_bad_input(tmp_path):
    err = _error(tmp_path, BASE + '\n[[queries]]\nname = "q0"\nstart = "home"\ngoal = "home"\n')
    assert "already the name of queries[0]" in str(err) and err.line == 14
    err = _error(tmp_path, BASE.replace('robot = "panda"\n', ""))
    assert "is missing" in str(err) and "panda, ur5" in str(err)
    err = _error(tmp_path, BASE.split("[[queries]]")[0])
    assert "at least one [[queries]]" in str(err)
    err = _error(tmp_path, BASE.replace('scene = "shelf"', 'scene = "my_cell.toml"'))
    assert "does not exist" in str(err) and "relative to the suite's folder" in str(err)
    err = _error(tmp_path, BASE + "min_clearance = 0.01 0.02\n")  # a TOML syntax error: the line from tomllib
    assert "line 12" in str(err)


# ------------------------------------------------------------------------------------ golden rewrite
TRICKY = """\
# header comment mentioning [[queries]] and golden_length = 1
robot = "panda"   # trailing comment
scene = 'shelf'
description = \"\"\"multi-line
[[queries]]
golden_length = 7 \"\"\"

[defaults]
golden_tolerance = 0.05

[[queries]]
name = "a # not a comment"
start = "home"
goal = [
  0.0, -0.785,  # a comment with ] in it
  0.0, -2.356, 0.0, 1.571, 0.785,
]   # after the goal
golden_length = 1.0   # recorded by hand

  [[queries]]
  "name" = "b"
  start = "home"
  goal = "low_left"

[[queries]]
name = "c"
start = "home"
goal = 'mid_right'
golden_length=9.5
"""


def test_rewrite_golden_changes_only_the_golden_values():
    out, changes = rewrite_golden(TRICKY, {0: 2.345678, 1: 3.0, 2: 1.23})
    before, after = TRICKY.split("\n"), out.split("\n")
    assert after[17] == "golden_length = 2.3457   # recorded by hand"
    assert after[23] == "  golden_length = 3.0000"  # inserted after b's goal, with its indentation
    assert after[29] == "golden_length=1.2300"
    assert [line for i, line in enumerate(after) if i not in (17, 23, 29)] == [
        line for i, line in enumerate(before) if i not in (17, 28)]
    assert [(c.query, c.old, c.new) for c in changes] == [("a # not a comment", 1.0, 2.3457), ("b", None, 3.0),
                                                          ("c", 9.5, 1.23)]
    data = tomllib.loads(out)
    assert [q["golden_length"] for q in data["queries"]] == [2.3457, 3.0, 1.23]
    assert data["description"] == tomllib.loads(TRICKY)["description"]


def test_rewrite_golden_keeps_crlf_and_adds_a_missing_tolerance():
    text = BASE.replace("\n", "\r\n")
    out, changes = rewrite_golden(text, {0: 3.25})
    assert out == text.replace('goal = "low_left"\r\n', 'goal = "low_left"\r\ngolden_length = 3.2500\r\ngolden_tolerance = 0.05\r\n')
    assert changes[0].added_tolerance
    again, _ = rewrite_golden(out, {0: 3.25})
    assert again == out


def test_rewrite_golden_refuses_inline_queries():
    text = 'robot = "panda"\nscene = "shelf"\nqueries = [{start = "home", goal = "low_left"}]\n'
    with pytest.raises(SuiteFileError, match="write the query as a"):
        rewrite_golden(text, {0: 1.0})


def test_field_lines():
    layout = FieldLines(TRICKY)
    assert layout.line_of("robot") == 2
    assert layout.line_of("queries[0].goal") == 14
    assert layout.line_of("queries[1].name") == 21
    assert layout.line_of("queries[1].golden_length") == 20  # missing key: its table's header
    assert layout.line_of("queries[2].golden_length") == 29
    assert layout.line_of("defaults.golden_tolerance") == 9
    assert layout.line_of("nothing") is None
    odd = 'a = ["""x""", \'\'\'y\'\'\'\'\'] # c\nb = """q""""  # d\nc = 1\n'
    assert tomllib.loads(odd) == {"a": ["x", "y\'\'"], "b": 'q"', "c": 1}
    layout = FieldLines(odd)
    assert [layout.line_of(k) for k in "abc"] == [1, 2, 3]


def test_rewrite_golden_of_the_examples_changes_only_the_golden_numbers():
    """tomlkit edits the examples in place: every line but the golden_length lines is kept byte for byte, and in
    those only the number changes (key, spacing and any comment stay)."""
    for path in EXAMPLES.values():
        text = path.read_text()
        n = len(tomllib.loads(text)["queries"])
        out, changes = rewrite_golden(text, {i: 1.0 + i / 7 for i in range(n)})
        before, after = text.split("\n"), out.split("\n")
        assert len(before) == len(after) and [c.new for c in changes] == [round(1.0 + i / 7, 4) for i in range(n)]
        changed = [i for i, (a, b) in enumerate(zip(before, after)) if a != b]
        assert len(changed) == n
        for k, i in enumerate(changed):
            key, _, rest = before[i].partition("=")
            assert key.strip() == "golden_length"
            assert after[i] == f"{key}= {1.0 + k / 7:.4f}{rest.strip().partition(' ')[1]}{rest.strip().partition(' ')[2]}"
        assert [q.get("golden_length") for q in tomllib.loads(out)["queries"]] == [round(1.0 + i / 7, 4) for i in range(n)]


def test_rewrite_golden_keeps_comments_around_edited_and_added_values():
    text = ("# head\n[defaults]  # the defaults\ngolden_tolerance = 0.1\n\n"
            "[[queries]]  # first\nname = 'a'\nstart = 'home'   # from home\ngoal = 'low_left'\n"
            "golden_length = 2.0     # old value, recorded by hand\nseed = 4 # fixed\n\n"
            "# the second query has no golden value yet\n[[queries]]\nname = 'b'\nstart = 'home'\n"
            "goal = [0.0, 0.1,  # a comment inside the goal\n  0.2]\nbudget = 1.5\n\n# tail comment\n")
    out, changes = rewrite_golden(text, {0: 2.5, 1: 3.25})
    assert out == text.replace("golden_length = 2.0     # old", "golden_length = 2.5000     # old").replace(
        "  0.2]\n", "  0.2]\ngolden_length = 3.2500\n")  # right after the (multi-line) goal, as before
    assert [(c.query, c.old, c.new, c.added_tolerance) for c in changes] == [("a", 2.0, 2.5, False), ("b", None, 3.25, False)]
    sub = "[[queries]]\nname = 'c'\nstart = 'home'\n[queries.goal]\nposition = [0.5, 0.0, 0.5]\n"
    out, changes = rewrite_golden(sub, {0: 1.5})  # a goal written as a sub-table: tomlkit puts the keys before it
    assert tomllib.loads(out)["queries"][0] == {"name": "c", "start": "home", "golden_length": 1.5, "golden_tolerance": 0.05,
                                                "goal": {"position": [0.5, 0.0, 0.5]}}
    assert out.startswith("[[queries]]\nname = 'c'\nstart = 'home'\ngolden_length = 1.5000\ngolden_tolerance = 0.05\n")


def _generated_suite(rng: np.random.Generator) -> tuple[str, dict[str, int]]:
    """A suite-like TOML text with comments, blank lines, multi-line arrays and strings placed at random, and the
    line of every key and [[queries]] header as written (the oracle for FieldLines)."""
    lines: list[str] = []  # physical lines
    where: dict[str, int] = {}

    def filler() -> None:
        for _ in range(int(rng.integers(0, 3))):
            lines.append(str(rng.choice(["", "# a comment with [[queries]] and x = 1 in it", "   ", "  # indented"])))

    def key(name: str, field: str) -> None:
        filler()
        where[field] = len(lines) + 1
        kind = int(rng.integers(0, 4))
        if kind == 0:
            lines.append(f"{name} = {float(rng.uniform(0, 5)):.3f}   # trailing")
        elif kind == 1:
            lines.append(f"{name} = [")
            lines.extend(f"  {float(v):.2f},  # ] inside" for v in rng.uniform(-1, 1, int(rng.integers(1, 4))))
            lines.append("]")
        elif kind == 2:
            lines.extend([f'{name} = """multi', "[[queries]]", 'line = 3"""'])
        else:
            lines.append(f"{name} = 'x = [1]'")

    key("robot", "robot")
    for i in range(int(rng.integers(1, 5))):
        filler()
        where[f"queries[{i}]"] = len(lines) + 1
        lines.append(str(rng.choice(["[[queries]]", "  [[queries]]", "[[queries]]  # q"])))
        for k in ("name", "start", "goal"):
            key(k, f"queries[{i}].{k}")
    return "\n".join(lines) + "\n", where


def test_field_lines_match_the_lines_as_written():
    rng = np.random.default_rng(7)
    for _ in range(60):
        text, where = _generated_suite(rng)
        found = FieldLines(text)
        assert {f: found.line_of(f) for f in where} == where, text


def test_testing_is_the_layer_below_suite():
    """manip_planner.testing imports nothing of manip_planner.suite, at module level or inside functions."""
    import ast

    package = Path(__file__).resolve().parents[1] / "manip_planner" / "testing"
    imported = set()
    for source in package.glob("*.py"):
        for node in ast.walk(ast.parse(source.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                imported.add(node.module)
            elif isinstance(node, ast.Import):
                imported.update(a.name for a in node.names)
    assert "manip_planner.testing.violations" in imported  # the walk sees the package's own imports
    assert not [m for m in imported if m == "manip_planner.suite" or m.startswith("manip_planner.suite.")]


def test_padding_is_a_query_setting_the_plan_keeps(tmp_path):
    """``padding`` (m) in [defaults] or a query sets the plan's padding; out of [0, 0.2] it is a located error."""
    from manip_planner.testing import path_clearance

    path = tmp_path / "pad.toml"
    path.write_text(BASE.replace("budget = 1.0", "budget = 1.0\npadding = 0.002").replace(
        'goal = "low_left"', 'goal = "low_left"\npadding = 0.006\n\n[[queries]]\nname = "q1"\nstart = "home"\n'
        'goal = "mid_right"'))
    suite = load_suite(path)
    assert [q.expect.padding for q in suite.queries] == [0.006, 0.002]
    for q in suite.queries:
        out = run_query(suite, q)
        assert out.plan.space.padding == q.expect.padding
        assert out.status == "solved"
        # by exact distances, states 0.005 rad apart: the path keeps the query's padding (its ends are free of it)
        assert path_clearance(out.plan.space, out.plan.path, 0.05, 0.005).distance >= q.expect.padding
    for bad in ("-0.001", "0.5", '"wide"'):
        err = _error(tmp_path, BASE.replace("budget = 1.0", f"budget = 1.0\npadding = {bad}"))
        assert err.field == "defaults.padding" and err.line == 7, str(err)
