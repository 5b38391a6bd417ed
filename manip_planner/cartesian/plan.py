"""``plan_cartesian``: a Cartesian move from a script, followed, timed, checked and played back.

::

    import manip_planner as mp
    move = mp.plan_cartesian("panda", "table", start="home", move="dz=-0.1")        # straight down 10 cm
    move.reason, move.fraction          # StopReason.COMPLETED, 1.0 (or where and why it stopped)
    move.trajectory                     # timed (the trajectory stage; stop-and-go if that leaves the line)
    move.max_position_error, move.max_orientation_error   # of the timed trajectory to the line, m / rad

The stages: :func:`~manip_planner.cartesian.follow.follow` (IK along the path, each step certified);
the achieved waypoints re-checked discretely at 1/4 of the space's resolution (the independent check of
planned paths); time parameterisation of the achieved part
(:func:`manip_planner.execution.trajectory.time_parameterize`);
its positions checked for collisions (:func:`manip_planner.api.trajectory_free`) and their frame poses
against the path at ``check_rate`` Hz (Pinocchio); a spline that fails either is replaced by the exact
polyline (:func:`~manip_planner.execution.trajectory.stop_and_go`); then MuJoCo playback. A partial move keeps
its trajectory and playback, as MoveIt's ``computeCartesianPath`` returns the part it achieved.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from manip_planner.api import build_space, trajectory_free, warm_up_trajectory
from manip_planner.cartesian.follow import CartesianResult, CartesianSettings, StopReason, follow
from manip_planner.cartesian.path import CartesianPath, parse_delta
from manip_planner.errors import InvalidParameterError, UnknownNameError, check_positive
from manip_planner.execution.playback import KinematicPlayback, PDPlayback, PlaybackReport, Player
from manip_planner.execution.trajectory import TimeParameterization, Trajectory, stop_and_go, time_parameterize
from manip_planner.query.result import FrozenDict, PlanResult, Status
from manip_planner.query.solve import VERIFY_RESOLUTION_FACTOR
from manip_planner.robot.loader import Robot, load_robot
from manip_planner.scene.scene import Scene, load_scene
from manip_planner.spaces.arm import ArmSpace

#: The default trajectory and playback settings (one instance each: settings objects are frozen).
DEFAULT_TIMING = TimeParameterization()
DEFAULT_PLAYBACK = PDPlayback()
#: Largest pose error (m, rad) of the timed trajectory to the path before it falls back to stop-and-go.
TRAJECTORY_POSITION_TOLERANCE = 1e-3
TRAJECTORY_ORIENTATION_TOLERANCE = 0.01
#: Rate (Hz) at which the timed trajectory's poses are checked against the path.
POSE_CHECK_RATE = 1000.0


def frame_pose(robot: Robot, q: np.ndarray, frame: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World position (m) and rotation matrix of ``frame`` (default: the end effector) at ``q``.

    Raises:
        UnknownNameError: unknown frame (valid frames listed).
    """
    frame = robot.ee_frame if frame is None else frame
    model: Any = robot.model
    names = [f.name for f in model.frames]
    if frame not in names:
        raise UnknownNameError(f"{robot.name} frame", frame, names)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    M = data.oMf[int(model.getFrameId(frame))]
    return np.array(M.translation), np.array(M.rotation)


def path_from(
    robot: Robot,
    q: np.ndarray,
    *,
    move: str | Sequence[float] | None = None,
    rotation: Sequence[float] | None = None,
    poses: Sequence[object] | None = None,
    frame: str | None = None,
    orientation: str | None = None,
    in_frame: bool = False,
) -> CartesianPath:
    """The Cartesian path from ``frame``'s pose at ``q``: a relative ``move`` (``"dz=-0.1,rz=0.2"`` or a
    translation ``(dx, dy, dz)`` m with ``rotation`` ``(rx, ry, rz)`` rad), or a list of ``poses``.
    ``in_frame``: the move's axes are the frame's own (the tool's z for an approach), not the world's.

    Raises:
        InvalidParameterError: neither or both of ``move`` and ``poses``; a malformed move.
    """
    if (move is None) == (poses is None):
        raise InvalidParameterError("give a Cartesian move (e.g. 'dz=-0.1') or a list of poses, one of them")
    p0, R0 = frame_pose(robot, q, frame)
    if poses is not None:
        return CartesianPath.through(p0, R0, poses, orientation=orientation or "slerp")
    if isinstance(move, str):
        if rotation is not None:
            raise InvalidParameterError("a move given as text holds its rotation (rx, ry, rz): rotation must be None")
        dp, w = parse_delta(move)
    else:
        dp = np.asarray(move, dtype=float)
        w = np.zeros(3) if rotation is None else np.asarray(rotation, dtype=float)
        if dp.shape != (3,) or w.shape != (3,):
            raise InvalidParameterError(f"move and rotation must be 3 numbers each, got {move!r} and {rotation!r}")
    if in_frame:
        dp, w = R0 @ dp, R0 @ w
    return CartesianPath.line(p0, R0, dp, w, orientation=orientation)


@dataclass(frozen=True)
class CartesianPlan:
    """What :func:`plan_cartesian` produced (frozen).

    Attributes:
        move: the :class:`CartesianResult` (reason, fraction, waypoints).
        result: the achieved waypoints as a :class:`PlanResult` (planner ``"cartesian"``, path stage
            ``"cartesian"``), ``SOLVED`` when at least one step was made (the achieved part is a verified
            path, complete or not: see ``reason``), for recordings and the summary.
        trajectory: the timed achieved part, or ``None`` (no step made, or not asked for).
        playback: MuJoCo's execution of it, or ``None``.
        space: the space the move was certified in.
        trajectory_valid: whether the timed trajectory passed the collision check.
        max_position_error, max_orientation_error: of the timed trajectory's frame poses (at
            :data:`POSE_CHECK_RATE`) to the path, m and rad (``nan`` without a trajectory).
        timings: seconds per stage (``cartesian``, ``verify``, ``time_parameterize``, ``trajectory_check``,
            ``playback``).
        message: what happened besides the move (a fallback to stop-and-go, ...).
    """

    move: CartesianResult
    result: PlanResult
    trajectory: Trajectory | None
    playback: PlaybackReport | None
    space: ArmSpace
    trajectory_valid: bool | None = None
    max_position_error: float = math.nan
    max_orientation_error: float = math.nan
    timings: Mapping[str, float] = field(default_factory=FrozenDict)
    message: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.timings, FrozenDict):
            object.__setattr__(self, "timings", FrozenDict(self.timings))

    @property
    def reason(self) -> StopReason:
        return self.move.reason

    @property
    def fraction(self) -> float:
        return self.move.fraction

    @property
    def completed(self) -> bool:
        """The whole path was followed, and its trajectory (when timed) is collision-free and on the line."""
        return self.move.completed and self.trajectory_valid is not False and self.pose_ok is not False

    @property
    def pose_ok(self) -> bool | None:
        """Whether the timed trajectory stays within 1 mm / 0.01 rad of the path (``None``: no trajectory)."""
        if self.trajectory is None:
            return None
        return (
            self.max_position_error <= TRAJECTORY_POSITION_TOLERANCE
            and self.max_orientation_error <= TRAJECTORY_ORIENTATION_TOLERANCE
        )

    @property
    def path(self) -> np.ndarray:
        return self.move.path

    @property
    def robot(self) -> Robot:
        return self.space.robot

    @property
    def scene(self) -> Scene:
        return self.space.scene

    # what recordings of plans read (viz.arm.record_arm)
    trajectory_status = None
    playback_status = None

    def summary(self) -> dict[str, object]:
        return {
            "kind": "cartesian",
            **self.move.summary(),
            "robot": self.robot.name,
            "scene": self.scene.name,
            "joint_names": list(self.robot.joint_names),
            "completed": self.completed,
            "trajectory": None
            if self.trajectory is None
            else {**self.trajectory.summary(), "collision_free": self.trajectory_valid},
            "max_position_error_m": self.max_position_error,
            "max_orientation_error_rad": self.max_orientation_error,
            "playback": None if self.playback is None else self.playback.summary(),
            "timings": dict(self.timings),
            "message": self.message,
        }


def pose_errors(robot: Robot, frame: str, path: CartesianPath, positions: np.ndarray) -> tuple[float, float]:
    """Largest position (m) and orientation (rad) error to ``path`` of ``frame`` at each joint configuration of
    ``positions`` ``(T, dof)`` (Pinocchio forward kinematics; :meth:`CartesianPath.deviation`)."""
    model: Any = robot.model
    data = model.createData()
    fid = int(model.getFrameId(frame))
    P = np.empty((len(positions), 3))
    Rs = np.empty((len(positions), 3, 3))
    for k, q in enumerate(positions):
        pin.framesForwardKinematics(model, data, q)
        P[k], Rs[k] = data.oMf[fid].translation, data.oMf[fid].rotation
    pe, oe = path.deviation(P, Rs)
    return float(pe.max()), float(oe.max())


def time_move(
    space: ArmSpace,
    move: CartesianResult,
    settings: TimeParameterization = DEFAULT_TIMING,
    check_rate: float = POSE_CHECK_RATE,
) -> tuple[Trajectory, bool, float, float, str, dict[str, float]]:
    """The timed trajectory of a move's waypoints: the trajectory stage's, or the exact polyline when that
    collides or leaves the path by more than 1 mm / 0.01 rad. Returns it with its collision verdict, its
    largest pose errors (m, rad, at ``check_rate`` Hz), a message and the stage times."""
    check_positive("check_rate", check_rate)
    robot = space.robot
    check = space.with_padding(move.padding) if space.padding != move.padding else space
    fine = space.resolution * VERIFY_RESOLUTION_FACTOR
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    traj = time_parameterize(move.path, robot.velocity_limits, robot.acceleration_limits, settings)
    timings["time_parameterize"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    message = ""
    valid = bool(trajectory_free(check, traj, fine))
    pe, oe = pose_errors(robot, move.frame, move.cartesian, traj.sample(check_rate).positions)
    if not valid or pe > TRAJECTORY_POSITION_TOLERANCE or oe > TRAJECTORY_ORIENTATION_TOLERANCE:
        why = "collides" if not valid else f"leaves the line ({pe * 1000:.2f} mm, {oe:.4f} rad)"
        traj = stop_and_go(move.path, robot.velocity_limits, robot.acceleration_limits, settings)
        valid = bool(trajectory_free(check, traj, fine))
        pe, oe = pose_errors(robot, move.frame, move.cartesian, traj.sample(check_rate).positions)
        message = f"the spline trajectory {why}; using the exact polyline (stop-and-go)"
    timings["trajectory_check"] = time.perf_counter() - t0
    return traj, valid, pe, oe, message, timings


def verify_waypoints(space: ArmSpace, move: CartesianResult) -> bool:
    """The independent check: every segment of the achieved waypoints free at 1/4 of the space's resolution
    (discrete, at the padding the move was certified at)."""
    check = space.with_padding(move.padding) if space.padding != move.padding else space
    fine = space.resolution * VERIFY_RESOLUTION_FACTOR
    P = move.path
    return all(check.is_motion_valid(a, b, resolution=fine) for a, b in zip(P[:-1], P[1:], strict=False))


def as_plan_result(move: CartesianResult, start: np.ndarray, verified: bool) -> PlanResult:
    """The achieved waypoints as a :class:`PlanResult` (``SOLVED`` when a step was made and they verify)."""
    ok = len(move.path) >= 2 and verified
    msg = "" if move.completed else f"{move.reason.value} at {100 * move.fraction:.1f}%: {move.message}"
    if ok:
        status = Status.SOLVED
    elif len(move.path) >= 2:
        status = Status.VERIFICATION_FAILED
    else:  # not one step: the start is in collision, or the path cannot be entered from it
        status = Status.INVALID_START if move.stats.get("start_invalid") else Status.INVALID_GOAL
    return PlanResult(
        status,
        "cartesian",
        np.asarray(start, float),
        np.asarray(move.path[-1], float),
        paths={"cartesian": move.path},
        path=move.path if ok else None,
        stage_times={"cartesian": move.time},
        message=msg,
        verified=ok,
    )


def plan_cartesian(
    robot: Robot | str = "panda",
    scene: Scene | str | Path = "empty",
    start: object = "home",
    move: str | Sequence[float] | None = None,
    *,
    rotation: Sequence[float] | None = None,
    poses: Sequence[object] | None = None,
    frame: str | None = None,
    orientation: str | None = None,
    in_frame: bool = False,
    space: ArmSpace | None = None,
    padding: float | None = None,
    settings: CartesianSettings | None = None,
    time_parameterization: TimeParameterization | None = DEFAULT_TIMING,
    playback: PDPlayback | KinematicPlayback | None = DEFAULT_PLAYBACK,
) -> CartesianPlan:
    """Move ``frame`` (default: the end effector) along a straight line or through poses from ``start``.

    Args:
        robot, scene, start: as for :func:`manip_planner.api.plan`.
        move: ``"dz=-0.1"`` (keys dx dy dz m, rx ry rz rad) or a translation ``(dx, dy, dz)`` m.
        rotation: with a translation, a rotation vector ``(rx, ry, rz)`` rad (world axes, about the frame).
        poses: instead of ``move``: poses to pass through (``PoseGoal`` or ``(position, quaternion wxyz)``).
        orientation: ``"hold"`` (default for a move without rotation) or ``"slerp"``.
        in_frame: the move's axes are the frame's own.
        space: a prebuilt space (its allowed contacts and held objects apply); ``padding``: m.
        settings: :class:`CartesianSettings`.
        time_parameterization: trajectory settings; ``None`` skips the trajectory and playback.
        playback: playback settings; ``None`` skips playback.

    Raises:
        UnknownNameError, InvalidStateError, InvalidParameterError: bad names, start or move (before any work).
    """
    if space is None:
        robot_obj = load_robot(robot) if isinstance(robot, (str, Path)) else robot
        scene_obj = load_scene(scene) if isinstance(scene, (str, Path)) else scene
        space = build_space(robot_obj, scene_obj)
    elif not isinstance(space, ArmSpace):
        raise InvalidParameterError(f"space must be an ArmSpace, got {type(space).__name__}")
    if padding is not None:
        space = space.with_padding(padding)
    q0 = space.configuration(start, "start")
    path = path_from(
        space.robot,
        q0,
        move=move,
        rotation=rotation,
        poses=poses,
        frame=frame,
        orientation=orientation,
        in_frame=in_frame,
    )
    if time_parameterization is not None:
        warm_up_trajectory(space.robot, time_parameterization)
    res = follow(space, q0, path, frame=frame, settings=settings)
    timings = {"cartesian": res.time}
    t0 = time.perf_counter()
    verified = verify_waypoints(space, res) if len(res.path) >= 2 else False
    timings["verify"] = time.perf_counter() - t0
    result = as_plan_result(res, q0, verified)
    if not result.solved or time_parameterization is None:
        return CartesianPlan(res, result, None, None, space, timings=timings, message=result.message)
    traj, valid, pe, oe, message, t = time_move(space, res, time_parameterization)
    timings.update(t)
    report = None
    if playback is not None and valid:
        t0 = time.perf_counter()
        report = Player(space.robot, space.scene, playback).play(traj)
        timings["playback"] = time.perf_counter() - t0
    return CartesianPlan(res, result, traj, report, space, valid, pe, oe, timings, message)


__all__ = [
    "CartesianPlan",
    "as_plan_result",
    "frame_pose",
    "path_from",
    "plan_cartesian",
    "pose_errors",
    "time_move",
    "verify_waypoints",
]
