"""Rerun recordings of planning results: trees, paths and executed motions.

This is the only module of manip_planner that imports ``rerun``; the planners,
worlds and post-processing never do. A recording is written from finished
results (nothing here runs during planning), in batched columns: one
``send_columns`` call per entity, never one call per node or per step.

Where a recording goes is a :class:`RecordingTarget`: an ``.rrd`` file, a
viewer spawned for it, a viewer already running (gRPC URL), or a file and a
viewer at once.

Timelines:

* ``iteration`` (sequence): the planner iteration at which a tree node was
  added. Views show every row up to the cursor, so scrubbing replays the
  search. The paths appear at the last iteration.
* ``time`` (duration, s): the executed motion of an arm.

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

The arm layout is documented at :func:`record_arm`.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from manip_planner.atomic import atomic_path, check_output_path
from manip_planner.errors import InvalidParameterError, OutputError, RecordingError
from manip_planner.result import PlanResult, TreeData, path_length

if TYPE_CHECKING:  # pragma: no cover
    import pyarrow as pa

    from manip_planner.worlds.maze2d import Maze2D

#: Sequence timeline of tree growth (planner iterations).
ITERATION_TIMELINE = "iteration"
#: Duration timeline of executed motions (s).
TIME_TIMELINE = "time"

#: RGB colours (0-255).
START_TREE_COLOR = (220, 50, 47)
GOAL_TREE_COLOR = (38, 110, 220)
PATH_COLORS: dict[str, tuple[int, int, int]] = {
    "raw": (140, 140, 140),
    "shortened": (235, 150, 20),
    "smoothed": (30, 170, 60),
}
OBSTACLE_COLOR = (90, 90, 90)
START_COLOR = (220, 50, 47)
GOAL_COLOR = (38, 110, 220)
FORCE_COLOR = (200, 60, 200)

#: Default gRPC URL of a running viewer (rerun's own default).
DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
_URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


# ---------------------------------------------------------------------------------------------- targets
class ViewerUnavailableError(RecordingError):
    """No rerun viewer could be reached or started (nothing listens at the URL, or the spawned viewer died)."""


@dataclass(frozen=True)
class RecordingTarget:
    """Where a recording goes. At least one of ``path``, ``spawn`` and ``url`` must be set.

    Attributes:
        path: write an ``.rrd`` file here (its folder must exist).
        spawn: start a rerun viewer and stream to it (needs a display; see :func:`headless_fallback`).
        url: stream to a viewer that is already running, e.g. ``rerun+http://127.0.0.1:9876/proxy``.
        port: port of a spawned viewer.
        application_id: the recording's application id (the viewer groups recordings by it).
    """

    path: Path | None = None
    spawn: bool = False
    url: str | None = None
    port: int = 9876
    application_id: str = "manip_planner"

    def __post_init__(self) -> None:
        if self.path is not None:
            object.__setattr__(self, "path", Path(self.path))
        if self.path is None and not self.spawn and self.url is None:
            raise InvalidParameterError("a RecordingTarget needs a path, spawn=True or a viewer url")
        if self.spawn and self.url is not None:
            raise InvalidParameterError("give either spawn=True or a url of a running viewer, not both")
        if self.url is not None and not self.url.startswith(_URL_SCHEMES):
            raise InvalidParameterError(
                f"viewer url must start with one of {', '.join(_URL_SCHEMES)} (e.g. {DEFAULT_VIEWER_URL}), got {self.url!r}"
            )

    @classmethod
    def file(cls, path: str | os.PathLike[str], **kw: Any) -> "RecordingTarget":
        """Save to an ``.rrd`` file."""
        return cls(path=Path(path), **kw)

    @classmethod
    def viewer(cls, *, path: str | os.PathLike[str] | None = None, **kw: Any) -> "RecordingTarget":
        """Spawn a viewer (and also save to ``path`` if given)."""
        return cls(path=None if path is None else Path(path), spawn=True, **kw)

    @classmethod
    def connect(cls, url: str = DEFAULT_VIEWER_URL, **kw: Any) -> "RecordingTarget":
        """Stream to a viewer that is already running at ``url``."""
        return cls(url=url, **kw)

    def check(self) -> None:
        """Raise :class:`RecordingError` now if the file cannot be written (before any work is done).

        Checks that the folder exists and is a writable folder, that the path is not a
        folder, that an existing file may be overwritten, and that the name ends in ``.rrd``.
        """
        if self.path is None:
            return
        p = self.path
        if p.suffix != ".rrd":
            raise RecordingError(f"recording path {p} must end in .rrd (rerun's file format)")
        folder = p.parent if str(p.parent) else Path(".")
        if not folder.exists():
            raise RecordingError(f"cannot write recording {p}: folder {folder} does not exist")
        if not folder.is_dir():
            raise RecordingError(f"cannot write recording {p}: {folder} is not a folder")
        if p.is_dir():
            raise RecordingError(f"cannot write recording {p}: it is a folder")
        if p.exists() and not os.access(p, os.W_OK):
            raise RecordingError(f"cannot write recording {p}: the file is not writable")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise RecordingError(f"cannot write recording {p}: folder {folder} is not writable")
        try:
            check_output_path(p, "recording")  # a real write test (read-only file systems, root), not a device
        except OutputError as exc:
            raise RecordingError(str(exc).removeprefix("recording: ")) from None


@dataclass(frozen=True)
class RecordingInfo:
    """What a ``record_*`` call wrote.

    Attributes:
        path: the ``.rrd`` file written, or ``None`` when only streamed to a viewer.
        entities: the entity paths logged (without the leading ``/``).
        seconds: wall time of logging and writing, s.
        viewer: the viewer URL streamed to, if any.
    """

    path: Path | None
    entities: tuple[str, ...]
    seconds: float
    viewer: str | None = None

    @property
    def size_bytes(self) -> int:
        """Size of the written file in bytes (0 without a file)."""
        return self.path.stat().st_size if self.path is not None and self.path.exists() else 0


def display_available() -> bool:
    """True when a viewer window can open: always on macOS and Windows, on Linux with X11 or Wayland."""
    if sys.platform.startswith(("darwin", "win")):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("WAYLAND_SOCKET"))


def headless_fallback(target: RecordingTarget, default_path: str | os.PathLike[str]) -> tuple[RecordingTarget, str | None]:
    """Turn a spawn target into a file target when no display is available.

    Returns the target to use and a message for the user (``None`` when nothing changed).
    The file is ``target.path`` if set, else ``default_path``.
    """
    if not target.spawn or display_available():
        return target, None
    path = target.path if target.path is not None else Path(default_path)
    msg = (
        f"no display (DISPLAY/WAYLAND_DISPLAY unset): cannot spawn the rerun viewer; "
        f"writing {path} instead (open it with `rerun {path}`)"
    )
    return replace(target, spawn=False, path=Path(path)), msg


def _viewer_executable() -> str | None:
    """The ``rerun`` viewer next to this interpreter (a venv that is not activated), else on PATH."""
    exe = "rerun.exe" if sys.platform.startswith("win") else "rerun"
    local = Path(sys.executable).parent / exe
    if local.is_file():
        return str(local)
    return shutil.which("rerun")


def _probe_viewer(url: str, timeout_s: float = 1.0) -> None:
    """Raise :class:`RecordingError` unless something listens at the host and port of ``url``."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(url.replace("rerun+", "", 1).replace("rerun://", "http://", 1))
    host = parts.hostname or "127.0.0.1"
    port = parts.port or (443 if parts.scheme == "https" else 9876)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ViewerUnavailableError(
            f"no rerun viewer reachable at {url} ({exc}); start one with `rerun` or use a file or spawn target"
        ) from None


@contextmanager
def open_recording(
    target: RecordingTarget,
    blueprint: rrb.Blueprint | None = None,
    *,
    name: str | None = None,
) -> Iterator[rr.RecordingStream]:
    """A fresh :class:`rerun.RecordingStream` connected to ``target``; flushed and closed on exit.

    The file is complete (footer written) when the ``with`` block ends; it is written under a
    temporary name and replaces ``target.path`` only then, so an exception inside the block
    leaves an existing recording as it was.

    Raises:
        RecordingError: the file cannot be written, or the viewer cannot be spawned.
    """
    target.check()
    with contextlib.ExitStack() as stack:
        # the file is written under a temporary name in the same folder and moved over the target
        # only once complete, so an error or a full disk never leaves a truncated recording
        tmp = None if target.path is None else stack.enter_context(atomic_path(target.path, suffix=".rrd"))
        with _open_stream(target, blueprint, name, tmp) as rec:
            yield rec


@contextmanager
def _open_stream(target: RecordingTarget, blueprint: rrb.Blueprint | None, name: str | None,
                 file_path: Path | None) -> Iterator[rr.RecordingStream]:
    rec = rr.RecordingStream(target.application_id, recording_id=uuid.uuid4(), send_properties=True)
    sinks: list[Any] = []
    if file_path is not None:
        sinks.append(rr.FileSink(str(file_path)))
    url = target.url
    if target.spawn:
        exe = _viewer_executable()
        if exe is None:
            raise RecordingError("cannot spawn the rerun viewer: no `rerun` executable found next to Python or on PATH")
        try:
            rr.spawn(port=target.port, connect=False, executable_path=exe, recording=rec)
        except Exception as exc:  # rerun raises RuntimeError with its own explanation
            raise ViewerUnavailableError(f"cannot spawn the rerun viewer: {exc}") from None
        url = f"rerun+http://127.0.0.1:{target.port}/proxy"
        try:
            _probe_viewer(url)  # rerun's spawn waits for the port; nothing there means the viewer died
        except ViewerUnavailableError:
            raise ViewerUnavailableError(
                f"the spawned rerun viewer did not start (no graphics, or DISPLAY set but unusable?); "
                f"nothing listens at {url}"
            ) from None
    if url is not None:
        if not target.spawn:
            _probe_viewer(url)
        sinks.append(rr.GrpcSink(url))
    try:
        rec.set_sinks(*sinks, default_blueprint=blueprint)
    except Exception as exc:  # rerun raises RuntimeError (e.g. "Failed to create file: ...")
        where = f"write recording {target.path}" if target.path is not None else f"stream to the viewer at {url}"
        raise RecordingError(f"cannot {where}: {exc}") from None
    if name:
        rec.send_recording_name(name)
    try:
        yield rec
    finally:
        try:
            rec.flush(timeout_sec=30.0)
        except Exception as exc:  # rerun raises RuntimeError when a sink cannot deliver
            raise RecordingError(f"cannot deliver the recording to {url or target.path}: {exc}") from None
        finally:
            rec.disconnect()


# ---------------------------------------------------------------------------------------------- helpers
def _ent(*parts: str) -> str:
    return "/".join(p.strip("/") for p in parts if p and p.strip("/"))


def _rgba(rgb: Sequence[int], n: int, alpha: int = 255) -> np.ndarray:
    """``(n,)`` packed 0xRRGGBBAA colours (one per row)."""
    r, g, b = (int(c) for c in rgb)
    return np.full(n, (r << 24) | (g << 16) | (b << 8) | alpha, dtype=np.uint32)


def _edges(points: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """``(N, 2, d)`` segments parent->node; the root's segment is degenerate (root->root)."""
    par = np.where(parents < 0, np.arange(len(parents)), parents)
    return np.stack([points[par], points], axis=1)


def _seq(values: np.ndarray | Sequence[int]) -> rr.TimeColumn:
    """An ``iteration`` time column."""
    return rr.TimeColumn(ITERATION_TIMELINE, sequence=np.asarray(values, dtype=np.int64))


def _indexes(iterations: np.ndarray | Sequence[int], at_time_zero: bool) -> list[rr.TimeColumn]:
    """The ``iteration`` column, plus 0 s on the ``time`` timeline for every row if asked."""
    its = np.asarray(iterations, dtype=np.int64).reshape(-1)
    cols = [_seq(its)]
    if at_time_zero:
        cols.append(rr.TimeColumn(TIME_TIMELINE, duration=np.zeros(len(its))))
    return cols


def _last_iteration(result: PlanResult) -> int:
    last = int(result.iterations)
    for t in result.trees:
        if t.size:
            last = max(last, int(np.max(t.iterations)))
    return last


def _summary_markdown(result: PlanResult, title: str) -> str:
    lines = [
        f"# {title}",
        "",
        f"* status: **{result.status.value}**" + (f" ({result.message})" if result.message else ""),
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


def _tree_names(result: PlanResult) -> list[str]:
    names = ["start", "goal"]
    return [names[i] if i < 2 else f"tree{i}" for i in range(len(result.trees))]


# ---------------------------------------------------------------------------------------------- maze
def log_maze_world(rec: rr.RecordingStream, maze: "Maze2D", root: str = "maze") -> list[str]:
    """Log the map and its obstacles (static) under ``root``. Returns the entity paths logged."""
    out = []
    rec.log(
        root,
        rr.Transform3D(translation=[0.0, maze.height, 0.0], scale=[1.0, -1.0, 1.0]),
        static=True,
    )
    out.append(root)
    e = _ent(root, "world/bounds")
    rec.log(e, rr.Boxes2D(mins=[[0.0, 0.0]], sizes=[[maze.width, maze.height]], colors=[OBSTACLE_COLOR],
                          radii=0.08), static=True)
    out.append(e)
    if maze.circles:
        e = _ent(root, "world/circles")
        centers = np.array([[c.x, c.y] for c in maze.circles])
        radii = np.array([c.radius for c in maze.circles])
        rec.log(e, rr.Ellipses2D(centers=centers, half_sizes=np.stack([radii, radii], axis=1),
                                 colors=[OBSTACLE_COLOR], line_radii=0.12), static=True)
        out.append(e)
    if maze.rectangles:
        e = _ent(root, "world/rectangles")
        mins = np.array([[r.x_min, r.y_min] for r in maze.rectangles])
        maxs = np.array([[r.x_max, r.y_max] for r in maze.rectangles])
        rec.log(e, rr.Boxes2D(mins=mins, sizes=maxs - mins, colors=[OBSTACLE_COLOR], radii=0.12), static=True)
        out.append(e)
    return out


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
    segs = _edges(pts, np.asarray(tree.parents))
    colors = _rgba(color, n)
    radii = np.full(n, radius, dtype=np.float32)
    if pts.shape[1] == 2:
        cols = [*rr.LineStrips2D.columns(strips=segs, colors=colors, radii=radii),
                *rr.Points2D.columns(positions=pts, colors=colors, radii=radii * 1.5)]
    else:
        cols = [*rr.LineStrips3D.columns(strips=segs, colors=colors, radii=radii),
                *rr.Points3D.columns(positions=pts, colors=colors, radii=radii * 1.5)]
    rec.send_columns(entity, indexes=_indexes(tree.iterations, at_time_zero), columns=cols)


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
    strip = strips_t.columns(strips=[strip_pts], colors=_rgba(color, 1), radii=[radius])
    wps = points_t.columns(positions=pts, colors=_rgba(color, n), radii=np.full(n, radius * 1.6, np.float32))
    cols = [*strip, *wps.partition([n])]
    rec.send_columns(entity, indexes=_indexes([iteration], at_time_zero), columns=cols)


def log_maze_result(rec: rr.RecordingStream, result: PlanResult, maze: "Maze2D", root: str = "maze") -> list[str]:
    """Log the world, endpoints, both trees, every path stage and a summary of one maze result under ``root``.

    Returns the entity paths logged.
    """
    out = log_maze_world(rec, maze, root)
    for name, q, color in (("start", result.start, START_COLOR), ("goal", result.goal, GOAL_COLOR)):
        e = _ent(root, name)
        rec.log(e, rr.Points2D([np.asarray(q, dtype=float)[:2]], colors=[color], radii=0.5, labels=[name]), static=True)
        out.append(e)
    for tname, tree, color in zip(_tree_names(result), result.trees, (START_TREE_COLOR, GOAL_TREE_COLOR, (120, 120, 120))):
        e = _ent(root, "tree", tname)
        log_tree(rec, e, tree, color, radius=0.06)
        out.append(e)
    last = _last_iteration(result)
    for stage, pts in result.paths.items():
        e = _ent(root, "path", stage)
        width = 0.25 if stage == "smoothed" else 0.15
        log_path(rec, e, pts, PATH_COLORS.get(stage, (0, 0, 0)), iteration=last, radius=width)
        out.append(e)
    e = _ent(root, "summary")
    rec.log(e, rr.TextDocument(_summary_markdown(result, root), media_type="text/markdown"), static=True)
    out.append(e)
    return out


def _growth_range() -> rrb.VisibleTimeRange:
    """Everything from the start of the search up to the time cursor."""
    return rrb.VisibleTimeRange(
        ITERATION_TIMELINE,
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(seq=0),
    )


def _maze_view(root: str, name: str) -> rrb.Spatial2DView:
    parent = "/" + root.rsplit("/", 1)[0] if "/" in root else "/"
    return rrb.Spatial2DView(origin=parent, contents=[f"/{root}/**"], name=name, time_ranges=_growth_range())


def maze_blueprint(roots: Sequence[str], names: Sequence[str] | None = None) -> rrb.Blueprint:
    """One 2D view per maze result root, in a grid, each showing the trees grown up to the cursor."""
    names = list(names) if names is not None else list(roots)
    views = [_maze_view(r, n) for r, n in zip(roots, names)]
    return rrb.Blueprint(rrb.Grid(*views), collapse_panels=False)


def record_maze(
    result: PlanResult,
    maze: "Maze2D",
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
    maze: "Maze2D",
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
        for root, (_, result) in zip(roots, items):
            entities += log_maze_result(rec, result, maze, root)
    return _info(target, entities, t0)


def _info(target: RecordingTarget, entities: list[str], t0: float) -> RecordingInfo:
    url = target.url
    if target.spawn:
        url = f"rerun+http://127.0.0.1:{target.port}/proxy"
    return RecordingInfo(target.path, tuple(entities), time.perf_counter() - t0, url)


# ---------------------------------------------------------------------------------------------- arm
@dataclass(frozen=True)
class _Geom:
    """One URDF ``<collision>`` element: its link, origin in the link frame and shape."""

    link: str
    xyz: np.ndarray
    rpy: np.ndarray
    kind: str  # "mesh", "box", "cylinder", "sphere"
    mesh: Path | None = None
    scale: np.ndarray | None = None
    size: np.ndarray | None = None  # box full sizes (m)
    radius: float = 0.0
    length: float = 0.0


def robot_geometry(robot: Any) -> list[_Geom]:
    """The collision geometry of ``robot`` (a :class:`manip_planner.robots.Robot`), read from its prepared URDF.

    Mesh paths are absolute (the Robot's URDF has them resolved); rerun reads the STL
    files directly. Only links in ``robot.links`` are returned.
    """
    import xml.etree.ElementTree as ET

    root = ET.fromstring(robot.urdf_xml)
    wanted = set(robot.links)
    out: list[_Geom] = []
    for link in root.findall("link"):
        name = link.get("name", "")
        if name not in wanted:
            continue
        for col in link.findall("collision"):
            origin = col.find("origin")
            xyz = np.fromstring(origin.get("xyz", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
            rpy = np.fromstring(origin.get("rpy", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
            geo = col.find("geometry")
            if geo is None or len(geo) == 0:
                continue
            g = geo[0]
            if g.tag == "mesh":
                scale = np.fromstring(g.get("scale", "1 1 1"), sep=" ")
                out.append(_Geom(name, xyz, rpy, "mesh", mesh=Path(g.get("filename", "")), scale=scale))
            elif g.tag == "box":
                out.append(_Geom(name, xyz, rpy, "box", size=np.fromstring(g.get("size", "0 0 0"), sep=" ")))
            elif g.tag == "cylinder":
                out.append(_Geom(name, xyz, rpy, "cylinder", radius=float(g.get("radius", 0)), length=float(g.get("length", 0))))
            elif g.tag == "sphere":
                out.append(_Geom(name, xyz, rpy, "sphere", radius=float(g.get("radius", 0))))
    return out


def _quat_xyzw_from_matrices(R: np.ndarray) -> np.ndarray:
    """``(N, 4)`` unit quaternions (x, y, z, w) of ``(N, 3, 3)`` rotation matrices."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()


def _quat_xyzw_from_rpy(rpy: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", rpy).as_quat()  # URDF rpy: fixed axes x, y, z


def _wxyz_to_xyzw(q: Sequence[float]) -> list[float]:
    return [float(q[1]), float(q[2]), float(q[3]), float(q[0])]


_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


class _Kinematics:
    """Forward kinematics of many configurations at once (positions in m).

    Chains of revolute and prismatic joints (aligned or not) are evaluated in numpy,
    batched over configurations: ``oMi = oMparent * jointPlacement * joint(q)``; any other
    joint type falls back to Pinocchio's ``forwardKinematics`` one configuration at a time.
    Frames are ``oMi[parentJoint] * frame.placement``.
    """

    def __init__(self, robot: Any) -> None:
        import pinocchio as pin

        self.pin = pin
        self.model = m = robot.model
        self.data = m.createData()
        self.ee = int(robot.ee_frame_id)
        self.link_frames = [int(m.getFrameId(l, pin.BODY)) for l in robot.links]
        self._joints: list[tuple[int, int, np.ndarray, str, np.ndarray]] | None = []
        for j in range(1, m.njoints):
            short = m.joints[j].shortname()
            kind = axis = None
            if short.startswith("JointModelR") and short[-1] in _AXES and len(short) == 12:
                kind, axis = "R", _AXES[short[-1]]
            elif short.startswith("JointModelP") and short[-1] in _AXES and len(short) == 12:
                kind, axis = "P", _AXES[short[-1]]
            elif short in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
                kind, axis = short[10], np.asarray(m.joints[j].extract().axis, dtype=float).reshape(3)
            if kind is None or m.joints[j].nq != 1:
                self._joints = None
                break
            self._joints.append((int(m.parents[j]), int(m.joints[j].idx_q), np.asarray(m.jointPlacements[j].homogeneous),
                                 kind, axis / np.linalg.norm(axis)))

    def _joint_poses(self, qs: np.ndarray) -> np.ndarray:
        """``(N, njoints, 4, 4)`` world placements of every joint (index 0: the universe)."""
        qs = np.asarray(qs, dtype=float).reshape(-1, self.model.nq)
        n, nj = len(qs), self.model.njoints
        out = np.empty((n, nj, 4, 4))
        out[:, 0] = np.eye(4)
        if self._joints is None:
            pin, m, d = self.pin, self.model, self.data
            for i, q in enumerate(qs):
                pin.forwardKinematics(m, d, q)
                for j in range(1, nj):
                    out[i, j] = d.oMi[j].homogeneous
            return out
        for j, (parent, iq, placement, kind, axis) in enumerate(self._joints, start=1):
            local = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
            v = qs[:, iq]
            if kind == "R":  # Rodrigues: R = I + sin K + (1 - cos) K^2
                K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
                local[:, :3, :3] += np.sin(v)[:, None, None] * K + (1.0 - np.cos(v))[:, None, None] * (K @ K)
            else:
                local[:, :3, 3] = v[:, None] * axis
            out[:, j] = out[:, parent] @ placement @ local
        return out

    def frame_poses(self, qs: np.ndarray, frames: Sequence[int]) -> np.ndarray:
        """``(N, F, 4, 4)`` world placements of the given Pinocchio frames."""
        oMi = self._joint_poses(qs)
        out = np.empty((oMi.shape[0], len(frames), 4, 4))
        for k, f in enumerate(frames):
            fr = self.model.frames[f]
            out[:, k] = oMi[:, int(fr.parentJoint)] @ np.asarray(fr.placement.homogeneous)
        return out

    def ee_positions(self, qs: np.ndarray) -> np.ndarray:
        """``(N, 3)`` end-effector positions of ``(N, dof)`` configurations."""
        return self.frame_poses(qs, [self.ee])[:, 0, :3, 3].copy()

    def link_poses(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Link translations ``(N, L, 3)``, rotations ``(N, L, 3, 3)`` and EE positions ``(N, 3)`` (world frame)."""
        M = self.frame_poses(qs, [*self.link_frames, self.ee])
        return M[:, :-1, :3, 3].copy(), M[:, :-1, :3, :3].copy(), M[:, -1, :3, 3].copy()

    def ee_jacobian_linear(self, q: np.ndarray) -> np.ndarray:
        """``(3, dof)`` linear part of the end-effector Jacobian in the world-aligned frame."""
        pin = self.pin
        J = pin.computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float), self.ee,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.asarray(J[:3])


def densify(path: np.ndarray, max_step: float) -> np.ndarray:
    """The path with straight joint-space interpolation so that no step exceeds ``max_step`` (inf-norm, rad)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.copy()
    pieces = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        k = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step)))
        t = np.arange(1, k + 1)[:, None] / k
        pieces.append(a + t * (b - a))
    return np.concatenate(pieces)


def log_scene(rec: rr.RecordingStream, scene: Any, root: str = "arm") -> list[str]:
    """Log a scene's obstacles (static, world frame, m) as Boxes3D / Cylinders3D / Ellipsoids3D."""
    out = []
    groups: dict[str, list[Any]] = {"box": [], "cylinder": [], "sphere": []}
    for o in scene.obstacles:
        groups.setdefault(o.type, []).append(o)
    color = [(150, 150, 160, 255)]
    if groups["box"]:
        obs = groups["box"]
        e = _ent(root, "world/boxes")
        rec.log(e, rr.Boxes3D(centers=[o.pos for o in obs], half_sizes=[o.half_extents for o in obs],
                              quaternions=[_wxyz_to_xyzw(o.quat_wxyz) for o in obs], colors=color,
                              fill_mode="solid", labels=[o.name for o in obs], show_labels=False), static=True)
        out.append(e)
    if groups["cylinder"]:
        obs = groups["cylinder"]
        e = _ent(root, "world/cylinders")
        rec.log(e, rr.Cylinders3D(centers=[o.pos for o in obs], radii=[o.radius for o in obs],
                                  lengths=[o.length for o in obs],
                                  quaternions=[_wxyz_to_xyzw(o.quat_wxyz) for o in obs], colors=color,
                                  fill_mode="solid", labels=[o.name for o in obs], show_labels=False), static=True)
        out.append(e)
    if groups["sphere"]:
        obs = groups["sphere"]
        e = _ent(root, "world/spheres")
        rec.log(e, rr.Ellipsoids3D(centers=[o.pos for o in obs], half_sizes=[[o.radius] * 3 for o in obs],
                                   colors=color, fill_mode="solid", labels=[o.name for o in obs],
                                   show_labels=False), static=True)
        out.append(e)
    return out


def log_robot_geometry(rec: rr.RecordingStream, robot: Any, root: str = "arm") -> list[str]:
    """Log the robot's collision meshes and primitives (static) under ``root/robot/<link>/geom<i>``.

    Each geometry entity has a static Transform3D (its URDF origin in the link frame, and
    the mesh scale); the link entities get their poses from :func:`log_robot_motion`.
    """
    out = []
    counter: dict[str, int] = {}
    link_color = (235, 235, 240, 255)
    for g in robot_geometry(robot):
        i = counter.get(g.link, 0)
        counter[g.link] = i + 1
        e = _ent(root, "robot", g.link, f"geom{i}")
        scale = g.scale if g.kind == "mesh" and g.scale is not None else None
        placement = rr.Transform3D(translation=g.xyz, quaternion=_quat_xyzw_from_rpy(g.rpy), scale=scale)
        if g.kind == "mesh":
            if g.mesh is None or not g.mesh.is_file():
                raise RecordingError(f"robot mesh {g.mesh} of link {g.link!r} not found")
            shape: Any = rr.Asset3D(path=g.mesh, albedo_factor=link_color)
        elif g.kind == "box":
            shape = rr.Boxes3D(half_sizes=[0.5 * g.size], colors=[link_color], fill_mode="solid")
        elif g.kind == "cylinder":
            shape = rr.Cylinders3D(lengths=[g.length], radii=[g.radius], colors=[link_color], fill_mode="solid")
        else:
            shape = rr.Ellipsoids3D(half_sizes=[[g.radius] * 3], colors=[link_color], fill_mode="solid")
        rec.log(e, placement, shape, static=True)
        out.append(e)
    return out


def log_held_objects(rec: rr.RecordingStream, scene: Any, root: str = "arm") -> list[str]:
    """Log ``scene.held`` (static) under ``root/robot/<link>/held<i>``: a child of its link's entity, placed by its
    pose in the link frame (m), so it moves with the link's transforms of :func:`log_robot_motion`."""
    out = []
    color = [(220, 140, 50, 255)]
    for i, h in enumerate(getattr(scene, "held", ())):
        o = h.shape
        e = _ent(root, "robot", h.link, f"held{i}")
        placement = rr.Transform3D(translation=list(o.pos), quaternion=_wxyz_to_xyzw(o.quat_wxyz))
        if o.type == "box":
            shape: Any = rr.Boxes3D(half_sizes=[o.half_extents], colors=color, fill_mode="solid", labels=[h.name])
        elif o.type == "cylinder":
            shape = rr.Cylinders3D(lengths=[o.length], radii=[o.radius], colors=color, fill_mode="solid",
                                   labels=[h.name])
        else:
            shape = rr.Ellipsoids3D(half_sizes=[[o.radius] * 3], colors=color, fill_mode="solid", labels=[h.name])
        rec.log(e, placement, shape, static=True)
        out.append(e)
    return out


def log_robot_motion(
    rec: rr.RecordingStream,
    robot: Any,
    times: np.ndarray,
    positions: np.ndarray,
    *,
    root: str = "arm",
    iteration: int = 0,
    kin: _Kinematics | None = None,
) -> list[str]:
    """Log an executed motion: link transforms, end-effector trace and joint angles per step, batched.

    Args:
        times: ``(T,)`` step times, s (the ``time`` timeline).
        positions: ``(T, dof)`` joint positions, rad (or m), one row per step.
        iteration: index of the motion rows on the ``iteration`` timeline (the search's last
            iteration + 1), so that the arm is drawn on that timeline too; an extra row at
            iteration 0 holds the first configuration.

    Entities: ``root/robot/<link>`` Transform3D (T + 1 rows), ``root/motion/ee`` Points3D
    (T rows, m), ``root/joints`` Scalars (T rows of ``dof`` values, rad).
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    qs = np.asarray(positions, dtype=float)
    if qs.ndim != 2 or qs.shape[1] != robot.dof or len(qs) != len(times):
        raise InvalidParameterError(
            f"motion needs (T,) times and (T, {robot.dof}) positions, got {times.shape} and {qs.shape}"
        )
    if len(qs) == 0:
        return []
    kin = kin or _Kinematics(robot)
    p, R, ee = kin.link_poses(qs)
    quats = _quat_xyzw_from_matrices(R).reshape(len(qs), len(robot.links), 4)
    out = []
    t_col = rr.TimeColumn(TIME_TIMELINE, duration=np.concatenate([[times[0]], times]))
    it_col = _seq(np.concatenate([[0], np.full(len(times), iteration)]))
    for j, link in enumerate(robot.links):
        e = _ent(root, "robot", link)
        if link in robot.static_links:
            rec.log(e, rr.Transform3D(translation=p[0, j], quaternion=quats[0, j]), static=True)
        else:
            tr = np.concatenate([p[:1, j], p[:, j]])
            qu = np.concatenate([quats[:1, j], quats[:, j]])
            rec.send_columns(e, indexes=[t_col, it_col],
                             columns=rr.Transform3D.columns(translation=tr, quaternion=qu))
        out.append(e)
    e = _ent(root, "motion/ee")
    rec.send_columns(e, indexes=[rr.TimeColumn(TIME_TIMELINE, duration=times)],
                     columns=rr.Points3D.columns(positions=ee.astype(np.float32), colors=_rgba((120, 40, 160), len(ee)),
                                                 radii=np.full(len(ee), 0.004, np.float32)))
    out.append(e)
    e = _ent(root, "joints")
    rec.log(e, rr.SeriesLines(names=list(robot.joint_names)), static=True)
    rec.send_columns(e, indexes=[rr.TimeColumn(TIME_TIMELINE, duration=times)],
                     columns=rr.Scalars.columns(scalars=qs.reshape(-1)).partition(np.full(len(qs), qs.shape[1])))
    out.append(e)
    return out


def _pick_force_nodes(result: PlanResult, count: int) -> list[tuple[int, int]]:
    picks: list[tuple[int, int]] = []
    sizes = result.tree_sizes
    total = sum(sizes)
    if total == 0 or count <= 0:
        return picks
    for ti, n in enumerate(sizes):
        k = max(1, round(count * n / total)) if n else 0
        picks += [(ti, int(i)) for i in np.unique(np.linspace(0, n - 1, k).round().astype(int))]
    return picks


def log_apf_forces(
    rec: rr.RecordingStream,
    space: Any,
    result: PlanResult,
    nodes: Sequence[tuple[int, int]],
    *,
    root: str = "arm",
    kin: _Kinematics,
    length: float = 0.08,
) -> str | None:
    """Log the APF force at chosen tree nodes as task-space arrows (one row per node, at its iteration).

    The joint-space force ``f = space.apf_force(q, target)`` (target: the other tree's root)
    is drawn at the node's end-effector position as ``J_ee(q) f``, the end-effector velocity it
    induces, scaled so the longest arrow is ``length`` m.
    """
    if not nodes:
        return None
    params = space.default_apf_params()
    origins, vecs, iters, colors = [], [], [], []
    for ti, ni in nodes:
        tree = result.trees[ti]
        q = np.asarray(tree.nodes[ni], dtype=float)
        target = np.asarray(result.goal if ti == 0 else result.start, dtype=float)
        f = np.asarray(space.apf_force(q, target, params), dtype=float)
        origins.append(kin.ee_positions(q[None])[0])
        vecs.append(kin.ee_jacobian_linear(q) @ f)
        iters.append(int(tree.iterations[ni]))
        colors.append(START_TREE_COLOR if ti == 0 else GOAL_TREE_COLOR)
    v = np.asarray(vecs)
    peak = float(np.max(np.linalg.norm(v, axis=1))) or 1.0
    v = v * (length / peak)
    e = _ent(root, "apf/force")
    n = len(v)
    rec.send_columns(e, indexes=[_seq(iters), rr.TimeColumn(TIME_TIMELINE, duration=np.zeros(n))],
                     columns=rr.Arrows3D.columns(vectors=v.astype(np.float32), origins=np.asarray(origins, np.float32),
                                                 colors=np.concatenate([_rgba(c, 1) for c in colors]),
                                                 radii=np.full(n, 0.003, np.float32)))
    return e


def log_arm_result(
    rec: rr.RecordingStream,
    result: PlanResult,
    robot: Any,
    scene: Any,
    *,
    times: np.ndarray | None = None,
    positions: np.ndarray | None = None,
    playback: Any = None,
    space: Any = None,
    force_nodes: int | Sequence[tuple[int, int]] | None = None,
    root: str = "arm",
    trace_step: float = 0.02,
) -> list[str]:
    """Log an arm result under ``root``; see :func:`record_arm_result` for the arguments and layout."""
    if playback is not None and positions is None:
        times, positions = np.asarray(playback.times), np.asarray(playback.positions)
    kin = _Kinematics(robot)
    out = [root]
    rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    out += log_scene(rec, scene, root)
    out += log_robot_geometry(rec, robot, root)
    out += log_held_objects(rec, scene, root)
    last = _last_iteration(result)
    for name, q, color in (("start", result.start, START_COLOR), ("goal", result.goal, GOAL_COLOR)):
        if not np.all(np.isfinite(q)):  # a task-space goal without an IK solution
            continue
        e = _ent(root, name)
        pos = kin.ee_positions(np.asarray(q, dtype=float)[None])
        rec.log(e, rr.Points3D(pos, colors=[color], radii=0.015, labels=[name]), static=True)
        out.append(e)
    target = getattr(result.goal_report, "goal", None)
    if getattr(target, "position", None) is not None:  # a pose or position goal: its target, with axes for a pose
        e = _ent(root, "goal_pose")
        p = np.asarray(target.position, dtype=float)
        rec.log(e, rr.Points3D([p], colors=[GOAL_COLOR], radii=0.01, labels=["target"]), static=True)
        rotation = getattr(target, "rotation", None)
        if rotation is not None:
            rec.log(_ent(root, "goal_pose", "axes"), rr.Arrows3D(origins=[p] * 3, vectors=0.08 * np.asarray(rotation).T,
                                                                colors=[(230, 60, 60), (60, 200, 60), (60, 90, 230)]),
                    static=True)
        out.append(e)
    for tname, tree, color in zip(_tree_names(result), result.trees, (START_TREE_COLOR, GOAL_TREE_COLOR, (120, 120, 120))):
        if tree.size == 0:
            continue
        e = _ent(root, "tree", tname)
        log_tree(rec, e, tree, color, points=kin.ee_positions(tree.nodes), radius=0.0015, at_time_zero=True)
        out.append(e)
    for stage, path in result.paths.items():
        if len(path) == 0:
            continue
        e = _ent(root, "path", stage)
        log_path(rec, e, kin.ee_positions(path), PATH_COLORS.get(stage, (0, 0, 0)), iteration=last,
                 radius=0.005 if stage == "smoothed" else 0.003, line=kin.ee_positions(densify(path, trace_step)),
                 at_time_zero=True)
        out.append(e)
    if positions is None:
        times, positions = np.zeros(1), np.asarray(result.start, dtype=float)[None]
    out += log_robot_motion(rec, robot, np.asarray(times), np.asarray(positions), root=root, iteration=last + 1, kin=kin)
    reference = getattr(playback, "reference", None)
    if reference is not None and len(reference) == len(positions):
        e = _ent(root, "playback/tracking_error")
        err = np.max(np.abs(np.asarray(positions) - np.asarray(reference)), axis=1)
        rec.log(e, rr.SeriesLines(names=["max |q - q_ref| (rad)"]), static=True)
        rec.send_columns(e, indexes=[rr.TimeColumn(TIME_TIMELINE, duration=np.asarray(times, dtype=float))],
                         columns=rr.Scalars.columns(scalars=err))
        out.append(e)
    if force_nodes is not None and space is not None and result.trees:
        nodes = _pick_force_nodes(result, force_nodes) if isinstance(force_nodes, int) else list(force_nodes)
        e = log_apf_forces(rec, space, result, nodes, root=root, kin=kin)
        if e:
            out.append(e)
    e = _ent(root, "summary")
    rec.log(e, rr.TextDocument(_summary_markdown(result, f"{robot.name} in {scene.name}"), media_type="text/markdown"),
            static=True)
    out.append(e)
    return out


def arm_blueprint(root: str = "arm") -> rrb.Blueprint:
    """A 3D view of scene, robot, trees and paths (history up to the cursor), the joint plot and the summary."""
    ranges = [
        _growth_range(),
        rrb.VisibleTimeRange(TIME_TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                             end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0)),
    ]
    r = "/" + root.strip("/")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=r, contents=["$origin/**", f"- {r}/joints", f"- {r}/playback/**",
                                                  f"- {r}/summary"], name="scene", time_ranges=ranges),
            rrb.Vertical(
                rrb.TimeSeriesView(origin=f"{r}/joints", name="joint angles (rad)"),
                rrb.TimeSeriesView(origin=f"{r}/playback", name="tracking error (rad)"),
                rrb.TextDocumentView(origin=f"{r}/summary", name="summary"),
                row_shares=[3, 1, 2],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


def record_arm_result(
    result: PlanResult,
    robot: Any,
    scene: Any,
    *,
    target: RecordingTarget,
    times: np.ndarray | None = None,
    positions: np.ndarray | None = None,
    playback: Any = None,
    space: Any = None,
    force_nodes: int | Sequence[tuple[int, int]] | None = None,
    root: str = "arm",
    trace_step: float = 0.02,
) -> RecordingInfo:
    """Write an arm result to ``target``.

    Args:
        result: the query's :class:`PlanResult` (joint-space trees and paths, rad).
        robot: its :class:`manip_planner.robots.Robot`; scene: its :class:`manip_planner.scenes.Scene`.
        times, positions: the executed motion, ``(T,)`` s and ``(T, dof)`` rad; without it
            (and without ``playback``) the robot is drawn at the start configuration.
        playback: a :class:`manip_planner.playback.PlaybackReport` (MuJoCo execution): its
            ``times`` and ``positions`` are the motion, and ``reference`` gives the tracking error.
        space: the :class:`~manip_planner.worlds.arm.ArmSpace`, needed only for ``force_nodes``.
        force_nodes: APF force arrows at these ``(tree, node)`` indices, or at this many nodes
            spread over both trees.
        root: entity root.
        trace_step: joint-space step (rad, inf-norm) of the dense end-effector traces of the paths.

    Entity layout under ``root``::

        root/world/{boxes,cylinders,spheres}   the scene's obstacles (m, world frame)
        root/robot/<link>                       Transform3D per motion step (time) + one at iteration 0
        root/robot/<link>/geom<i>               collision mesh (Asset3D, STL) or primitive, static
        root/start, root/goal                   end-effector positions
        root/goal_pose[/axes]                   a pose / position goal's target (and its axes, 8 cm)
        root/tree/{start,goal}                  one row per node: EE position and edge to the parent's
        root/path/<stage>                       dense EE trace (LineStrips3D) + EE at the waypoints (Points3D)
        root/motion/ee                          EE position per motion step
        root/joints                             joint angles per motion step (Scalars, rad)
        root/playback/tracking_error            max |q - q_ref| per step (rad), with a playback report
        root/apf/force                          APF arrows at chosen nodes (optional)
        root/summary                            TextDocument

    Raises:
        RecordingError: the file cannot be written, the viewer cannot be reached, a mesh is missing.
    """
    t0 = time.perf_counter()
    with open_recording(target, arm_blueprint(root), name=f"{robot.name}/{scene.name}") as rec:
        entities = log_arm_result(rec, result, robot, scene, times=times, positions=positions, playback=playback,
                                  space=space, force_nodes=force_nodes, root=root, trace_step=trace_step)
    return _info(target, entities, t0)


def record_arm(
    plan: Any,
    *,
    target: RecordingTarget,
    force_nodes: int | Sequence[tuple[int, int]] | None = None,
    root: str = "arm",
    trace_step: float = 0.02,
) -> RecordingInfo:
    """Write what :func:`manip_planner.api.plan` returned (an :class:`~manip_planner.api.ArmPlan`) to ``target``.

    The executed motion is the MuJoCo playback (``plan.playback``); without one, the
    time-parameterised trajectory (``plan.trajectory``) is drawn instead, and without that
    the robot stands at the start configuration. See :func:`record_arm_result` for the
    layout and the other arguments.
    """
    times = positions = None
    playback = getattr(plan, "playback", None)
    trajectory = getattr(plan, "trajectory", None)
    if playback is None and trajectory is not None:
        times, positions = np.asarray(trajectory.times), np.asarray(trajectory.positions)
    return record_arm_result(plan.result, plan.robot, plan.scene, target=target, times=times, positions=positions,
                             playback=playback, space=getattr(plan, "space", None), force_nodes=force_nodes,
                             root=root, trace_step=trace_step)


# ---------------------------------------------------------------------------------------------- reading back
@dataclass
class RecordedEntity:
    """All chunks of one entity read back from an ``.rrd`` file.

    Attributes:
        path: entity path, without the leading ``/``.
        batches: the chunks as Arrow record batches, in file order.
    """

    path: str
    batches: list["pa.RecordBatch"] = field(default_factory=list)

    @property
    def num_rows(self) -> int:
        """Rows over all chunks (static and temporal)."""
        return sum(b.num_rows for b in self.batches)

    @property
    def columns(self) -> set[str]:
        """Every column name seen (components such as ``Points2D:positions`` and timelines such as ``iteration``)."""
        return {n for b in self.batches for n in b.schema.names}

    def column(self, name: str) -> list[Any]:
        """The values of one column over every chunk that has it, one entry per row (Python objects).

        Duration timelines (``time``) come back as float seconds; sequence timelines as ints.
        """
        import pyarrow as pa

        out: list[Any] = []
        for b in self.batches:
            if name in b.schema.names:
                col = b.column(name)
                if pa.types.is_duration(col.type):
                    ns = col.cast(pa.int64()).to_pylist()
                    out.extend(None if v is None else v / 1e9 for v in ns)
                else:
                    out.extend(col.to_pylist())
        return out

    def rows_with(self, name: str) -> int:
        """Rows whose chunk has column ``name``."""
        return sum(b.num_rows for b in self.batches if name in b.schema.names)


def read_recording(path: str | os.PathLike[str]) -> dict[str, RecordedEntity]:
    """Read an ``.rrd`` file back with rerun's own reader: entity path (no leading ``/``) -> :class:`RecordedEntity`.

    Only the recording store is read (not the blueprint). Entities that rerun adds itself
    (``__properties``) are included under their own names.

    Raises:
        RecordingError: the file does not exist or is not a rerun recording.
    """
    from rerun import chunk

    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"no recording at {p}")
    try:
        stream = chunk.RrdReader(p).stream()
        out: dict[str, RecordedEntity] = {}
        for c in stream:
            key = str(c.entity_path).lstrip("/")
            out.setdefault(key, RecordedEntity(key)).batches.append(c.to_record_batch())
    except (ValueError, OSError, RuntimeError) as exc:
        raise RecordingError(f"cannot read recording {p}: {exc}") from None
    return out


__all__ = [
    "DEFAULT_VIEWER_URL",
    "GOAL_TREE_COLOR",
    "ITERATION_TIMELINE",
    "PATH_COLORS",
    "RecordedEntity",
    "RecordingInfo",
    "RecordingTarget",
    "START_TREE_COLOR",
    "TIME_TIMELINE",
    "ViewerUnavailableError",
    "display_available",
    "headless_fallback",
    "log_maze_result",
    "log_maze_world",
    "log_path",
    "log_tree",
    "maze_blueprint",
    "open_recording",
    "read_recording",
    "record_arm",
    "record_arm_result",
    "record_maze",
    "record_maze_runs",
    "robot_geometry",
]
