"""The benchmark on the engine layer: local processes and a local Ray (2 CPUs) give the same records
(timings aside), and a task whose worker dies or hangs is recorded while the run completes, on both engines."""

from __future__ import annotations

import functools
import os
import time

import pytest
import ray  # the test extra installs it: these tests run in CI, they are never skipped

from manip_planner.bench import runner
from manip_planner.bench.problems import EVERY_SPLIT, Problem, select_problems

PLANNERS = "apf-rrt-connect,rrt-connect(step=2)"


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _without_timings(records: list[dict]) -> list[dict]:
    """Records without what depends on the clock or the process: ``time_*`` fields, the worker's pid, the
    wall-clock start, and the OMPL set-up time inside the settings."""
    out = []
    for r in records:
        out.append({k: v for k, v in r.items() if not k.startswith("time_") and k not in ("worker", "started_at")})
    return out


def test_local_and_ray_engines_give_the_same_records(tmp_path):
    probs = select_problems("maze-random", "dev", count=3) + select_problems("maze", "dev", count=1)
    loc = runner.run_benchmark(probs, PLANNERS, seeds=2, time_limit=1.0, workers=2, engine="local", progress=False,
                               out=tmp_path / "local")
    ray_run = runner.run_benchmark(probs, PLANNERS, seeds=2, time_limit=1.0, workers=2, engine="ray", progress=False,
                                   out=tmp_path / "ray")
    assert loc.meta["engine"] == "local" and ray_run.meta["engine"] == "ray" and ray_run.meta["workers"] == 2
    a, b = _without_timings(loc.records), _without_timings(ray_run.records)
    assert len(a) == len(probs) * 2 * 2
    assert a == b
    assert sum(r["solved"] for r in a) >= len(a) - 2  # real plans, not failure records
    assert {r["worker"] for r in loc.records}.isdisjoint({os.getpid()})  # they ran in worker processes
    assert ray.is_initialized()  # the benchmark leaves a Ray it did not start running


@pytest.mark.parametrize("engine", ["local", "ray"])
def test_a_dying_or_hanging_task_is_recorded_and_the_run_completes(tmp_path, engine):
    dies = Problem("test/dies/1", "dies", "maze", EVERY_SPLIT, functools.partial(os._exit, 3), "dies", (1.0, 1.0),
                   (2.0, 2.0), 1)
    hangs = Problem("test/hangs/1", "hangs", "maze", EVERY_SPLIT, functools.partial(time.sleep, 600), "hangs",
                    (1.0, 1.0), (2.0, 2.0), 1)
    fine = select_problems("maze-random", "dev", count=2)
    t0 = time.monotonic()
    # a task's deadline is 0.5 s x 2 + 45 s: a fresh worker's start-up (imports, numba's cache, a Ray worker) on a
    # loaded machine fits in it many times over (at 3 s a fine maze query was killed beside other work), and the
    # hang (600 s) is still far past it
    res = runner.run_benchmark([dies, hangs, *fine], "apf-rrt-connect,rrt-connect", seeds=1, time_limit=0.5,
                               workers=2, engine=engine, out=tmp_path, progress=False, timeout_factor=2.0,
                               timeout_grace=45.0)
    assert time.monotonic() - t0 < 400
    st = {(r["problem"], r["planner"]): r for r in res.records}
    assert len(st) == 8 and res.meta["state"] == "finished"
    for p in ("apf-rrt-connect", "rrt-connect"):
        assert st[("test/dies/1", p)]["status"] == "crash" and "died" in st[("test/dies/1", p)]["message"]
        assert st[("test/hangs/1", p)]["status"] == "overrun" and st[("test/hangs/1", p)]["message"]
        for f in fine:
            assert st[(f.name, p)]["solved"], (f.name, p, st[(f.name, p)]["message"])
    assert len((tmp_path / "runs.jsonl").read_text().splitlines()) == 8


def test_engine_settings_are_checked_before_anything_runs(tmp_path):
    from manip_planner.batch import RayUnavailableError
    from manip_planner.errors import InvalidParameterError, UnknownNameError

    probs = select_problems("maze", "dev", count=1)
    with pytest.raises(UnknownNameError, match="local, ray"):
        runner.run_benchmark(probs, "rrt-connect", engine="dask", out=tmp_path / "a", progress=False)
    with pytest.raises(InvalidParameterError, match="address"):
        runner.run_benchmark(probs, "rrt-connect", engine="local", address="127.0.0.1:1", out=tmp_path / "b",
                             progress=False)
    with pytest.raises(RayUnavailableError, match="cannot reach"):
        runner.run_benchmark(probs, "rrt-connect", engine="ray", address="127.0.0.1:1", out=tmp_path / "c",
                             progress=False)
    assert not any((tmp_path / n).exists() for n in "abc")
