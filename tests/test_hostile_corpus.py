"""A corpus of hostile inputs to the command line: arguments, scene, MBM and suite files, output paths.

Every case runs ``manip_planner.cli.main`` in this process (a handful also as a real
``python -m manip_planner.cli`` subprocess) and must

* exit with 1, 2, 3 or 130 (never 0, never an uncaught exception),
* print no traceback,
* leave the test's folder exactly as it was: no output file, no partial file, no temporary
  file, and every input file unchanged.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from manip_planner.cli import main

REPO = Path(__file__).resolve().parents[1]
SUITE_OK = (REPO / "scenes" / "suites" / "ur5_table.toml").read_text()
EXIT_CODES = {1, 2, 3, 130}
GOOD_GOAL = "0.5,-0.5,0,-2.0,0,1.6,0.8"

#: Input files a case may refer to as {name}; created fresh in the case's folder.
SCENE = 'kind = "arm"\n[[obstacles]]\ntype = "sphere"\npos = [0.6, 0.0, 0.5]\nradius = 0.05\n'
MBM_OK = {
    "robot": "panda", "scene": "box",
    "joint_names": [f"panda_joint{i}" for i in range(1, 8)],
    "problems": [{"id": 1, "split": "dev", "start": [0, -0.5, 0, -2.0, 0, 1.6, 0.8],
                  "goal": [0.5, -0.5, 0, -2.0, 0, 1.6, 0.8],
                  "obstacles": [{"type": "box", "pos": [0.6, 0, 0.3], "half_extents": [0.1, 0.1, 0.1]}]}],
}


def _mbm(**change) -> str:
    doc = json.loads(json.dumps(MBM_OK))
    for key, value in change.items():
        if key.startswith("p_"):
            doc["problems"][0][key[2:]] = value
        elif key.startswith("o_"):
            doc["problems"][0]["obstacles"][0][key[2:]] = value
        else:
            doc[key] = value
    return json.dumps(doc)


def _suite(old: str, new: str) -> str:
    assert old in SUITE_OK, old
    return SUITE_OK.replace(old, new, 1)


# ----------------------------------------------------------------------------- the corpus
# (id, argv with {tmp} for the case's folder, files {name: text or bytes})
CASES: list[tuple[str, list[str], dict[str, str | bytes]]] = []


def case(cid: str, argv: list[str], **files: str | bytes) -> None:
    CASES.append((cid, argv, files))


# plan: configurations
for cid, goal in [
    ("empty", ""), ("comma", ","), ("empty-field", "0,0,,0,0,0,0"), ("trailing-comma", GOOD_GOAL + ","),
    ("nan", "nan,0,0,-2,0,1.6,0.8"), ("inf", "inf,0,0,-2,0,1.6,0.8"), ("overflow", "1e400,0,0,-2,0,1.6,0.8"),
    ("six-values", "0,0,0,-2,0,1.6"), ("hundred-values", ",".join(["0"] * 100)), ("out-of-limits", "9,0,0,-2,0,1.6,0.8"),
    ("unknown-name", "no_such_pose"), ("nul", "a\x00b"), ("long-name", "x" * 100_000), ("hex", "0x10,0,0,-2,0,1.6,0.8"),
    ("brackets-only", "[]"), ("space-name", "home home"), ("complex", "1+2j,0,0,-2,0,1.6,0.8"),
    ("mixed", "home,0,0"), ("negative-out-of-limits", "-9,-9,-9,-9,-9,-9,-9"),
]:
    case(f"plan-goal-{cid}", ["plan", "--goal", goal, "--playback", "none", "--json", "{tmp}/out.json"])
case("plan-start-unknown", ["plan", "--start", "nowhere", "--goal", "home", "--json", "{tmp}/out.json"])
case("plan-start-negative-out-of-limits", ["plan", "--start=-9,0,0,-2,0,1.6,0.8", "--goal", "home"])
case("plan-no-goal", ["plan", "--json", "{tmp}/out.json"])
case("plan-goal-missing-value", ["plan", "--goal"])
# plan: names and files
case("plan-robot-unknown", ["plan", "--robot", "kuka", "--goal", "home"])
case("plan-robot-path-escape", ["plan", "--robot", "../../etc/passwd", "--goal", "home"])
case("plan-scene-unknown", ["plan", "--scene", "kitchen", "--goal", "home"])
case("plan-scene-escape", ["plan", "--scene", "../scenes/shelf", "--goal", "home"])
case("plan-scene-missing-file", ["plan", "--scene", "{tmp}/missing.toml", "--goal", "home"])
case("plan-scene-dev-null", ["plan", "--scene", "/dev/null", "--goal", "home"])
case("plan-scene-folder", ["plan", "--scene", "{tmp}/dir.toml", "--goal", "home"], **{"dir.toml/": ""})
case("plan-scene-symlink-loop", ["plan", "--scene", "{tmp}/loop.toml", "--goal", "home"], **{"loop.toml@": "loop.toml"})
for cid, text in [
    ("syntax", "kind = \n"), ("kind", 'kind = "maze2d"\n'), ("empty", ""), ("binary", b"\x00\xff\xfe" * 100),
    ("utf16", SCENE.encode("utf-16")), ("radius-1e300", SCENE.replace("0.05", "1e300")),
    ("radius-2km", SCENE.replace("0.05", "2000.0")), ("pos-far", SCENE.replace("0.6, 0.0, 0.5", "1e9, 0.0, 0.5")),
    ("pos-nan", SCENE.replace("0.6, 0.0, 0.5", "nan, 0.0, 0.5")), ("radius-inf", SCENE.replace("0.05", "inf")),
    ("radius-negative", SCENE.replace("0.05", "-1.0")), ("radius-zero", SCENE.replace("0.05", "0.0")),
    ("type-unknown", SCENE.replace("sphere", "torus")), ("pos-two", SCENE.replace("0.6, 0.0, 0.5", "0.6, 0.0")),
    ("pos-string", SCENE.replace("[0.6, 0.0, 0.5]", '"here"')), ("huge-int", SCENE.replace("0.05", "1" + "0" * 5000)),
    ("deep-nesting", 'kind = "arm"\nx = ' + "[" * 5000 + "]" * 5000 + "\n"),
    ("box-no-extents", SCENE.replace('"sphere"', '"box"')), ("quat-zero", SCENE + "quat_wxyz = [0, 0, 0, 0]\n"),
    ("config-wrong-length", 'kind = "arm"\n[configurations.panda]\nhome = [0, 0]\n'),
    ("obstacles-not-tables", 'kind = "arm"\nobstacles = 3\n'),
]:
    case(f"scene-{cid}", ["plan", "--scene", "{tmp}/bad.toml", "--goal", "home", "--json", "{tmp}/out.json"],
         **{"bad.toml": text})
# plan: settings
for cid, extra in [
    ("seed-negative", ["--seed", "-1"]), ("seed-huge", ["--seed", str(2**64)]), ("seed-text", ["--seed", "one"]),
    ("time-zero", ["--time-limit", "0"]), ("time-negative", ["--time-limit", "-1"]), ("time-nan", ["--time-limit", "nan"]),
    ("time-inf", ["--time-limit", "inf"]), ("time-1e30", ["--time-limit", "1e30"]), ("time-text", ["--time-limit", "soon"]),
    ("planner-unknown", ["--planner", "prm"]), ("playback-unknown", ["--playback", "real"]), ("unknown-flag", ["--fast"]),
]:
    case(f"plan-{cid}", ["plan", "--goal", "home", *extra, "--json", "{tmp}/out.json"])
# plan: MotionBenchMaker files
case("mbm-no-problem", ["plan", "--mbm", "{tmp}/p.json"], **{"p.json": _mbm()})
case("problem-without-mbm", ["plan", "--problem", "1", "--goal", "home"])
case("mbm-unknown-id", ["plan", "--mbm", "{tmp}/p.json", "--problem", "99", "--json", "{tmp}/out.json"], **{"p.json": _mbm()})
case("mbm-with-robot", ["plan", "--mbm", "{tmp}/p.json", "--problem", "1", "--robot", "ur5"], **{"p.json": _mbm()})
case("mbm-with-scene", ["plan", "--mbm", "{tmp}/p.json", "--problem", "1", "--scene", "shelf"], **{"p.json": _mbm()})
case("mbm-with-goal", ["plan", "--mbm", "{tmp}/p.json", "--problem", "1", "--goal", "home"], **{"p.json": _mbm()})
case("mbm-missing", ["plan", "--mbm", "{tmp}/none.json", "--problem", "1"])
case("mbm-folder", ["plan", "--mbm", "{tmp}/d.json", "--problem", "1"], **{"d.json/": ""})
case("mbm-loop", ["plan", "--mbm", "{tmp}/l.json", "--problem", "1"], **{"l.json@": "l.json"})
for cid, text in [
    ("not-json", "{"), ("empty", ""), ("array", "[]"), ("deep", "[" * 100_000 + "]" * 100_000),
    ("huge-int", '{"x": ' + "9" * 5000 + "}"), ("utf16", _mbm().encode("utf-16")), ("binary", b"\x89PNG\r\n" * 50),
    ("no-joints", _mbm(joint_names=[])), ("wrong-joints", _mbm(joint_names=[f"j{i}" for i in range(7)])),
    ("problems-not-list", _mbm(problems={"a": 1})), ("start-short", _mbm(p_start=[0, 0])),
    ("start-nan", _mbm().replace('"start": [0', '"start": [NaN')), ("start-strings", _mbm(p_start=["a"] * 7)),
    ("id-float", _mbm(p_id=1.5)), ("radius-1e300", _mbm(o_type="sphere", o_half_extents=None).replace(
        '"half_extents": null', '"radius": 1e300')), ("extents-negative", _mbm(o_half_extents=[-1, 1, 1])),
    ("pos-far", _mbm(o_pos=[1e7, 0, 0])), ("type-unknown", _mbm(o_type="blob")),
]:
    case(f"mbm-{cid}", ["plan", "--mbm", "{tmp}/p.json", "--problem", "1", "--playback", "none",
                        "--json", "{tmp}/out.json"], **{"p.json": text})
case("mbm-goal-out-of-limits", ["plan", "--mbm", "{tmp}/p.json", "--problem", "1"], **{"p.json": _mbm(p_goal=[9] * 7)})
# plan: output paths
for cid, extra in [
    ("json-proc", ["--json", "/proc/out.json"]), ("json-dev-full", ["--json", "/dev/full"]),
    ("json-folder", ["--json", "{tmp}"]), ("json-missing-folder", ["--json", "{tmp}/no/out.json"]),
    ("json-under-a-file", ["--json", "{tmp}/file.txt/out.json"]), ("json-equals-rrd", ["--json", "{tmp}/x.rrd", "--rrd", "{tmp}/x.rrd"]),
    ("rrd-not-rrd", ["--rrd", "{tmp}/out.txt"]), ("rrd-proc", ["--rrd", "/proc/out.rrd"]),
    ("rrd-folder", ["--rrd", "{tmp}/sub.rrd"]), ("json-empty-name", ["--json", ""]),
    ("json-onto-scene", ["--scene", "{tmp}/s.toml", "--json", "{tmp}/s.toml"]),
]:
    files = {"file.txt": "x", "sub.rrd/": "", "s.toml": SCENE}
    case(f"plan-{cid}", ["plan", "--goal", "home", "--playback", "none", *extra], **files)

# maze-study
for cid, extra in [
    ("runs-zero", ["--runs", "0"]), ("runs-negative", ["--runs", "-1"]), ("runs-huge", ["--runs", str(10**7)]),
    ("runs-text", ["--runs", "many"]), ("cases-empty", ["--cases", ""]), ("cases-unknown", ["--cases", "9"]),
    ("cases-text", ["--cases", "a,b"]), ("time-zero", ["--time-limit", "0"]), ("time-1e30", ["--time-limit", "1e30"]),
    ("seed-negative", ["--seed", "-5"]), ("attraction-unknown", ["--attraction", "magnet"]),
    ("json-proc", ["--json", "/proc/s.json"]), ("json-folder", ["--json", "{tmp}"]),
    ("json-dev-full", ["--json", "/dev/full"]), ("json-equals-rrd", ["--json", "{tmp}/a.rrd", "--rrd", "{tmp}/a.rrd"]),
]:
    case(f"maze-{cid}", ["maze-study", "--runs", "1", *extra] if cid.startswith("runs") is False else ["maze-study", *extra])

# bench
for cid, extra in [
    ("seed-negative", ["--seed", "-1"]), ("seeds-zero", ["--seeds", "0"]), ("workers-negative", ["--workers", "-1"]),
    ("time-zero", ["--time-limit", "0"]), ("time-nan", ["--time-limit", "nan"]), ("time-1e30", ["--time-limit", "1e30"]),
    ("planner-unknown", ["--planners", "foo"]), ("planner-setting-nan", ["--planners", "rrt-connect(step=nan)"]),
    ("planner-unclosed", ["--planners", "rrt-connect(step=1"]), ("source-unknown", ["--problems", "nothing"]),
    ("split-unknown", ["--split", "test"]), ("count-zero", ["--count", "0"]), ("factor-zero", ["--independent-factor", "0"]),
    ("out-proc", ["--out", "/proc/results"]), ("out-dev-full", ["--out", "/dev/full"]),
    ("out-a-file", ["--out", "{tmp}/file.txt"]), ("out-under-a-file", ["--out", "{tmp}/file.txt/res"]),
    ("mbm-dir-missing", ["--problems", "mbm", "--mbm-dir", "{tmp}/none"]),
]:
    base = ["bench", "--problems", "maze", "--split", "dev", "--count", "1", "--workers", "0", "--no-progress"]
    argv = base + extra
    if "--out" not in extra:
        argv += ["--out", "{tmp}/res"]
    case(f"bench-{cid}", argv, **{"file.txt": "x"})

# check: suite files and outputs
case("check-missing", ["check", "{tmp}/none.toml"])
case("check-folder", ["check", "{tmp}/d.toml"], **{"d.toml/": ""})
case("check-dev-null", ["check", "/dev/null"])
case("check-loop", ["check", "{tmp}/l.toml"], **{"l.toml@": "l.toml"})
for cid, old, new in [
    ("robot-unknown", 'robot = "ur5"', 'robot = "kuka"'), ("scene-unknown", 'scene = "table"', 'scene = "kitchen"'),
    ("resolution-1e-9", "budget = 2.0 ", "resolution = 1e-9\nbudget = 2.0 "),
    ("resolution-1e-6", "budget = 2.0 ", "resolution = 1e-6\nbudget = 2.0 "),
    ("budget-zero", "budget = 2.0 ", "budget = 0.0 "), ("budget-1e30", "budget = 2.0 ", "budget = 1e30 "),
    ("budget-nan", "budget = 2.0 ", "budget = nan "), ("step-tiny", '[planner]\nname = "apf-rrt-connect"', '[planner]\nname = "apf-rrt-connect"\nstep_size = 1e-9'),
    ("planner-unknown", '[planner]\nname = "apf-rrt-connect"', '[planner]\nname = "prm"'), ("unknown-key", "budget = 2.0 ", "speed = 2.0\nbudget = 2.0 "),
    ("clearance-huge", "min_clearance = 0.002", "min_clearance = 1e6"), ("tolerance-negative", "golden_tolerance = 0.10", "golden_tolerance = -1.0"),
    ("start-unknown", 'start = "home"', 'start = "nowhere"'), ("start-short", 'start = "home"', "start = [0.0, 1.0]"),
    ("start-nan", 'start = "home"', "start = [nan, 0, 0, 0, 0, 0]"), ("syntax", 'robot = "ur5"', 'robot = "ur5'),
    ("seed-negative", 'robot = "ur5"', 'robot = "ur5"\nseed = -1'), ("golden-zero", "golden_length = 4.6513", "golden_length = 0.0"),
]:
    case(f"suite-{cid}", ["check", "{tmp}/s.toml", "--junit", "{tmp}/report.xml"], **{"s.toml": _suite(old, new)})
for cid, extra in [
    ("junit-proc", ["--junit", "/proc/r.xml"]), ("junit-folder", ["--junit", "{tmp}"]),
    ("junit-dev-full", ["--junit", "/dev/full"]), ("junit-is-suite", ["--junit", "{tmp}/s.toml"]),
    ("junit-missing-folder", ["--junit", "{tmp}/no/r.xml"]), ("rrd-is-a-file", ["--rrd", "{tmp}/file.txt"]),
    ("rrd-proc", ["--rrd", "/proc/recordings"]), ("query-unknown", ["--query", "nope"]),
]:
    case(f"check-{cid}", ["check", "{tmp}/s.toml", *extra], **{"s.toml": SUITE_OK, "file.txt": "x"})
# ----------------------------------------------------------------------------- round three (issue 25)
UR5_TOML = (REPO / "robots" / "ur5.toml").read_text()
TABLE_TOML = (REPO / "scenes" / "table.toml").read_text()
QUERY_OK = {"id": "a", "robot": "panda", "scene": "empty", "start": "home", "goal": [0.1, -0.5, 0, -2.0, 0, 1.6, 0.8]}
MJCF_NAN = '<mujoco><worldbody><geom type="box" pos="nan 0 0.5" size="0.1 0.1 0.1"/></worldbody></mujoco>\n'
# 1: a warning while planning used to loop for ever; coordinates beyond the 1 km scene bound are refused
case("plan-goal-position-1e200", ["plan", "--scene", "table", "--goal-position", "1e200,0,0", "--playback", "none"])
case("plan-goal-pose-2km", ["plan", "--goal-pose", "2000,0,0.5,1,0,0,0", "--playback", "none"])
# 3: an output onto an input
case("plan-json-onto-robot", ["plan", "--robot", "{tmp}/ur5.toml", "--goal", "home", "--playback", "none",
                              "--json", "{tmp}/ur5.toml"], **{"ur5.toml": UR5_TOML})
case("plan-csv-onto-mjcf-scene", ["plan", "--scene", "{tmp}/s.xml", "--goal", "home", "--csv", "{tmp}/s.xml"],
     **{"s.xml": "<mujoco><worldbody/></mujoco>\n"})
case("check-junit-is-scene", ["check", "{tmp}/s.toml", "--junit", "{tmp}/sc.toml"],
     **{"s.toml": _suite('scene = "table"', 'scene = "sc.toml"'), "sc.toml": TABLE_TOML})
case("check-junit-is-robot", ["check", "{tmp}/s.toml", "--junit", "{tmp}/r.toml"],
     **{"s.toml": _suite('robot = "ur5"', 'robot = "r.toml"'),
        "r.toml": UR5_TOML.replace('name = "ur5"', 'name = "r"')})
# 6, 12, 13, 19: batch bounds and messages
for cid, extra in [
    ("workers-1000", ["{tmp}/q.jsonl", "--workers", "1000"]), ("workers-zero", ["{tmp}/q.jsonl", "--workers", "0"]),
    ("count-1e9", ["--generate", "random", "--scene", "empty", "--count", "1000000000"]),
    ("time-limit-line-1e6", ["{tmp}/big.jsonl"]), ("several-bad-lines", ["{tmp}/bad.jsonl"]),
    ("duplicate-key", ["{tmp}/dup.jsonl"]), ("out-proc", ["{tmp}/q.jsonl", "--out", "/proc/o"]),
    ("time-limit-1e6", ["--generate", "random", "--scene", "empty", "--count", "2", "--time-limit", "1e6"]),
]:
    argv = ["batch", *extra]
    if "--out" not in extra:
        argv += ["--out", "{tmp}/o"]
    case(f"batch-{cid}", argv, **{
        "q.jsonl": json.dumps(QUERY_OK) + "\n",
        "big.jsonl": json.dumps({**QUERY_OK, "time_limit": 1e6}) + "\n",
        "bad.jsonl": "".join(json.dumps({**QUERY_OK, "id": i, "goal": [0] * (i % 3)}) + "\n" for i in range(30)),
        "dup.jsonl": json.dumps(QUERY_OK)[:-1] + ', "id": "b"}\n',
    })
# 17, 19: scene and suite files
case("scene-mjcf-nan", ["plan", "--scene", "{tmp}/s.xml", "--goal", "home", "--playback", "none"],
     **{"s.xml": MJCF_NAN})
case("scene-bom", ["plan", "--scene", "{tmp}/b.toml", "--goal", "home", "--playback", "none"],
     **{"b.toml": b"\xef\xbb\xbf" + SCENE.encode()})
case("mbm-duplicate-key", ["plan", "--mbm", "{tmp}/p.json", "--problem", "1", "--playback", "none"],
     **{"p.json": _mbm().replace('"robot": "panda"', '"robot": "panda", "robot": "ur5"')})
case("suite-robot-loop", ["check", "{tmp}/s.toml"],
     **{"s.toml": _suite('robot = "ur5"', 'robot = "l.toml"'), "l.toml@": "l.toml"})
case("suite-robot-folder", ["check", "{tmp}/s.toml"],
     **{"s.toml": _suite('robot = "ur5"', 'robot = "d.toml"'), "d.toml/": ""})
case("suite-pose-1e200", ["check", "{tmp}/s.toml"],
     **{"s.toml": _suite('goal = "front_low"', "goal = { position = [1e200, 0.0, 0.5] }")})
case("suite-bom", ["check", "{tmp}/s.toml"], **{"s.toml": b"\xef\xbb\xbf" + SUITE_OK.encode()})
# 19: bounds the CLI shares with suites
case("plan-step-1e308", ["plan", "--goal", "home", "--planner", "apf-rrt-connect(step=1e308)", "--playback", "none"])
case("plan-position-tolerance-1e9", ["plan", "--goal-position", "0.5,0,0.5", "--position-tolerance", "1e9",
                                     "--playback", "none"])
case("bench-step-1e308", ["bench", "--problems", "maze", "--split", "dev", "--count", "1", "--workers", "0",
                          "--no-progress", "--planners", "rrt-connect(step=1e308)", "--out", "{tmp}/res"])

case("no-command", [])
case("unknown-command", ["fly"])


# ----------------------------------------------------------------------------- running a case
def _materialise(tmp: Path, files: dict[str, str | bytes]) -> None:
    for name, content in files.items():
        if name.endswith("/"):
            (tmp / name[:-1]).mkdir()
        elif name.endswith("@"):
            (tmp / name[:-1]).symlink_to(tmp / content)
        else:
            p = tmp / name
            p.write_bytes(content if isinstance(content, bytes) else content.encode())


def _snapshot(tmp: Path) -> dict[str, bytes | None]:
    out = {}
    for p in sorted(tmp.rglob("*")):
        rel = str(p.relative_to(tmp))
        if p.is_symlink() or p.is_dir():
            out[rel] = None
        else:
            out[rel] = p.read_bytes()
    return out


def _argv(argv: list[str], tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in argv]


def test_the_corpus_is_large_and_distinct():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids))
    assert len(ids) >= 100, len(ids)


@pytest.mark.parametrize("cid, argv, files", CASES, ids=[c[0] for c in CASES])
def test_hostile_input(tmp_path, capsys, cid, argv, files):
    _materialise(tmp_path, files)
    before = _snapshot(tmp_path)
    try:
        code = main(_argv(argv, tmp_path))
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    assert code in EXIT_CODES, (code, err[-2000:])
    assert "Traceback" not in err, err[-2000:]
    assert len(err) < 20_000
    assert _snapshot(tmp_path) == before, "the case wrote, changed or left a file"


SUBPROCESS_CASES = ["plan-goal-empty-field", "scene-radius-1e300", "mbm-deep", "bench-out-dev-full",
                    "suite-resolution-1e-9", "plan-json-equals-rrd",
                    # round three: a hang (now bounded by the timeout), a log file MuJoCo left in the working folder
                    "plan-goal-position-1e200", "scene-mjcf-nan", "batch-workers-1000"]


@pytest.mark.parametrize("cid", SUBPROCESS_CASES)
def test_hostile_input_in_a_real_process(tmp_path, cid):
    _, argv, files = next(c for c in CASES if c[0] == cid)
    _materialise(tmp_path, files)
    before = _snapshot(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-m", "manip_planner.cli", *_argv(argv, tmp_path)], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode in EXIT_CODES, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert _snapshot(tmp_path) == before
