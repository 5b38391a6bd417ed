"""The benchmark: a small run end to end (metrics present and sane), failure handling, reports, bad input."""

from __future__ import annotations

import functools
import json
import math
import os
import sqlite3
import time
from pathlib import Path

import numpy as np
import pytest

from manip_planner.bench import groups, markdown, metrics, records, report, runner, stats
from manip_planner.bench.metrics import REQUIRED_KEYS, evaluate, independent_check
from manip_planner.bench.ompl_adapter import Outcome, ompl_available
from manip_planner.bench.problems import EVERY_SPLIT, Problem, maze_world, problem_seed, select_problems
from manip_planner.cli import main
from manip_planner.errors import InvalidParameterError, UnknownNameError
from manip_planner.query.result import CheckCounts

needs_ompl = pytest.mark.skipif(not ompl_available(), reason="OMPL (the bench extra) is not installed")

OURS = ["apf-rrt-connect", "rrt-connect"]
ALL_PLANNERS = OURS + ["ompl-rrtconnect", "ompl-rrtconnect-simplified", "ompl-rrtconnect+ours"]


def _arm_ready() -> bool:
    try:
        import manip_planner.spaces.arm  # noqa: F401
    except ImportError:
        return False
    from manip_planner.bench.problems import default_mbm_dir

    return (default_mbm_dir() / "box.json").is_file()


def small_problems() -> list[Problem]:
    probs = select_problems("maze", "dev", count=2) + select_problems("maze-random", "dev", count=2)
    if _arm_ready():
        probs += select_problems("mbm/table_pick", "dev", count=1)
    return probs


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A few problems x 1 seed x every planner, over 2 worker processes, with its report."""
    out = tmp_path_factory.mktemp("bench")
    planners = ALL_PLANNERS if ompl_available() else OURS
    probs = small_problems()
    res = runner.run_benchmark(probs, ",".join(planners), seeds=1, time_limit=1.0, workers=2, out=out,
                               progress=False, command="pytest")
    written = report.write_report(out, res.records, res.meta)
    return res, probs, planners, out, written


def test_every_run_is_recorded_with_every_metric(small_run):
    res, probs, planners, out, _ = small_run
    lines = (out / "runs.jsonl").read_text().splitlines()
    assert len(lines) == len(res.records) == len(probs) * len(planners)
    recs = [json.loads(line) for line in lines]
    assert {(r["problem"], r["planner"]) for r in recs} == {(p.name, s) for p in probs for s in planners}
    for r in recs:
        missing = [k for k in REQUIRED_KEYS if k not in r]
        assert not missing, f"{r['planner']} on {r['problem']}: missing {missing}"
    meta = json.loads((out / "meta.json").read_text())
    assert meta["runs"] == len(recs) and meta["machine"]["cores"] and meta["time_limit_s"] == 1.0


def test_metrics_are_sane(small_run):
    res, probs, planners, _, _ = small_run
    by_name = {p.name: p for p in probs}
    for r in res.records:
        where = f"{r['planner']} on {r['problem']}"
        p = by_name[r["problem"]]
        assert r["run_seed"] == problem_seed(p, r["seed"]), where
        assert r["problem_valid"] is True, where
        assert r["status"] in ("solved", "timeout"), where
        assert r["time_total_s"] > 0 and r["time_plan_s"] > 0, where
        assert r["state_checks"] > 0, where
        if not r["solved"]:
            assert r["length_final"] is None and r["valid_independent"] is None, where
            continue
        assert r["time_total_s"] <= 1.0 * (1 + metrics.OVERRUN_TOLERANCE) + metrics.OVERRUN_SLACK_S, where
        straight = math.dist(p.start, p.goal)
        assert r["length_final"] >= straight - 1e-9, where
        assert r["length_raw"] >= r["length_final"] - 1e-6, where  # post-processing never lengthens
        assert r["ee_length_final"] is not None and r["ee_length_final"] >= 0, where
        assert r["smoothness_final"] >= 0 and r["smoothness_raw"] >= 0, where
        assert r["clearance_min_final"] is not None and r["clearance_min_final"] >= 0, where
        assert r["waypoints_final"] >= 2 and r["tree_nodes"] >= 2, where
        assert isinstance(r["valid_independent"], bool), where
        assert r["independent_resolution"] < r["resolution"], where
        stages = {"time_shorten_s", "time_smooth_s"} if r["planner"] in OURS + ["ompl-rrtconnect+ours"] else set()
        if r["planner"] == "ompl-rrtconnect-simplified":
            stages = {"time_simplify_s"}
            assert isinstance(r["simplify_ok"], bool), where
        if r["length_raw"] and r["waypoints_final"] > 2:
            for k in stages:
                assert r[k] is not None and r[k] >= 0, f"{where}: {k}"
    # every solved arm path gets the trajectory stage plan() runs: timed, proven, and its bound is true
    for r in res.records:
        if r["solved"] and r.get("trajectory_clearance_bound_m") is not None:
            where = f"{r['planner']} on {r['problem']}"
            assert r["time_param_s"] > 0 and r["trajectory_check_s"] > 0 and r["trajectory_s_per_rad"] > 0, where
            assert r["trajectory_corners_blended"] <= r["trajectory_corners"], where
            assert r["trajectory_proven"] is True or r["planner"] not in OURS, where
            if r["trajectory_proven"]:
                assert r["trajectory_clearance_1khz"] >= r["trajectory_clearance_bound_m"] - 2e-6, where
    # our planners' final paths pass the independent check on these problems
    for r in res.records:
        if r["planner"] in OURS and r["solved"]:
            assert r["valid_independent"], f"{r['planner']} on {r['problem']}: {r['invalid_reason']}"


@needs_ompl
def test_ompl_variants_share_one_plan(small_run):
    res, *_ = small_run
    by = {}
    for r in res.records:
        by.setdefault((r["problem"], r["seed"]), {})[r["planner"]] = r
    for runs in by.values():
        raw, simp, ours = runs["ompl-rrtconnect"], runs["ompl-rrtconnect-simplified"], runs["ompl-rrtconnect+ours"]
        assert raw["time_plan_s"] == simp["time_plan_s"] == ours["time_plan_s"]
        assert raw["length_raw"] == simp["length_raw"] == ours["length_raw"]
        if raw["solved"]:
            assert raw["time_shorten_s"] is None and raw["time_simplify_s"] is None
            assert raw["length_final"] == raw["length_raw"]


def test_tables_and_plots_are_produced(small_run):
    res, probs, planners, out, written = small_run
    md = (out / "report.md").read_text()
    assert "## Targets" in md and "## Overall" in md
    for scene in {p.scene for p in probs}:
        assert f"## {scene}" in md
    for planner in planners:
        assert f"| {planner} |" in md
    assert "time apf-rrt-connect / rrt-connect" in md
    for name in ("time_boxplot", "length_boxplot", "success_vs_budget"):
        png = written[name]
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5_000
        assert f"plots/{name}.png" in md
    summary = json.loads((out / "summary.json").read_text())
    assert summary["targets"] and summary["summary"]
    con = sqlite3.connect(written["database"])
    (n,) = con.execute("SELECT COUNT(*) FROM runs").fetchone()
    (k,) = con.execute("SELECT COUNT(*) FROM plannerConfigs").fetchone()
    con.close()
    assert n == len(res.records) and k == len(planners)


# ----------------------------------------------------------------------------- invalid paths
def _maze_problem(start, goal) -> Problem:
    return Problem("test/maze/1", "maze-test", "maze", EVERY_SPLIT, functools.partial(maze_world, "maze_2d"),
                   "maze:maze_2d", tuple(start), tuple(goal), 1)


def test_independent_check_flags_a_path_through_an_obstacle(maze):
    start, goal = np.array([2.0, 2.0]), np.array([48.0, 24.0])
    through = np.stack([start, goal])  # crosses the walls
    ok, reason, n, res = independent_check(maze, through, start, goal)
    assert ok is False and "collision" in reason and n > 0 and res < maze.resolution
    # a path that does not end at the goal is invalid too
    ok, reason, _, _ = independent_check(maze, np.stack([start, start + 0.5]), start, goal)
    assert ok is False and "goal" in reason


def test_an_injected_invalid_path_is_flagged_in_the_benchmark(tmp_path, monkeypatch):
    """A planner that claims a path through the walls: its run is recorded as claimed but not a success."""
    real = groups.run_group

    def fake(group, problem, space, start, goal, seed, time_limit):
        if group[0].kind == "rrt-connect":
            path = np.stack([start, goal])
            return [Outcome(group[0].label, "solved", paths={"raw": path}, path=path, stage_times={"plan": 1e-3},
                            stage_counts={"plan": CheckCounts(1, 1, 0)}, tree_sizes=(1, 1))]
        return real(group, problem, space, start, goal, seed, time_limit)

    monkeypatch.setattr(groups, "run_group", fake)
    probs = [_maze_problem((2.0, 2.0), (48.0, 24.0))]
    res = runner.run_benchmark(probs, "apf-rrt-connect,rrt-connect", seeds=2, time_limit=1.0, workers=0,
                               out=tmp_path, progress=False)
    bad = [r for r in res.records if r["planner"] == "rrt-connect"]
    assert len(bad) == 2 and all(r["solved"] and r["valid_independent"] is False for r in bad)
    assert all("collision" in r["invalid_reason"] for r in bad)
    good = [r for r in res.records if r["planner"] == "apf-rrt-connect"]
    assert all(r["valid_independent"] for r in good)
    s = stats.summarize(res.records)[(records.ALL, "rrt-connect")]
    assert s["claimed"] == 1.0 and s["success"] == 0.0 and s["invalid_paths"] == 2
    md = markdown.markdown(res.records, res.meta)
    assert "| rrt-connect | 2 | 0.0% | 0.0% | 100.0% | 2 |" in md


def test_evaluate_marks_an_overrun_as_a_failure(maze):
    start, goal = np.array([2.0, 2.0]), np.array([2.0, 6.0])
    path = np.stack([start, goal])
    o = Outcome("x", "solved", paths={"raw": path}, path=path, stage_times={"plan": 3.0})
    rec = evaluate(o, maze, start, goal, 1.0, {"planner": "x"}, True)
    assert rec["solved"] is False and rec["status"] == "overrun" and rec["valid_independent"] is True


# ----------------------------------------------------------------------------- failures
def test_a_crashing_planner_is_recorded_and_the_benchmark_goes_on(tmp_path, monkeypatch):
    real = groups.run_group

    def flaky(group, problem, space, start, goal, seed, time_limit):
        if group[0].kind == "rrt-connect" and problem.id == 1:
            raise RuntimeError("boom")
        return real(group, problem, space, start, goal, seed, time_limit)

    monkeypatch.setattr(groups, "run_group", flaky)
    probs = [_maze_problem((2.0, 2.0), (48.0, 24.0)),
             Problem("test/maze/2", "maze-test", "maze", EVERY_SPLIT, functools.partial(maze_world, "maze_2d"),
                     "maze:maze_2d", (24.0, 5.0), (4.0, 24.0), 2)]
    res = runner.run_benchmark(probs, "apf-rrt-connect,rrt-connect", seeds=1, time_limit=1.0, workers=0,
                               out=tmp_path, progress=False)
    st = {(r["problem"], r["planner"]): r for r in res.records}
    assert st[("test/maze/1", "rrt-connect")]["status"] == "crash"
    assert "boom" in st[("test/maze/1", "rrt-connect")]["message"]
    assert st[("test/maze/2", "rrt-connect")]["solved"]
    assert st[("test/maze/1", "apf-rrt-connect")]["solved"]


def test_a_dying_or_hanging_worker_is_replaced(tmp_path):
    """A world whose construction kills the worker, and one that hangs: both recorded; the rest still runs."""
    dies = Problem("test/dies/1", "dies", "maze", EVERY_SPLIT, functools.partial(os._exit, 3), "dies", (1.0, 1.0),
                   (2.0, 2.0), 1)
    hangs = Problem("test/hangs/1", "hangs", "maze", EVERY_SPLIT, functools.partial(time.sleep, 600), "hangs",
                    (1.0, 1.0), (2.0, 2.0), 1)
    fine = _maze_problem((24.0, 5.0), (4.0, 24.0))
    t0 = time.monotonic()
    # 45 s of grace: room for a fresh worker's start-up on a loaded machine (at 3 s it failed beside other work);
    # the hang (600 s) is still far past the deadline
    res = runner.run_benchmark([dies, hangs, fine], "apf-rrt-connect,rrt-connect", seeds=1, time_limit=0.5,
                               workers=2, out=tmp_path, progress=False, timeout_grace=45.0)
    assert time.monotonic() - t0 < 400
    st = {(r["problem"], r["planner"]): r for r in res.records}
    assert len(st) == 6
    assert {st[("test/dies/1", p)]["status"] for p in ("apf-rrt-connect", "rrt-connect")} == {"crash"}
    assert {st[("test/hangs/1", p)]["status"] for p in ("apf-rrt-connect", "rrt-connect")} == {"overrun"}
    assert st[("test/maze/1", "apf-rrt-connect")]["solved"] and st[("test/maze/1", "rrt-connect")]["solved"]
    assert len((tmp_path / "runs.jsonl").read_text().splitlines()) == 6


# ----------------------------------------------------------------------------- determinism
def test_runs_are_deterministic_across_workers_and_order(tmp_path):
    probs = select_problems("maze-random", "dev", count=3)
    a = runner.run_benchmark(probs, "apf-rrt-connect,rrt-connect", seeds=2, time_limit=1.0, workers=0,
                             progress=False)
    b = runner.run_benchmark(probs[::-1], "rrt-connect,apf-rrt-connect", seeds=2, time_limit=1.0, workers=2,
                             progress=False)
    key = lambda r: (r["problem"], r["seed"], r["planner"])  # noqa: E731
    fa = {key(r): (r["run_seed"], r["length_final"], r["state_checks"], r["tree_nodes"]) for r in a.records}
    fb = {key(r): (r["run_seed"], r["length_final"], r["state_checks"], r["tree_nodes"]) for r in b.records}
    assert fa == fb


@needs_ompl
def test_ompl_runs_are_deterministic(maze):
    from manip_planner.bench.ompl_adapter import run_ompl

    start, goal = np.array([2.0, 2.0]), np.array([48.0, 24.0])
    first = run_ompl(maze, start, goal, 7, 1.0)
    run_ompl(maze, np.array([24.0, 5.0]), np.array([4.0, 24.0]), 8, 1.0)  # something else in between
    again = run_ompl(maze, start, goal, 7, 1.0)
    for x, y in zip(first, again, strict=True):
        assert x.planner == y.planner and x.status == y.status == "solved"
        assert np.array_equal(x.path, y.path)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "argv, words",
    [
        (["--planners", "apf-rrt-connect,foo"], ["unknown planner 'foo'", "rrt-connect"]),
        (["--problems", "maze", "--scenes", "nowhere"], ["unknown scene 'nowhere'", "maze-cases"]),
        (["--problems", "maze-random", "--split", "test"], ["unknown split 'test'", "dev, eval"]),
        (["--problems", "nothing"], ["unknown problem source 'nothing'", "mbm"]),
        (["--problems", "maze-random", "--count", "0"], ["count must be a positive integer"]),
        (["--planners", "apf-rrt-connect(Q=1)"], ["unknown apf-rrt-connect setting 'Q'"]),
        (["--planners", "rrt-connect(step=-1)"], ["step must be finite and > 0"]),
    ],
)
def test_bad_input_fails_before_anything_runs(tmp_path, capsys, argv, words):
    out = tmp_path / "res"
    code = main(["bench", "--problems", "maze", "--split", "dev", "--out", str(out), "--no-progress", *argv])
    err = capsys.readouterr().err
    assert code == 2, err
    for w in words:
        assert w in err
    assert not out.exists()


def test_empty_selection_is_an_error():
    with pytest.raises(InvalidParameterError, match="empty"):
        runner.run_benchmark([], "apf-rrt-connect", progress=False)
    with pytest.raises(UnknownNameError):
        select_problems("maze/not-a-scene", "dev")


def test_cli_runs_a_small_benchmark(tmp_path, capsys):
    out = tmp_path / "res"
    code = main(["bench", "--problems", "maze", "--split", "dev", "--count", "1", "--planners",
                 "apf-rrt-connect,rrt-connect(step=2)", "--seeds", "1", "--workers", "0", "--out", str(out),
                 "--no-progress"])
    text = capsys.readouterr().out
    assert code == 0
    assert (out / "runs.jsonl").is_file() and (out / "report.md").is_file()
    recs = records.load_runs(out)
    assert {r["planner"] for r in recs} == {"apf-rrt-connect", "rrt-connect(step=2.0)"}
    assert "wrote" in text and "Targets" not in text
    # a gzipped copy (how large committed runs are kept) reads back the same, as a folder or as a file
    import gzip

    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "runs.jsonl.gz").write_bytes(gzip.compress((out / "runs.jsonl").read_bytes()))
    assert records.load_runs(kept) == recs == records.load_runs(kept / "runs.jsonl.gz")


def test_missing_ompl_is_a_clear_error_naming_the_extra(monkeypatch):
    from manip_planner.bench import ompl_adapter

    monkeypatch.setattr(ompl_adapter, "ompl_available", lambda: False)
    with pytest.raises(ompl_adapter.OMPLUnavailableError, match=r"manip_planner\[bench\]"):
        runner.run_benchmark(select_problems("maze", "dev", count=1), "apf-rrt-connect,ompl-rrtconnect",
                             progress=False, workers=0)


def test_ompl_with_our_validator_receives_our_validator_object():
    """OMPL's motion checks go to the very motion-validator instance our planners use."""
    pytest.importorskip("ompl")  # the bench extra is installed in CI; .ci/run fails if this skips
    from arm_support import MBM

    from manip_planner.bench.ompl_adapter import RAW, run_ompl
    from manip_planner.scene.scene import load_mbm_problem
    from manip_planner.spaces.arm import ArmSpace

    p = load_mbm_problem(MBM / "bookshelf_small.json", 2)
    space = ArmSpace(p.robot, p.scene)
    validator = space.motion_validator
    before = validator.motion_checks
    [raw] = run_ompl(space, np.array(p.start), np.array(p.goal), seed=3, time_limit=2.0, variants=(RAW,),
                     motion_validator=validator)
    assert validator.motion_checks - before >= raw.stage_counts["plan"].motion_checks > 0
    assert raw.extra["settings"]["motion_validator"] == "CertifiedMotionValidator"
    if raw.solved:
        assert space.is_path_valid(raw.path)  # every edge was certified by our validator


def test_an_invalid_path_at_any_grid_is_a_failure():
    base = {"solved": True, "valid_independent": True, "valid_verify_grid": True}
    assert records.success(base)
    assert not records.success({**base, "valid_verify_grid": False})  # a collision at the 0.25 x grid
    assert not records.success({**base, "valid_independent": False})  # or at the 0.1 x grid
    assert not records.success({**base, "solved": False})


def test_ompl_set_up_is_reported_apart_from_its_planning_time():
    """OMPL's clock starts at the start/goal checks and stops with the path in hand, as ours does; building the
    state space and the planner is set-up, recorded as ``setup_s``, and not in the plan time."""
    pytest.importorskip("ompl")
    from manip_planner.bench.ompl_adapter import RAW, run_ompl
    from manip_planner.scene.scene import Scene
    from manip_planner.spaces.arm import ArmSpace

    space = ArmSpace("panda", Scene("empty"))
    home = space.configuration("home")
    t0 = time.perf_counter()
    [raw] = run_ompl(space, home, home + 0.3, seed=1, time_limit=1.0, variants=(RAW,))
    wall = time.perf_counter() - t0
    setup, plan = raw.extra["settings"]["setup_s"], raw.stage_times["plan"]
    assert raw.solved and setup > 0.0 and plan > 0.0
    assert setup + plan <= wall


def test_targets_find_the_ompl_planners_by_their_spec_and_print_a_miss_as_missed():
    """The round-3 run names OMPL ``ompl-rrtconnect(range=0.6)``: the targets against OMPL are matched by spec
    (kind, validator), so they are evaluated (both missed there), not "n/a"."""
    from manip_planner.bench.records import load_meta, load_runs
    from manip_planner.bench.stats import planner_by_spec, summarize, targets

    folder = Path(__file__).resolve().parents[1] / "results" / "round3" / "mbm-eval"
    runs = load_runs(folder)
    names = records.planners_in(runs)
    assert planner_by_spec(names, "ompl-rrtconnect") == "ompl-rrtconnect(range=0.6)"
    assert planner_by_spec(names, "ompl-rrtconnect-simplified") == "ompl-rrtconnect-simplified(range=0.6)"
    assert planner_by_spec(names, "ompl-rrtconnect(validator=ours)") == "ompl-rrtconnect(range=0.6,validator=ours)"
    assert planner_by_spec(names + ["ompl-rrtconnect(range=0.3)"], "ompl-rrtconnect") is None  # ambiguous
    got = {what: (measured, met) for what, measured, met in targets(runs, summarize(runs), load_meta(folder))}
    ompl = {w: v for w, v in got.items() if "ompl-rrtconnect" in w}
    assert len(ompl) == 2 and all(met is False and measured != "n/a" for measured, met in ompl.values()), ompl
