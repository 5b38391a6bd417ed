"""Clearance checks: the smallest exact distance (m) between the moving links and the obstacles along a path."""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from manip_planner.collision.mujoco import CollisionChecker
from manip_planner.errors import InvalidParameterError
from manip_planner.spaces.arm import ArmSpace
from manip_planner.testing.path_checks import as_path, check_resolution, segment_label, segment_states, waypoint_label
from manip_planner.testing.violations import Violation, raise_if

#: Zero-margin MuJoCo models per space for exact distances (each compiled on first use).
_CLEARANCE_MODELS: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def _clearance_model(space: Any):
    """``(checker, pairs)``: a zero-margin MuJoCo model of ``space``'s robot and scene with its own data, and
    every (moving robot geom, obstacle geom) pair of it."""
    robot, scene = getattr(space, "robot", None), getattr(space, "scene", None)
    if robot is None or scene is None:
        raise InvalidParameterError("clearance checks need an ArmSpace (a space with .robot and .scene)")
    cached = _CLEARANCE_MODELS.get(space)
    if cached is None:
        checker = CollisionChecker(robot, scene, self_collision=False)
        index = checker.index
        moving = [g for g in range(checker.model.ngeom) if index.link_index[g] >= 0
                  and robot.links[int(index.link_index[g])] not in robot.static_links]
        obstacles = [g for g in range(checker.model.ngeom) if index.obstacle_index[g] >= 0]
        cached = _CLEARANCE_MODELS[space] = (checker, [(g, o) for g in moving for o in obstacles])
    return cached


@dataclass(frozen=True)
class ClearanceReport:
    """The smallest robot-obstacle distance found along a path, within a search radius.

    Attributes:
        distance: smallest distance between a moving link's collision geometry and an obstacle, m
            (``inf`` when nothing came within ``radius``; negative = penetration).
        radius: the search radius, m.
        where: waypoint or segment of that state ("" when nothing came within ``radius``).
        pair: ``(link, obstacle label)`` of the nearest pair (empty when none).
        index: the waypoint, or the first waypoint of the segment, of that state (``None`` when none).
    """

    distance: float
    radius: float
    where: str = ""
    pair: tuple[str, str] | tuple[()] = ()
    index: int | None = None


def path_clearance(space: ArmSpace, path: object, radius: float, resolution: float | None = None,
                   *, stop_below: float | None = None) -> ClearanceReport:
    """Smallest distance (m) between the moving links and the obstacles along ``path``, looked for within
    ``radius`` m, at the waypoints and at states at most ``resolution`` rad apart along each segment.

    Distances are exact: ``mj_geomDistance`` of every moving-link geom and obstacle pair on a zero-margin
    model (GJK on the same convex shapes MuJoCo collides), not the contacts of a margin model, whose
    distances can over-state a box's clearance.

    The robot's static links (its base) are not included: they do not move. With ``stop_below``
    (m), the search stops at the first state (in path order) nearer than that.

    Raises:
        InvalidParameterError: a bad radius or resolution, a malformed path, or a space that is not an arm's.
    """
    rad = float(radius)
    if not (math.isfinite(rad) and rad > 0):
        raise InvalidParameterError(f"radius must be a finite number > 0 (m), got {radius!r}")
    res = check_resolution(space, resolution)
    arr, bad = as_path(space, path)
    if arr is None:
        raise InvalidParameterError(bad[0].message)
    checker, pairs = _clearance_model(space)
    m, d, index = checker.model, checker.data, checker.index
    robot, scene = space.robot, space.scene
    n = len(arr)
    best = ClearanceReport(math.inf, rad)
    fromto = np.zeros(6)

    def visit(q: np.ndarray, where: str, index_: int) -> bool:
        nonlocal best
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        dist, pair = math.inf, None
        for g, o in pairs:  # exact distances of every pair (GJK on the convex shapes), within the radius
            x = mujoco.mj_geomDistance(m, d, g, o, rad, fromto)
            if x < dist:
                dist, pair = x, (g, o)
        if pair is None or dist >= rad:
            return False
        if dist < best.distance:
            ob = int(index.obstacle_index[pair[1]])
            name = scene.obstacles[ob].name
            link = robot.links[int(index.link_index[pair[0]])]
            best = ClearanceReport(float(dist), rad, where, (link, f"obstacle {ob}" + (f" ({name})" if name else "")),
                                   index_)
        return stop_below is not None and dist < stop_below

    if visit(arr[0], waypoint_label(0, n), 0):
        return best
    for i in range(n - 1):
        states, fractions = segment_states(arr[i], arr[i + 1], res)
        for q, t in zip(states, fractions, strict=True):
            where = waypoint_label(i + 1, n) if t >= 1.0 else segment_label(i, float(t))
            if visit(q, where, i + 1 if t >= 1.0 else i):
                return best
    return best


def find_clearance_violations(space: ArmSpace, path: object, min_clearance: float,
                              resolution: float | None = None) -> list[Violation]:
    """Check that the moving links stay at least ``min_clearance`` m from every obstacle along ``path``
    (at the waypoints and at states at most ``resolution`` rad apart; see :func:`path_clearance`).

    Returns:
        ``[]`` when the clearance holds (always for ``min_clearance == 0``), else one
        :class:`Violation` naming the first state nearer than ``min_clearance`` and its pair.
    """
    c = float(min_clearance)
    if not (math.isfinite(c) and c >= 0):
        raise InvalidParameterError(f"min_clearance must be a finite number >= 0 (m), got {min_clearance!r}")
    if c == 0:
        return []
    rep = path_clearance(space, path, c, resolution, stop_below=c)
    if rep.distance >= c:
        return []
    assert rep.pair, "a distance below the search radius comes with its pair"
    return [Violation(
        "clearance",
        f"clearance {1000 * rep.distance:.1f} mm < {1000 * c:.1f} mm between {rep.pair[0]} and {rep.pair[1]} "
        f"at {rep.where}",
        rep.index,
    )]


def assert_min_clearance(space: ArmSpace, path: object, min_clearance: float, resolution: float | None = None) -> None:
    """Raise :class:`CheckFailedError` if the moving links come nearer than ``min_clearance`` m to an obstacle
    along ``path``; the message names the waypoint or segment, the pair and the distance."""
    raise_if(find_clearance_violations(space, path, min_clearance, resolution))


__all__ = ["ClearanceReport", "assert_min_clearance", "find_clearance_violations", "path_clearance"]
