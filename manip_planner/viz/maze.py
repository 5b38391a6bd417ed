"""Rerun recordings of 2D maze results: the map, both trees growing over ``iteration``, every path stage.

Entity layout of a maze result under ``root`` (default ``maze``)::

    root                      Transform3D (static): y up on screen, data in map units
    root/world/bounds         Boxes2D: the map, (0, 0) .. (width, height)
    root/world/circles        Ellipses2D: circle obstacles
    root/world/rectangles     Boxes2D: rectangle obstacles
    root/start, root/goal     Points2D
    root/tree/start           one row per node (red): LineStrips2D parent->node, Points2D node
    root/tree/goal            the same for the goal tree (blue)
    root/path/<stage>         one row per stage of ``result.paths`` ("raw", "shortened", "smoothed" green)
    root/summary              TextDocument: status, times, sizes, lengths
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from manip_planner.errors import InvalidParameterError
from manip_planner.query.result import PlanResult
from manip_planner.viz.common import (
    GOAL_COLOR,
    OBSTACLE_COLOR,
    PATH_COLORS,
    START_COLOR,
    entity_path,
    growth_range,
    last_iteration,
    log_path,
    log_tree,
    result_trees,
    summary_markdown,
)
from manip_planner.viz.targets import RecordingInfo, RecordingTarget, open_recording, recording_info

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.spaces.maze2d import Maze2D


def log_maze_world(rec: rr.RecordingStream, maze: Maze2D, root: str = "maze") -> list[str]:
    """Log the map and its obstacles (static) under ``root``. Returns the entity paths logged."""
    out = []
    rec.log(
        root,
        rr.Transform3D(translation=[0.0, maze.height, 0.0], scale=[1.0, -1.0, 1.0]),
        static=True,
    )
    out.append(root)
    e = entity_path(root, "world/bounds")
    rec.log(e, rr.Boxes2D(mins=[[0.0, 0.0]], sizes=[[maze.width, maze.height]], colors=[OBSTACLE_COLOR],
                          radii=0.08), static=True)
    out.append(e)
    if maze.circles:
        e = entity_path(root, "world/circles")
        centers = np.array([[c.x, c.y] for c in maze.circles])
        radii = np.array([c.radius for c in maze.circles])
        rec.log(e, rr.Ellipses2D(centers=centers, half_sizes=np.stack([radii, radii], axis=1),
                                 colors=[OBSTACLE_COLOR], line_radii=0.12), static=True)
        out.append(e)
    if maze.rectangles:
        e = entity_path(root, "world/rectangles")
        mins = np.array([[r.x_min, r.y_min] for r in maze.rectangles])
        maxs = np.array([[r.x_max, r.y_max] for r in maze.rectangles])
        rec.log(e, rr.Boxes2D(mins=mins, sizes=maxs - mins, colors=[OBSTACLE_COLOR], radii=0.12), static=True)
        out.append(e)
    return out


def log_maze_result(rec: rr.RecordingStream, result: PlanResult, maze: Maze2D, root: str = "maze") -> list[str]:
    """Log the world, endpoints, both trees, every path stage and a summary of one maze result under ``root``.

    Returns the entity paths logged.
    """
    out = log_maze_world(rec, maze, root)
    for name, q, color in (("start", result.start, START_COLOR), ("goal", result.goal, GOAL_COLOR)):
        e = entity_path(root, name)
        rec.log(e, rr.Points2D([np.asarray(q, dtype=float)[:2]], colors=[color], radii=0.5, labels=[name]), static=True)
        out.append(e)
    for tname, tree, color in result_trees(result):
        e = entity_path(root, "tree", tname)
        log_tree(rec, e, tree, color, radius=0.06)
        out.append(e)
    last = last_iteration(result)
    for stage, pts in result.paths.items():
        e = entity_path(root, "path", stage)
        width = 0.25 if stage == "smoothed" else 0.15
        log_path(rec, e, pts, PATH_COLORS.get(stage, (0, 0, 0)), iteration=last, radius=width)
        out.append(e)
    e = entity_path(root, "summary")
    rec.log(e, rr.TextDocument(summary_markdown(result, root), media_type="text/markdown"), static=True)
    out.append(e)
    return out


def _maze_view(root: str, name: str) -> rrb.Spatial2DView:
    parent = "/" + root.rsplit("/", 1)[0] if "/" in root else "/"
    return rrb.Spatial2DView(origin=parent, contents=[f"/{root}/**"], name=name, time_ranges=growth_range())


def maze_blueprint(roots: Sequence[str], names: Sequence[str] | None = None) -> rrb.Blueprint:
    """One 2D view per maze result root, in a grid, each showing the trees grown up to the cursor."""
    names = list(names) if names is not None else list(roots)
    views = [_maze_view(r, n) for r, n in zip(roots, names, strict=True)]
    return rrb.Blueprint(rrb.Grid(*views), collapse_panels=False)


def record_maze(
    result: PlanResult,
    maze: Maze2D,
    *,
    target: RecordingTarget,
    root: str = "maze",
) -> RecordingInfo:
    """Write one maze result (world, both trees growing over ``iteration``, the paths) to ``target``.

    Raises:
        RecordingError: the file cannot be written or the viewer cannot be reached.
    """
    return record_maze_runs([(root, result)], maze, target=target)


def record_maze_runs(
    runs: Sequence[tuple[str, PlanResult]] | Mapping[str, PlanResult],
    maze: Maze2D,
    *,
    target: RecordingTarget,
) -> RecordingInfo:
    """Write several maze results into one recording, each under its own root (e.g. ``maze/case1/apf-rrt-connect``).

    Args:
        runs: ``(root, result)`` pairs (or a mapping root -> result); roots must be distinct.
        maze: the world they were planned in.
        target: where to write.
    """
    items = list(runs.items()) if isinstance(runs, Mapping) else list(runs)
    roots = [r.strip("/") for r, _ in items]
    if len(set(roots)) != len(roots):
        raise InvalidParameterError(f"maze recording roots must be distinct, got {roots}")
    if not items:
        raise InvalidParameterError("nothing to record: no results given")
    t0 = time.perf_counter()
    entities: list[str] = []
    with open_recording(target, maze_blueprint(roots), name="maze") as rec:
        for root, (_, result) in zip(roots, items, strict=True):
            entities += log_maze_result(rec, result, maze, root)
    return recording_info(target, entities, t0)


__all__ = ["log_maze_result", "log_maze_world", "maze_blueprint", "record_maze", "record_maze_runs"]
