"""A suite report as JUnit XML, built with junitparser (``manip-planner check --junit``).

One ``<testsuite>`` in ``<testsuites>``, one ``<testcase>`` per query: a failed check is a
``<failure>`` (its message the first reason, its text all of them, its type the first reason's
kind), an exception an ``<error>``, a query not run ``<skipped>``; the measured values are in the
case's ``<system-out>``. Under pytest the same report comes from ``pytest --junitxml`` (see
:mod:`manip_planner.suite.pytest_items`).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from junitparser import Error, Failure, JUnitXml, Skipped, TestCase, TestSuite

from manip_planner.atomic import atomic_open
from manip_planner.suite.run import QueryOutcome, SuiteReport


def _fmt_metric(key: str, value: float) -> str:
    if key in ("seed", "playback_contact_steps"):
        return str(int(value))
    return f"{value:.6g}"


def outcome_lines(outcome: QueryOutcome) -> list[str]:
    """The measured values of a query, one ``key: value`` a line (status, start, goal, length in rad,
    the metrics, then the stage times in s)."""
    o = outcome
    lines = [f"status: {o.status}", f"start: {o.query.start}", f"goal: {o.query.goal}"]
    if o.length is not None:
        lines.append(f"length_rad: {o.length:.6f}")
    lines += [f"{k}: {_fmt_metric(k, v)}" for k, v in o.metrics.items()]
    lines += [f"time_{k}_s: {v:.4f}" for k, v in o.timings.items()]
    return lines


def _case(outcome: QueryOutcome, classname: str) -> TestCase:
    o = outcome
    case = TestCase(o.name, classname, round(o.seconds, 3))
    first = o.reasons[0] if o.reasons else o.status
    if not o.run:
        case.result = [Skipped(o.reasons[0] if o.reasons else "not run")]
    elif o.error:
        error = Error(first, "error")
        error.text = "\n".join(o.reasons + ([o.details] if o.details else []))
        case.result = [error]
    elif not o.passed:
        failure = Failure(first, first.split(":", 1)[0] if o.reasons else o.status)
        failure.text = "\n".join(o.reasons)
        case.result = [failure]
    case.system_out = "\n".join(outcome_lines(o))
    return case


def junit_report(report: SuiteReport) -> JUnitXml:
    """The report as a :class:`junitparser.JUnitXml` (counts from junitparser, the times the run's)."""
    suite = report.suite
    ts = TestSuite(suite.name)
    ts.timestamp = report.started.strftime("%Y-%m-%dT%H:%M:%S")
    for k, v in (("suite_file", str(suite.path)), ("robot", suite.robot.name), ("scene", suite.scene.name),
                 ("planner", suite.planner.kind), ("seed", str(suite.seed))):
        ts.add_property(k, v)
    classname = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"manip_planner.suite.{suite.name}")
    for o in report.outcomes:
        ts.add_testcase(_case(o, classname))
    ts.update_statistics()
    ts.time = round(report.seconds, 3)  # the run's wall time, not only the sum of its cases
    xml = JUnitXml(suite.name)
    xml.add_testsuite(ts)
    xml.update_statistics()
    xml.time = ts.time
    return xml


def junit_xml(report: SuiteReport) -> ET.ElementTree:
    """:func:`junit_report` as an indented :class:`xml.etree.ElementTree.ElementTree`."""
    root = ET.fromstring(junit_report(report).tostring())
    ET.indent(root)
    return ET.ElementTree(root)


def write_junit(report: SuiteReport, path: str | Path) -> Path:
    """Write :func:`junit_xml` of ``report`` to ``path`` (UTF-8, with an XML declaration), atomically."""
    p = Path(path)
    with atomic_open(p, "wb") as fh:
        junit_xml(report).write(fh, encoding="utf-8", xml_declaration=True)
    return p


__all__ = ["junit_report", "junit_xml", "outcome_lines", "write_junit"]
