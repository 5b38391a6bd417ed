"""Assertions and fixtures for users' own pytest suites of robot-cell motions.

Each ``assert_*`` function raises :class:`CheckFailedError` (an
``AssertionError``, so pytest reports it as a test failure) whose message says
*where* the check failed (waypoint, segment and how far along it, joint, time)
and *why* (the colliding pair, the value and the limit). The ``find_*``
functions do the same checks and return the :class:`Violation` records instead
of raising; regression suites (:mod:`manip_planner.suite`, the layer above) use them.
This package imports nothing of :mod:`manip_planner.suite`.

Example ``conftest.py`` / test module::

    from manip_planner.testing import (assert_min_clearance, assert_path_valid, assert_trajectory_within_limits,
                                       make_cell_fixture)

    panda_shelf = make_cell_fixture("panda", "shelf")      # built once per test session

    def test_home_to_low_left(panda_shelf):
        plan = panda_shelf.plan("home", "low_left", seed=0, time_limit=2.0)
        assert plan.solved, plan.message
        assert_path_valid(panda_shelf.space, plan.path, resolution=0.01)
        assert_min_clearance(panda_shelf.space, plan.path, 0.005)
        assert_trajectory_within_limits(panda_shelf.robot, plan.trajectory)

Units: joint values in rad, resolutions in rad (Euclidean joint-space step),
distances in m, times in s, velocities in rad/s, accelerations in rad/s^2.
"""

from manip_planner.testing.cell import Cell, load_cell, make_cell_fixture
from manip_planner.testing.clearance import (
    ClearanceReport,
    assert_min_clearance,
    find_clearance_violations,
    path_clearance,
)
from manip_planner.testing.motion_checks import (
    assert_playback_ok,
    assert_trajectory_within_limits,
    find_limit_violations,
    find_playback_violations,
)
from manip_planner.testing.path_checks import assert_path_valid, find_path_violations, segment_states
from manip_planner.testing.violations import CheckFailedError, Violation

__all__ = [
    "Cell",
    "CheckFailedError",
    "ClearanceReport",
    "Violation",
    "assert_min_clearance",
    "assert_path_valid",
    "assert_playback_ok",
    "assert_trajectory_within_limits",
    "find_clearance_violations",
    "find_limit_violations",
    "find_path_violations",
    "find_playback_violations",
    "load_cell",
    "make_cell_fixture",
    "path_clearance",
    "segment_states",
]
