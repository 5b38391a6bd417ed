"""``manip-planner task FILE``: run a task file (stages one after another; pick and place as one call).

Examples::

    manip-planner task tasks/pick_place.toml --rrd out/task.rrd --json out/task.json
    manip-planner task pick_place --playback kinematic

Prints one line per stage (its status, time and, for a failure, why) and the playback's contacts; exit
code 0 when every stage succeeded and the playback touched nothing but allowed contacts, 1 when a stage
failed (the stages before it are kept in ``--json``), 2 bad input (a malformed file, an unknown name).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from manip_planner.atomic import write_text
from manip_planner.commands import EXIT_FAILED, EXIT_OK, check_outputs


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the ``task`` sub-command."""
    p = sub.add_parser(
        "task",
        help="run a task file: planned and Cartesian stages, attach and detach",
        description="Run the stages of a task file (format: manip_planner/tasks/load.py) one after "
        "another, each from where the last ended; time them, play them back in MuJoCo.",
    )
    p.add_argument("file", help="a task file (.toml) or the name of one in tasks/")
    p.add_argument("--playback", choices=("pd", "kinematic", "none"), default="pd", help="MuJoCo playback (default pd)")
    p.add_argument("--json", type=Path, help="write the result (per stage, with paths) as JSON here")
    p.add_argument("--rrd", type=Path, help="write a rerun recording of the whole task here")
    p.add_argument("--spawn", action="store_true", help="open the rerun viewer with the recording")
    p.set_defaults(run=run)


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def run(args: argparse.Namespace) -> int:
    """Run ``task``; returns the exit code."""
    from manip_planner.execution.playback import KinematicPlayback, PDPlayback
    from manip_planner.tasks import load_task, run_task

    check_outputs(
        {"--json": args.json, "--rrd": args.rrd},
        {"FILE": Path(args.file) if str(args.file).endswith(".toml") else None},
    )
    if args.rrd is not None or args.spawn:
        from manip_planner.commands.recording import check_recording_args

        check_recording_args(args.rrd, args.spawn)
    task = load_task(args.file)
    modes: dict[str, PDPlayback | KinematicPlayback | None] = {"pd": PDPlayback(), "kinematic": KinematicPlayback(),
                                                                "none": None}
    playback = modes[args.playback]
    result = run_task(task, playback=playback)
    print(
        f"task {task.name!r} ({task.robot} in {task.scene}): "
        f"{'solved' if result.solved else 'failed at stage ' + repr(result.failed)}"
    )
    for s in result.stages:
        extra = "" if s.trajectory is None else f", {s.trajectory.duration:.2f} s of motion"
        print(
            f"  {s.name} ({s.kind}): {'ok' if s.solved else 'FAILED'} in {1000 * s.time:.0f} ms{extra}"
            + (f"; {s.message}" if s.message else "")
        )
    if result.trajectory is not None:
        print(f"  trajectory: {result.trajectory.duration:.2f} s")
    pb = result.playback
    if pb is not None:
        print(
            f"  playback ({pb.mode}): max tracking error {pb.max_tracking_error:.2e} rad, obstacle contact steps "
            f"{pb.obstacle_contacts}, allowed contact steps {pb.allowed_contacts}"
        )
    if args.json is not None:
        write_text(args.json, json.dumps(_clean(result.summary()), indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.rrd is not None or args.spawn:
        from manip_planner.commands.recording import write_task_recording

        write_task_recording(result, args.rrd, spawn=args.spawn)
    if not result.solved or (pb is not None and not pb.collision_free):
        return EXIT_FAILED
    return EXIT_OK


__all__ = ["add_parser", "run"]
