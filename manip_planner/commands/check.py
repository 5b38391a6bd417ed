"""``manip-planner check``: run a regression suite of arm motions headless, for CI.

Examples::

    manip-planner check scenes/suites/panda_shelf.toml
    manip-planner check my_cell.toml --junit report.xml --rrd failures/
    manip-planner check my_cell.toml --update-golden
    manip-planner check my_cell.toml --query home->slot_3

Prints one line per query (``PASS`` / ``FAIL`` / ``ERROR``, the path length in rad, the planning and
total times in s, and for a failure every reason) and a summary. The suite format is documented in
``docs/suites.md``. Exit codes (see :mod:`manip_planner.commands`): 0 every query passed, 1 a query
failed, 2 bad input (a malformed suite: the message names the file, the line and the field),
130 cancelled.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from manip_planner.commands import (
    EXIT_CANCELLED,
    EXIT_FAILED,
    EXIT_OK,
    cancel_on_sigint,
    check_outputs,
    robot_input_files,
    scene_input_file,
)

#: Seconds after a Ctrl-C after which a query that has not stopped at its next look at the cancel
#: token is interrupted (see :func:`manip_planner.commands.cancel_on_sigint`).
HARD_STOP_S = 0.7


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the ``check`` sub-command."""
    p = sub.add_parser(
        "check",
        help="run a regression suite of arm motions headless (CI); exit 1 if any query fails",
        description=(
            "Run every query of a suite file headless and deterministically (fixed seeds): plan it within its "
            "budget, check the path (collision-free at the suite's resolution, minimum clearance), the trajectory "
            "(joint velocity and acceleration limits) and the MuJoCo playback (no contact, tracking error), and "
            "compare the path length with its golden value. The format is documented in docs/suites.md."
        ),
    )
    p.add_argument("suite", type=Path, metavar="SUITE", help="the suite file (.toml)")
    p.add_argument("--junit", type=Path, metavar="FILE", help="write a JUnit XML report here (one test case per query)")
    p.add_argument("--rrd", type=Path, metavar="DIR",
                   help="write a rerun recording of each failed query into this folder (created if missing)")
    p.add_argument("--update-golden", action="store_true",
                   help="record the path lengths of the queries that pass their other checks as their new "
                        "golden_length in SUITE (nothing else in the file changes)")
    p.add_argument("--query", action="append", metavar="NAME", help="run only this query (repeatable)")
    p.set_defaults(run=run)


def _line(outcome) -> str:
    """One line for a query outcome."""
    tag = "PASS" if outcome.passed else ("ERROR" if outcome.error else ("SKIP" if not outcome.run else "FAIL"))
    parts = [f"{tag:<5} {outcome.name}"]
    if outcome.length is not None:
        parts.append(f"{outcome.length:.4f} rad")
    if "planning_time" in outcome.metrics:
        parts.append(f"plan {outcome.metrics['planning_time']:.2f} s")
    if outcome.run:
        parts.append(f"total {outcome.seconds:.2f} s")
    text = "  ".join(parts)
    if not outcome.passed:
        text += "  -- " + "; ".join(outcome.reasons)
    return text


def _check_outputs(args: argparse.Namespace) -> None:
    """Fail before planning if the report or the recordings cannot be written, or if the report
    would overwrite the suite file.

    Raises:
        OutputError: naming the flag and the reason.
    """
    from manip_planner.atomic import check_output_folder

    check_outputs({"--junit": args.junit}, {"SUITE": args.suite})
    if args.rrd is not None:
        check_output_folder(args.rrd, "--rrd", create=False)


def run(args: argparse.Namespace) -> int:
    """Run ``check``; returns the exit code."""
    from manip_planner.suite import load_suite, record_golden, recording_name, run_suite, write_junit

    _check_outputs(args)
    suite = load_suite(args.suite)
    inputs = {"SUITE": suite.path, **robot_input_files(suite.robot.description, "the suite's robot"),
              **scene_input_file(suite.scene.source, "the suite's scene")}
    check_outputs({"--junit": args.junit}, inputs)  # the report must not replace a file the suite reads
    if args.query:
        for name in args.query:
            suite.query(name)  # unknown names are bad input (exit 2), listed
    selected = len(set(args.query)) if args.query else len(suite.queries)
    if suite.trajectory is not None:  # the trajectory stage's warm-up, before any query runs
        from manip_planner.api import warm_up_trajectory

        warm_up_trajectory(suite.robot, suite.trajectory)
    print(f"suite {suite.name} ({suite.path}): {suite.robot.name} in {suite.scene.name}, planner {suite.planner.kind}, "
          f"{selected} of {len(suite.queries)} queries")

    def progress(outcome) -> None:
        print("  " + _line(outcome), flush=True)

    with cancel_on_sigint(hard_stop_after=HARD_STOP_S) as token:
        report = run_suite(suite, only=args.query, progress=progress, cancel=token,
                           check_golden=not args.update_golden, keep_plans="failed" if args.rrd else "none")
    for o in report.outcomes:
        if not o.run:
            print("  " + _line(o))
    c = report.counts()
    summary = f"{c['passed']} passed, {c['failed']} failed"
    if c["errors"]:
        summary += f", {c['errors']} errors"
    if c["not_run"]:
        summary += f", {c['not_run']} not run"
    print(f"{suite.name}: {summary} ({c['queries']} queries) in {report.seconds:.1f} s"
          + (" -- cancelled" if report.cancelled else ""))

    if args.rrd is not None and report.failed:
        from manip_planner.commands.recording import write_arm_recording

        args.rrd.mkdir(exist_ok=True)
        for o in report.failed:
            if o.plan is None:
                print(f"  no recording of {o.name}: it did not produce a plan")
                continue
            if o.query.kind == "task":
                from manip_planner.commands.recording import write_task_recording

                write_task_recording(o.plan, args.rrd / recording_name(o), spawn=False, out=sys.stdout)
            else:
                write_arm_recording(o.plan, args.rrd / recording_name(o), spawn=False, out=sys.stdout)
    if args.junit is not None:
        write_junit(report, args.junit)
        print(f"wrote {args.junit}")
    if args.update_golden and not report.cancelled:
        changes = record_golden(suite, report)
        for ch in changes:
            old = "(none)" if ch.old is None else f"{ch.old:.4f}"
            extra = " (with golden_tolerance)" if ch.added_tolerance else ""
            print(f"  golden {ch.query}: {old} -> {ch.new:.4f} rad{extra}")
        kept = [o.name for o in report.outcomes if o.run and not o.passed]
        if kept:
            print(f"  golden values kept (the query failed): {', '.join(kept)}")
        print(f"updated {len(changes)} golden values in {suite.path}" if changes else f"golden values unchanged in {suite.path}")
    if report.cancelled:
        return EXIT_CANCELLED
    return EXIT_OK if report.passed else EXIT_FAILED
