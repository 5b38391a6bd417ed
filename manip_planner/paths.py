"""Path geometry: length, turning angles and densification of ``(N, dof)`` paths.

A path is an ``(N, dof)`` array of states (rad for an arm, map units for the maze). Distances are
Euclidean in the state space, the metric of the spaces' ``distance`` and of their motion resolution.
One rule for each, used by post-processing, the benchmark's metrics, results and recordings:

* :func:`path_length`: the sum of segment lengths, space units. No path (``None`` or zero states)
  has no length: ``nan``. One state, or only repeated states: ``0.0``.
* :func:`turning_angles`: the sum of the angles between consecutive segments, rad (0 for a straight
  line). Zero-length segments (repeated states) are skipped. No path: ``nan``; fewer than two
  segments of non-zero length: ``0.0``.
* :func:`densify`: states inserted on each segment, evenly, so that no step is longer than
  ``max_step`` (space units, Euclidean); every waypoint is kept bit for bit and in order (repeated
  states too); with ``max_points`` the step grows just enough for at most that many states (never
  fewer than the waypoints). Zero or one state: a copy.
"""

from __future__ import annotations

import math

import numpy as np

from manip_planner.errors import InvalidParameterError, NonFiniteStateError, StateDimensionError

#: Segments shorter than this (space units) have no direction for :func:`turning_angles`.
DEGENERATE_SEGMENT = 1e-12


def _as_path(path: object, what: str = "path") -> np.ndarray:
    """``path`` as a float ``(N, dof)`` array (``(0, 0)`` for an empty sequence)."""
    pts = np.asarray(path, dtype=float)
    if pts.size == 0 and pts.ndim == 1:
        return pts.reshape(0, 0)
    if pts.ndim != 2:
        raise StateDimensionError(f"{what} must be an (N, dof) array of states, got shape {pts.shape}")
    return pts


def segment_lengths(path: np.ndarray) -> np.ndarray:
    """``(N - 1,)`` Euclidean lengths of the segments of an ``(N, dof)`` path, space units (empty for N < 2)."""
    pts = _as_path(path)
    if len(pts) < 2:
        return np.zeros(0)
    return np.linalg.norm(np.diff(pts, axis=0), axis=1)


def path_length(path: np.ndarray | None) -> float:
    """Sum of the segment lengths of an ``(N, dof)`` path, space units; ``nan`` for no path
    (``None`` or zero states), ``0.0`` for one state."""
    if path is None or len(path) == 0:
        return float("nan")
    return float(segment_lengths(path).sum())


def turning_angles(path: np.ndarray | None) -> float:
    """Sum of the angles between consecutive non-zero segments of a path, rad (0 for a straight line);
    ``nan`` for no path (``None`` or zero states)."""
    if path is None or len(path) == 0:
        return float("nan")
    pts = _as_path(path)
    d = np.diff(pts, axis=0)
    n = np.linalg.norm(d, axis=1)
    keep = n > DEGENERATE_SEGMENT
    d = d[keep] / n[keep][:, None]
    if len(d) < 2:
        return 0.0
    cos = np.clip(np.einsum("ij,ij->i", d[:-1], d[1:]), -1.0, 1.0)
    return float(np.arccos(cos).sum())


def _steps_per_segment(seg: np.ndarray, step: float) -> np.ndarray:
    """How many steps each segment is cut into (at least one; a zero-length segment is one step)."""
    return np.maximum(1, np.ceil(seg / step)).astype(np.int64)


def densify(path: np.ndarray, max_step: float, max_points: int | None = None) -> np.ndarray:
    """The path with states inserted so that no segment is longer than ``max_step`` (space units).

    Each segment of length ``L`` is cut into ``ceil(L / max_step)`` equal steps (one for ``L = 0``);
    the original waypoints are kept bit for bit and in order, repeated ones too. If that would give
    more than ``max_points`` states, the step grows to fit them (at least the waypoints are
    returned, so a cap below ``len(path)`` returns the path itself). ``max_step`` may be ``inf``
    (no insertion). Zero or one state: a copy.

    Raises:
        InvalidParameterError: ``max_step`` not > 0, or ``max_points`` not a positive integer.
        StateDimensionError, NonFiniteStateError: ``path`` is not a finite ``(N, dof)`` array.
    """
    step = float(max_step)
    if not step > 0:  # also rejects nan
        raise InvalidParameterError(f"max_step must be > 0 (space units), got {max_step!r}")
    if max_points is not None and (int(max_points) != max_points or max_points < 1):
        raise InvalidParameterError(f"max_points must be a positive integer, got {max_points!r}")
    pts = _as_path(path)
    if len(pts) < 2:
        return pts.copy()
    if not np.all(np.isfinite(pts)):
        raise NonFiniteStateError("path holds NaN or infinity")
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    counts = _steps_per_segment(seg, step)
    if max_points is not None and 1 + int(counts.sum()) > max_points:
        cap = max(int(max_points), len(pts))
        step = max(step, float(seg.sum()) / max(cap - len(pts), 1))
        counts = _steps_per_segment(seg, step)
        while 1 + int(counts.sum()) > cap:  # only rounding in seg / step can leave one state too many
            step = math.nextafter(step, math.inf) * (1.0 + 1e-12)
            counts = _steps_per_segment(seg, step)
    total = int(counts.sum())
    owner = np.repeat(np.arange(len(seg)), counts)  # the segment of each new state
    k = np.arange(1, total + 1) - np.repeat(np.cumsum(counts) - counts, counts)  # 1 .. counts[owner]
    t = k / counts[owner]
    out = np.empty((total + 1, pts.shape[1]))
    out[0] = pts[0]
    out[1:] = pts[owner] + t[:, None] * (pts[owner + 1] - pts[owner])
    out[np.cumsum(counts)] = pts[1:]  # the waypoints themselves, bit for bit
    return out


__all__ = ["DEGENERATE_SEGMENT", "densify", "path_length", "segment_lengths", "turning_angles"]
