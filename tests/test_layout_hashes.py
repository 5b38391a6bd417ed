"""The round-four layout moves changed no behaviour (issue 23): 35 seeded MotionBenchMaker dev queries (5 per
scene), iteration-capped so that the clock cannot change them, give bit for bit the final paths of the code
before the moves (commit ``4006fd0``).

The bits of a path depend on the floating-point environment as well as on the code: numpy's SIMD dispatch,
OpenBLAS's kernels and numba's host target differ between machine types, and an RRT tree that rounds one
distance differently grows differently from there on. The hashes first recorded (round four) matched 0 of 35 on
an AMD EPYC with AVX2 in round five, where ``4006fd0``, the round-five code before the compiled loop (``e8c46a3``)
and main gave identical bits to each other. So the reference is per environment:
``tests/data/layout_path_hashes.json`` maps an environment fingerprint (CPU, numpy's SIMD extensions, the
numeric libraries' versions) to the hashes that ``4006fd0``'s code gave in it. In an environment with no record,
the test runs ``4006fd0``'s code from the repository's history in a subprocess (about a minute, most of it numba
compiling the old kernels) and keeps the result in the user's cache for the next run.

The spaces of the current code use the reference (``field="python"``) potential field and therefore the Python
RRT loop, the only ones at ``4006fd0``; the compiled field's and loop's agreement with them is tested in
``test_arm_field_kernel.py`` and ``test_arm_loop.py``.

Record the current environment (writes the JSON above): ``python tests/test_layout_hashes.py``.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np
import pytest

import manip_planner as mp
from manip_planner.scene.scene import load_mbm_problems
from manip_planner.spaces.arm import ArmSpace

REPO = Path(__file__).resolve().parents[1]
MBM = REPO.parent / "shared" / "mbm" / "panda"
RECORDS = Path(__file__).parent / "data" / "layout_path_hashes.json"
BEFORE_THE_MOVES = "4006fd0"
SCENES = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick")
PROBLEM_IDS = range(1, 6)
MAX_ITERATIONS = 5000
# Seconds for the old code's subprocess: about 60 s on an idle 2-core machine with a cold numba cache (round
# five), so 15x headroom for a loaded one.
REFERENCE_TIMEOUT_S = 900.0
LIBRARIES = ("numpy", "scipy", "numba", "llvmlite", "mujoco", "pin")

# Runs inside 4006fd0's tree: its public API had no space argument, and its default space was the reference field.
_OLD_CODE_SCRIPT = """
import hashlib, json, sys
from pathlib import Path
import numpy as np
import manip_planner as mp
mbm, scenes, cap = Path(sys.argv[1]), sys.argv[2].split(","), int(sys.argv[4])
ids = [int(i) for i in sys.argv[3].split(",")]
out = {}
for scene in scenes:
    for pid in ids:
        plan = mp.plan_mbm(mbm / f"{scene}.json", pid, "apf-rrt-connect", seed=pid,
                           budget=mp.Budget(time_limit=None, max_iterations=cap),
                           time_parameterization=None, playback=None)
        path = plan.result.path
        digest = None if path is None else hashlib.sha256(
            np.ascontiguousarray(path, dtype=np.float64).tobytes()).hexdigest()
        out[f"{scene}#{pid}"] = {"status": plan.status.name, "sha256": digest}
print(json.dumps(out))
"""


def path_hash(path: np.ndarray | None) -> str | None:
    """SHA-256 of a path's float64 bytes, or None for no path."""
    if path is None:
        return None
    return hashlib.sha256(np.ascontiguousarray(path, dtype=np.float64).tobytes()).hexdigest()


def environment() -> dict[str, str]:
    """What decides the bits of a seeded path besides the code."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features  # what numpy dispatches on
        simd = ",".join(sorted(k for k, v in features.items() if v))
    except ImportError:
        simd = "unknown"
    env = {"machine": platform.machine(), "cpu": cpu, "python": platform.python_version(), "numpy_simd": simd}
    env.update({lib: importlib.metadata.version(lib) for lib in LIBRARIES})
    return env


def fingerprint(env: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(env, sort_keys=True).encode()).hexdigest()[:16]


def hashes_before_the_moves() -> dict[str, dict]:
    """The 35 results of ``4006fd0``'s code in this environment (from git history, in a subprocess)."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "old.tar"
        try:
            subprocess.run(["git", "-C", str(REPO), "archive", "-o", str(archive), BEFORE_THE_MOVES,
                            "manip_planner", "robots", "scenes"], check=True, capture_output=True, timeout=120)
        except (OSError, subprocess.CalledProcessError) as exc:
            pytest.fail(f"no record for this environment, and commit {BEFORE_THE_MOVES} cannot be read from git "
                        f"to make one (a shallow clone?): {exc}")
        tree = Path(tmp) / "tree"
        with tarfile.open(archive) as tar:
            tar.extractall(tree, filter="data")
        script = Path(tmp) / "old_paths.py"
        script.write_text(_OLD_CODE_SCRIPT)
        env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(Path(tmp) / "numba")}
        done = subprocess.run(
            [sys.executable, str(script), str(MBM), ",".join(SCENES), ",".join(map(str, PROBLEM_IDS)),
             str(MAX_ITERATIONS)], cwd=tree, env=env, capture_output=True, text=True, timeout=REFERENCE_TIMEOUT_S)
        assert done.returncode == 0, done.stderr[-3000:]
        return json.loads(done.stdout.strip().splitlines()[-1])


def _cache_file(fp: str) -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "manip_planner" / "layout-hashes" / f"{BEFORE_THE_MOVES}-{fp}.json"


def _reference() -> tuple[dict[str, dict], str]:
    env = environment()
    fp = fingerprint(env)
    records = json.loads(RECORDS.read_text())
    if fp in records:
        return records[fp]["hashes"], f"recorded for {env}"
    cached = _cache_file(fp)
    try:
        return json.loads(cached.read_text()), f"computed earlier from {BEFORE_THE_MOVES} ({cached})"
    except (OSError, ValueError):
        pass
    hashes = hashes_before_the_moves()
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(hashes))
        os.replace(tmp, cached)
    except OSError:
        pass  # an unwritable cache only costs the next run a minute
    return hashes, f"computed now from {BEFORE_THE_MOVES}"


@pytest.fixture(scope="module")
def reference() -> tuple[dict[str, dict], str]:
    if not MBM.is_dir():
        pytest.fail(f"the MotionBenchMaker problems are missing: {MBM}")
    return _reference()


def current_result(scene: str, pid: int, problems: dict) -> tuple[str, str | None]:
    space = ArmSpace(problems[pid].robot, problems[pid].scene, field="python")
    plan = mp.plan_mbm(MBM / f"{scene}.json", pid, "apf-rrt-connect", seed=pid, space=space,
                       budget=mp.Budget(time_limit=None, max_iterations=MAX_ITERATIONS),
                       time_parameterization=None, playback=None)
    return plan.status.name, path_hash(plan.result.path)


@pytest.mark.parametrize("scene", SCENES)
def test_seeded_paths_are_those_of_the_code_before_the_moves(scene, reference):
    hashes, source = reference
    problems = {p.id: p for p in load_mbm_problems(MBM / f"{scene}.json")}
    for pid in PROBLEM_IDS:
        key = f"{scene}#{pid}"
        status, digest = current_result(scene, pid, problems)
        assert status == hashes[key]["status"], f"{key}: reference {source}"
        assert digest == hashes[key]["sha256"], f"{key}: reference {source}"


def test_the_reference_has_every_query_and_solves_most(reference):
    hashes, _ = reference
    assert set(hashes) == {f"{s}#{i}" for s in SCENES for i in PROBLEM_IDS}
    assert sum(h["status"] == "SOLVED" and h["sha256"] is not None for h in hashes.values()) >= 30


if __name__ == "__main__":
    env = environment()
    records = json.loads(RECORDS.read_text()) if RECORDS.exists() else {}
    records[fingerprint(env)] = {"environment": env, "commit": BEFORE_THE_MOVES, "hashes": hashes_before_the_moves()}
    tmp = RECORDS.with_suffix(".tmp")
    tmp.write_text(json.dumps(records, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, RECORDS)
    print(f"recorded {fingerprint(env)}: {env}")
