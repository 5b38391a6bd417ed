"""Regression suites: the motions a robot cell must keep able to do, checked headless in CI.

A suite file (TOML, documented in ``docs/suites.md`` and at the top of the
example suites in ``scenes/suites/``) names a robot, a scene, the planner and
its settings, and a list of queries. Each query is a start and a goal (named
configurations or joint values, rad) plus what must hold:

* it is solved within its time ``budget`` (s, planning and post-processing);
* the final path is collision-free at ``resolution`` (rad) and keeps
  ``min_clearance`` (m) from every obstacle;
* the trajectory keeps to the joint velocity and acceleration limits (within
  ``limit_tolerance``, a fraction);
* its MuJoCo playback has no contact, and its tracking error stays under
  ``max_tracking_error`` (rad);
* optionally, the final path length (rad, joint space) stays within
  ``golden_tolerance`` (a fraction) of ``golden_length``.

The package, one concept a module (each depends only on those above it):

* :mod:`~manip_planner.suite.schema`: the keys, their ranges, and the parsed :class:`Suite`;
* :mod:`~manip_planner.suite.field_lines`: the line of each key in the text (for messages);
* :mod:`~manip_planner.suite.parse`: :func:`load_suite` (every error names the file, the line and the
  field, and lists the valid names or keys);
* :mod:`~manip_planner.suite.evaluate`: :func:`evaluate_plan`, on the checks of :mod:`manip_planner.testing`;
* :mod:`~manip_planner.suite.run`: :func:`run_query` / :func:`run_suite` (fixed seeds, a fresh planning
  space per query) and :func:`assert_query_passes`;
* :mod:`~manip_planner.suite.junit`: :func:`junit_xml` / :func:`write_junit` (junitparser);
* :mod:`~manip_planner.suite.golden`: :func:`record_golden` (tomlkit: only the golden values change);
* :mod:`~manip_planner.suite.pytest_items`: suite files as pytest items (plugin ``manip_planner_pytest``).
"""

from manip_planner.extras import require_extra

require_extra("suite", "manip_planner.suite")

from manip_planner.suite.evaluate import evaluate_plan
from manip_planner.suite.field_lines import FieldLines
from manip_planner.suite.golden import GoldenChange, record_golden, rewrite_golden
from manip_planner.suite.junit import junit_report, junit_xml, write_junit
from manip_planner.suite.parse import load_suite
from manip_planner.suite.run import (
    QueryOutcome,
    SuiteReport,
    assert_query_passes,
    query_failure,
    recording_name,
    run_query,
    run_suite,
)
from manip_planner.suite.schema import (
    DEFAULT_GOLDEN_TOLERANCE,
    EXPECTATION_KEYS,
    Expectations,
    PlannerSpec,
    QuerySpec,
    Suite,
    SuiteFileError,
)

__all__ = [
    "DEFAULT_GOLDEN_TOLERANCE",
    "EXPECTATION_KEYS",
    "Expectations",
    "FieldLines",
    "GoldenChange",
    "PlannerSpec",
    "QueryOutcome",
    "QuerySpec",
    "Suite",
    "SuiteFileError",
    "SuiteReport",
    "assert_query_passes",
    "evaluate_plan",
    "junit_report",
    "junit_xml",
    "load_suite",
    "query_failure",
    "record_golden",
    "recording_name",
    "rewrite_golden",
    "run_query",
    "run_suite",
    "write_junit",
]
