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
