"""Regression tests of issue 14 (reliability, round two): one test (or more) per bug of the issue.

Each test fails on the code before the fix: budgets that did not hold on long paths, outputs
written in place, prompts that ignored Ctrl-C, inputs that leaked tracebacks.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import manip_planner as mp
from manip_planner import Budget, Status
from manip_planner.cli import main
from manip_planner.errors import (
    InvalidParameterError,
    InvalidStateError,
    MissingFileError,
    OutputError,
    SceneFileError,
)
from manip_planner.postprocess import BSplineSmoothing, DijkstraShortcut
from manip_planner.query.budget import MAX_TIME_LIMIT_S, CancelToken
from manip_planner.spaces.maze2d import Maze2D, Rectangle

REPO = Path(__file__).resolve().parents[1]
SLACK_S = 0.05


def _cli(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _sine_path(n: int = 10_000) -> np.ndarray:
    """A valid path of ``n`` waypoints in an empty 50 x 30 map (a CONNECT chain of that size)."""
    x = np.linspace(1.0, 49.0, n)
    y = 15.0 + 10.0 * np.sin(np.linspace(0.0, 60.0 * np.pi, n))
    return np.stack([x, y], axis=1)


def _length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


# ------------------------------------------------------------------------------------- budgets
@pytest.mark.parametrize("time_limit", [1e-4, 0.05, 1.0])
def test_shortening_a_huge_path_is_bounded_in_time_and_memory(time_limit):
    """10^4 waypoints: the old pass built 10^4 x 10^4 x 2 arrays (1.6 GB) and O(n^2) heap entries."""
    maze = Maze2D(50, 30)
    path = _sine_path()
    clock = Budget(time_limit=time_limit).start(maze.state_check_count)
    tracemalloc.start()
    t0 = time.perf_counter()
    out = DijkstraShortcut().apply(maze, path, clock)
    took = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert took <= time_limit + SLACK_S, took
    assert peak < 50e6, f"peak {peak / 1e6:.0f} MB"
    assert np.array_equal(out[0], path[0]) and np.array_equal(out[-1], path[-1])
    assert _length(out) <= _length(path) + 1e-9
    assert maze.is_path_valid(out)


def test_shortening_with_a_tenth_of_a_millisecond_returns_at_once():
    """The issue: 0.55 s on a 1,000-point path with a 0.1 ms budget."""
    maze = Maze2D(50, 30)
    path = _sine_path(1000)
    clock = Budget(time_limit=1e-4).start(maze.state_check_count)
    t0 = time.perf_counter()
    out = DijkstraShortcut().apply(maze, path, clock)
    assert time.perf_counter() - t0 < 0.02
    assert maze.is_path_valid(out) and _length(out) <= _length(path) + 1e-9


def test_smoothing_a_huge_path_is_bounded():
    maze = Maze2D(50, 30, rectangles=[Rectangle(24, 0, 26, 26)])
    up = np.stack([np.full(3000, 1.0), np.linspace(1.0, 28.0, 3000)], axis=1)
    across = np.stack([np.linspace(1.0, 49.0, 4000), np.full(4000, 28.0)], axis=1)[1:]
    down = np.stack([np.full(3000, 49.0), np.linspace(28.0, 1.0, 3000)], axis=1)[1:]
    path = np.concatenate([up, across, down])
    assert maze.is_path_valid(path)
    for time_limit in (1e-4, 0.2):
        clock = Budget(time_limit=time_limit).start(maze.state_check_count)
        t0 = time.perf_counter()
        out = BSplineSmoothing().apply(maze, path, clock)
        assert time.perf_counter() - t0 <= time_limit + SLACK_S
        assert np.array_equal(out[0], path[0]) and np.array_equal(out[-1], path[-1])
        assert maze.is_path_valid(out) and _length(out) <= _length(path) + 1e-9


class _LatePlanner:
    """Returns a precomputed raw path once only ``leave`` seconds of the planner's budget are left (a planner
    object takes the keywords of :class:`manip_planner.planners.base.Planner`; this one has no goal region)."""

    def __init__(self, output, leave: float) -> None:
        self.output, self.leave, self.name = output, leave, "late"

    def solve(self, space, start, goal, rng, clock, *, goal_roots=(), goal_sampler=None, goal_sample_interval=0):
        while clock.remaining() > self.leave:
            time.sleep(0.001)
        return self.output


@pytest.fixture(scope="module")
def wall_maze_raw():
    """The issue's one-wall maze with step 0.05: a raw path of about 2,000 points."""
    maze = Maze2D(50, 30, rectangles=[Rectangle(24, 0, 26, 26)], step_size=0.05)
    planner = mp.make_planner("apf-rrt-connect")
    out = planner.solve(maze, np.array([1.0, 1.0]), np.array([49.0, 29.0]), np.random.default_rng(0),
                        Budget(time_limit=60.0).start(maze.state_check_count))
    assert out.status is Status.SOLVED and len(out.path) > 500
    return maze, out


def test_a_path_found_with_no_budget_left_comes_back_solved(wall_maze_raw):
    """The issue: shortening ran on after the deadline (9.15 s for a 1 s query) and the query then
    returned TIMEOUT although it had found a path."""
    maze, output = wall_maze_raw
    for leave in (0.0, 0.02):
        t0 = time.perf_counter()
        r = mp.solve(maze, (1, 1), (49, 29), _LatePlanner(output, leave), seed=0, budget=Budget(time_limit=1.0))
        took = time.perf_counter() - t0
        assert r.status is Status.SOLVED, (leave, r.status, r.message)
        assert took <= 1.0 + SLACK_S, (leave, took)
        assert maze.is_path_valid(r.path) and _length(r.path) <= _length(output.path) + 1e-9


@pytest.mark.parametrize("value", [1e30, 3601.0, float("inf")])
def test_huge_time_limits_are_refused(value, capsys):
    with pytest.raises(InvalidParameterError, match="3600" if value != float("inf") else "finite"):
        Budget(time_limit=value)
    for argv in (["plan", "--goal", "home"], ["maze-study", "--runs", "1"], ["bench", "--problems", "maze"]):
        code, _, err = _cli([*argv, "--time-limit", str(value)], capsys)
        assert code == 2 and "--time-limit" in err and "Traceback" not in err, err
    assert MAX_TIME_LIMIT_S == 3600.0


def test_a_solved_path_keeps_its_trajectory_when_planning_spent_the_whole_budget(monkeypatch):
    """The trajectory stage has its own budget: a query whose planning ends past its deadline (as on a loaded
    machine) still gets a proven, blended trajectory, not a TIMEOUT (the old plan() gave TIMEOUT here)."""
    import manip_planner.api as api

    real_solve = api.solve

    def slow_solve(*args, **kwargs):
        out = real_solve(*args, **kwargs)
        time.sleep(2.1)  # the query's 2 s budget is spent (planning itself gets 10x+ headroom under load)
        return out

    monkeypatch.setattr(api, "solve", slow_solve)
    out = mp.plan("panda", "shelf", "home", "mid_right", seed=0, time_limit=2.0, playback=None)
    assert out.result.solved and out.trajectory_status is Status.SOLVED and out.trajectory_valid is True
    assert out.trajectory.corners_blended == out.trajectory.corners > 0, out.message


def test_the_trajectory_stage_keeps_its_own_budget():
    """Planning keeps the query's limit; the trajectory stage (proof and timing) its own budget."""
    from manip_planner.execution.trajectory import TimeParameterization

    mp.plan("panda", "shelf", "home", "mid_right", seed=0, playback=None)  # warm-up
    own = TimeParameterization().budget
    for limit in (0.05, 0.2):
        out = mp.plan("panda", "shelf", "home", "mid_right", seed=3, time_limit=limit, playback=None)
        stage = out.timings.get("trajectory_check", 0.0) + out.timings.get("time_parameterize", 0.0)
        planning = sum(out.timings.values()) - stage  # the query's stages (building the world is not in the budget)
        assert planning <= limit + SLACK_S, (limit, planning, out.timings)
        assert stage <= own + SLACK_S, (limit, stage, out.timings)


# --------------------------------------------------------------------------------------- suite
SUITE = """name = "cell"
robot = "panda"
scene = "shelf"
[planner]
name = "apf-rrt-connect"
{planner}
[[queries]]
name = "q"
start = "home"
goal = "mid_right"
{query}
"""


@pytest.mark.parametrize("planner, query, field", [
    ("", "resolution = 1e-9", "resolution"),
    ("", "resolution = 1e-6", "resolution"),
    ("", "resolution = 5.0", "resolution"),
    ("step_size = 1e-9", "", "step_size"),
    ("step_size = 100.0", "", "step_size"),
    ("", "budget = 1e30", "budget"),
    ("", "min_clearance = 1e6", "min_clearance"),
    ("", "max_tracking_error = 1e9", "max_tracking_error"),
])
def test_suite_settings_have_sane_bounds(tmp_path, planner, query, field):
    from manip_planner.suite import SuiteFileError, load_suite

    p = tmp_path / "cell.toml"
    p.write_text(SUITE.format(planner=planner, query=query))
    with pytest.raises(SuiteFileError) as info:
        load_suite(p)
    assert field in str(info.value) and "must be" in str(info.value)


# ------------------------------------------------------------------------------------- outputs
def test_atomic_write_keeps_the_old_file_when_the_disk_is_full(tmp_path, monkeypatch):
    from manip_planner import atomic

    target = tmp_path / "plan.json"
    target.write_text("old content\n")
    real_fsync = os.fsync

    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full_disk)
    with pytest.raises(OutputError, match="No space left"):
        atomic.write_text(target, "x" * 100_000)
    monkeypatch.setattr(atomic.os, "fsync", real_fsync)
    assert target.read_text() == "old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_plan_json_on_a_full_disk_keeps_the_old_file_and_exits_with_a_message(tmp_path, monkeypatch, capsys):
    from manip_planner import atomic

    target = tmp_path / "plan.json"
    target.write_text('{"old": true}\n')

    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full_disk)
    code, _, err = _cli(["plan", "--goal", "home", "--playback", "none", "--json", str(target)], capsys)
    assert code in (1, 2) and "No space left" in err and "Traceback" not in err
    assert target.read_text() == '{"old": true}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_an_interrupted_recording_leaves_the_old_one(tmp_path, monkeypatch):
    """rerun's FileSink truncated an existing .rrd at once; an error later left a partial file."""
    import manip_planner.viz.maze as rr_viz

    maze = mp.load_maze()
    result = mp.solve(maze, (2, 2), (48, 24), seed=1)
    target = tmp_path / "run.rrd"
    rr_viz.record_maze(result, maze, target=rr_viz.RecordingTarget.file(target))
    before = target.read_bytes()

    def broken(*args, **kwargs):
        raise RuntimeError("disk full while logging")

    monkeypatch.setattr(rr_viz, "log_maze_result", broken)
    with pytest.raises(RuntimeError):
        rr_viz.record_maze(result, maze, target=rr_viz.RecordingTarget.file(target))
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]


@pytest.fixture
def read_only_folder(tmp_path) -> Path:
    """A folder that refuses new files even to root (/proc), else a chmod 500 folder."""
    if os.geteuid() == 0:
        return Path("/proc")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    return d


def test_check_junit_into_a_read_only_folder_fails_before_the_suite_runs(read_only_folder, capsys):
    suite = REPO / "scenes" / "suites" / "ur5_table.toml"
    t0 = time.perf_counter()
    code, out, err = _cli(["check", str(suite), "--junit", str(read_only_folder / "report.xml")], capsys)
    assert code == 2 and "--junit" in err and "Traceback" not in err
    assert "PASS" not in out and "FAIL" not in out
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize("where", ["read-only", "dev-full"])
def test_bench_out_that_cannot_be_written_fails_before_any_run(read_only_folder, capsys, where):
    out = read_only_folder / "results" if where == "read-only" else Path("/dev/full")
    code, _, err = _cli(["bench", "--problems", "maze", "--split", "dev", "--count", "1", "--planners",
                         "rrt-connect", "--workers", "0", "--no-progress", "--out", str(out)], capsys)
    assert code == 2 and "--out" in err and "Traceback" not in err, err


def test_json_to_dev_full_is_refused_before_planning(capsys):
    code, out, err = _cli(["plan", "--goal", "home", "--json", "/dev/full"], capsys)
    assert code == 2 and "not a regular file" in err and "solved" not in out


@pytest.mark.parametrize("argv", [
    ["plan", "--goal", "home", "--json", "{x}", "--rrd", "{x}"],
    ["maze-study", "--runs", "1", "--json", "{x}", "--rrd", "{x}"],
])
def test_two_outputs_on_the_same_path_are_refused(tmp_path, capsys, argv):
    x = str(tmp_path / "same.rrd")
    code, out, err = _cli([a.replace("{x}", x) for a in argv], capsys)
    assert code == 2 and "same file" in err and not Path(x).exists()


def test_junit_onto_the_suite_file_is_refused(tmp_path, capsys):
    suite = tmp_path / "s.toml"
    suite.write_text((REPO / "scenes" / "suites" / "ur5_table.toml").read_text())
    before = suite.read_text()
    code, _, err = _cli(["check", str(suite), "--junit", str(suite)], capsys)
    assert code == 2 and "same file" in err and suite.read_text() == before


def _bench_argv(out: Path) -> list[str]:
    return ["bench", "--problems", "maze", "--split", "dev", "--count", "2", "--planners", "rrt-connect",
            "--workers", "0", "--no-progress", "--no-report", "--time-limit", "0.2", "--out", str(out)]


def test_a_second_bench_run_on_the_same_folder_is_refused(tmp_path, capsys):
    from manip_planner.bench.output import OutputLock

    out = tmp_path / "res"
    out.mkdir()
    lock = OutputLock(out)
    try:
        code, _, err = _cli(_bench_argv(out), capsys)
    finally:
        lock.release()
    assert code == 2 and "another bench run" in err and str(os.getpid()) in err
    assert not (out / "runs.jsonl").exists() and not (out / "meta.json").exists()
    code, _, err = _cli(_bench_argv(out), capsys)  # the lock is free again
    assert code == 0, err


def test_meta_json_is_written_at_the_start_of_a_bench_run(tmp_path, monkeypatch, capsys):
    """A killed run must not leave the previous run's meta.json beside its own runs."""
    from manip_planner.bench import tasks

    out = tmp_path / "res"
    out.mkdir()
    (out / "meta.json").write_text(json.dumps({"started": "a previous run"}))
    (out / "runs.jsonl").write_text('{"old": 1}\n')
    seen = []
    original = tasks.run_task

    def spy(task):
        seen.append((json.loads((out / "meta.json").read_text()), (out / "runs.jsonl").exists()))
        return original(task)

    monkeypatch.setattr(tasks, "run_task", spy)
    code, _, err = _cli(_bench_argv(out), capsys)
    assert code == 0, err
    meta_during, old_runs_present = seen[0]
    assert meta_during["state"] == "running" and meta_during["started"] != "a previous run"
    assert not old_runs_present
    meta_after = json.loads((out / "meta.json").read_text())
    assert meta_after["state"] == "finished" and meta_after["runs"] == 2
    assert not (out / "runs.jsonl.partial").exists()


def test_a_cancelled_bench_says_how_to_build_the_report(tmp_path, monkeypatch, capsys):
    from manip_planner.bench import report, tasks

    out = tmp_path / "res"
    calls = []
    original = tasks.run_task

    def interrupt_second(task):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return original(task)

    monkeypatch.setattr(tasks, "run_task", interrupt_second)
    code, _, err = _cli(_bench_argv(out), capsys)
    assert code == 130 and "Traceback" not in err
    assert f"python -m manip_planner.bench.report {out}" in err and "1 finished runs" in err
    assert json.loads((out / "meta.json").read_text())["state"] == "interrupted"
    assert report.main([str(out)]) == 0
    assert (out / "report.md").is_file()


# -------------------------------------------------------------------------------- cancellation
def test_a_cancel_after_planning_stops_plan_before_the_trajectory_and_playback(monkeypatch):
    """Ctrl-C during `check` waited for the trajectory check, playback and path checks (34 s)."""
    import manip_planner.api as api

    token = CancelToken()
    original = api.time_parameterize
    monkeypatch.setattr(api, "time_parameterize", lambda *a, **k: (token.cancel(), original(*a, **k))[1])
    played = []
    monkeypatch.setattr(api.Player, "play", lambda *a, **k: played.append(1))
    out = mp.plan("panda", "shelf", "home", "mid_right", seed=0, budget=Budget(time_limit=5.0, cancel=token))
    assert out.status is Status.CANCELLED and not played


def test_playback_polls_the_cancel_token():
    plan = mp.plan("panda", "shelf", "home", "mid_right", seed=0, playback=None)
    token = CancelToken()
    token.cancel()
    report = mp.Player(plan.robot, plan.scene).play(plan.trajectory, cancel=token)
    assert report.cancelled and len(report.positions) == 0


def test_run_query_skips_the_checks_of_a_cancelled_query(monkeypatch):
    import manip_planner.api as api
    import manip_planner.suite as suite_mod
    import manip_planner.suite.run as suite_run

    suite = suite_mod.load_suite(REPO / "scenes" / "suites" / "panda_shelf.toml")
    token = CancelToken()
    original = api.time_parameterize
    monkeypatch.setattr(api, "time_parameterize", lambda *a, **k: (token.cancel(), original(*a, **k))[1])
    monkeypatch.setattr(suite_run, "evaluate_plan", lambda *a, **k: pytest.fail("checks ran after the cancel"))
    out = suite_mod.run_query(suite, suite.queries[0], cancel=token)
    assert out.status == "cancelled"


def test_ctrl_c_during_check_stops_within_a_second(tmp_path):
    """A real SIGINT to `manip-planner check` one second into a suite whose trajectories run at
    0.1 % of the velocity and acceleration limits (about 40 minutes each, so the trajectory stage,
    the playback and the checks of one query take about 10 s after its planning). The old command
    ignored the cancel after planning and waited for the query to finish (9.6 s measured). Measured:
    from the signal to the suite's summary line (the interpreter's own exit comes after it)."""
    suite = tmp_path / "slow.toml"
    queries = "".join(f'[[queries]]\nname = "q{i}"\nstart = "home"\ngoal = "{g}"\nseed = {i}\nbudget = 30.0\n'
                      for i in range(3) for g in ("mid_right",))
    suite.write_text('name = "slow"\nrobot = "panda"\nscene = "shelf"\n[trajectory]\nvelocity_scale = 0.001\n'
                     'acceleration_scale = 0.001\n' + queries)
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    for delay in (1.0,):
        proc = subprocess.Popen(
            [sys.executable, "-m", "manip_planner.cli", "check", str(suite)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=tmp_path,
        )
        try:
            assert proc.stdout.readline().startswith("suite slow")
            time.sleep(delay)
            t0 = time.perf_counter()
            proc.send_signal(signal.SIGINT)
            lines = []
            for line in proc.stdout:
                lines.append(line)
                if line.startswith("slow:"):
                    break
            latency = time.perf_counter() - t0
            rest, err = proc.communicate(timeout=30)
        finally:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
        assert proc.returncode == 130, (delay, lines, err)
        assert lines and lines[-1].rstrip().endswith("-- cancelled"), lines
        assert latency < 1.0, (delay, latency, lines)
        assert "Traceback" not in err


def _cancel_during_solve(monkeypatch, token: CancelToken, at_call: int) -> None:
    """Emulate a Ctrl-C while the maze study's ``at_call``-th query runs."""
    import manip_planner.bench.maze_study as study

    calls = []
    real = study.solve

    def solve(*args, **kwargs):
        calls.append(1)
        if len(calls) == at_call:
            token.cancel()
        return real(*args, **kwargs)

    monkeypatch.setattr(study, "solve", solve)


def test_a_cancelled_maze_study_writes_partial_results(tmp_path, monkeypatch, capsys):
    """The table said 100 % while the JSON counted the cancelled queries as failures."""
    import manip_planner.commands.maze_study as cmd

    token = CancelToken()

    @contextlib.contextmanager
    def fake_sigint():
        yield token

    monkeypatch.setattr(cmd, "cancel_on_sigint", fake_sigint)
    _cancel_during_solve(monkeypatch, token, at_call=4)
    target = tmp_path / "study.json"
    code, out, err = _cli(["maze-study", "--runs", "5", "--cases", "1", "--json", str(target)], capsys)
    assert code == 130 and "Traceback" not in err
    doc = json.loads(target.read_text())
    assert doc["partial"] is True and doc["queries_done"] == 3 and doc["queries_planned"] == 10
    assert "Partial results" in out and "3 of 10 queries" in out
    assert sum(c["runs"] for c in doc["cases"]) == 3
    for c in doc["cases"]:
        assert c["success_rate"] == 1.0, c  # every counted query ran to its end (and this case solves)


def test_run_study_never_counts_a_cancelled_query(monkeypatch):
    from manip_planner.bench.maze_study import run_study

    token = CancelToken()
    _cancel_during_solve(monkeypatch, token, at_call=2)
    stats = run_study(runs=3, cases=[1], cancel=token)
    assert sum(s.runs for s in stats) == 1
    assert all(r.status is not Status.CANCELLED for s in stats for r in s.results)


# ------------------------------------------------------------------------------------ inputs
@pytest.mark.parametrize("field, value", [("radius", "1e300"), ("radius", "1001.0")])
def test_huge_spheres_are_a_scene_file_error(tmp_path, field, value):
    p = tmp_path / "big.toml"
    p.write_text(f'kind = "arm"\n[[obstacles]]\ntype = "sphere"\npos = [1.0, 0.0, 0.0]\n{field} = {value}\n')
    with pytest.raises(SceneFileError, match=r"obstacles\[0\]\.radius.*1000"):
        mp.load_scene(p)


def test_far_positions_are_refused():
    p_err = pytest.raises(InvalidParameterError, match="1000 m")
    with p_err:
        mp.Scene.from_primitives([mp.Obstacle.sphere((0.0, 0.0, 1e5), 0.1)])
    with pytest.raises(InvalidParameterError):
        mp.Obstacle.box((0, 0, 0), (1e300, 1, 1))


def test_a_mujoco_error_is_a_scene_file_error(monkeypatch):
    import mujoco

    import manip_planner.api as api

    def fatal(robot, scene):
        raise mujoco.FatalError("mj_collision: bad bounding volume")

    monkeypatch.setattr(api, "ArmSpace", fatal)
    with pytest.raises(SceneFileError, match="MuJoCo cannot build the scene"):
        mp.plan("panda", "shelf", "home", "mid_right")


GOAL = ["-0.3", "-0.5", "0", "-2.0", "0", "1.5", "0.7"]


@pytest.mark.parametrize("form", ["comma", "equals", "spaces", "quoted-spaces"])
def test_negative_joint_values_on_the_command_line(form, capsys):
    from manip_planner.commands.plan import join_configuration_args, parse_configuration

    goal = {
        "comma": ["--goal", ",".join(GOAL)],
        "equals": ["--goal=" + ",".join(GOAL)],
        "spaces": ["--goal", *GOAL],
        "quoted-spaces": ["--goal", " ".join(GOAL)],
    }[form]
    argv = ["plan", *goal, "--start", "-0.2,-0.4,0,-2.1,0,1.6,0.8", "--playback", "none", "--time-limit", "0.5"]
    joined = join_configuration_args(argv)
    value = next(a for a in joined if a.startswith("--goal=")).split("=", 1)[1]
    assert parse_configuration(value) == [float(g) for g in GOAL]
    code, out, err = _cli(argv, capsys)
    assert code == 0, err
    assert "solved" in out


@pytest.mark.parametrize("text", ["0,0,,0,0,0,0", "0,0,0,0,0,0,0,", ",0,0,0,0,0,0,0", "0, ,0"])
def test_an_empty_field_in_a_vector_is_an_error(text, capsys):
    code, _, err = _cli(["plan", "--goal", text], capsys)
    assert code == 2 and "empty field" in err


@pytest.mark.parametrize("call", [
    lambda: mp.plan(robot=None, goal="home"),
    lambda: mp.plan(scene=42, goal="home"),
    lambda: mp.plan(planner=None, goal="home"),
    lambda: mp.plan(time_limit="1", goal="home"),
    lambda: mp.plan(budget=1.0, goal="home"),
    lambda: Budget(max_iterations=2.5),
    lambda: Budget(max_checks=True),
    lambda: Budget(cancel=True),
], ids=["robot-None", "scene-42", "planner-None", "time-limit-str", "budget-float", "iterations-float",
        "checks-bool", "cancel-bool"])
def test_typed_errors_in_the_python_api(call):
    with pytest.raises(InvalidParameterError):
        call()


@pytest.mark.parametrize("state", [("2", "2"), (2 + 1j, 2.0), np.array([2 + 0j, 2.0]), np.array(["2", "2"]),
                                   [True, 2.0], (b"2", 2.0)],
                         ids=["strings", "complex", "complex-array", "string-array", "bool", "bytes"])
def test_complex_and_string_coordinates_are_refused(state):
    maze = mp.load_maze()
    with pytest.raises(InvalidStateError, match="real numbers"):
        mp.solve(maze, state, (48.0, 24.0), seed=0)
    q = np.resize(state, 7) if isinstance(state, np.ndarray) else [state[0]] * 7
    with pytest.raises(InvalidStateError, match="real numbers"):
        mp.plan("panda", "empty", "home", q)


@pytest.mark.parametrize("flag", ["--robot", "--scene"])
def test_mbm_with_robot_or_scene_is_refused(flag, capsys):
    from arm_support import MBM

    value = "ur5" if flag == "--robot" else "shelf"
    code, _, err = _cli(["plan", "--mbm", str(MBM / "box.json"), "--problem", "1", flag, value], capsys)
    assert code == 2 and flag in err and "--mbm" in err


def test_scene_paths_are_reported_as_what_they_are(tmp_path, capsys):
    loop = tmp_path / "loop.toml"
    loop.symlink_to(tmp_path / "loop.toml")
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    dangling = tmp_path / "dangling.toml"
    dangling.symlink_to(tmp_path / "nowhere.toml")
    cases = [(tmp_path / "missing.toml", "does not exist", MissingFileError), (folder, "is a folder", SceneFileError),
             (loop, "symlink loop", SceneFileError), (dangling, "symlink to a missing file", MissingFileError)]
    for path, words, error in cases:
        with pytest.raises(error, match=words):
            mp.load_scene(path)
        code, _, err = _cli(["plan", "--scene", str(path), "--goal", "home"], capsys)
        assert code == 2 and words in err and "unknown scene" not in err, err
    for path, words, _ in cases:
        with pytest.raises(SceneFileError, match=words):
            mp.load_mbm_problems(path)


def test_bench_refuses_a_negative_seed(tmp_path, capsys):
    code, _, err = _cli(["bench", "--problems", "maze", "--seed", "-1", "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "--seed" in err and not (tmp_path / "r").exists()
    with pytest.raises(InvalidParameterError, match="base_seed"):
        from manip_planner.bench.problems import select_problems
        from manip_planner.bench.runner import run_benchmark

        run_benchmark(select_problems("maze", "dev", None, 1), "rrt-connect", base_seed=-1, progress=False)
