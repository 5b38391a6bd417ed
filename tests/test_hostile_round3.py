"""Hostile inputs, round three (issue 25): one test per defect that the CLI corpus cannot express alone
(the exact exit code or message, the Python API, files outside the case folder, signals, concurrency).

The CLI cases themselves are in ``test_hostile_corpus.py`` (section "round three").
"""

from __future__ import annotations

import json
import os
import re
import stat
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import pytest

from manip_planner.atomic import FolderLock, atomic_open, resolve_output, write_text
from manip_planner.cli import main
from manip_planner.errors import InvalidParameterError, OutputError, SceneFileError

REPO = Path(__file__).resolve().parents[1]
QUERY = {"id": "a", "robot": "panda", "scene": "empty", "start": "home", "goal": [0.1, -0.5, 0, -2.0, 0, 1.6, 0.8]}
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def _cli(args: list[str], cwd: Path, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "manip_planner.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env or ENV, timeout=timeout)


# ----------------------------------------------------------------------------- 1: the warning loop
def test_a_warning_raised_while_planning_is_passed_on_once_and_does_not_loop():
    code = textwrap.dedent("""
        import warnings
        from manip_planner.commands.plan import cell_warnings
        with warnings.catch_warnings(record=True) as outer:
            warnings.simplefilter("always")
            with cell_warnings() as seen:
                warnings.warn("first", RuntimeWarning)
                warnings.warn("second", UserWarning)
        print(sorted(str(w.message) for w in outer), seen)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "['first', 'second'] []"


def test_an_unwritable_sphere_cache_warns_once_and_plan_finishes(tmp_path):
    proc = _cli(["plan", "--scene", "shelf", "--goal", "mid_right", "--playback", "none", "--time-limit", "5"],
                tmp_path, env={**ENV, "MANIP_PLANNER_CACHE": "/proc/nocache"})
    assert proc.returncode in (0, 1), proc.stderr[-2000:]  # 1: a timeout on a loaded machine, not a hang
    assert proc.stderr.count("SphereCacheWarning") == 1, proc.stderr[-2000:]


@pytest.mark.parametrize("argv, words", [
    (["--goal-position", "1e200,0,0"], ["1000 m", "scene-size bound"]),
    (["--goal-pose", "0,0,2000.5,1,0,0,0"], ["1000 m"]),
    (["--goal-position", "0.5,0,0.5", "--position-tolerance", "1e9"], ["position_tolerance", "0.5"]),
    (["--goal-pose", "0.5,0,0.5,1,0,0,0", "--orientation-tolerance", "7"], ["orientation_tolerance", "3.142"]),
])
def test_pose_goals_beyond_the_scene_bound_or_with_a_vacuous_tolerance_are_bad_input(capsys, argv, words):
    assert main(["plan", "--scene", "table", *argv, "--playback", "none"]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err, err


# ----------------------------------------------------------------------------- 2, 9, 15, 23: one atomic write
def _samples():
    import numpy as np

    from manip_planner.execution.export import TrajectorySamples

    t = np.array([0.0, 0.5])
    q = np.zeros((2, 2))
    return TrajectorySamples(2.0, ("j1", "j2"), ("rad", "rad"), t, q, q, q, "toppra")


def _junit_report():
    from manip_planner.suite import load_suite
    from manip_planner.suite.run import SuiteReport

    return SuiteReport(load_suite(REPO / "scenes" / "suites" / "ur5_table.toml"), [])


@pytest.mark.parametrize("writer", ["csv", "junit", "text", "queries"])
def test_the_python_writers_refuse_a_fifo_and_a_device(tmp_path, writer):
    from manip_planner.batch import write_queries
    from manip_planner.batch.queries import check_queries
    from manip_planner.execution.export import write_csv
    from manip_planner.suite import write_junit

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    write = {"csv": lambda p: write_csv(_samples(), p), "junit": lambda p: write_junit(_junit_report(), p),
             "text": lambda p: write_text(p, "x"),
             "queries": lambda p: write_queries(p, check_queries([QUERY]))}[writer]
    for target in (fifo, Path("/dev/full"), Path("/dev/null")):
        with pytest.raises(OutputError, match="FIFO|device"):
            write(target)
        assert not stat.S_ISREG(os.stat(target).st_mode), f"{target} was replaced by a regular file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]  # no temporary file left


def test_an_atomic_write_through_a_symlink_replaces_the_target_and_keeps_the_link(tmp_path):
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "suite.toml"
    target.write_text("old")
    link = tmp_path / "link.toml"
    link.symlink_to(Path("real") / "suite.toml")
    write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    with pytest.raises(OutputError, match="symbolic links|loop"):
        write_text(loop, "x")
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "real" / "new.txt")
    write_text(dangling, "created")
    assert dangling.is_symlink() and (tmp_path / "real" / "new.txt").read_text() == "created"
    assert resolve_output(link) == target.resolve()


def test_check_update_golden_on_a_symlinked_suite_updates_the_suite(tmp_path):
    real = tmp_path / "suites" / "ur5_table.toml"
    real.parent.mkdir()
    text = (REPO / "scenes" / "suites" / "ur5_table.toml").read_text()
    real.write_text(text.replace("golden_length = 4.6513", "golden_length = 9.9"))
    link = tmp_path / "link.toml"
    link.symlink_to(real)
    code = main(["check", str(link), "--update-golden", "--query", "home_to_front_low"])
    assert code in (0, 1)
    assert link.is_symlink(), "the link was replaced by a file"
    assert "golden_length = 9.9" not in real.read_text()


def test_new_outputs_respect_the_umask_and_replaced_ones_keep_their_mode(tmp_path):
    from manip_planner.batch.store import MANIFEST, ResultStore, part_files

    old = os.umask(0o027)
    try:
        with ResultStore(tmp_path / "out", "h" * 64, 0) as store:
            store.add({"id": "q", "status": "solved"})
        write_text(tmp_path / "t.txt", "x")
    finally:
        os.umask(old)
    for p in (tmp_path / "out" / MANIFEST, *part_files(tmp_path / "out"), tmp_path / "t.txt"):
        assert stat.S_IMODE(os.stat(p).st_mode) == 0o640, p
    os.chmod(tmp_path / "t.txt", 0o600)
    write_text(tmp_path / "t.txt", "y")
    assert stat.S_IMODE(os.stat(tmp_path / "t.txt").st_mode) == 0o600


def test_there_is_one_atomic_write_routine():
    """The copies in the sphere cache and the batch store and query writer are gone (issue 23)."""
    for rel in ("collision/broadphase/spheres.py", "batch/store.py", "batch/queries.py"):
        text = (REPO / "manip_planner" / rel).read_text()
        assert "mkstemp" not in text and "os.replace(" not in text, rel
    users = [p for p in (REPO / "manip_planner").rglob("*.py") if "mkstemp" in p.read_text()]
    assert [p.name for p in users] == ["atomic.py"], users


# ----------------------------------------------------------------------------- 3: outputs onto inputs
def test_an_output_onto_the_robots_urdf_is_refused(tmp_path, capsys):
    from manip_planner.robot.description import load_description

    urdf = load_description("ur5").urdf_path
    assert main(["plan", "--robot", "ur5", "--goal", "home", "--playback", "none", "--json", str(urdf)]) == 2
    assert "URDF" in capsys.readouterr().err


# ----------------------------------------------------------------------------- 4: one run per batch folder
def test_a_second_store_on_a_locked_folder_is_refused_and_the_lock_is_released(tmp_path):
    from manip_planner.batch.store import ResultStore

    first = ResultStore(tmp_path, "h" * 64, 0)
    with pytest.raises(OutputError, match=f"another batch run \\(pid {os.getpid()}\\)"):
        ResultStore(tmp_path, "h" * 64, 0)
    first.close()
    ResultStore(tmp_path, "h" * 64, 0).close()


def test_a_second_batch_process_on_the_same_folder_is_refused(tmp_path):
    from manip_planner.batch import plan_many

    queries = tmp_path / "q.jsonl"
    queries.write_text("".join(json.dumps({**QUERY, "id": f"q{i}", "time_limit": 0.2}) + "\n" for i in range(60)))
    out = tmp_path / "out"
    runner = subprocess.Popen([sys.executable, "-m", "manip_planner.cli", "batch", str(queries), "--out", str(out),
                               "--workers", "1", "--no-progress"], env=ENV, cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lock = out / ".batch.lock"
        deadline = time.monotonic() + 240  # a fresh interpreter's imports on a loaded machine
        while runner.poll() is None and time.monotonic() < deadline:
            if lock.is_file() and lock.read_text().strip() == str(runner.pid):
                break
            time.sleep(0.1)
        assert runner.poll() is None, "the first run ended before the test could start the second"
        with pytest.raises(OutputError, match=f"another batch run \\(pid {runner.pid}\\)"):
            plan_many(queries, out=out, progress=False)
    finally:
        runner.kill()
        runner.communicate()


def test_a_folder_with_an_id_twice_is_reported_as_damaged(tmp_path):
    from manip_planner.batch import plan_many
    from manip_planner.batch.queries import file_hash
    from manip_planner.batch.store import ResultStore

    queries = tmp_path / "q.jsonl"
    queries.write_text(json.dumps(QUERY) + "\n")
    for _ in range(2):  # two runs that each wrote the row (what two concurrent runs used to do)
        with ResultStore(tmp_path / "out", file_hash(queries), 0) as store:
            store.add({"id": "a", "status": "solved"})
    with pytest.raises(InvalidParameterError, match="damaged: id 'a'"):
        plan_many(queries, out=tmp_path / "out", progress=False)


# ----------------------------------------------------------------------------- 5: Ctrl-C on a Ray batch
def _session_members(sid: int) -> list[str]:
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            if int(fields[3]) == sid:
                found.append(f"{d.name}: {(d / 'cmdline').read_bytes()[:100]!r}")
        except (OSError, IndexError, ValueError):
            continue
    return found


@pytest.mark.xdist_group("ray")  # never beside another test that starts Ray (see conftest.py)
def test_ctrl_c_on_a_ray_batch_exits_130_and_leaves_no_ray_process(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "manip_planner.cli", "batch", "--generate", "random", "--scene", "shelf",
         "--count", "400", "--time-limit", "0.5", "--engine", "ray", "--workers", "2", "--part-rows", "1",
         "--out", str(out), "--no-progress"], env=ENV, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True)  # its own process group, as a terminal's job: the SIGINT goes to all of it
    try:
        deadline = time.monotonic() + 300  # Ray's start-up on a machine at load 4
        while proc.poll() is None and time.monotonic() < deadline and not list(out.glob("part-*.parquet")):
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        os.killpg(proc.pid, 2)  # SIGINT to the whole group, as Ctrl-C does
        _, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
            proc.communicate()
    assert proc.returncode == 130, err[-3000:]
    assert "Check failed" not in err and "Traceback" not in err, err[-3000:]
    left = _session_members(proc.pid)
    deadline = time.monotonic() + 30
    while left and time.monotonic() < deadline:
        time.sleep(1)
        left = _session_members(proc.pid)
    assert not left, left


# ----------------------------------------------------------------------------- 6: batch bounds
def test_workers_above_the_cpu_count_warn(tmp_path, capsys):
    from manip_planner.batch.engines import WorkersWarning, check_engine

    n = min(64, (os.cpu_count() or 1) + 1)
    with pytest.warns(WorkersWarning, match=f"{n} workers on"):
        check_engine("local", workers=n)
    (tmp_path / "q.jsonl").write_text("{\n")
    assert main(["batch", str(tmp_path / "q.jsonl"), "--out", str(tmp_path / "o"), "--workers", str(n)]) == 2
    err = capsys.readouterr().err
    assert "warning:" in err and "CPUs" in err


def test_random_generation_shows_progress(capsys):
    from manip_planner.batch import random_queries

    random_queries("empty", 3, progress=True)
    assert "generating queries in empty" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["--workers", "1000"], ["--workers", "64"]),
    (["--generate", "random", "--scene", "empty", "--count", "1000000000"], ["--count", "1000000"]),
])
def test_batch_bounds_are_bad_input_before_any_work(tmp_path, capsys, argv, words):
    q = tmp_path / "q.jsonl"
    q.write_text(json.dumps(QUERY) + "\n")
    args = ["batch", *([] if "--generate" in argv else [str(q)]), *argv, "--out", str(tmp_path / "o")]
    assert main(args) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- 10: plan_many in a script
def test_plan_many_in_a_script_without_the_main_guard_says_so_in_one_line(tmp_path):
    script = tmp_path / "s.py"
    script.write_text("from manip_planner.batch import plan_many\n"
                      f"plan_many([{QUERY!r}], out='o', workers=1)\n")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, env=ENV,
                          timeout=300)
    assert proc.returncode != 0
    assert 'if __name__ == "__main__":' in proc.stderr and "RuntimeError" not in proc.stderr, proc.stderr[-3000:]
    assert len(proc.stderr) < 4000, len(proc.stderr)
    assert not (tmp_path / "manifest.json").exists()


def test_the_readme_batch_snippet_has_the_main_guard():
    readme = (REPO / "README.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "plan_many(" in b)
    assert 'if __name__ == "__main__":' in block
    guarded = block.split('if __name__ == "__main__":', 1)[1]
    assert "plan_many(" in guarded


# ----------------------------------------------------------------------------- 11: playback names
def test_plan_takes_playback_and_trajectory_names_and_refuses_others_before_any_work():
    from manip_planner.api import plan

    r = plan("panda", "empty", "home", [0.1, -0.5, 0, -2.0, 0, 1.6, 0.8], playback="none",
             time_parameterization="stop-and-go", time_limit=10.0)
    assert r.solved and r.trajectory is not None and r.playback is None
    r = plan("panda", "empty", "home", [0.1, -0.5, 0, -2.0, 0, 1.6, 0.8], playback="kinematic",
             time_parameterization="none", time_limit=10.0)
    assert r.solved and r.trajectory is None
    for kwargs, word in (({"playback": "physics"}, "'pd', 'kinematic', 'none'"),
                         ({"time_parameterization": "toppra"}, "'blend', 'stop-and-go', 'none'")):
        t0 = time.perf_counter()
        with pytest.raises(InvalidParameterError, match=word):
            plan("panda", "no-such-scene", **kwargs)  # refused before the scene is even looked up
        assert time.perf_counter() - t0 < 5.0


# ----------------------------------------------------------------------------- 12, 13, 19: query files
def test_every_bound_of_a_query_is_checked_up_front(tmp_path):
    from manip_planner.batch.queries import QueryFileError, read_queries

    q = tmp_path / "q.jsonl"
    q.write_text(json.dumps({**QUERY, "time_limit": 1e6}) + "\n")
    with pytest.raises(QueryFileError, match="time_limit.*3600"):
        read_queries(q)
    q.write_text(json.dumps({**QUERY, "planner": "apf-rrt-connect(step=1e308)"}) + "\n")
    with pytest.raises(QueryFileError, match="step must be in"):
        read_queries(q)


def test_several_bad_lines_are_all_reported_up_to_twenty(tmp_path):
    from manip_planner.batch.queries import QueryFileErrors, read_queries

    q = tmp_path / "q.jsonl"
    lines = [json.dumps({**QUERY, "id": i}) for i in range(40)]
    lines[2] = "{not json"
    lines[5] = json.dumps({**QUERY, "id": 5, "robot": "kuka"})
    lines[9] = json.dumps({**QUERY, "id": 9, "goal": [0, 0]})
    q.write_text("\n".join(lines) + "\n")
    with pytest.raises(QueryFileErrors) as info:
        read_queries(q)
    msg = str(info.value)
    assert msg.startswith("3 bad queries") and f"{q}:3:" in msg and f"{q}:6:" in msg and f"{q}:10:" in msg, msg
    assert info.value.line == 3
    q.write_text("\n".join(json.dumps({**QUERY, "id": i, "robot": "kuka"}) for i in range(30)) + "\n")
    with pytest.raises(QueryFileErrors) as info:
        read_queries(q)
    msg = str(info.value)
    assert msg.startswith("30 bad queries") and "... and 10 more" in msg and msg.count("unknown robot") == 20


def test_duplicate_json_keys_are_refused(tmp_path):
    from manip_planner.batch.queries import QueryFileError, read_queries
    from manip_planner.scene.scene import load_mbm_problems

    q = tmp_path / "q.jsonl"
    q.write_text(json.dumps(QUERY)[:-1] + ', "id": "b"}\n')
    with pytest.raises(QueryFileError, match="duplicate key 'id'"):
        read_queries(q)
    mbm = tmp_path / "p.json"
    mbm.write_text('{"robot": "panda", "robot": "ur5", "joint_names": ["a"], "problems": []}')
    with pytest.raises(SceneFileError, match="duplicate key 'robot'"):
        load_mbm_problems(mbm)


# ----------------------------------------------------------------------------- 14: a standard Parquet dataset
def test_a_batch_folder_is_a_parquet_dataset_for_standard_readers(tmp_path):
    import pandas as pd
    import pyarrow.dataset as ds
    import pyarrow.parquet as pq

    from manip_planner.batch.store import LOCK, MANIFEST, ResultStore, load_results

    out = tmp_path / "out"
    with ResultStore(out, "h" * 64, 0, rows_per_part=2) as store:
        for i in range(5):
            store.add({"id": f"q{i}", "status": "solved", "path": [[0.0, 1.0]]})
    assert (out / MANIFEST).is_file() and (out / LOCK).is_file()
    assert ds.dataset(out).to_table().num_rows == 5
    assert sorted(pq.read_table(out).column("id").to_pylist()) == [f"q{i}" for i in range(5)]
    assert sorted(pd.read_parquet(out)["id"]) == [f"q{i}" for i in range(5)]
    assert load_results(out).num_rows == 5


def test_a_folder_of_an_earlier_version_is_read_and_its_manifest_renamed(tmp_path):
    from manip_planner.batch.store import MANIFEST, OLD_MANIFEST, ResultStore, check_folder

    out = tmp_path / "out"
    with ResultStore(out, "h" * 64, 7) as store:
        store.add({"id": "q", "status": "solved"})
    (out / MANIFEST).rename(out / OLD_MANIFEST)  # what earlier versions wrote
    assert check_folder(out, "h" * 64, 7)["batch_seed"] == 7
    with ResultStore(out, "h" * 64, 7) as store:
        assert store.done_ids() == {"q"}
    assert (out / MANIFEST).is_file() and not (out / OLD_MANIFEST).exists()


# ----------------------------------------------------------------------------- 16: --quiet
def test_batch_no_progress_keeps_the_summary_on_stdout(tmp_path, capsys):
    q = tmp_path / "q.jsonl"
    q.write_text(json.dumps({**QUERY, "time_limit": 10.0}) + "\n")
    for flag in ("--quiet", "--no-progress"):
        assert main(["batch", str(q), "--out", str(tmp_path / flag.strip("-")), "--workers", "1", flag]) == 0
        captured = capsys.readouterr()
        assert "batch: 1 queries" in captured.out and "batch: 1 queries" not in captured.err


# ----------------------------------------------------------------------------- 17: MuJoCo's log file
def test_an_mjcf_scene_with_nan_leaves_no_log_file_in_the_working_folder(tmp_path):
    (tmp_path / "s.xml").write_text('<mujoco><worldbody><geom type="box" pos="nan 0 0.5" size="0.1 0.1 0.1"/>'
                                    "</worldbody></mujoco>\n")
    proc = _cli(["plan", "--scene", "s.xml", "--goal", "home", "--playback", "none"], tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "NaN" in proc.stderr and "pos must be finite" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.xml"]


# ----------------------------------------------------------------------------- 18: --version
def test_version_comes_from_the_package_metadata(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"manip-planner {version('manip_planner')}"


# ----------------------------------------------------------------------------- 19: bounds and messages
def test_a_suite_pose_at_1e200_is_refused_without_overflow_warnings(tmp_path):
    from manip_planner.suite import load_suite
    from manip_planner.suite.schema import SuiteFileError

    text = (REPO / "scenes" / "suites" / "ur5_table.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text.replace('goal = "front_low"', "goal = { position = [1e200, 0.0, 0.5] }", 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy overflow warning fails the test
        with pytest.raises(SuiteFileError, match="1000 m"):
            load_suite(path)


def test_a_byte_order_mark_is_named(tmp_path):
    from manip_planner.scene.scene import load_scene

    p = tmp_path / "b.toml"
    p.write_bytes(b"\xef\xbb\xbfkind = \"arm\"\n")
    with pytest.raises(SceneFileError, match="byte-order mark"):
        load_scene(p)


@pytest.mark.parametrize("make, words", [
    (lambda d: (d / "l.toml").symlink_to(d / "l.toml"), "symlink loop"),
    (lambda d: (d / "l.toml").mkdir(), "is a folder"),
])
def test_a_suite_robot_file_that_is_a_loop_or_a_folder_says_so(tmp_path, make, words):
    from manip_planner.suite import load_suite
    from manip_planner.suite.schema import SuiteFileError

    make(tmp_path)
    text = (REPO / "scenes" / "suites" / "ur5_table.toml").read_text()
    (tmp_path / "s.toml").write_text(text.replace('robot = "ur5"', 'robot = "l.toml"', 1))
    with pytest.raises(SuiteFileError, match=words):
        load_suite(tmp_path / "s.toml")


def test_the_cli_planner_step_has_the_suites_bound(capsys):
    from manip_planner.suite.schema import SETTING_RANGES

    assert main(["plan", "--goal", "home", "--planner", "apf-rrt-connect(step=1e308)", "--playback", "none"]) == 2
    assert f"[0.001, {SETTING_RANGES['step'][1]:g}]" in capsys.readouterr().err


def test_batch_out_under_proc_is_bad_input(tmp_path, capsys):
    q = tmp_path / "q.jsonl"
    q.write_text(json.dumps(QUERY) + "\n")
    assert main(["batch", str(q), "--out", "/proc/o"]) == 2
    assert "--out" in capsys.readouterr().err


# ----------------------------------------------------------------------------- 20: docs against behaviour
def test_an_unquoted_equals_goal_with_spaces_is_one_value():
    from manip_planner.commands.plan import join_configuration_args

    argv = ["plan", "--goal=-1.5", "-0.78", "0", "-2.36", "0", "1.57", "0.78", "--seed", "1"]
    assert join_configuration_args(argv) == ["plan", "--goal=-1.5 -0.78 0 -2.36 0 1.57 0.78", "--seed", "1"]


def test_the_readme_query_example_is_jsonl():
    readme = (REPO / "README.md").read_text()
    block = next(b for b in re.findall(r"```json\n(.*?)```", readme, re.S) if '"shelf-17"' in b)
    rows = [json.loads(line) for line in block.splitlines() if line.strip()]
    assert len(rows) == 1 and rows[0]["id"] == "shelf-17"


def test_plan_help_names_xarm7_and_mjcf_scenes(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "xarm7" in out and ".xml" in out


def test_the_docs_say_what_exit_code_3_means():
    readme = " ".join((REPO / "README.md").read_text().split())
    assert "3 the query itself is invalid" in readme and "out of reach" in readme


def test_the_readme_cage_example_solves_within_its_time_limit():
    from manip_planner.api import plan_mbm

    readme = " ".join((REPO / "README.md").read_text().split())
    m = re.search(r"manip-planner plan --mbm \.\./shared/mbm/panda/cage\.json --problem (\d+) "
                  r"--allow-goal-contact ([\d.]+) --time-limit ([\d.]+)", readme)
    assert m, "the README's cage example"
    cage = REPO.parent / "shared" / "mbm" / "panda" / "cage.json"
    if not cage.is_file():
        cage = Path("/work/shared/mbm/panda/cage.json")
    r = plan_mbm(cage, int(m.group(1)), goal_contact=float(m.group(2)), time_limit=float(m.group(3)),
                 playback="none")
    assert r.solved, r.message


# ----------------------------------------------------------------------------- 8: xArm7 tracking
def test_the_xarm7_tracks_its_trajectory_like_the_other_arms():
    from manip_planner.api import plan
    from manip_planner.execution.playback import MAX_TRACKING_ERROR

    r = plan("xarm7", "shelf", "q1", "q2", seed=0, time_limit=10.0)
    assert r.solved and r.playback is not None
    assert r.playback.max_tracking_error < MAX_TRACKING_ERROR / 2  # was 0.607 rad


def test_plan_warns_when_the_playback_tracks_worse_than_the_bound(monkeypatch, capsys):
    import manip_planner.execution.playback as playback

    monkeypatch.setattr(playback, "MAX_TRACKING_ERROR", 1e-12)
    assert main(["plan", "--goal", "0.1,-0.5,0,-2.0,0,1.6,0.8", "--time-limit", "10"]) == 0
    err = capsys.readouterr().err
    assert "warning: the playback tracked the trajectory within" in err and "1e-12 rad" in err


# ----------------------------------------------------------------------------- the folder lock itself
def test_folder_lock_releases_on_exit(tmp_path):
    with FolderLock(tmp_path, ".x.lock"):
        with pytest.raises(OutputError, match="another run"):
            FolderLock(tmp_path, ".x.lock")
    FolderLock(tmp_path, ".x.lock").release()
    with atomic_open(tmp_path / "f", "w") as fh:
        fh.write("x")
    assert (tmp_path / "f").read_text() == "x"
