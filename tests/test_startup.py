"""The first-use notice (manip_planner/startup.py) and a light ``import manip_planner``."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from pathlib import Path

from manip_planner import startup

ROOT = Path(__file__).resolve().parents[1]


def _messages(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "manip_planner.startup"]


def test_a_long_first_use_logs_the_notice_then_each_step(caplog, monkeypatch):
    monkeypatch.setattr(startup, "NOTICE_AFTER_S", 0.05)
    caplog.set_level(logging.INFO, logger="manip_planner.startup")
    with startup.first_use("panda/shelf") as progress:
        time.sleep(0.2)  # the timer announces meanwhile
        progress.step("spheres ready")
        with startup.first_use("inner") as inner:  # nested blocks stay silent
            inner.step("inner step")
    got = _messages(caplog)
    assert got[0] == f"panda/shelf: {startup.NOTICE} ..."
    assert got[1].startswith("  spheres ready (") and got[-1].startswith("  ready (")
    assert not any("inner" in m for m in got)


def test_a_short_block_says_nothing(caplog):
    caplog.set_level(logging.INFO, logger="manip_planner.startup")
    with startup.first_use("quick") as progress:
        progress.step("done")
    assert _messages(caplog) == []


def test_the_cli_prints_the_notice_to_stderr(capsys, monkeypatch):
    monkeypatch.setattr(startup, "NOTICE_AFTER_S", 0.0)
    startup.install_cli_handler()
    startup.install_cli_handler()  # idempotent: one handler
    try:
        with startup.first_use("x") as progress:
            time.sleep(0.05)
            progress.step("kernels ready")
        err = capsys.readouterr().err.splitlines()
        assert err[0] == f"x: {startup.NOTICE} ..." and err[1].startswith("  kernels ready (")
    finally:
        for h in list(startup.logger.handlers):
            startup.logger.removeHandler(h)
        startup.logger.setLevel(logging.NOTSET)


def test_import_manip_planner_leaves_numba_scipy_mujoco_and_pinocchio_unloaded():
    code = ("import sys, manip_planner as mp; heavy = [m for m in ('numba', 'scipy', 'mujoco', 'pinocchio', "
            "'toppra') if m in sys.modules]; print(heavy); mp.Budget; mp.InvalidParameterError")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    # the lazy names still resolve
    code = "import manip_planner as mp; print(mp.solve.__name__, mp.RRTConnect.__name__, 'Maze2D' in dir(mp))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["solve", "RRTConnect", "True"]


_USED = """
import importlib, json, sys
from numba.core.registry import CPUDispatcher
import manip_planner as mp
from manip_planner import precompile
from manip_planner.spaces.arm import ArmSpace
space = ArmSpace("panda", "shelf")
names = space.named_configurations()
mp.solve(space, names["home"], names["mid_right"], seed=0, budget=mp.Budget(time_limit=None, max_iterations=500))
listed = {(m, n, precompile._signature(t)) for m, n, t, _ in precompile.ENTRIES}
used = set()
for module in [m for m in sys.modules if m.startswith("manip_planner")]:  # every loaded module of ours
    for name, value in vars(sys.modules[module]).items():
        if isinstance(value, CPUDispatcher) and value.__module__ == module:
            used |= {(module, name, tuple(sig)) for sig in value.signatures}
print(json.dumps({"used": len(used), "missing": sorted(str(u) for u in used - listed)}))
"""


def test_the_precompile_list_names_every_kernel_an_arm_space_calls():
    """Every compiled entry point a space and a solve call (in a fresh process), with the argument types they
    call it with, is in precompile.ENTRIES (a kernel missing there still works; it just compiles serially on a
    first use)."""
    import json

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", _USED], env=env, capture_output=True, text=True, check=True,
                         timeout=1200)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["used"] >= 8 and got["missing"] == []


def test_a_cold_space_compiles_its_kernels_in_helpers_and_caches_them(tmp_path):
    """With an empty numba cache, a first ArmSpace leaves every listed kernel in the cache (helpers and this
    process share the work) and plans."""
    code = ("import manip_planner as mp; from manip_planner import precompile; "
            "from manip_planner.spaces.arm import ArmSpace; s = ArmSpace('panda', 'shelf'); "
            "print(all(precompile.is_cached(*e[:3]) for e in precompile.ENTRIES))")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "MANIP_PLANNER_COMPILE_JOBS": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                         timeout=1200)
    assert out.stdout.strip() == "True"
