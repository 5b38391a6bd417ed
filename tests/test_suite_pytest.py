"""Suite files collected by pytest (the ``manip_planner_pytest`` plugin): one item per query, -k, -x and
--junitxml, which .toml files are collected and which are not, bad input as a collection error, and the
pytest11 entry point. Each test runs pytest in a fresh process on files it writes, with ``-p`` (so it does
not depend on the installed entry point) and its own ini file (so this repository's settings stay out)."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from test_suite import BASE, write_box_suite

import manip_planner_pytest

REPO = Path(__file__).resolve().parents[1]


def run_pytest(cwd: Path, *args: str, plugin: bool = True, extra_path: Path | None = None,
               autoload: bool = False) -> subprocess.CompletedProcess:
    """pytest in a fresh process in ``cwd``, with ``cwd/pytest.ini`` as its ini file (written if missing)."""
    ini = cwd / "pytest.ini"
    if not ini.exists():
        ini.write_text("[pytest]\n")
    path = [str(REPO)] + ([str(extra_path)] if extra_path else [])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    env.pop("PYTEST_ADDOPTS", None)
    if autoload:
        env.pop("PYTEST_DISABLE_PLUGIN_AUTOLOAD", None)
    else:
        env["PYTEST_DISABLE_PLUGIN_AUTOLOAD"] = "1"  # only what -p names, whatever else is installed
    cmd = [sys.executable, "-m", "pytest", "-c", str(ini), "--rootdir", str(cwd), "-p", "no:cacheprovider"]
    if plugin:
        cmd += ["-p", "manip_planner_pytest"]
    return subprocess.run(cmd + list(args), cwd=cwd, capture_output=True, text=True, env=env, timeout=300)


def _impossible_suite(folder: Path) -> Path:
    """The box cell of test_suite with its impossible query twice (each fails at once: the goal collides)."""
    suite = write_box_suite(folder)
    text = suite.read_text().replace('name = "home_to_side"\nstart = "home"\ngoal = "side"\n',
                                     'name = "into_the_box_first"\nstart = "home"\ngoal = "in_box"\n')
    path = folder / "impossible.toml"
    path.write_text(text)
    return path


# ---------------------------------------------------------------------------------------------- running
def test_each_query_is_an_item_with_junit(tmp_path):
    suite = write_box_suite(tmp_path)
    proc = run_pytest(tmp_path, str(suite), "-v", "--junitxml", str(tmp_path / "j.xml"))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out  # a test failed
    assert "box_suite.toml::home_to_side PASSED" in out and "box_suite.toml::into_the_box FAILED" in out
    assert "box_cell / into_the_box: invalid_goal: goal is in collision" in out and "bin_box" in out
    assert "1 failed, 1 passed" in out
    cases = ET.parse(tmp_path / "j.xml").getroot().find("testsuite").findall("testcase")
    assert [c.get("name") for c in cases] == ["home_to_side", "into_the_box"]
    assert cases[0].find("failure") is None
    assert "goal is in collision" in cases[1].find("failure").get("message")
    props = {p.get("name"): p.get("value") for p in cases[0].iter("property")}
    assert props["status"] == "solved" and float(props["length_rad"]) > 0 and "planning_time" in props
    assert {p.get("name"): p.get("value") for p in cases[1].iter("property")}["status"] == "invalid_goal"


def test_k_selects_queries_and_x_stops_at_the_first_failure(tmp_path):
    suite = _impossible_suite(tmp_path)
    proc = run_pytest(tmp_path, str(suite), "-q", "-k", "first")
    assert proc.returncode == 1 and "1 failed, 1 deselected" in proc.stdout, proc.stdout + proc.stderr
    proc = run_pytest(tmp_path, str(suite), "-q", "-x")
    assert proc.returncode == 1 and "1 failed in" in proc.stdout, proc.stdout + proc.stderr
    assert "into_the_box_first" in proc.stdout and "::into_the_box " not in proc.stdout.replace("\n", " ")
    proc = run_pytest(tmp_path, f"{suite}::into_the_box", "-q", "--collect-only")
    assert proc.returncode == 0 and "impossible.toml::into_the_box\n" in proc.stdout, proc.stdout + proc.stderr
    assert "into_the_box_first" not in proc.stdout


def test_a_malformed_suite_is_a_collection_error_with_file_line_and_field(tmp_path):
    path = tmp_path / "bad_suite.toml"
    path.write_text(BASE.replace('goal = "low_left"', 'goal = "slot_9"'))
    proc = run_pytest(tmp_path, str(path), "-q")
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out  # interrupted: errors during collection
    assert f"{path}:11: field 'queries[0].goal': unknown configuration 'slot_9'" in out
    assert "Traceback" not in out


# ------------------------------------------------------------------------------------ what is collected
def _project(tmp_path: Path) -> Path:
    """A project whose tests/ folder holds a plain test, a suite file, and a scene file (not a suite)."""
    tests = tmp_path / "tests"
    tests.mkdir()
    (tests / "test_plain.py").write_text("def test_plain():\n    assert True\n")
    write_box_suite(tests)  # tests/box_suite.toml and its scene tests/cell.toml
    (tmp_path / "pytest.ini").write_text("[pytest]\ntestpaths = tests\n")
    return tests


def test_suites_in_walked_folders_are_not_collected_unless_configured(tmp_path):
    tests = _project(tmp_path)
    proc = run_pytest(tmp_path, "--collect-only", "-q")  # testpaths walks tests/: only the Python test
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "tests/test_plain.py::test_plain" in proc.stdout and ".toml" not in proc.stdout
    proc = run_pytest(tmp_path, "--collect-only", "-q", "-o", f"{manip_planner_pytest.SUITES_INI}=tests")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "tests/box_suite.toml::home_to_side" in proc.stdout and "tests/box_suite.toml::into_the_box" in proc.stdout
    assert "cell.toml" not in proc.stdout  # a scene file under the configured folder is not a suite
    proc = run_pytest(tmp_path, str(tests / "box_suite.toml"), "--collect-only", "-q")  # named on the command line
    assert proc.returncode == 0 and "tests/box_suite.toml::into_the_box" in proc.stdout, proc.stdout + proc.stderr
    proc = run_pytest(tmp_path, str(tests / "cell.toml"), "--collect-only", "-q")  # named, but not a suite
    assert proc.returncode != 0 and "::" not in proc.stdout


def test_this_repository_does_not_collect_its_suites():
    """With this repository's own pytest configuration, walking scenes/ (which holds the example suites)
    collects nothing: they are run by tests/test_suite.py, not a second time by the plugin."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"}
    proc = subprocess.run([sys.executable, "-m", "pytest", "-p", "manip_planner_pytest", "-p", "no:cacheprovider",
                           "--collect-only", "-q", "scenes"], cwd=REPO, capture_output=True, text=True, env=env,
                          timeout=300)
    assert proc.returncode == 5, proc.stdout + proc.stderr  # no tests collected
    assert ".toml::" not in proc.stdout
    assert (
        manip_planner_pytest.SUITES_INI
        not in tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    )


def test_the_plugin_module_does_not_import_manip_planner():
    code = ("import sys, manip_planner_pytest; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'manip_planner'))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode == 0 and proc.stdout.strip() == "[]", proc.stdout + proc.stderr


# -------------------------------------------------------------------------------------------- entry point
def test_entry_point_metadata_registers_the_plugin(tmp_path):
    """The pytest11 entry point of pyproject.toml names the plugin module under its own name; installed as
    such (a dist-info written here), pytest loads it without -p, and with -p too without registering it twice."""
    eps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["entry-points"]["pytest11"]
    assert eps == {"manip_planner_pytest": "manip_planner_pytest"}
    site = tmp_path / "site"
    info = site / "manip_planner_suite_probe-0.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: manip_planner_suite_probe\nVersion: 0.0\n")
    (info / "entry_points.txt").write_text("[pytest11]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()))
    work = tmp_path / "work"
    work.mkdir()
    suite = write_box_suite(work)
    for plugin in (False, True):
        proc = run_pytest(work, str(suite), "--collect-only", "-q", plugin=plugin, extra_path=site, autoload=True)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "box_suite.toml::home_to_side" in proc.stdout and "box_suite.toml::into_the_box" in proc.stdout


@pytest.mark.parametrize("text, expected", [
    ("[[queries]]\nstart = 'home'\n", True),
    ("  [[ queries ]]\n", True),
    ("queries = [{start = 'a', goal = 'b'}]\n", True),
    ("kind = 'arm'\n[[obstacles]]\n", False),
    ("# [[queries]] in a comment\nname = 'x'\n", False),
])
def test_what_looks_like_a_suite(tmp_path, text, expected):
    path = tmp_path / "f.toml"
    path.write_text(text)
    assert manip_planner_pytest.is_suite_file(path) is expected
