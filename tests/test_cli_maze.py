"""``manip-planner maze-study``: output shape, exit codes, and bad input."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from manip_planner.bench.maze_study import CASES
from manip_planner.cli import main
from manip_planner.commands import EXIT_BAD_INPUT, EXIT_OK

KEYS = {"case", "planner", "runs", "success_rate", "mean_time_s", "median_time_s", "mean_length"}
PLANNER_NAMES = {"rrt-connect", "apf-rrt-connect"}


def check_doc(doc: dict, runs: int, cases: list[int]) -> None:
    assert set(doc) == {"cases", "partial", "queries_planned", "queries_done"}
    assert doc["partial"] is False and doc["queries_done"] == doc["queries_planned"] == 2 * runs * len(cases)
    entries = doc["cases"]
    assert len(entries) == 2 * len(cases)
    seen = set()
    for e in entries:
        assert KEYS <= set(e), f"missing keys: {KEYS - set(e)}"
        assert e["case"] in cases and e["planner"] in PLANNER_NAMES
        seen.add((e["case"], e["planner"]))
        assert e["runs"] == runs
        assert 0.0 <= e["success_rate"] <= 1.0
        assert e["mean_time_s"] > 0 and e["median_time_s"] > 0
        assert e["mean_time_s"] < 60 and e["median_time_s"] < 60
        if e["success_rate"] > 0:
            assert math.isfinite(e["mean_length"]) and e["mean_length"] > 0
            case = next(c for c in CASES if c.number == e["case"])
            assert e["mean_length"] >= math.dist(case.start, case.goal) - 1e-9  # no path beats the straight line
    assert seen == {(c, p) for c in cases for p in PLANNER_NAMES}
    assert [e["case"] for e in entries] == sorted(e["case"] for e in entries)


def test_maze_study_json(tmp_path, capsys):
    out = tmp_path / "out.json"
    code = main(["maze-study", "--runs", "2", "--json", str(out)])
    assert code == EXIT_OK
    check_doc(json.loads(out.read_text()), runs=2, cases=[1, 2, 3, 4])
    printed = capsys.readouterr().out
    assert "| case | planner |" in printed and str(out) in printed


def test_maze_study_subset_and_seed_are_reproducible_in_lengths(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for p in (a, b):
        assert main(["maze-study", "--runs", "2", "--cases", "3", "--seed", "5", "--json", str(p)]) == EXIT_OK
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    check_doc(da, runs=2, cases=[3])
    for ea, eb in zip(da["cases"], db["cases"], strict=True):
        assert ea["success_rate"] == eb["success_rate"]
        if ea["success_rate"] == 1.0:  # same seeds, all solved: the same paths
            assert ea["mean_length"] == eb["mean_length"]


def test_maze_study_subprocess(tmp_path):
    out = tmp_path / "out.json"
    proc = subprocess.run(
        [sys.executable, "-m", "manip_planner.cli", "maze-study", "--runs", "2", "--json", str(out)],
        capture_output=True, text=True, timeout=180,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    check_doc(json.loads(out.read_text()), runs=2, cases=[1, 2, 3, 4])


def _run(args, capsys):
    code = main(["maze-study", "--runs", "1", *args])
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    "args,words",
    [
        (["--cases", "9"], ["9", "1, 2, 3, 4"]),
        (["--cases", "1,5"], ["5"]),
        (["--cases", "a,b"], ["--cases"]),
        (["--cases", ","], ["--cases"]),  # no case at all is not a study
        (["--runs", "0"], ["runs"]),
        (["--runs", "-3"], ["runs"]),
        (["--time-limit", "0"], ["--time-limit"]),
        (["--time-limit", "nan"], ["--time-limit"]),
    ],
    ids=["unknown-case", "one-unknown-case", "not-integers", "no-case", "zero-runs", "negative-runs", "zero-time",
         "nan-time"],
)
def test_bad_values_exit_2_with_a_message(args, words, capsys):
    code, err = _run(args, capsys)
    assert code == EXIT_BAD_INPUT, err
    assert err.startswith("manip-planner maze-study: error:"), err
    for w in words:
        assert w in err, err
    assert "Traceback" not in err


def _unwritable_folder(tmp_path: Path) -> Path:
    """A folder that exists but cannot be written to (root ignores permissions, so use /proc then)."""
    if os.geteuid() == 0:
        return Path("/proc")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    return d


@pytest.mark.parametrize("where", ["missing-folder", "parent-is-a-file", "unwritable-folder", "target-is-a-folder"])
def test_bad_json_destination_exits_2_with_a_message(where, tmp_path, capsys):
    if where == "missing-folder":
        target = tmp_path / "no" / "such" / "out.json"
    elif where == "parent-is-a-file":
        f = tmp_path / "file"
        f.write_text("x")
        target = f / "out.json"
    elif where == "unwritable-folder":
        target = _unwritable_folder(tmp_path) / "out.json"
    else:
        target = tmp_path / "adir"
        target.mkdir()
    try:
        code, err = _run(["--cases", "1", "--json", str(target)], capsys)
    except OSError as exc:  # an uncaught OSError is a crash, not a clear error
        pytest.fail(f"crashed with {type(exc).__name__}: {exc}")
    assert code == EXIT_BAD_INPUT, err
    assert "--json" in err or str(target) in err, err


def test_argparse_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["maze-study", "--runs", "many"])
    assert info.value.code == 2
    assert "--runs" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["no-such-command"])
    assert info.value.code == 2
