"""Rerun recordings of maze results, read back with rerun's own reader (headless)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from manip_planner.bench.maze_study import CASES, planners_for, run_study
from manip_planner.cli import main
from manip_planner.errors import ManipPlannerError, RecordingError
from manip_planner.query.solve import solve
from manip_planner.spaces.maze2d import load_maze

import manip_planner.viz.targets as rr_viz
from manip_planner.viz.common import GOAL_TREE_COLOR, PATH_COLORS, START_TREE_COLOR
from manip_planner.viz.maze import record_maze
from manip_planner.viz.reading import read_recording
from manip_planner.viz.targets import RecordingTarget, headless_fallback

F32 = dict(rtol=0, atol=1e-4)  # positions are stored as float32 (map units up to 50)


def _packed(rgb: tuple[int, int, int]) -> int:
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 255


@pytest.fixture(scope="module")
def maze():
    return load_maze()


@pytest.fixture(scope="module")
def result(maze):
    case = CASES[0]
    r = solve(maze, case.start, case.goal, planners_for(case)["apf-rrt-connect"], seed=3)
    assert r.solved and set(r.paths) == {"raw", "shortened", "smoothed"}
    return r


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, result, maze):
    path = tmp_path_factory.mktemp("rrd") / "maze.rrd"
    info = record_maze(result, maze, target=RecordingTarget.file(path))
    return info, read_recording(path)


def test_file_written_and_entities(recorded, maze) -> None:
    info, data = recorded
    assert info.path.is_file() and info.size_bytes > 0
    expected = {
        "maze", "maze/world/bounds", "maze/world/circles", "maze/world/rectangles", "maze/start", "maze/goal",
        "maze/tree/start", "maze/tree/goal", "maze/path/raw", "maze/path/shortened", "maze/path/smoothed",
        "maze/summary",
    }
    assert expected <= set(data)
    assert expected == set(info.entities)
    circles = data["maze/world/circles"]
    assert np.allclose(circles.column("Ellipses2D:centers")[0], [[c.x, c.y] for c in maze.circles], **F32)
    assert np.allclose(np.asarray(circles.column("Ellipses2D:half_sizes")[0])[:, 0], [c.radius for c in maze.circles], **F32)
    boxes = data["maze/world/rectangles"]
    centers = np.asarray(boxes.column("Boxes2D:centers")[0])
    assert np.allclose(centers, [[(r.x_min + r.x_max) / 2, (r.y_min + r.y_max) / 2] for r in maze.rectangles], **F32)
    assert np.allclose(data["maze/start"].column("Points2D:positions")[0], [CASES[0].start], **F32)
    assert np.allclose(data["maze/goal"].column("Points2D:positions")[0], [CASES[0].goal], **F32)


def test_trees_one_row_per_node_on_iteration_timeline(recorded, result) -> None:
    _, data = recorded
    for name, tree, color in zip(("start", "goal"), result.trees, (START_TREE_COLOR, GOAL_TREE_COLOR)):
        ent = data[f"maze/tree/{name}"]
        assert ent.num_rows == tree.size  # as many nodes as the result reports
        assert "iteration" in ent.columns
        assert ent.column("iteration") == tree.iterations.tolist()
        pos = np.array([p[0] for p in ent.column("Points2D:positions")])
        assert np.allclose(pos, tree.nodes, **F32)
        strips = ent.column("LineStrips2D:strips")
        assert all(len(s) == 1 and len(s[0]) == 2 for s in strips)  # one edge per row
        par = np.where(tree.parents < 0, np.arange(tree.size), tree.parents)
        assert np.allclose([s[0][0] for s in strips], tree.nodes[par], **F32)
        assert np.allclose([s[0][1] for s in strips], tree.nodes, **F32)
        assert set(c[0] for c in ent.column("LineStrips2D:colors")) == {_packed(color)}


def test_paths_match_result_arrays(recorded, result) -> None:
    _, data = recorded
    last = max(result.iterations, *(int(t.iterations.max()) for t in result.trees))
    for stage, arr in result.paths.items():
        ent = data[f"maze/path/{stage}"]
        assert ent.num_rows == 1
        assert ent.column("iteration") == [last]
        strip = ent.column("LineStrips2D:strips")[0][0]
        assert np.allclose(strip, arr, **F32)
        assert np.allclose(ent.column("Points2D:positions")[0], arr, **F32)
    assert data["maze/path/smoothed"].column("LineStrips2D:colors")[0] == [_packed(PATH_COLORS["smoothed"])]
    assert PATH_COLORS["smoothed"][1] > max(PATH_COLORS["smoothed"][0], PATH_COLORS["smoothed"][2])  # green


def test_recording_has_a_blueprint(recorded) -> None:
    from rerun import chunk

    info, _ = recorded
    reader = chunk.RrdReader(info.path)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1


def test_missing_folder_and_unwritable_paths(tmp_path, result, maze) -> None:
    with pytest.raises(RecordingError, match="does not exist"):
        record_maze(result, maze, target=RecordingTarget.file(tmp_path / "missing" / "x.rrd"))
    afile = tmp_path / "plain.txt"
    afile.write_text("x")
    with pytest.raises(RecordingError, match="not a folder"):
        record_maze(result, maze, target=RecordingTarget.file(afile / "x.rrd"))
    (tmp_path / "dir.rrd").mkdir()
    with pytest.raises(RecordingError, match="is a folder"):
        record_maze(result, maze, target=RecordingTarget.file(tmp_path / "dir.rrd"))
    with pytest.raises(RecordingError, match=r"\.rrd"):
        record_maze(result, maze, target=RecordingTarget.file(tmp_path / "x.txt"))
    with pytest.raises(RecordingError):
        record_maze(result, maze, target=RecordingTarget.file("/proc/manip_planner_test.rrd"))
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            with pytest.raises(RecordingError, match="not writable"):
                record_maze(result, maze, target=RecordingTarget.file(ro / "x.rrd"))
        finally:
            ro.chmod(0o700)
    assert issubclass(RecordingError, ManipPlannerError)


def test_headless_spawn_falls_back_to_a_file(monkeypatch, tmp_path) -> None:
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(var, raising=False)
    if sys.platform.startswith(("darwin", "win")):
        pytest.skip("a display is assumed on macOS and Windows")
    target, msg = headless_fallback(RecordingTarget.viewer(), tmp_path / "fallback.rrd")
    assert not target.spawn and target.path == tmp_path / "fallback.rrd"
    assert "no display" in msg and "fallback.rrd" in msg
    target, msg = headless_fallback(RecordingTarget.viewer(path=tmp_path / "mine.rrd"), tmp_path / "other.rrd")
    assert target.path == tmp_path / "mine.rrd" and msg
    monkeypatch.setenv("DISPLAY", ":0")
    target, msg = headless_fallback(RecordingTarget.viewer(), tmp_path / "fallback.rrd")
    assert target.spawn and msg is None


def test_unreachable_viewer_is_a_clear_error(result, maze) -> None:
    with socket.socket() as s:  # a port with nothing listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(RecordingError, match="no rerun viewer reachable"):
        record_maze(result, maze, target=RecordingTarget.connect(f"rerun+http://127.0.0.1:{port}/proxy"))
    assert time.perf_counter() - t0 < 5
    with pytest.raises(ManipPlannerError):
        RecordingTarget(url="http://127.0.0.1:9876")


def test_streams_to_a_running_viewer(tmp_path, result, maze) -> None:
    """A rerun gRPC server (no window) that saves what it receives stands in for a running viewer."""
    exe = rr_viz._viewer_executable()
    if exe is None:
        pytest.skip("no rerun executable")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "served.rrd"
    # `rerun` is a Python launcher that starts the viewer binary as its child: give them their own
    # process group so that the cleanup below ends both (terminating the launcher alone orphaned the server)
    proc = subprocess.Popen([exe, "--port", str(port), "--save", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 20
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.1)
        info = record_maze(result, maze, target=RecordingTarget.connect(f"rerun+http://127.0.0.1:{port}/proxy"))
        assert info.path is None and info.viewer.endswith(f":{port}/proxy")
        rows = None
        while time.time() < deadline:
            try:
                with _quiet():
                    rows = read_recording(out).get("maze/tree/start")
            except RecordingError:
                rows = None
            if rows is not None and rows.num_rows == result.trees[0].size:
                break
            time.sleep(0.2)
        assert rows is not None and rows.num_rows == result.trees[0].size
    finally:
        _stop_process_group(proc)
    assert _processes_mentioning(str(out)) == [], "the rerun server outlived the test"


def _stop_process_group(proc: subprocess.Popen) -> None:
    """End ``proc`` and every process of its group: TERM, then KILL if the group is not empty after 10 s."""
    import signal

    def group_alive() -> bool:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return False
        return True

    for sig, wait in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        if group_alive():
            os.killpg(proc.pid, sig)
        deadline = time.time() + wait
        while time.time() < deadline:
            proc.poll()  # reap the launcher
            if not group_alive():
                return
            time.sleep(0.1)


def _processes_mentioning(text: str) -> list[int]:
    """Pids of the live processes whose command line contains ``text`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (entry / "stat").read_text().split(") ", 1)[1][0]
        except OSError:
            continue
        if text in cmd and state != "Z":
            found.append(int(entry.name))
    return found


class _quiet:
    """Silence rerun's warning about a file without footer (the server is still writing it)."""

    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore")

    def __exit__(self, *exc):
        return self._w.__exit__(*exc)


def test_maze_study_recording_one_run_per_case_and_planner(tmp_path, maze) -> None:
    from manip_planner.commands.recording import write_maze_recording
    import io

    stats = run_study(runs=2, cases=[1, 3], time_limit=1.0, seed=0, maze=maze)
    buf = io.StringIO()
    info = write_maze_recording(stats, tmp_path / "study.rrd", spawn=False, maze=maze, out=buf)
    assert "wrote" in buf.getvalue()
    data = read_recording(info.path)
    for s in stats:
        root = f"maze/case{s.case}/{s.planner}"
        chosen = next(r for r in s.results if r.solved)
        assert data[f"{root}/tree/start"].num_rows == chosen.trees[0].size
        assert data[f"{root}/tree/goal"].num_rows == chosen.trees[1].size
        assert np.allclose(data[f"{root}/path/smoothed"].column("Points2D:positions")[0], chosen.paths["smoothed"], **F32)


def test_cli_maze_study_rrd_and_spawn(tmp_path, monkeypatch, capsys) -> None:
    out = tmp_path / "cli.rrd"
    assert main(["maze-study", "--runs", "1", "--cases", "2", "--rrd", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    data = read_recording(out)
    assert {"maze/case2/rrt-connect/tree/start", "maze/case2/apf-rrt-connect/path/smoothed"} <= set(data)

    for var in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.chdir(tmp_path)
    assert main(["maze-study", "--runs", "1", "--cases", "2", "--spawn"]) == 0
    text = capsys.readouterr().out
    assert "no display" in text and (tmp_path / "maze_study.rrd").is_file()

    assert main(["maze-study", "--runs", "1", "--cases", "2", "--rrd", str(tmp_path / "nope" / "x.rrd")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_planning_code_never_imports_rerun() -> None:
    code = (
        "import sys, manip_planner, manip_planner.query.solve, manip_planner.bench.maze_study, manip_planner.cli, "
        "manip_planner.commands.maze_study, manip_planner.commands.recording\n"
        "bad = [m for m in sys.modules if m == 'rerun' or m.startswith('rerun.') or m == 'manip_planner.viz']\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_spawn_that_fails_falls_back_to_a_file(tmp_path) -> None:
    """A display is set but the viewer cannot start: the command layer writes the file and says so."""
    import io

    from manip_planner.commands.recording import _record
    from manip_planner.viz.targets import RecordingInfo, ViewerUnavailableError

    seen = []

    def write(target):
        seen.append(target)
        if target.spawn or target.url:
            raise ViewerUnavailableError("the spawned rerun viewer did not start")
        return RecordingInfo(target.path, (), 0.0)

    buf = io.StringIO()
    info = _record(write, RecordingTarget.viewer(), tmp_path / "default.rrd", buf)
    assert info.path == tmp_path / "default.rrd" and [t.spawn for t in seen] == [True, False]
    assert "did not start" in buf.getvalue() and "default.rrd" in buf.getvalue()
    with pytest.raises(ViewerUnavailableError):
        _record(write, RecordingTarget.connect(), tmp_path / "default.rrd", buf)
