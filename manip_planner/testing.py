"""Assertions and fixtures for users' own pytest suites of robot-cell motions.

Each ``assert_*`` function raises :class:`CheckFailedError` (an
``AssertionError``, so pytest reports it as a test failure) whose message says
*where* the check failed (waypoint, segment and how far along it, joint, time)
and *why* (the colliding pair, the value and the limit). The ``find_*``
functions do the same checks and return the :class:`Violation` records instead
of raising; regression suites (:mod:`manip_planner.suite`) use them.

Example ``conftest.py`` / test module::

    from manip_planner.testing import (assert_min_clearance, assert_path_valid, assert_trajectory_within_limits,
                                       make_cell_fixture)

    panda_shelf = make_cell_fixture("panda", "shelf")      # built once per test session

    def test_home_to_low_left(panda_shelf):
        plan = panda_shelf.plan("home", "low_left", seed=0, time_limit=2.0)
        assert plan.solved, plan.message
        assert_path_valid(panda_shelf.space, plan.path, resolution=0.01)
        assert_min_clearance(panda_shelf.space, plan.path, 0.005)
        assert_trajectory_within_limits(panda_shelf.robot, plan.trajectory)

Units: joint values in rad, resolutions in rad (Euclidean joint-space step),
distances in m, times in s, velocities in rad/s, accelerations in rad/s^2.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from manip_planner.errors import InvalidParameterError, ManipPlannerError

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.api import ArmPlan
    from manip_planner.collision import ProximityModel
    from manip_planner.playback import PlaybackReport
    from manip_planner.robots import Robot
    from manip_planner.scenes import Scene
    from manip_planner.suite import QueryOutcome, QuerySpec, Suite
    from manip_planner.trajectory import Trajectory
    from manip_planner.worlds.arm import ArmSpace

#: Relative slack (on top of any tolerance) for floating-point noise in limit comparisons.
_LIMIT_EPS = 1e-9


@dataclass(frozen=True)
class Violation:
    """One failed check.

    Attributes:
        check: which check failed: ``"path"``, ``"clearance"``, ``"position_limits"``,
            ``"velocity_limits"``, ``"acceleration_limits"``, ``"contacts"`` or ``"tracking_error"``.
        message: what failed, where and why (one line).
        index: the waypoint (path checks) or sample (trajectory / playback checks) concerned, if any.
        time: the time concerned, s, if any.
    """

    check: str
    message: str
    index: int | None = None
    time: float | None = None

    def __str__(self) -> str:
        return self.message


class CheckFailedError(ManipPlannerError, AssertionError):
    """An ``assert_*`` check failed. ``violations`` holds every :class:`Violation` found."""

    def __init__(self, violations: Sequence[Violation]) -> None:
        self.violations = tuple(violations)
        super().__init__("; ".join(v.message for v in self.violations))


def _raise_if(violations: list[Violation]) -> None:
    if violations:
        raise CheckFailedError(violations)


# ------------------------------------------------------------------------------------------- paths
def _coordinate_name(space: Any, i: int) -> str:
    name = getattr(space, "coordinate_name", None)
    return name(i) if callable(name) else f"q[{i}]"


def _explain(space: Any, q: np.ndarray) -> str:
    explain = getattr(space, "explain", None)
    if not callable(explain):
        return ""
    try:
        return str(explain(q))
    except Exception:  # noqa: BLE001 - a diagnostic must not hide the failure it explains
        return ""


def _waypoint_label(i: int, n: int) -> str:
    if i == 0:
        return "waypoint 0 (the start)"
    if i == n - 1:
        return f"waypoint {i} (the goal)"
    return f"waypoint {i}"


def _segment_label(i: int, t: float) -> str:
    return f"segment {i} (waypoints {i} -> {i + 1}), {100.0 * t:.0f} % along"


def _as_path(space: Any, path: object) -> tuple[np.ndarray | None, list[Violation]]:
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
        return None, [Violation("path", f"{_waypoint_label(int(bad[0]), len(arr))} holds NaN or infinity", int(bad[0]))]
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


def _resolution(space: Any, resolution: float | None) -> float:
    if resolution is None:
        from manip_planner.query import VERIFY_RESOLUTION_FACTOR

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
    one along the path; for an :class:`~manip_planner.worlds.arm.ArmSpace` it names the colliding pair.

    Returns:
        ``[]`` when the path is valid, else one :class:`Violation` (the first failure).
    """
    res = _resolution(space, resolution)
    arr, bad = _as_path(space, path)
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
                f"{_waypoint_label(i, n)} is outside the bounds: {_coordinate_name(space, j)} = {q[j]:.6g} "
                f"not in [{lower[j]:.6g}, {upper[j]:.6g}]",
                i,
            )]
    if not space.is_valid(arr[0]):
        why = _explain(space, arr[0])
        return [Violation("path", f"{_waypoint_label(0, n)} is in collision" + (f": {why}" if why else ""), 0)]
    for i in range(n - 1):
        states, fractions = segment_states(arr[i], arr[i + 1], res)
        for q, t in zip(states, fractions):
            if space.is_valid(q):
                continue
            why = _explain(space, q)
            where = _waypoint_label(i + 1, n) if t >= 1.0 else _segment_label(i, float(t))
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
    _raise_if(find_path_violations(space, path, resolution))


# ---------------------------------------------------------------------------------------- clearance
#: Zero-margin MuJoCo models per space for exact distances (each compiled on first use).
_CLEARANCE_MODELS: "weakref.WeakKeyDictionary[Any, Any]" = weakref.WeakKeyDictionary()


def _clearance_model(space: Any):
    """``(checker, pairs)``: a zero-margin MuJoCo model of ``space``'s robot and scene with its own data, and
    every (moving robot geom, obstacle geom) pair of it."""
    from manip_planner.collision import CollisionChecker

    robot, scene = getattr(space, "robot", None), getattr(space, "scene", None)
    if robot is None or scene is None:
        raise InvalidParameterError("clearance checks need an ArmSpace (a space with .robot and .scene)")
    cached = _CLEARANCE_MODELS.get(space)
    if cached is None:
        checker = CollisionChecker(robot, scene, margin=0.0, self_collision=False)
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
    pair: tuple[str, str] = ()
    index: int | None = None


def path_clearance(space: "ArmSpace", path: object, radius: float, resolution: float | None = None,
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
    res = _resolution(space, resolution)
    arr, bad = _as_path(space, path)
    if arr is None:
        raise InvalidParameterError(bad[0].message)
    import mujoco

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

    if visit(arr[0], _waypoint_label(0, n), 0):
        return best
    for i in range(n - 1):
        states, fractions = segment_states(arr[i], arr[i + 1], res)
        for q, t in zip(states, fractions):
            where = _waypoint_label(i + 1, n) if t >= 1.0 else _segment_label(i, float(t))
            if visit(q, where, i + 1 if t >= 1.0 else i):
                return best
    return best


def find_clearance_violations(space: "ArmSpace", path: object, min_clearance: float,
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
    return [Violation(
        "clearance",
        f"clearance {1000 * rep.distance:.1f} mm < {1000 * c:.1f} mm between {rep.pair[0]} and {rep.pair[1]} "
        f"at {rep.where}",
        rep.index,
    )]


def assert_min_clearance(space: "ArmSpace", path: object, min_clearance: float, resolution: float | None = None) -> None:
    """Raise :class:`CheckFailedError` if the moving links come nearer than ``min_clearance`` m to an obstacle
    along ``path``; the message names the waypoint or segment, the pair and the distance."""
    _raise_if(find_clearance_violations(space, path, min_clearance, resolution))


# -------------------------------------------------------------------------------------- trajectories
def _limit_violation(kind: str, values: np.ndarray, limits: np.ndarray, times: np.ndarray, names: Sequence[str],
                     unit: str, tolerance: float) -> Violation | None:
    ratio = np.abs(values) / limits
    over = ratio > 1.0 + tolerance + _LIMIT_EPS
    if not over.any():
        return None
    rows = np.flatnonzero(over.any(axis=1))
    k = int(rows[0])
    j = int(np.argmax(np.where(over[k], ratio[k], -np.inf)))
    wk, wj = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    worst = ""
    if (int(wk), int(wj)) != (k, j):
        worst = f"; worst {100 * (ratio[wk, wj] - 1):.2f} % over ({names[wj]} at t = {times[wk]:.3f} s)"
    return Violation(
        f"{kind}_limits",
        f"{kind} of {names[j]} is {values[k, j]:.4g} {unit} at t = {times[k]:.3f} s (sample {k}), "
        f"{100 * (ratio[k, j] - 1):.2f} % over its limit {limits[j]:.4g} {unit} (tolerance {100 * tolerance:.2f} %); "
        f"{len(rows)} of {len(times)} samples over a limit{worst}",
        k,
        float(times[k]),
    )


def find_limit_violations(robot: Any, trajectory: "Trajectory", tolerance: float = 0.0,
                          rate: float | None = None) -> list[Violation]:
    """Check a trajectory against the robot's joint position, velocity and acceleration limits.

    Args:
        robot: a :class:`~manip_planner.robots.Robot`, or any object with ``velocity_limits`` (rad/s) and
            ``acceleration_limits`` (rad/s^2), optionally ``lower`` / ``upper`` (rad) and ``joint_names``.
        trajectory: a :class:`~manip_planner.trajectory.Trajectory`.
        tolerance: allowed relative excess over a velocity or acceleration limit (0.01 = 1 %).
        rate: re-sample the trajectory at this rate (Hz) before checking; default: its own samples.

    Returns:
        At most one :class:`Violation` per kind (position, velocity, acceleration): the first sample in
        time that exceeds a limit, naming the joint, the time, the value and the limit.
    """
    tol = float(tolerance)
    if not (math.isfinite(tol) and tol >= 0):
        raise InvalidParameterError(f"tolerance must be a finite number >= 0, got {tolerance!r}")
    traj = trajectory.sample(rate) if rate is not None else trajectory
    dof = traj.dof
    names = list(getattr(robot, "joint_names", None) or [f"joint {j}" for j in range(dof)])
    vlim = np.asarray(robot.velocity_limits, dtype=float)
    alim = np.asarray(robot.acceleration_limits, dtype=float)
    if vlim.shape != (dof,) or alim.shape != (dof,):
        raise InvalidParameterError(f"the robot's limits have {vlim.shape[0]} / {alim.shape[0]} joints; "
                                    f"the trajectory has {dof}")
    times = np.asarray(traj.times, dtype=float)
    out: list[Violation] = []
    lower, upper = getattr(robot, "lower", None), getattr(robot, "upper", None)
    if lower is not None and upper is not None:
        pos = np.asarray(traj.positions, dtype=float)
        lo, hi = np.asarray(lower, float), np.asarray(upper, float)
        bad = (pos < lo - 1e-9) | (pos > hi + 1e-9)
        if bad.any():
            k = int(np.flatnonzero(bad.any(axis=1))[0])
            j = int(np.flatnonzero(bad[k])[0])
            out.append(Violation(
                "position_limits",
                f"position of {names[j]} is {pos[k, j]:.6g} rad at t = {times[k]:.3f} s (sample {k}), "
                f"outside its limits [{lo[j]:.6g}, {hi[j]:.6g}] rad",
                k, float(times[k]),
            ))
    for kind, values, limits, unit in (("velocity", traj.velocities, vlim, "rad/s"),
                                       ("acceleration", traj.accelerations, alim, "rad/s^2")):
        v = _limit_violation(kind, np.asarray(values, dtype=float), limits, times, names, unit, tol)
        if v is not None:
            out.append(v)
    return out


def assert_trajectory_within_limits(robot: Any, trajectory: "Trajectory", tolerance: float = 0.0,
                                    rate: float | None = None) -> None:
    """Raise :class:`CheckFailedError` if ``trajectory`` exceeds a joint position, velocity or acceleration
    limit of ``robot`` (by more than ``tolerance``, relative); see :func:`find_limit_violations`."""
    _raise_if(find_limit_violations(robot, trajectory, tolerance, rate))


# ------------------------------------------------------------------------------------------ playback
def find_playback_violations(report: "PlaybackReport", max_tracking_error: float | None = None, *,
                             allow_contacts: bool = False, joint_names: Sequence[str] | None = None) -> list[Violation]:
    """Check a MuJoCo playback: no contact (robot-obstacle or self) unless ``allow_contacts``, and the largest
    tracking error ``|q - q_ref|`` at most ``max_tracking_error`` rad (not checked when ``None``).

    Returns:
        The violations: the first contact (its pair, time and depth) and the largest tracking error
        (its joint and time).
    """
    out: list[Violation] = []
    if not allow_contacts and report.contacts:
        first = report.contacts[0]
        kind = "obstacle" if first.with_obstacle else "self"
        counts = []
        if report.obstacle_contacts:
            counts.append(f"{report.obstacle_contacts} steps with obstacle contact")
        if report.self_contacts:
            counts.append(f"{report.self_contacts} steps with self contact")
        out.append(Violation(
            "contacts",
            f"playback ({report.mode}): {kind} contact between {first.geom1} and {first.geom2} at t = {first.time:.3f} s "
            f"({max(0.0, -1000 * first.dist):.1f} mm deep); {', '.join(counts) or 'contacts seen'}",
            None, first.time,
        ))
    if max_tracking_error is not None and report.max_tracking_error > float(max_tracking_error):
        err = np.abs(np.asarray(report.positions) - np.asarray(report.reference))
        k, j = np.unravel_index(int(np.argmax(err)), err.shape)
        names = list(joint_names) if joint_names is not None else [f"joint {i}" for i in range(err.shape[1])]
        out.append(Violation(
            "tracking_error",
            f"playback ({report.mode}): tracking error {report.max_tracking_error:.4g} rad > {float(max_tracking_error):.4g} rad "
            f"({names[int(j)]} at t = {float(report.times[k]):.3f} s)",
            int(k), float(report.times[k]),
        ))
    return out


def assert_playback_ok(report: "PlaybackReport", max_tracking_error: float | None = None, *,
                       allow_contacts: bool = False, joint_names: Sequence[str] | None = None) -> None:
    """Raise :class:`CheckFailedError` on a playback contact or a tracking error above ``max_tracking_error`` rad."""
    _raise_if(find_playback_violations(report, max_tracking_error, allow_contacts=allow_contacts,
                                       joint_names=joint_names))


# -------------------------------------------------------------------------------------------- suites
def assert_query_passes(suite: "Suite", query: "QuerySpec | str") -> "QueryOutcome":
    """Run one query of a regression suite (:mod:`manip_planner.suite`) and raise :class:`CheckFailedError`
    with its reasons unless it passes; returns the outcome.

    For ``pytest.mark.parametrize("query", suite.queries, ids=lambda q: q.name)``.
    """
    from manip_planner.suite import run_query

    spec = suite.query(query) if isinstance(query, str) else query
    outcome = run_query(suite, spec)
    if not outcome.passed:
        raise CheckFailedError([Violation("suite", f"{suite.name} / {spec.name}: {r}") for r in outcome.reasons])
    return outcome


# ------------------------------------------------------------------------------------------ fixtures
class Cell:
    """A robot in a scene, loaded once: for tests that plan many motions in the same cell.

    Attributes:
        robot: the :class:`~manip_planner.robots.Robot`.
        scene: the :class:`~manip_planner.scenes.Scene`.
    """

    def __init__(self, robot: "Robot", scene: "Scene") -> None:
        self.robot, self.scene = robot, scene

    @functools.cached_property
    def space(self) -> "ArmSpace":
        """A shared :class:`~manip_planner.worlds.arm.ArmSpace` of the cell, for checks and configurations
        (:meth:`plan` plans in a fresh one, so checks never change what a plan finds)."""
        return self.new_space()

    def new_space(self) -> "ArmSpace":
        """A fresh :class:`~manip_planner.worlds.arm.ArmSpace` (about 10-50 ms to build)."""
        from manip_planner.worlds.arm import ArmSpace

        return ArmSpace(self.robot, self.scene)

    def configuration(self, value: object) -> np.ndarray:
        """A named configuration (the scene's, then the robot's) or checked joint values, rad."""
        return self.space.configuration(value)

    def plan(self, start: object, goal: object, **kwargs: Any) -> "ArmPlan":
        """:func:`manip_planner.api.plan` in this cell. Each call plans in a fresh space, so that results
        depend only on the arguments (not on earlier calls); pass ``space=`` to override."""
        from manip_planner.api import plan

        kwargs.setdefault("space", self.new_space())
        return plan(self.robot, self.scene, start, goal, **kwargs)

    def __repr__(self) -> str:
        return f"Cell({self.robot.name!r}, {self.scene.name!r})"


def load_cell(robot: "Robot | str | Path", scene: "Scene | str | Path") -> Cell:
    """A :class:`Cell` from a robot and a scene (names, description / scene file paths, or objects).

    Raises:
        UnknownNameError: unknown robot or scene name (the valid names are listed).
        SceneFileError: a malformed robot or scene file.
    """
    from manip_planner.robots import load_robot
    from manip_planner.scenes import load_scene

    robot_obj = load_robot(robot) if isinstance(robot, (str, Path)) else robot
    scene_obj = load_scene(scene) if isinstance(scene, (str, Path)) else scene
    return Cell(robot_obj, scene_obj)


def make_cell_fixture(robot: "Robot | str | Path", scene: "Scene | str | Path", *, scope: str = "session",
                      name: str | None = None) -> Callable[[], Cell]:
    """A pytest fixture that loads ``robot`` in ``scene`` once per ``scope`` (default: the test session).

    Assign it to a module-level name in a test module or ``conftest.py``; that name is the fixture's
    name (or pass ``name=``)::

        panda_shelf = make_cell_fixture("panda", "shelf")

        def test_reach(panda_shelf):
            plan = panda_shelf.plan("home", "mid_left", seed=0)
            ...

    The fixture returns a :class:`Cell`; do not mutate its robot or scene.
    """
    import pytest

    @pytest.fixture(scope=scope, name=name)
    def _cell() -> Cell:
        return load_cell(robot, scene)

    return _cell


__all__ = [
    "Cell",
    "CheckFailedError",
    "ClearanceReport",
    "Violation",
    "assert_min_clearance",
    "assert_path_valid",
    "assert_playback_ok",
    "assert_query_passes",
    "assert_trajectory_within_limits",
    "find_clearance_violations",
    "find_limit_violations",
    "find_path_violations",
    "find_playback_violations",
    "load_cell",
    "make_cell_fixture",
    "path_clearance",
    "segment_states",
]
