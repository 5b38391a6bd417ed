"""The local batch engine: results independent of the worker count, failures recorded, resume after SIGKILL."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import batch_faults
from manip_planner.batch import TIMING_COLUMNS, load_results, plan_many, random_queries, write_queries
from manip_planner.batch.store import part_files

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def shelf_queries():
    """24 cheap shelf queries (ids shelf-1 ... shelf-24), 2 s budgets (they take ~0.1 s)."""
    return random_queries("shelf", 24, seed=11, time_limit=2.0)


def _rows(out: Path) -> list[dict]:
    table = load_results(out)
    return table.select([c for c in table.column_names if c not in TIMING_COLUMNS]).to_pylist()


def test_one_and_two_workers_give_the_same_rows(tmp_path):
    # the same 24 queries with 10 s budgets: a loaded machine must not turn one run's 0.1 s query into a timeout
    shelf_queries = random_queries("shelf", 24, seed=11, time_limit=10.0)
    one = plan_many(shelf_queries, out=tmp_path / "one", workers=1, progress=False)
    two = plan_many(shelf_queries, out=tmp_path / "two", workers=2, progress=False)
    assert (one.ran, two.ran, one.failed, two.failed) == (24, 24, 0, 0)
    a, b = _rows(tmp_path / "one"), _rows(tmp_path / "two")
    assert [r["id"] for r in a] == sorted(q.id for q in shelf_queries)
    assert a == b
    assert sum(r["solved"] for r in a) >= 20  # real plans, not empty rows
    solved = next(r for r in a if r["solved"])
    assert len(solved["path"]) == solved["waypoints"] >= 2 and solved["length_final"] > 0
    assert solved["code_version"].startswith("0.1.0") and '"step"' in solved["planner_settings"]


def test_a_killed_worker_records_one_failure_and_the_rest_completes(tmp_path, shelf_queries):
    s = plan_many(shelf_queries, out=tmp_path, workers=2, progress=False, execute=batch_faults.killing)
    rows = {r["id"]: r for r in _rows(tmp_path)}
    assert len(rows) == 24 and s.failed == 1
    assert rows["shelf-7"]["status"] == "worker_died" and "died" in rows["shelf-7"]["message"]
    assert all(r["status"] not in ("worker_died", "hung", "error") for i, r in rows.items() if i != "shelf-7")


def test_a_hung_query_is_killed_after_its_deadline(tmp_path, shelf_queries):
    qs = shelf_queries[:8]
    t0 = time.monotonic()
    # deadline 2 s x 1 + 5 s: room for a fresh worker's start-up on a loaded machine, none for a hang
    s = plan_many(qs, out=tmp_path, workers=2, progress=False, execute=batch_faults.hanging,
                  timeout_factor=1.0, timeout_grace=5.0)
    rows = {r["id"]: r for r in _rows(tmp_path)}
    assert time.monotonic() - t0 < 60
    assert len(rows) == 8 and s.failed == 1
    assert rows["shelf-5"]["status"] == "hung" and "deadline 7 s" in rows["shelf-5"]["message"]


def test_a_query_that_raises_is_an_error_row(tmp_path, shelf_queries):
    s = plan_many(shelf_queries[:6], out=tmp_path, workers=1, progress=False, execute=batch_faults.raising_world)
    rows = {r["id"]: r for r in _rows(tmp_path)}
    assert s.failed == 1 and rows["shelf-3"]["status"] == "error"
    assert "injected: the world cannot be built" in rows["shelf-3"]["message"]
    assert sum(r["solved"] for r in rows.values()) >= 4


def _digest(paths: list[Path]) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def test_resume_after_sigkill_of_the_driver_loses_and_repeats_nothing(tmp_path):
    qs = random_queries("shelf", 60, seed=12, time_limit=2.0)
    qfile = write_queries(tmp_path / "q.jsonl", qs)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "manip_planner.cli", "batch", str(qfile), "--out", str(out),
                             "--workers", "1", "--part-rows", "4", "--quiet"],
                            env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while len(part_files(out)) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)  # the driver only; its worker exits on its own
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()[-2000:]
    before = _digest(part_files(out))
    done_before = {r["id"] for r in _rows(out)}
    assert 8 <= len(done_before) < 60  # it was killed mid-batch

    s = plan_many(qfile, out=out, workers=2, progress=False)
    assert (s.skipped, s.ran) == (len(done_before), 60 - len(done_before))  # repeats nothing
    after = _digest(part_files(out))
    assert {k: after[k] for k in before} == before  # loses nothing that had been written
    ids = [r["id"] for r in _rows(out)]
    assert sorted(ids) == sorted(q.id for q in qs) and len(ids) == len(set(ids))  # no gaps, no duplicates
    again = plan_many(qfile, out=out, workers=1, progress=False)
    assert (again.skipped, again.ran) == (60, 0)


def test_cli_generates_and_resumes(tmp_path, capsys):
    from manip_planner.cli import main

    args = ["batch", "--generate", "random", "--scene", "empty", "--count", "6", "--out", str(tmp_path), "--quiet",
            "--workers", "1", "--trajectory"]
    assert main(args) == 0
    assert "6 queries, 0 already" in capsys.readouterr().out
    assert main(args) == 0
    assert "6 queries, 6 already" in capsys.readouterr().out
    rows = _rows(tmp_path)
    solved = [r for r in rows if r["solved"]]
    assert solved and all(len(r["trajectory_times"]) == len(r["trajectory_positions"]) >= 2 for r in solved)
    assert all(r["trajectory_positions"][-1] == pytest.approx(r["path"][-1], abs=1e-9) for r in solved)
    other = ["batch", "--generate", "random", "--scene", "empty", "--count", "7", "--out", str(tmp_path), "--quiet"]
    assert main(other) == 2
    assert "another query source" in capsys.readouterr().err


def test_progress_bar_shows_done_failed_and_rate_and_is_off_when_not_a_terminal(tmp_path, capsys):
    qs = random_queries("empty", 3, seed=5, time_limit=1.0)
    plan_many(qs, out=tmp_path / "a", workers=1, progress=True)
    err = capsys.readouterr().err
    assert "3/3" in err and "failed=0" in err and "solved=" in err and ("query/s" in err or "s/query" in err), err
    plan_many(qs, out=tmp_path / "b", workers=1)  # stderr is not a terminal under pytest
    assert capsys.readouterr().err == ""


def test_ctrl_c_writes_the_rows_received_and_a_second_run_completes(tmp_path):
    qs = random_queries("shelf", 12, seed=11, time_limit=2.0)  # one worker runs them in order
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        plan_many(qs, out=out, workers=1, progress=False, rows_per_part=1000, execute=batch_faults.interrupting)
    written = {r["id"] for r in _rows(out)}  # the rows received before Ctrl-C, in one part
    assert {f"shelf-{i}" for i in range(1, 6)} <= written <= {f"shelf-{i}" for i in range(1, 7)}
    assert len(part_files(out)) == 1
    s = plan_many(qs, out=out, workers=2, progress=False)
    assert (s.skipped, s.ran) == (len(written), 12 - len(written))
    ids = [r["id"] for r in _rows(out)]
    assert sorted(ids) == sorted(q.id for q in qs) and len(ids) == len(set(ids))
