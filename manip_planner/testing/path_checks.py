"""Path checks: every waypoint within the bounds and collision-free, every segment collision-free at a resolution.

Units: joint values and resolutions in rad (Euclidean joint-space step). The helpers that name a
waypoint or a segment, and that turn a path into an array, serve the clearance check too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from manip_planner.errors import InvalidParameterError
from manip_planner.query.solve import VERIFY_RESOLUTION_FACTOR
from manip_planner.testing.violations import Violation, raise_if


def coordinate_name(space: Any, i: int) -> str:
    """The name of coordinate ``i`` of ``space`` (a joint name for an arm), else ``q[i]``."""
    name = getattr(space, "coordinate_name", None)
    return name(i) if callable(name) else f"q[{i}]"


def explain(space: Any, q: np.ndarray) -> str:
    """Why ``q`` is invalid in ``space`` (the colliding pair for an arm), or "" when the space cannot say."""
    method = getattr(space, "explain", None)
    if not callable(method):
        return ""
    try:
        return str(method(q))
    except Exception:  # noqa: BLE001 - a diagnostic must not hide the failure it explains
        return ""


def waypoint_label(i: int, n: int) -> str:
    """``"waypoint i"``, marking the start and the goal of a path of ``n`` waypoints."""
    if i == 0:
        return "waypoint 0 (the start)"
    if i == n - 1:
        return f"waypoint {i} (the goal)"
    return f"waypoint {i}"


def segment_label(i: int, t: float) -> str:
    """``"segment i (waypoints i -> i+1), p % along"`` for the fraction ``t`` of the segment."""
    return f"segment {i} (waypoints {i} -> {i + 1}), {100.0 * t:.0f} % along"


def as_path(space: Any, path: object) -> tuple[np.ndarray | None, list[Violation]]:
    """``path`` as a finite ``(N, dof)`` array, or the violation saying why it is not one."""
    try:
        arr = np.asarray(path, dtype=float)
    except (TypeError, ValueError):
        return None, [Violation("path", f"path is not an array of numbers: {path!r:.80}")]
    dof = int(getattr(space, "dof", arr.shape[-1] if arr.ndim else 0))
    if arr.ndim != 2 or arr.shape[1] != dof or len(arr) == 0:
        return None, [Violation("path", f"path must be an (N, {dof}) array with N >= 1, got shape {arr.shape}")]
    bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
    if bad.size:
        return None, [Violation("path", f"{waypoint_label(int(bad[0]), len(arr))} holds NaN or infinity", int(bad[0]))]
    return arr, []


def segment_states(q0: np.ndarray, q1: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """States along ``q0 -> q1`` at most ``resolution`` apart (rad), in order, ``q0`` excluded, ``q1`` included.

    Returns:
        ``(states (n, dof), fractions (n,))`` with fractions ``k / n`` for ``k = 1 .. n``.
    """
    d = float(np.linalg.norm(q1 - q0))
    n = max(1, int(math.ceil(d / resolution - 1e-12)))
    t = np.arange(1, n + 1, dtype=float) / n
    states = q0 + t[:, None] * (q1 - q0)
    states[-1] = q1
    return states, t


def check_resolution(space: Any, resolution: float | None) -> float:
    """``resolution`` (rad) checked, or the space's planning resolution x ``VERIFY_RESOLUTION_FACTOR`` for ``None``."""
    if resolution is None:
        return float(space.resolution) * VERIFY_RESOLUTION_FACTOR
    res = float(resolution)
    if not (math.isfinite(res) and res > 0):
        raise InvalidParameterError(f"resolution must be a finite number > 0 (rad), got {resolution!r}")
    return res


def find_path_violations(space: Any, path: object, resolution: float | None = None) -> list[Violation]:
    """Check that every waypoint of ``path`` is within the bounds and collision-free, and every segment is
    collision-free at states at most ``resolution`` apart (rad; default: the space's resolution x
    ``VERIFY_RESOLUTION_FACTOR``, the planner's own verification grid).

    States are checked in path order with ``space.is_valid``, so the violation returned is the first
    one along the path; for an :class:`~manip_planner.spaces.arm.ArmSpace` it names the colliding pair.

    Returns:
        ``[]`` when the path is valid, else one :class:`Violation` (the first failure).
    """
    res = check_resolution(space, resolution)
    arr, bad = as_path(space, path)
    if arr is None:
        return bad
    n = len(arr)
    lower, upper = np.asarray(space.lower, float), np.asarray(space.upper, float)
    for i, q in enumerate(arr):
        out = np.flatnonzero((q < lower - 1e-9) | (q > upper + 1e-9))
        if out.size:
            j = int(out[0])
            return [Violation(
                "path",
                f"{waypoint_label(i, n)} is outside the bounds: {coordinate_name(space, j)} = {q[j]:.6g} "
                f"not in [{lower[j]:.6g}, {upper[j]:.6g}]",
                i,
            )]
    if not space.is_valid(arr[0]):
        why = explain(space, arr[0])
        return [Violation("path", f"{waypoint_label(0, n)} is in collision" + (f": {why}" if why else ""), 0)]
    for i in range(n - 1):
        states, fractions = segment_states(arr[i], arr[i + 1], res)
        for q, t in zip(states, fractions, strict=True):
            if space.is_valid(q):
                continue
            why = explain(space, q)
            where = waypoint_label(i + 1, n) if t >= 1.0 else segment_label(i, float(t))
            return [Violation(
                "path",
                f"{where} is in collision (checked at resolution {res:.4g} rad)" + (f": {why}" if why else ""),
                i + 1 if t >= 1.0 else i,
            )]
    return []


def assert_path_valid(space: Any, path: object, resolution: float | None = None) -> None:
    """Raise :class:`CheckFailedError` unless ``path`` is collision-free at ``resolution`` (rad).

    See :func:`find_path_violations`; the message names the first failing waypoint or
    segment (and how far along it), and the colliding pair.
    """
    raise_if(find_path_violations(space, path, resolution))


__all__ = ["assert_path_valid", "find_path_violations", "segment_states"]
