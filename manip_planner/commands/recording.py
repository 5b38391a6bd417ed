"""``--rrd`` / ``--spawn`` of the sub-commands: write rerun recordings of their results.

The recording code itself lives in :mod:`manip_planner.viz`; this module
turns command-line flags into a :class:`~manip_planner.viz.targets.RecordingTarget`,
applies the headless fallback of ``--spawn`` and prints what was written.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from manip_planner.errors import RecordingError

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.bench.maze_study import CaseStats
    from manip_planner.query.result import PlanResult
    from manip_planner.viz.targets import RecordingInfo, RecordingTarget
    from manip_planner.spaces.maze2d import Maze2D

#: File written by ``--spawn`` without ``--rrd`` when there is no display.
DEFAULT_MAZE_RRD = Path("maze_study.rrd")
DEFAULT_PLAN_RRD = Path("plan.rrd")


def check_recording_args(rrd_path: Path | None, spawn: bool = False) -> None:
    """Fail fast, before any planning, if ``--rrd`` cannot be written.

    Raises:
        RecordingError: the folder is missing, the path is a folder, not writable, or not ``.rrd``.
    """
    if rrd_path is None:
        return
    from manip_planner.viz.targets import RecordingTarget

    RecordingTarget(path=Path(rrd_path), spawn=spawn).check()


def _target(rrd_path: Path | None, spawn: bool, default: Path, out: TextIO) -> "RecordingTarget":
    from manip_planner.viz.targets import RecordingTarget, headless_fallback

    if rrd_path is None and not spawn:
        raise RecordingError("nothing to record to: give --rrd PATH and/or --spawn")
    target = RecordingTarget(path=None if rrd_path is None else Path(rrd_path), spawn=spawn)
    target, message = headless_fallback(target, default)
    if message:
        print(f"note: {message}", file=out)
    return target


def _record(write: Callable[["RecordingTarget"], "RecordingInfo"], target: "RecordingTarget", default: Path,
            out: TextIO) -> "RecordingInfo":
    """Run ``write(target)``; if the spawned viewer does not start, write the file instead and say so."""
    from dataclasses import replace

    from manip_planner.viz.targets import ViewerUnavailableError

    try:
        return write(target)
    except ViewerUnavailableError as exc:
        if not target.spawn:
            raise
        path = target.path if target.path is not None else default
        print(f"note: {exc}; writing {path} instead (open it with `rerun {path}`)", file=out)
        return write(replace(target, spawn=False, path=path))


def _report(info: "RecordingInfo", out: TextIO) -> None:
    if info.path is not None:
        print(f"wrote {info.path} ({info.size_bytes / 1e6:.2f} MB, {len(info.entities)} entities, "
              f"{info.seconds:.2f} s)", file=out)
    if info.viewer is not None:
        print(f"streamed the recording to the rerun viewer at {info.viewer}", file=out)


def representative_runs(stats: Sequence["CaseStats"]) -> list[tuple[str, "PlanResult"]]:
    """One result per case and planner: the first solved run, else the first run.

    Returns ``(root, result)`` pairs with roots ``maze/case{n}/{planner}``.
    """
    out = []
    for s in stats:
        if not s.results:
            continue
        chosen = next((r for r in s.results if r.solved), s.results[0])
        out.append((f"maze/case{s.case}/{s.planner}", chosen))
    return out


def write_maze_recording(
    stats: Sequence["CaseStats"],
    rrd_path: Path | None,
    spawn: bool = False,
    *,
    maze: "Maze2D | None" = None,
    out: TextIO | None = None,
) -> "RecordingInfo":
    """Record one run per case and planner of a maze study (see :func:`representative_runs`).

    Args:
        stats: what :func:`~manip_planner.bench.maze_study.run_study` returned.
        rrd_path: ``.rrd`` file to write, or ``None``.
        spawn: open the rerun viewer; without a display this writes ``rrd_path`` (or
            ``maze_study.rrd``) instead and says so.
        maze: the study's maze (default: the packaged ``maze_2d`` scene, as ``run_study`` uses).
        out: where messages go (default stdout).

    Raises:
        RecordingError: the file cannot be written, or the viewer cannot be started.
    """
    from manip_planner.viz.maze import record_maze_runs
    from manip_planner.spaces.maze2d import load_maze

    out = sys.stdout if out is None else out
    runs = representative_runs(stats)
    if not runs:
        raise RecordingError("nothing to record: the study has no runs")
    world = load_maze() if maze is None else maze
    info = _record(lambda t: record_maze_runs(runs, world, target=t), _target(rrd_path, spawn, DEFAULT_MAZE_RRD, out),
                   DEFAULT_MAZE_RRD, out)
    _report(info, out)
    return info


def write_arm_recording(
    plan: Any,
    rrd_path: Path | None,
    spawn: bool = False,
    *,
    out: TextIO | None = None,
    **options: Any,
) -> "RecordingInfo":
    """Record an arm plan (scene, robot, trees, paths, executed motion); see :func:`manip_planner.viz.arm.record_arm`.

    Args:
        plan: what :func:`manip_planner.api.plan` returned.
        rrd_path: ``.rrd`` file to write, or ``None``.
        spawn: open the rerun viewer; without a display this writes ``rrd_path`` (or
            ``plan.rrd``) instead and says so.
        out: where messages go (default stdout).
        options: passed on to ``record_arm`` (e.g. ``force_nodes``).

    Raises:
        RecordingError: the file cannot be written, or the viewer cannot be started.
    """
    from manip_planner.viz.arm import record_arm

    out = sys.stdout if out is None else out
    info = _record(lambda t: record_arm(plan, target=t, **options), _target(rrd_path, spawn, DEFAULT_PLAN_RRD, out),
                   DEFAULT_PLAN_RRD, out)
    _report(info, out)
    return info


DEFAULT_TASK_RRD = Path("task.rrd")


def write_task_recording(result: Any, rrd_path: Path | None, spawn: bool = False, *,
                         out: TextIO | None = None) -> RecordingInfo:
    """Record a task (:func:`manip_planner.viz.task.record_task`) to ``rrd_path`` and/or a spawned viewer.

    Raises:
        RecordingError: the file cannot be written, or the viewer cannot be started.
    """
    from manip_planner.viz.task import record_task

    out = sys.stdout if out is None else out
    info = _record(lambda t: record_task(result, target=t), _target(rrd_path, spawn, DEFAULT_TASK_RRD, out),
                   DEFAULT_TASK_RRD, out)
    _report(info, out)
    return info


__all__ = ["check_recording_args", "representative_runs", "write_arm_recording", "write_maze_recording",
           "write_task_recording"]
