"""Visualisation of planning results: rerun recordings (:mod:`manip_planner.viz.rerun`).

Importing this package imports ``rerun``; the planning code never does.
"""

from manip_planner.viz.rerun import (
    RecordedEntity,
    RecordingInfo,
    RecordingTarget,
    display_available,
    headless_fallback,
    open_recording,
    read_recording,
    record_arm,
    record_arm_result,
    record_maze,
    record_maze_runs,
)

__all__ = [
    "RecordedEntity",
    "RecordingInfo",
    "RecordingTarget",
    "display_available",
    "headless_fallback",
    "open_recording",
    "read_recording",
    "record_arm",
    "record_arm_result",
    "record_maze",
    "record_maze_runs",
]
