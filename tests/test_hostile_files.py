"""Hostile input files (issue 6 item 6): every one gives a clear error or works; none hangs or crashes.

Each load runs under a time bound (a daemon thread, so a hang fails the test
instead of stalling the suite). Covered loaders: the maze's ``load_maze``, the
arm's ``load_scene`` (TOML scenes) and ``load_mbm_problems`` (MotionBenchMaker JSON).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

from manip_planner import Budget, ManipPlannerError, SceneFileError, Status, UnknownNameError, load_maze, solve
from manip_planner.data import MAX_FILE_BYTES

#: Seconds any single load may take.
LOAD_BOUND = 20.0


def bounded(fn, *args, bound=LOAD_BOUND):
    """Run ``fn(*args)`` in a daemon thread; return its value or re-raise its exception; fail if it hangs."""
    box: dict = {}

    def target():
        try:
            box["value"] = fn(*args)
        except BaseException as exc:  # noqa: BLE001 - handed back to the caller
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t0 = time.perf_counter()
    t.start()
    t.join(bound)
    if t.is_alive():
        pytest.fail(f"{getattr(fn, '__name__', fn)} did not return within {bound} s (hang)")
    if "error" in box:
        raise box["error"]
    return box["value"], time.perf_counter() - t0


def expect_clear_error(fn, path, *words, kind=SceneFileError):
    """``fn(path)`` raises ``kind`` (a ManipPlannerError), the message names the file and holds ``words``."""
    try:
        bounded(fn, str(path))
    except kind as exc:
        msg = str(exc)
        assert isinstance(exc, ManipPlannerError)
        if kind is SceneFileError:
            assert str(path) in msg, msg
        for w in words:
            assert w in msg, msg
        assert len(msg) < 2000, f"message of {len(msg)} characters"
        return exc
    except Exception as exc:  # noqa: BLE001
        pytest.fail(f"crashed with {type(exc).__name__}: {str(exc)[:300]}")
    pytest.fail("no error raised")


def _load_scene(path):
    from manip_planner.scene.scene import load_scene

    return load_scene(path)


def _load_mbm(path):
    from manip_planner.scene.scene import load_mbm_problems

    return load_mbm_problems(path)


MAZE_HEAD = 'kind = "maze2d"\n[map]\nwidth = 50.0\nheight = 30.0\n'
ARM_HEAD = 'kind = "arm"\n'
LOADERS = {"maze": (load_maze, MAZE_HEAD), "arm-scene": (_load_scene, ARM_HEAD)}


@pytest.fixture(params=list(LOADERS))
def loader(request):
    return request.param, *LOADERS[request.param]


def circle(x, y, r):
    return f"[[circles]]\ncenter = [{x}, {y}]\nradius = {r}\n"


def box(x, y, z, h=0.02):
    return f'[[obstacles]]\ntype = "box"\npos = [{x}, {y}, {z}]\nhalf_extents = [{h}, {h}, {h}]\n'


# --------------------------------------------------------------------------- many obstacles
def _many_maze_text(n_circles, n_rects, rng):
    parts = [MAZE_HEAD]
    xy = rng.uniform([0, 28.6], [50, 29.9], size=(n_circles, 2))
    parts += [circle(f"{x:.4f}", f"{y:.4f}", 0.04) for x, y in xy]
    xy = rng.uniform([0, 28.6], [50, 29.9], size=(n_rects, 2))
    parts += [f"[[rectangles]]\nmin = [{x:.4f}, {y:.4f}]\nmax = [{x + 0.05:.4f}, {y + 0.05:.4f}]\n" for x, y in xy]
    parts.append("[[rectangles]]\nmin = [24.5, 0.0]\nmax = [25.5, 3.0]\n")  # a low wall across the route
    return "".join(parts)


def test_largest_allowed_maze_loads_and_plans(tmp_path):
    """10,000 circles and 10,000 rectangles (the per-kind limit): loads, and a query returns a status."""
    path = tmp_path / "many.toml"
    path.write_text(_many_maze_text(10_000, 9_999, np.random.default_rng(0)))
    assert path.stat().st_size < MAX_FILE_BYTES
    maze, took = bounded(load_maze, str(path))
    assert len(maze.circles) == 10_000 and len(maze.rectangles) == 10_000
    assert took < 10.0
    r, took = bounded(lambda: solve(maze, (1, 1), (49, 1), "rrt-connect", seed=0, budget=Budget(time_limit=0.3)))
    assert r.status in (Status.SOLVED, Status.TIMEOUT)


def test_largest_allowed_maze_honours_the_time_budget(tmp_path):
    """With 20,000 obstacles one motion check costs milliseconds; the whole query must still fit its budget."""
    path = tmp_path / "many.toml"
    path.write_text(_many_maze_text(10_000, 9_999, np.random.default_rng(1)))
    maze, _ = bounded(load_maze, str(path))
    slack = 0.2
    report = []
    for limit in (0.3, 1.0):
        for seed in (0, 1):
            t0 = time.perf_counter()
            r = solve(maze, (1, 1), (49, 1), "rrt-connect", seed=seed, budget=Budget(time_limit=limit))
            elapsed = time.perf_counter() - t0
            report.append(
                (limit, r.status.value, round(elapsed, 3), {k: round(v, 3) for k, v in r.stage_times.items()})
            )
    over = [x for x in report if x[2] > x[0] + slack]
    assert not over, f"queries over their time limit + {slack} s: {over}"


@pytest.mark.parametrize("what", ["maze-circles", "maze-rectangles", "arm-obstacles"])
def test_too_many_obstacles_is_a_clear_error(tmp_path, what):
    path = tmp_path / "too_many.toml"
    if what == "maze-circles":
        path.write_text(MAZE_HEAD + "".join(circle(1, 1, 0.1) for _ in range(10_001)))
        expect_clear_error(load_maze, path, "circles", "limit")
    elif what == "maze-rectangles":
        rect = "[[rectangles]]\nmin = [1, 1]\nmax = [2, 2]\n"
        path.write_text(MAZE_HEAD + rect * 10_001)
        expect_clear_error(load_maze, path, "rectangles", "limit")
    else:
        path.write_text(ARM_HEAD + "".join(box(1.0, 1.0, 1.0) for _ in range(10_001)))
        expect_clear_error(_load_scene, path, "obstacles", "limit")


def test_thousands_of_arm_obstacles_load_and_check(tmp_path):
    """2,000 small boxes around the Panda: the scene loads and an arm query returns a status, in a subprocess
    with a timeout."""
    pytest.importorskip("manip_planner.spaces.arm")
    rng = np.random.default_rng(0)
    pts = rng.uniform([-1.5, -1.5, 1.2], [1.5, 1.5, 1.6], size=(2000, 3))  # a cloud above the robot's reach
    path = tmp_path / "cloud.toml"
    path.write_text(ARM_HEAD + "".join(box(f"{x:.4f}", f"{y:.4f}", f"{z:.4f}") for x, y, z in pts))
    script = textwrap.dedent(f"""
        import time
        from manip_planner import Budget, solve
        from manip_planner.scene.scene import load_scene
        from manip_planner.spaces.arm import ArmSpace
        scene = load_scene({str(path)!r})
        space = ArmSpace("panda", scene)
        home = space.robot.configurations["home"]
        goal = home.copy(); goal[0] += 1.0
        # a fresh process compiles or loads its kernels on their first call: do that before the clock starts
        solve(space, home, goal, "apf-rrt-connect", seed=0, budget=Budget(time_limit=None, max_iterations=3))
        t0 = time.perf_counter()
        r = solve(space, home, goal, "apf-rrt-connect", seed=0, budget=Budget(time_limit=2.0))
        print(len(scene.obstacles), r.status.value, round(time.perf_counter() - t0, 3))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    n, status, elapsed = proc.stdout.split()
    assert int(n) == 2000
    assert status in ("solved", "timeout")
    assert float(elapsed) < 2.0 + 2.5  # the budget, plus room for one iteration on a loaded machine (load 4)


# --------------------------------------------------------------------------- NaN, infinity, huge numbers
NAN_CASES = {
    "maze": [
        ("width = 50.0", "width = nan", "map.width"),
        ("width = 50.0", "width = inf", "map.width"),
        ("height = 30.0", "height = -inf", "map.height"),
        (None, circle("nan", 1, 1), "circles[0].center"),
        (None, circle(1, 1, "nan"), "circles[0].radius"),
        (None, circle(1, 1, "+inf"), "circles[0].radius"),
        (None, "[[rectangles]]\nmin = [1, nan]\nmax = [2, 2]\n", "rectangles[0].min"),
        (None, "[configurations]\nstart = [nan, 1.0]\n", "configurations.start"),
        ("width = 50.0", "width = 1" + "0" * 400, "map.width"),
        (None, circle("1" + "0" * 400, 1, 1), "circles[0].center"),
    ],
    "arm-scene": [
        (None, box("nan", 0, 0), "obstacles[0].pos"),
        (None, box(0, 0, 0, "inf"), "obstacles[0].half_extents"),
        (None, '[[obstacles]]\ntype = "sphere"\npos = [0, 0, 1]\nradius = nan\n', "obstacles[0].radius"),
        (None, '[[obstacles]]\ntype = "box"\npos = [0, 0, 1]\nquat_wxyz = [nan, 0, 0, 0]\nhalf_extents = [1, 1, 1]\n',
         "obstacles[0].quat_wxyz"),
        (None, '[[obstacles]]\ntype = "cylinder"\npos = [0, 0, 1]\nradius = 0.1\nlength = 1' + "0" * 400 + "\n",
         "obstacles[0].length"),
        (None, "[configurations.panda]\nq = [nan, 0, 0, 0, 0, 0, 0]\n", "configurations.panda.q"),
    ],
}


@pytest.mark.parametrize("which,i", [(k, i) for k, v in NAN_CASES.items() for i in range(len(v))])
def test_non_finite_values_name_the_field(tmp_path, which, i):
    fn, head = LOADERS[which]
    old, new, field = NAN_CASES[which][i]
    text = head.replace(old, new) if old else head + new
    path = tmp_path / "nan.toml"
    path.write_text(text)
    expect_clear_error(fn, path, field, "finite")


def test_huge_integer_literal_is_a_clear_error(tmp_path, loader):
    _, fn, head = loader
    path = tmp_path / "bigint.toml"
    path.write_text(head + "x = 1" + "0" * 5000 + "\n")
    expect_clear_error(fn, path)


# --------------------------------------------------------------------------- size, encoding, syntax
def test_huge_file_is_a_size_error(tmp_path, loader):
    _, fn, head = loader
    path = tmp_path / "huge.toml"
    with path.open("w") as fh:
        fh.write(head)
        line = "# " + "x" * 1000 + "\n"
        for _ in range(MAX_FILE_BYTES // len(line) + 2):
            fh.write(line)
    assert path.stat().st_size > MAX_FILE_BYTES
    expect_clear_error(fn, path, "limit", str(MAX_FILE_BYTES))


def test_sparse_huge_file_is_rejected_before_reading(tmp_path, loader):
    _, fn, _ = loader
    path = tmp_path / "sparse.toml"
    with path.open("wb") as fh:
        fh.truncate(64 * 1024**3)  # 64 GiB of nothing: must not be read
    expect_clear_error(fn, path, "limit")


@pytest.mark.parametrize("payload", [
    b'kind = "\xff\xfe"\n',
    b"\xef\xbb\xbf\xff\n",
    "kind = 'maze2d'\n".encode("utf-16"),
    bytes(range(256)) * 4,
], ids=["bad-byte-in-string", "bom-then-garbage", "utf16", "binary"])
def test_non_utf8_bytes_are_a_clear_error(tmp_path, loader, payload):
    _, fn, _ = loader
    path = tmp_path / "bytes.toml"
    path.write_bytes(payload)
    expect_clear_error(fn, path)


@pytest.mark.parametrize("text", [
    "x = " + "[" * 20_000 + "]" * 20_000 + "\n",
    "x = " + "{a = " * 5_000 + "1" + "}" * 5_000 + "\n",
    "[" + ".".join(["a"] * 20_000) + "]\n",
], ids=["deep-arrays", "deep-inline-tables", "deep-dotted-table"])
def test_deep_nesting_is_a_clear_error(tmp_path, loader, text):
    _, fn, head = loader
    path = tmp_path / "deep.toml"
    path.write_text(head + text)
    try:
        bounded(fn, str(path))
    except SceneFileError as exc:
        assert str(path) in str(exc)
    except Exception as exc:  # noqa: BLE001
        pytest.fail(f"crashed with {type(exc).__name__}: {str(exc)[:200]}")
    # (loading without error is also fine: the extra key is ignored or the nesting is accepted)


@pytest.mark.parametrize("text", ["", "\n\n", "= 1\n", "kind = \"maze2d\"\nkind = \"maze2d\"\n", "[map]\n[map]\n",
                                  "a = 'unterminated\n", "\x00\n"])
def test_malformed_files_are_clear_errors(tmp_path, loader, text):
    _, fn, _ = loader
    path = tmp_path / "bad.toml"
    path.write_text(text)
    expect_clear_error(fn, path)


def test_a_string_where_a_table_belongs(tmp_path, loader):
    name, fn, _ = loader
    path = tmp_path / "wrong.toml"
    if name == "maze":
        path.write_text('kind = "maze2d"\nmap = "' + "x" * 100_000 + '"\n')
        exc = expect_clear_error(fn, path, "map")
    else:
        path.write_text('kind = "arm"\nobstacles = "' + "x" * 100_000 + '"\n')
        exc = expect_clear_error(fn, path, "obstacles")
    assert len(str(exc)) < 2000


# --------------------------------------------------------------------------- names and paths
@pytest.mark.parametrize("name", [
    "../maze_2d", "..", "../../etc/passwd", "scenes/../maze_2d", "..\\..\\x", "/etc/passwd", "~/x",
    "a\x00b", "x" * 5000, "x" * 5000 + ".toml", "/" + "a/" * 3000 + "b.toml", "", " ", "maze_2d ",
])
def test_names_that_are_not_scene_names_are_rejected(loader, name):
    _, fn, _ = loader
    try:
        bounded(fn, name)
    except UnknownNameError as exc:
        assert "valid" in str(exc)
        return
    except Exception as exc:  # noqa: BLE001
        pytest.fail(f"crashed with {type(exc).__name__}: {str(exc)[:200]}")
    pytest.fail(f"{name[:40]!r} was accepted as a scene name")


def test_a_folder_named_like_a_scene_file(tmp_path, loader):
    _, fn, _ = loader
    d = tmp_path / "folder.toml"
    d.mkdir()
    try:
        bounded(fn, str(d))
    except (UnknownNameError, SceneFileError):
        return
    except Exception as exc:  # noqa: BLE001
        pytest.fail(f"crashed with {type(exc).__name__}: {exc}")
    pytest.fail("a folder was loaded as a scene")


def test_an_unreadable_special_file(tmp_path, loader):
    """A symlink to /dev/null named like a scene: empty, so a clear error (not a read of a device)."""
    _, fn, _ = loader
    link = tmp_path / "null.toml"
    link.symlink_to("/dev/null")
    try:
        bounded(fn, str(link))
    except (UnknownNameError, SceneFileError):
        return
    except Exception as exc:  # noqa: BLE001
        pytest.fail(f"crashed with {type(exc).__name__}: {exc}")
    pytest.fail("a device was loaded as a scene")


# --------------------------------------------------------------------------- MotionBenchMaker JSON
def _mbm(problems, **top):
    doc = {
        "robot": "panda",
        "scene": "box",
        "joint_names": [f"panda_joint{i}" for i in range(1, 8)],
        "problems": problems,
    }
    doc.update(top)
    return doc


GOOD_PROBLEM = {"id": 1, "split": "dev", "start": [0.0] * 7, "goal": [0.1] * 7,
                "obstacles": [{"type": "box", "pos": [0.5, 0, 0.2], "quat_wxyz": [1, 0, 0, 0],
                               "half_extents": [0.1, 0.1, 0.1]}]}


@pytest.mark.parametrize("make,words", [
    (lambda: json.dumps(_mbm([GOOD_PROBLEM])).replace("0.5", "NaN"), ["finite"]),
    (lambda: json.dumps(_mbm([GOOD_PROBLEM])).replace("0.5", "Infinity"), ["finite"]),
    (lambda: json.dumps(_mbm([dict(GOOD_PROBLEM, start=[0.0] * 6)])), ["start"]),
    (lambda: json.dumps(_mbm([dict(GOOD_PROBLEM, id=1.5)])), ["id"]),
    (lambda: json.dumps(_mbm([GOOD_PROBLEM], joint_names="panda")), ["joint_names"]),
    (lambda: '{"problems": ' + "[" * 100_000 + "]" * 100_000 + "}", []),
    (lambda: "{" * 3, []),
    (lambda: json.dumps(_mbm([GOOD_PROBLEM])).replace("0.1, 0.1, 0.1", "1" + "0" * 5000 + ", 0.1, 0.1"), []),
], ids=["nan", "infinity", "short-start", "fractional-id", "joint-names", "deep-nesting", "truncated", "huge-int"])
def test_hostile_mbm_json_is_a_clear_error(tmp_path, make, words):
    path = tmp_path / "problems.json"
    path.write_text(make())
    expect_clear_error(_load_mbm, path, *words)


def test_mbm_json_non_utf8_and_sparse(tmp_path):
    path = tmp_path / "bytes.json"
    path.write_bytes(b'{"robot": "\xff"}')
    expect_clear_error(_load_mbm, path)
    sparse = tmp_path / "sparse.json"
    with sparse.open("wb") as fh:
        fh.truncate(64 * 1024**3)
    expect_clear_error(_load_mbm, sparse, "limit")


def test_good_mbm_json_loads(tmp_path):
    path = tmp_path / "ok.json"
    path.write_text(json.dumps(_mbm([GOOD_PROBLEM])))
    (p,), _ = bounded(_load_mbm, str(path))
    assert p.id == 1 and len(p.scene.obstacles) == 1 and p.start == (0.0,) * 7
