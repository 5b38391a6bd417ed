"""Visualisation of planning results as rerun recordings; the only package of manip_planner that imports ``rerun``.

* :mod:`~manip_planner.viz.targets`: where a recording goes (file, spawned viewer, running viewer).
* :mod:`~manip_planner.viz.maze`: maze results (map, trees, paths).
* :mod:`~manip_planner.viz.arm`: arm results (scene, robot, task-space trees and paths, motion, APF forces,
  shapes carried by links), with :mod:`~manip_planner.viz.robot` (geometry and link poses from Pinocchio)
  and :mod:`~manip_planner.viz.obstacles` (obstacle primitives).
* :mod:`~manip_planner.viz.common`: timelines, colours, trees and paths shared by both.
* :mod:`~manip_planner.viz.reading`: reading an ``.rrd`` file back.

Importing this package imports ``rerun``; the planning code never does.
"""

from manip_planner.viz.arm import log_attached_shape, record_arm, record_arm_result
from manip_planner.viz.maze import record_maze, record_maze_runs
from manip_planner.viz.reading import RecordedEntity, read_recording
from manip_planner.viz.targets import (
    RecordingInfo,
    RecordingTarget,
    ViewerUnavailableError,
    display_available,
    headless_fallback,
    open_recording,
)

__all__ = [
    "RecordedEntity",
    "RecordingInfo",
    "RecordingTarget",
    "ViewerUnavailableError",
    "display_available",
    "headless_fallback",
    "log_attached_shape",
    "open_recording",
    "read_recording",
    "record_arm",
    "record_arm_result",
    "record_maze",
    "record_maze_runs",
]
