"""Housekeeping of the commands: ``bench`` writes to a fresh run folder by default (never into ``results/``),
``maze-study`` shows a progress bar like ``bench`` has."""

from __future__ import annotations

import json
import re

from manip_planner.bench.output import default_run_folder
from manip_planner.cli import main

BENCH = ["bench", "--problems", "maze", "--split", "dev", "--count", "1", "--planners", "rrt-connect", "--workers", "0",
         "--no-progress", "--no-report", "--time-limit", "0.5"]


def test_bench_writes_a_fresh_run_folder_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(BENCH) == 0
    assert main(BENCH) == 0
    err = capsys.readouterr().err
    runs = sorted((tmp_path / "bench_runs").iterdir())
    assert len(runs) == 2 and not (tmp_path / "results").exists()
    for folder in runs:
        assert re.fullmatch(r"\d{8}T\d{6}Z-[0-9a-f]{8}(-\d+)?", folder.name), folder.name
        assert len((folder / "runs.jsonl").read_text().splitlines()) == 1
        assert json.loads((folder / "meta.json").read_text())["state"] == "finished"
        assert f"writing to {folder.relative_to(tmp_path)}" in err
    # the same settings give the same hash; another setting another one
    a = default_run_folder({"planners": ["rrt-connect"]}, tmp_path, now=0.0)
    assert a == default_run_folder({"planners": ["rrt-connect"]}, tmp_path, now=0.0)
    assert a.name.startswith("19700101T000000Z-")
    assert a != default_run_folder({"planners": ["apf-rrt-connect"]}, tmp_path, now=0.0)
    a.mkdir()
    assert default_run_folder({"planners": ["rrt-connect"]}, tmp_path, now=0.0).name == a.name + "-2"


def test_maze_study_shows_a_progress_bar(capsys):
    assert main(["maze-study", "--runs", "2", "--cases", "1"]) == 0
    err = capsys.readouterr().err
    assert "maze-study" in err and "4/4" in err and "query/s" in err
    assert main(["maze-study", "--runs", "2", "--cases", "1", "--no-progress"]) == 0
    assert "4/4" not in capsys.readouterr().err
