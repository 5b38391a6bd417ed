"""The Ray batch engine on a local Ray with 2 CPUs (one Ray for the module): same rows as the local engine,
failures recorded, the Ray it found left running."""

from __future__ import annotations

import os
import time

import batch_faults
import pytest
import ray  # the test extra installs it: these tests run in CI, they are never skipped

from manip_planner.batch import TIMING_COLUMNS, load_results, plan_many, random_queries


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.cloudpickle.register_pickle_by_value(batch_faults)  # Ray workers need not import the tests folder
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _rows(out) -> list[dict]:
    table = load_results(out)
    return table.select([c for c in table.column_names if c not in TIMING_COLUMNS]).to_pylist()


def test_ray_and_local_give_identical_rows_for_50_queries(tmp_path):
    qs = random_queries("shelf", 50, seed=21, time_limit=2.0)
    r = plan_many(qs, out=tmp_path / "ray", engine="ray", workers=2, progress=False)
    loc = plan_many(qs, out=tmp_path / "local", engine="local", workers=2, progress=False)
    assert (r.ran, loc.ran, r.failed, loc.failed) == (50, 50, 0, 0)
    a, b = _rows(tmp_path / "ray"), _rows(tmp_path / "local")
    assert len(a) == 50 and a == b
    assert sum(row["solved"] for row in a) >= 45 and sum(row["iterations"] > 0 for row in a) >= 10
    assert ray.is_initialized()  # plan_many leaves a Ray it did not start running


def test_a_killed_ray_worker_records_one_failure_and_the_rest_completes(tmp_path):
    qs = random_queries("shelf", 12, seed=11, time_limit=2.0)  # the ids the fault module knows
    s = plan_many(qs, out=tmp_path, engine="ray", workers=2, progress=False, execute=batch_faults.killing)
    rows = {row["id"]: row for row in _rows(tmp_path)}
    assert len(rows) == 12 and s.failed == 1
    assert rows["shelf-7"]["status"] == "worker_died"
    assert all(row["status"] not in ("worker_died", "hung", "error") for i, row in rows.items() if i != "shelf-7")


def test_a_hung_ray_task_is_cancelled_after_its_deadline(tmp_path):
    qs = random_queries("shelf", 6, seed=11, time_limit=1.0)
    t0 = time.monotonic()
    # deadline 1 s x 1 + 5 s: room for a fresh worker's start-up on a loaded machine, none for a hang
    s = plan_many(qs, out=tmp_path, engine="ray", workers=2, progress=False, execute=batch_faults.hanging,
                  timeout_factor=1.0, timeout_grace=5.0)
    rows = {row["id"]: row for row in _rows(tmp_path)}
    assert time.monotonic() - t0 < 40
    assert len(rows) == 6 and s.failed == 1 and rows["shelf-5"]["status"] == "hung"
    assert sum(row["solved"] for row in rows.values()) >= 4


def test_a_worker_start_slower_than_the_deadline_does_not_count_against_its_tasks(tmp_path):
    # every worker takes 8 s to start; a task's deadline is 1 s x 1 + 5 s, which the queries keep
    qs = random_queries("shelf", 4, seed=11, time_limit=1.0)
    s = plan_many(qs, out=tmp_path, engine="ray", workers=2, progress=False, execute=batch_faults.SlowToStart(8.0),
                  timeout_factor=1.0, timeout_grace=5.0)
    rows = _rows(tmp_path)
    assert len(rows) == 4 and s.failed == 0, [(r["id"], r["status"], r["message"]) for r in rows]


def test_ray_workers_run_at_the_drivers_priority():
    # Ray starts its workers at niceness 15: beside CPU-bound work they get a few % of a CPU and miss deadlines
    from manip_planner.batch.engines import make_engine

    eng = make_engine("ray", workers=2, execute=batch_faults.report_niceness)
    out: list[dict] = []
    try:
        eng.run([batch_faults.PlainTask() for _ in range(4)], out.append)
    finally:
        eng.close()
    assert [r.get("niceness") for r in out] == [os.nice(0)] * 4, out


def test_ray_resumes_a_local_dataset(tmp_path):
    qs = random_queries("empty", 10, seed=2, time_limit=1.0)
    first = plan_many(qs, out=tmp_path / "out", engine="local", workers=1, progress=False)
    again = plan_many(qs, out=tmp_path / "out", engine="ray", progress=False)
    assert (first.ran, again.skipped, again.ran) == (10, 10, 0)


def test_more_workers_than_ray_cpus_is_refused_before_any_work(tmp_path):
    from manip_planner.errors import InvalidParameterError

    qs = random_queries("empty", 2, seed=2, time_limit=1.0)
    with pytest.raises(InvalidParameterError, match="more than the Ray cluster's 2 CPUs"):
        plan_many(qs, out=tmp_path / "out", engine="ray", workers=3, progress=False)
    assert not (tmp_path / "out").exists() and ray.is_initialized()
