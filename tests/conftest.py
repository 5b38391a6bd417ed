"""Shared fixtures of the planner test suite (helpers live in ``planning_support.py``).

Arm cases are skipped only while ``manip_planner.spaces.arm`` does not exist
(``pytest.importorskip``); once it exists they run like the maze cases.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import planning_support as ps
import pytest
from hypothesis import settings as _hypothesis_settings

from manip_planner import Maze2D, load_maze

# CI runs the property tests on a fixed example sequence, so a red build always reproduces;
# local runs keep drawing new examples (and replay failures from .hypothesis/).
_hypothesis_settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    _hypothesis_settings.load_profile("ci")

MAZE_CASES = {c.id: c for c in ps.maze_cases()}
ARM_CASE_PARAMS = {cid: (family, pid) for cid, family, pid in ps.arm_case_params()}
ALL_CASE_IDS = list(MAZE_CASES) + list(ARM_CASE_PARAMS)
NONTRIVIAL_CASE_IDS = [cid for cid, c in MAZE_CASES.items() if c.nontrivial] + list(ARM_CASE_PARAMS)


def require_arm():
    """Skip while the arm world is not written yet; the module otherwise."""
    return pytest.importorskip("manip_planner.spaces.arm")


def get_case(cid: str) -> ps.Case:
    if cid in MAZE_CASES:
        return MAZE_CASES[cid]
    require_arm()
    return ps.arm_case(*ARM_CASE_PARAMS[cid])


@pytest.fixture(scope="session")
def maze() -> Maze2D:
    """The study maze (scenes/maze_2d.toml). Do not mutate."""
    return load_maze()


@pytest.fixture(params=ALL_CASE_IDS)
def case(request) -> ps.Case:
    """Every world x query of the contract: the maze's study and random queries, and fixed MBM problems."""
    return get_case(request.param)


@pytest.fixture(params=NONTRIVIAL_CASE_IDS)
def nontrivial_case(request) -> ps.Case:
    """Cases whose straight start-goal segment is blocked (so the planner's randomness matters)."""
    return get_case(request.param)


@pytest.fixture(params=list(ps.PLANNERS))
def planner_id(request) -> str:
    return request.param


@dataclass
class ImpossibleQuery:
    """A query without a solution (for budget tests), with the timing slack its world needs (s)."""

    kind: str
    space: object
    start: np.ndarray
    goal: np.ndarray
    slack: float
    #: Largest overshoot of a check budget that a world's granularity explains (state checks).
    check_slack: int


_IMPOSSIBLE_CACHE: dict[str, ImpossibleQuery] = {}


def _arm_impossible() -> ImpossibleQuery:
    """Box problem 1 with a joint-space slab around panda_joint1 = 0 that no path can cross."""
    require_arm()
    base = ps.build_world(("mbm", "box", 1))
    space = ps.slab_arm_space(base, joint=0, lo=-0.25, hi=0.25)
    check = ps.ArmIndependentCheck(base)
    home = np.asarray(base.robot.configurations["home"], dtype=float)
    picks = {}
    for sign in (-1.0, 1.0):
        for mag in np.linspace(0.5, 2.5, 21):
            q = home.copy()
            q[0] = sign * mag
            if check.state_ok(q) and space.is_valid(q):
                picks[sign] = q
                break
    assert set(picks) == {-1.0, 1.0}, "no valid arm configurations on both sides of the slab"
    # slack: the clock is read once per extension; one arm extension (an APF step, a motion check in compiled
    # code that holds the GIL) plus the timer thread's hand-off on a loaded 2-core machine measured up to
    # ~0.06 s. 0.1 s still fails a planner that ignores the token (the budget here is 5 s).
    return ImpossibleQuery("arm", space, picks[-1.0], picks[1.0], slack=0.1, check_slack=5_000)


@pytest.fixture(params=["maze", "arm"])
def impossible(request) -> ImpossibleQuery:
    """An impossible query per world: the maze's goal enclosed by walls; the arm cut by a joint slab."""
    kind = request.param
    if kind not in _IMPOSSIBLE_CACHE:
        if kind == "maze":
            m, s, g = ps.enclosed_goal_maze()
            _IMPOSSIBLE_CACHE[kind] = ImpossibleQuery("maze", m, s, g, slack=0.05, check_slack=200)
        else:
            _IMPOSSIBLE_CACHE[kind] = _arm_impossible()
    return _IMPOSSIBLE_CACHE[kind]


# --------------------------------------------------------------------------- parallel runs
#: Test files that start a local Ray cluster (module fixtures), besides tests marked ``xdist_group("ray")``.
RAY_FILES = frozenset({"test_batch_ray.py", "test_bench_engines.py"})


def pytest_collection_modifyitems(config, items):
    """Groups for ``pytest -n 2 --dist loadgroup`` (the README's test command): a test file stays on one worker,
    so its module fixtures are built once and its tests run in their order; every test that starts Ray shares
    one group, so two Ray clusters never run at once (each would see the other's processes). Without xdist the
    marks do nothing."""
    for item in items:
        if item.get_closest_marker("xdist_group") is not None:
            continue
        name = item.path.name
        item.add_marker(pytest.mark.xdist_group("ray" if name in RAY_FILES else name))


# --------------------------------------------------------------------------- CI: no green skips
# In CI every dependency (mujoco, pinocchio, coal, ompl, ray, the notebook kernel) is installed, so a
# skipped test means one failed to import: the run fails instead of passing with the tests unrun.
def pytest_terminal_summary(terminalreporter, exitstatus, config):
    skipped = terminalreporter.stats.get("skipped", [])
    if os.environ.get("CI") and skipped:
        terminalreporter.write_line(
            f"CI: {len(skipped)} test(s) skipped; in CI a skip means a dependency did not import, so the run fails",
            red=True,
        )


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = reporter.stats.get("skipped", []) if reporter is not None else []
    if os.environ.get("CI") and skipped and exitstatus == 0:
        session.exitstatus = 1
