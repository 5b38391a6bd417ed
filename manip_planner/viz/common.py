"""What maze and arm recordings share: timelines, colours, entity paths, trees, paths and the summary.

Timelines:

* ``iteration`` (sequence): the planner iteration at which a tree node was added. Views show every
  row up to the cursor, so scrubbing replays the search. The paths appear at the last iteration.
* ``time`` (duration, s): the executed motion of an arm.

Every ``log_*`` function sends one batched ``send_columns`` call per entity, never one call per node or step.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from manip_planner.errors import InvalidParameterError
from manip_planner.paths import path_length
from manip_planner.query.result import PlanResult, Status, TreeData

#: Sequence timeline of tree growth (planner iterations).
ITERATION_TIMELINE = "iteration"
#: Duration timeline of executed motions (s).
TIME_TIMELINE = "time"

#: RGB colours (0-255).
START_TREE_COLOR = (220, 50, 47)
GOAL_TREE_COLOR = (38, 110, 220)
OTHER_TREE_COLOR = (120, 120, 120)
PATH_COLORS: dict[str, tuple[int, int, int]] = {
    "raw": (140, 140, 140),
    "shortened": (235, 150, 20),
    "smoothed": (30, 170, 60),
}
OBSTACLE_COLOR = (90, 90, 90)
START_COLOR = (220, 50, 47)
GOAL_COLOR = (38, 110, 220)


def entity_path(*parts: str) -> str:
    """The parts joined by ``/`` (empty parts and their slashes dropped)."""
    return "/".join(p.strip("/") for p in parts if p and p.strip("/"))


def packed_colors(rgb: Sequence[int], n: int, alpha: int = 255) -> np.ndarray:
    """``(n,)`` packed 0xRRGGBBAA colours (one per row)."""
    r, g, b = (int(c) for c in rgb)
    return np.full(n, (r << 24) | (g << 16) | (b << 8) | alpha, dtype=np.uint32)


def tree_edges(points: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """``(N, 2, d)`` segments parent->node; the root's segment is degenerate (root->root)."""
    par = np.where(parents < 0, np.arange(len(parents)), parents)
    return np.stack([points[par], points], axis=1)


def iteration_column(values: np.ndarray | Sequence[int]) -> rr.TimeColumn:
    """An ``iteration`` time column."""
    return rr.TimeColumn(ITERATION_TIMELINE, sequence=np.asarray(values, dtype=np.int64))


def row_indexes(iterations: np.ndarray | Sequence[int], at_time_zero: bool) -> list[rr.TimeColumn]:
    """The ``iteration`` column, plus 0 s on the ``time`` timeline for every row if asked."""
    its = np.asarray(iterations, dtype=np.int64).reshape(-1)
    cols = [iteration_column(its)]
    if at_time_zero:
        cols.append(rr.TimeColumn(TIME_TIMELINE, duration=np.zeros(len(its))))
    return cols


def growth_range() -> rrb.VisibleTimeRange:
    """Everything from the start of the search up to the time cursor."""
    return rrb.VisibleTimeRange(
        ITERATION_TIMELINE,
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(seq=0),
    )


def last_iteration(result: PlanResult) -> int:
    """The search's last iteration: where the paths are drawn."""
    last = int(result.iterations)
    for t in result.trees:
        if t.size:
            last = max(last, int(np.max(t.iterations)))
    return last


def result_trees(result: PlanResult) -> Iterator[tuple[str, TreeData, tuple[int, int, int]]]:
    """``(name, tree, colour)`` of each tree: ``start`` (red), ``goal`` (blue), then ``tree<i>`` (grey)."""
    for i, tree in enumerate(result.trees):
        name = ("start", "goal")[i] if i < 2 else f"tree{i}"
        yield name, tree, ((START_TREE_COLOR, GOAL_TREE_COLOR)[i] if i < 2 else OTHER_TREE_COLOR)


def summary_markdown(result: PlanResult, title: str, stage_status: Mapping[str, Status | None] | None = None) -> str:
    """Status, planner, sizes, times (ms) and path lengths of a result, as markdown.

    ``stage_status`` holds the statuses of the stages after planning (``trajectory``, ``playback``;
    ``None`` for a stage that did not run); the headline status is the first failure among them.
    """
    after = {k: v for k, v in (stage_status or {}).items() if v is not None}
    overall = next((s for s in (result.status, *after.values()) if not s.solved), result.status)
    lines = [
        f"# {title}",
        "",
        f"* status: **{overall.value}**" + (f" ({result.message})" if result.message else ""),
        *(f"* {k} stage: {v.value}" for k, v in after.items()),
        f"* planner: {result.planner}, seed {result.seed}",
        f"* iterations: {result.iterations}; tree sizes (start, goal): {', '.join(map(str, result.tree_sizes))}",
        f"* total time: {1e3 * result.total_time:.2f} ms ("
        + ", ".join(f"{k} {1e3 * v:.2f} ms" for k, v in result.stage_times.items())
        + ")",
    ]
    for k, v in result.paths.items():
        lines.append(f"* path {k}: {len(v)} waypoints, length {path_length(v):.3f}")
    lines.append(f"* final path verified: {result.verified}")
    return "\n".join(lines)


def log_tree(
    rec: rr.RecordingStream,
    entity: str,
    tree: TreeData,
    color: Sequence[int],
    *,
    points: np.ndarray | None = None,
    radius: float = 0.08,
    at_time_zero: bool = False,
) -> None:
    """Log a tree as one row per node on the ``iteration`` timeline, in one batched call.

    Each row holds the edge parent->node (``LineStrips2D``/``3D``; the root's edge is
    degenerate) and the node (``Points2D``/``3D``). ``points`` are the drawn positions
    (default ``tree.nodes``; ``(N, 2)`` or ``(N, 3)``, e.g. end-effector positions in m);
    ``radius`` is the line and point radius in the same units. ``at_time_zero`` also puts
    every row at 0 s on the ``time`` timeline, so the tree stays visible while a motion plays.
    """
    pts = np.ascontiguousarray(tree.nodes if points is None else points, dtype=np.float32)
    n = len(pts)
    if n == 0:
        return
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise InvalidParameterError(f"tree points must be (N, 2) or (N, 3), got {pts.shape}")
    segs = tree_edges(pts, np.asarray(tree.parents))
    colors = packed_colors(color, n)
    radii = np.full(n, radius, dtype=np.float32)
    if pts.shape[1] == 2:
        cols = [*rr.LineStrips2D.columns(strips=segs, colors=colors, radii=radii),
                *rr.Points2D.columns(positions=pts, colors=colors, radii=radii * 1.5)]
    else:
        cols = [*rr.LineStrips3D.columns(strips=segs, colors=colors, radii=radii),
                *rr.Points3D.columns(positions=pts, colors=colors, radii=radii * 1.5)]
    rec.send_columns(entity, indexes=row_indexes(tree.iterations, at_time_zero), columns=cols)


def log_path(
    rec: rr.RecordingStream,
    entity: str,
    points: np.ndarray,
    color: Sequence[int],
    *,
    iteration: int,
    radius: float = 0.15,
    line: np.ndarray | None = None,
    at_time_zero: bool = False,
) -> None:
    """Log one path as a single row at ``iteration``: a line strip and its waypoints (2D or 3D).

    ``points`` are the waypoints (``Points2D``/``3D``); the strip goes through ``line``
    (default: the waypoints; e.g. a dense end-effector trace). ``radius`` is in the points' units.
    """
    pts = np.ascontiguousarray(points, dtype=np.float32)
    if len(pts) == 0:
        return
    n = len(pts)
    strip_pts = pts if line is None else np.ascontiguousarray(line, dtype=np.float32)
    two_d = pts.shape[1] == 2
    strips_t = rr.LineStrips2D if two_d else rr.LineStrips3D
    points_t = rr.Points2D if two_d else rr.Points3D
    strip = strips_t.columns(strips=[strip_pts], colors=packed_colors(color, 1), radii=[radius])
    wps = points_t.columns(positions=pts, colors=packed_colors(color, n), radii=np.full(n, radius * 1.6, np.float32))
    cols = [*strip, *wps.partition([n])]
    rec.send_columns(entity, indexes=row_indexes([iteration], at_time_zero), columns=cols)


__all__ = [
    "GOAL_COLOR",
    "GOAL_TREE_COLOR",
    "ITERATION_TIMELINE",
    "OBSTACLE_COLOR",
    "PATH_COLORS",
    "START_COLOR",
    "START_TREE_COLOR",
    "TIME_TIMELINE",
    "entity_path",
    "growth_range",
    "iteration_column",
    "last_iteration",
    "log_path",
    "log_tree",
    "packed_colors",
    "result_trees",
    "row_indexes",
    "summary_markdown",
    "tree_edges",
]
