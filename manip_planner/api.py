"""The script entry point for arms: :func:`plan` (and :func:`plan_mbm` for MotionBenchMaker problems).

``plan`` composes objects a user can also build by hand::

    robot = load_robot("panda")                       # robot/loader.py
    scene = load_scene("shelf")                       # scene/scene.py
    space = ArmSpace(robot, scene)                    # spaces/arm.py
    result = solve(space, start, goal, make_planner("apf-rrt-connect"), Pipeline(), seed=0)
    proof = certify_path(space, result.path)          # execution/blend_certify.py: blends, proven free
    trajectory = time_parameterize(result.path, robot.velocity_limits, robot.acceleration_limits,
                                   blends=proof.blends)
    report = Player(robot, scene).play(trajectory)    # execution/playback.py

and returns all of it in an :class:`ArmPlan`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import TypedDict, Unpack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from manip_planner.errors import (
    InvalidParameterError,
    InvalidStateError,
    ManipPlannerError,
    SceneFileError,
    UnknownNameError,
    check_real_coordinates,
)
from manip_planner.execution.blend_certify import PathCertificate, certify_path
from manip_planner.execution.export import check_rate, joint_units, sample_trajectory
from manip_planner.execution.playback import KinematicPlayback, PDPlayback, PlaybackReport, Player
from manip_planner.execution.trajectory import TIMINGS, TimeParameterization, Trajectory, time_parameterize
from manip_planner.paths import densify
from manip_planner.planners import RRTConnect, make_planner
from manip_planner.postprocess import Pipeline
from manip_planner.query.budget import Budget, CancelToken
from manip_planner.query.goals import Goal, GoalSet, JointGoal, PoseGoal, PositionGoal
from manip_planner.query.ik import IKSettings
from manip_planner.query.result import FrozenDict, PlanResult, Status
from manip_planner.query.solve import solve
from manip_planner.robot.loader import Robot, load_robot
from manip_planner.scene.scene import MBMProblem, Scene, allow_goal_contact, load_mbm_problem, load_scene
from manip_planner.spaces.arm import ArmSpace


@dataclass(frozen=True)
class ArmPlan:
    """Everything :func:`plan` produced, built once when it ends (frozen, like :class:`PlanResult`).

    The core result and the two stages after it each keep their own status: ``result.status`` is
    how planning, post-processing and verification ended (``solve``'s result, never rewritten),
    ``trajectory_status`` and ``playback_status`` how the trajectory and playback stages did.
    ``status`` is the first failure of the three, so a query whose trajectory check ran out of
    time has ``status`` TIMEOUT and ``trajectory_status`` TIMEOUT, while ``result`` stays the
    solved, verified result it was.

    Attributes:
        result: the core :class:`PlanResult` (status, paths per stage, timings, counts, trees).
        trajectory: the time-stamped trajectory of the final path (``None`` if unsolved).
        playback: the MuJoCo execution report (``None`` if unsolved or not asked for).
        space: the planning space (robot, scene, checker) the query ran in.
        timings: seconds per stage, the planner's stages plus ``"trajectory_check"`` (choosing the corner
            blends and proving the executed path free), ``"time_parameterize"`` and ``"playback"``.
        trajectory_valid: whether the executed path (blends and straight parts) was proven free
            (:mod:`manip_planner.execution.blend_certify`).
        certificate: that proof (blends, the padding proven, departure floors), ``None`` if it did not run.
        message: why the query failed or what was changed (empty when nothing to say).
        trajectory_status: the trajectory stage: ``SOLVED`` (a trajectory whose executed path is proven to
            keep the padding, and its departures' floors on their own segments), ``CANCELLED`` (a cancel came
            before or during it), ``VERIFICATION_FAILED`` (part of the executed path could not be proven free;
            the trajectory is kept, with the reason in ``message``); ``None`` when it did not run.
        playback_status: the playback stage: ``SOLVED`` (played to the end), ``CANCELLED``
            (cancelled before or during it); ``None`` when it did not run.
    """

    result: PlanResult
    trajectory: Trajectory | None
    playback: PlaybackReport | None
    space: ArmSpace
    timings: Mapping[str, float] = field(default_factory=FrozenDict)
    trajectory_valid: bool | None = None
    message: str = ""
    trajectory_status: Status | None = None
    playback_status: Status | None = None
    certificate: PathCertificate | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.timings, FrozenDict):
            object.__setattr__(self, "timings", FrozenDict(self.timings))
        if not self.result.solved and (self.trajectory_status is not None or self.playback_status is not None):
            raise InvalidParameterError("an unsolved result has no trajectory or playback stage")
        if self.playback_status is not None and self.trajectory_status is not Status.SOLVED:
            raise InvalidParameterError("playback runs only after a collision-free trajectory")

    @property
    def status(self) -> Status:
        """The first failure among planning, the trajectory stage and playback; ``SOLVED`` if none."""
        for s in (self.result.status, self.trajectory_status, self.playback_status):
            if s is not None and not s.solved:
                return s
        return Status.SOLVED

    @property
    def solved(self) -> bool:
        """True when the query was solved and every stage after it (trajectory, playback) that ran succeeded."""
        return self.status.solved

    @property
    def path(self) -> np.ndarray | None:
        """The final joint-space waypoints (the verified path of ``result``), ``(N, dof)`` rad."""
        return self.result.path

    @property
    def robot(self) -> Robot:
        return self.space.robot

    @property
    def scene(self) -> Scene:
        return self.space.scene

    def trajectory_samples(self, rate: float = 100.0):
        """The trajectory for a controller: time, positions, velocities and accelerations per joint at
        ``rate`` Hz plus the final instant (:class:`manip_planner.execution.export.TrajectorySamples`),
        or ``None`` when there is no trajectory (unsolved)."""
        check_rate(rate)
        if self.trajectory is None:
            return None
        return sample_trajectory(self.trajectory, self.robot.joint_names, rate, joint_units(self.robot))

    def summary(self) -> dict[str, object]:
        """JSON-ready summary: status, path, timings, lengths, counts, trajectory and playback."""
        out = self.result.summary()
        out.update(
            {
                "status": self.status.value,
                "stage_status": {
                    "plan": self.result.status.value,
                    "trajectory": None if self.trajectory_status is None else self.trajectory_status.value,
                    "playback": None if self.playback_status is None else self.playback_status.value,
                },
                "robot": self.robot.name,
                "scene": self.scene.name,
                "joint_names": list(self.robot.joint_names),
                "padding_m": float(getattr(self.space, "padding", 0.0)),
                "message": self.message or self.result.message,
                "timings": dict(self.timings),
                "time_total_s": float(sum(self.timings.values())),
                "trajectory": None
                if self.trajectory is None
                else {**self.trajectory.summary(), "collision_free": self.trajectory_valid,
                      "clearance_bound_m": None if self.certificate is None else self.certificate.clearance_bound},
                "playback": None if self.playback is None else self.playback.summary(),
            }
        )
        return out


def _resolve_world(robot: Robot | str, scene: Scene | str | Path) -> tuple[Robot, Scene]:
    if not isinstance(robot, (str, Path, Robot)):
        raise InvalidParameterError(f"robot must be a robot name, a description path or a Robot, got {robot!r}")
    if not isinstance(scene, (str, Path, Scene)):
        raise InvalidParameterError(f"scene must be a scene name, a scene file path or a Scene, got {scene!r}")
    robot = load_robot(robot) if isinstance(robot, (str, Path)) else robot
    scene = load_scene(scene) if isinstance(scene, (str, Path)) else scene
    return robot, scene


def build_space(robot: Robot, scene: Scene) -> ArmSpace:
    """``ArmSpace(robot, scene)``, with MuJoCo's own errors (a model it cannot compile) as a
    :class:`SceneFileError` naming the scene."""
    try:
        return ArmSpace(robot, scene)
    except ManipPlannerError:
        raise
    except Exception as exc:  # mujoco.FatalError, ValueError from the model compiler
        if not type(exc).__module__.startswith("mujoco") and not isinstance(exc, ValueError):
            raise
        raise SceneFileError(scene.source, "(obstacles)", f"MuJoCo cannot build the scene: {str(exc)[:300]}") from None


def warm_up_trajectory(robot: Robot, settings: TimeParameterization = TimeParameterization()) -> None:
    """Time a two-segment path once, outside any query's clock (kept for callers; the timing has no
    one-time set-up of its own since it no longer uses TOPP-RA)."""
    q = np.zeros((3, robot.dof))
    q[1, 0], q[2, 0] = 0.05, 0.1
    time_parameterize(np.clip(q, robot.lower, robot.upper), robot.velocity_limits, robot.acceleration_limits, settings)


#: Names ``plan`` accepts for its ``playback`` argument (as the CLI's ``--playback``).
PLAYBACK_NAMES = ("pd", "kinematic", "none")
#: Names ``plan`` accepts for its ``time_parameterization`` argument: a timing (:data:`TIMINGS`), or none.
TIME_PARAMETERIZATION_NAMES = (*TIMINGS, "none")


def playback_setting(value: object) -> PDPlayback | KinematicPlayback | None:
    """``plan``'s ``playback``: a settings object, ``None``, or one of :data:`PLAYBACK_NAMES`.

    Raises:
        InvalidParameterError: anything else (the valid values listed).
    """
    if value is None or isinstance(value, (PDPlayback, KinematicPlayback)):
        return value
    if value == "pd":
        return PDPlayback()
    if value == "kinematic":
        return KinematicPlayback()
    if value == "none":
        return None
    raise InvalidParameterError(f"playback must be one of {', '.join(map(repr, PLAYBACK_NAMES))}, a PDPlayback or "
                                f"KinematicPlayback, or None; got {value!r}")


def time_parameterization_setting(value: object) -> TimeParameterization | None:
    """``plan``'s ``time_parameterization``: settings, ``None``, or one of :data:`TIME_PARAMETERIZATION_NAMES`.

    Raises:
        InvalidParameterError: anything else (the valid values listed).
    """
    if value is None or isinstance(value, TimeParameterization):
        return value
    if isinstance(value, str) and value in TIME_PARAMETERIZATION_NAMES:
        return None if value == "none" else TimeParameterization(timing=value)
    raise InvalidParameterError(f"time_parameterization must be one of "
                                f"{', '.join(map(repr, TIME_PARAMETERIZATION_NAMES))}, a TimeParameterization, "
                                f"or None; got {value!r}")


def plan(
    robot: Robot | str = "panda",
    scene: Scene | str | Path = "empty",
    start: object = "home",
    goal: object = "home",
    planner: RRTConnect | str = "apf-rrt-connect",
    *,
    seed: int | np.random.Generator = 0,
    time_limit: float | None = 1.0,
    budget: Budget | None = None,
    postprocess: Pipeline | None = None,
    space: ArmSpace | None = None,
    time_parameterization: TimeParameterization | str | None = TimeParameterization(),
    playback: PDPlayback | KinematicPlayback | str | None = PDPlayback(),
    ik: IKSettings | None = None,
    padding: float | None = None,
) -> ArmPlan:
    """Plan a collision-free motion of an arm, time-parameterise it and execute it in MuJoCo.

    Args:
        robot: a robot name (``"panda"``, ``"ur5"``), a description path, or a :class:`Robot`.
        scene: a scene name (``"shelf"`` ...), a scene file path, or a :class:`Scene`.
        start: a named configuration (the scene's, then the robot's) or joint values, rad.
        goal: the same, or a scene's named pose, or a goal object (:mod:`manip_planner.query.goals`:
            ``PoseGoal``, ``PositionGoal``, ``GoalSet``, ``JointGoal``). Task-space goals are reached
            through inverse kinematics (stage ``"ik"``; settings ``ik``).
        planner: ``"apf-rrt-connect"``, ``"rrt-connect"`` or a planner object.
        seed: seed (or generator) of the query's randomness.
        time_limit: seconds for planning, post-processing and verification (ignored if ``budget`` is
            given). The trajectory stage has its own budget, ``time_parameterization.budget``: its blend
            search stops when both that (counted from the stage's start) and the query's budget are spent.
        postprocess: the post-processing passes (default: shortening then smoothing).
        space: a prebuilt :class:`ArmSpace` of this robot and scene (to reuse its models across queries).
        time_parameterization: trajectory settings (``timing="stop-and-go"`` to stop at every waypoint), or a
            timing's name (``"blend"``, ``"stop-and-go"``: the default settings with it); ``None`` or ``"none"``
            skips the trajectory (and playback).
        playback: playback settings, or ``"pd"`` / ``"kinematic"`` (their defaults); ``None`` or ``"none"``
            skips playback.
        ik: IK settings for task-space goals (default :class:`~manip_planner.query.ik.IKSettings`).
        padding: the distance (m) the path and its trajectory keep from the obstacles (default: the
            robot's ``[planning] padding``, or the given space's); a start or goal nearer than it leaves it
            along a short certified departure (:mod:`manip_planner.query.departure`).

    Returns:
        An :class:`ArmPlan`. A start or goal in collision gives status
        ``INVALID_START`` / ``INVALID_GOAL`` with the colliding pairs in the message.

    Raises:
        UnknownNameError: unknown robot, scene, planner or configuration name (valid names listed).
        InvalidStateError: start or goal with the wrong number of joints, NaN, or outside the joint limits.
        SceneFileError: a malformed scene or robot file.
        InvalidParameterError: a bad setting (``playback``, ``time_parameterization`` ...), before any work.
    """
    time_parameterization = time_parameterization_setting(time_parameterization)
    playback = playback_setting(playback)
    if space is None:
        robot_obj, scene_obj = _resolve_world(robot, scene)
        space = build_space(robot_obj, scene_obj)
    elif not isinstance(space, ArmSpace):
        raise InvalidParameterError(f"space must be an ArmSpace, got {type(space).__name__}")
    if padding is not None:
        space = space.with_padding(padding)
    for which, q in (("start", start), ("goal", goal)):
        if not isinstance(q, str):
            check_real_coordinates(q, which)
    q_start = space.configuration(start, "start")
    q_goal = resolve_goal(space, goal)
    if not isinstance(planner, (str, RRTConnect)):
        raise InvalidParameterError(f"planner must be a planner name or a planner object, got {planner!r}")
    planner_obj = make_planner(planner) if isinstance(planner, str) else planner
    if budget is not None and not isinstance(budget, Budget):
        raise InvalidParameterError(f"budget must be a Budget, got {type(budget).__name__}")
    budget = budget if budget is not None else Budget(time_limit=time_limit)

    t_query = time.perf_counter()
    result = solve(space, q_start, q_goal, planner_obj, postprocess, seed=seed, budget=budget, ik=ik)
    message = ""
    if result.status is Status.INVALID_START:
        in_padding = space.padding > 0 and space.with_padding(0.0).is_valid(q_start)
        message = result.message if in_padding else f"start is in collision: {space.explain(q_start)}"
    elif result.status is Status.INVALID_GOAL:
        if isinstance(q_goal, np.ndarray) and space.padding > 0 and space.with_padding(0.0).is_valid(q_goal):
            message = result.message
        elif isinstance(q_goal, np.ndarray):
            message = f"goal is in collision: {space.explain(q_goal)}"
        else:
            message = f"goal: {result.message}"
    if not result.solved or time_parameterization is None:
        return ArmPlan(result, None, None, space, timings=dict(result.stage_times), message=message)
    return _after_planning(space, result, budget, t_query, time_parameterization, playback)


def _after_planning(
    space: ArmSpace, result: PlanResult, budget: Budget, t_query: float,
    settings: TimeParameterization, playback: PDPlayback | KinematicPlayback | None,
) -> ArmPlan:
    """The trajectory and playback stages of a solved ``result``, and the query's :class:`ArmPlan`."""
    assert result.path is not None, "called for a solved result, which has its path"
    robot_obj = space.robot
    timings: dict[str, float] = dict(result.stage_times)
    traj: Trajectory | None = None
    proof: PathCertificate | None = None

    def done(trajectory_status: Status, message: str, valid: bool | None = None, report: PlaybackReport | None = None,
             playback_status: Status | None = None) -> ArmPlan:
        return ArmPlan(result, traj, report, space, timings=timings, trajectory_valid=valid, message=message,
                       trajectory_status=trajectory_status, playback_status=playback_status, certificate=proof)

    deadline = None if budget.time_limit is None else t_query + budget.time_limit
    if budget.cancel is not None and budget.cancel.cancelled:
        return done(Status.CANCELLED, "cancelled before the trajectory stage")
    t0 = time.perf_counter()
    stage_deadline = t0 + settings.budget if deadline is None else max(deadline, t0 + settings.budget)
    proof = certify_path(space, result.path, settings, stage_deadline, budget.cancel)
    timings["trajectory_check"] = time.perf_counter() - t0
    if proof.proven is None:
        return done(Status.CANCELLED, "cancelled while proving the trajectory free")
    t0 = time.perf_counter()
    traj = time_parameterize(result.path, robot_obj.velocity_limits, robot_obj.acceleration_limits, settings,
                             proof.blends)
    timings["time_parameterize"] = time.perf_counter() - t0
    valid = bool(proof.proven)
    message = proof.message
    if not valid:
        return done(Status.VERIFICATION_FAILED, f"the executed trajectory could not be proven free: {message}", valid)
    if playback is None:
        return done(Status.SOLVED, message, valid)
    if budget.cancel is not None and budget.cancel.cancelled:
        return done(Status.SOLVED, "cancelled before the playback", valid, None, Status.CANCELLED)
    t0 = time.perf_counter()
    report = Player(robot_obj, space.scene, playback).play(traj, cancel=budget.cancel)
    timings["playback"] = time.perf_counter() - t0
    if report.cancelled:
        return done(Status.SOLVED, "cancelled during the playback", valid, report, Status.CANCELLED)
    return done(Status.SOLVED, message, valid, report, Status.SOLVED)


def resolve_goal(space: ArmSpace, goal: object) -> np.ndarray | Goal:
    """A goal argument as a configuration array or a goal object: names are configurations
    (the scene's, then the robot's) or the scene's named poses; names inside goal objects are resolved.

    Raises:
        UnknownNameError: a name that is neither (the valid configuration and pose names are listed).
    """
    if isinstance(goal, str):
        poses = space.scene.named_poses(space.robot.name)
        if goal in poses and goal not in space.named_configurations():
            return poses[goal]
        try:
            return space.configuration(goal, "goal")
        except UnknownNameError:
            names = set(space.named_configurations()) | set(poses)
            raise UnknownNameError(f"{space.robot.name} configuration or pose", goal, names) from None
    if isinstance(goal, JointGoal):
        return space.configuration(goal.configuration, "goal")
    if isinstance(goal, GoalSet):
        return GoalSet(tuple(space.configuration(c, f"goal set member {i}") for i, c in enumerate(goal.configurations)))
    if isinstance(goal, (PoseGoal, PositionGoal)):
        return goal
    return space.configuration(goal, "goal")


#: States checked between two looks at the deadline in :func:`trajectory_free`.
_TRAJECTORY_CHUNK = 64


def trajectory_free(
    space: ArmSpace, trajectory: Trajectory, spacing: float, deadline: float | None = None,
    cancel: CancelToken | None = None,
) -> bool | None:
    """True when the trajectory's positions, resampled so that consecutive states are at most
    ``spacing`` rad apart (joint-space distance), are all collision-free (exact geometry).

    ``deadline`` is a ``time.perf_counter()`` value; past it, or once ``cancel`` is set, the check
    stops and returns ``None``.
    """
    pts = trajectory.positions
    if len(pts) < 2:
        return space.states_valid(pts)
    dense = densify(pts, spacing)
    for i in range(0, len(dense), _TRAJECTORY_CHUNK):
        if deadline is not None and time.perf_counter() > deadline:
            return None
        if cancel is not None and cancel.cancelled:
            return None
        if not space.states_valid(dense[i : i + _TRAJECTORY_CHUNK]):
            return False
    return True


class PlanOptions(TypedDict, total=False):
    """The keyword options of :func:`plan` that :func:`plan_mbm` passes on (all but ``space``)."""

    seed: int | np.random.Generator
    time_limit: float | None
    budget: Budget | None
    postprocess: Pipeline | None
    time_parameterization: TimeParameterization | str | None
    playback: PDPlayback | KinematicPlayback | str | None
    ik: IKSettings | None
    padding: float | None


def plan_mbm(
    path: str | Path,
    problem: int,
    planner: RRTConnect | str = "apf-rrt-connect",
    *,
    robot: Robot | str | None = None,
    goal_contact: float | None = None,
    space: ArmSpace | None = None,
    **kwargs: Unpack[PlanOptions],
) -> ArmPlan:
    """Plan one MotionBenchMaker problem (by its ``id``) the same way as :func:`plan`.

    ``goal_contact`` (rad): the gripper may touch the family's grasp target within that distance of the goal
    (:func:`manip_planner.scene.scene.allow_goal_contact`; MBM's ``cage`` goals touch their cube).

    A start or goal outside the robot's joint limits is reported as status
    ``INVALID_START`` / ``INVALID_GOAL`` with the reason (not raised), like one in collision.

    Raises:
        UnknownNameError: no problem with that id (the ids are listed).
        SceneFileError: a malformed problem file.
        InvalidParameterError: a bad ``playback`` or ``time_parameterization``, before any work.
    """
    if "playback" in kwargs:
        kwargs["playback"] = playback_setting(kwargs["playback"])
    if "time_parameterization" in kwargs:
        kwargs["time_parameterization"] = time_parameterization_setting(kwargs["time_parameterization"])
    prob = load_mbm_problem(path, problem)
    if goal_contact is not None:
        prob = allow_goal_contact(prob, goal_contact)
    robot_obj = load_robot(robot or prob.robot) if not isinstance(robot, Robot) else robot
    _check_joint_names(prob, robot_obj)
    space = space or build_space(robot_obj, prob.scene)
    for which, q in (("start", prob.start), ("goal", prob.goal)):
        try:
            space.validate_state(q, which)
        except InvalidStateError as exc:
            status = Status.INVALID_START if which == "start" else Status.INVALID_GOAL
            res = PlanResult(status, str(planner if isinstance(planner, str) else planner.name),
                             np.asarray(prob.start, float), np.asarray(prob.goal, float), message=str(exc))
            return ArmPlan(res, None, None, space, message=f"{prob.scene.name}: {exc}")
    return plan(robot_obj, prob.scene, "start", "goal", planner, space=space, **kwargs)


def _check_joint_names(prob: MBMProblem, robot: Robot) -> None:
    if tuple(prob.joint_names) != tuple(robot.joint_names):
        raise SceneFileError(
            prob.scene.source, "joint_names",
            f"are {list(prob.joint_names)}; {robot.name}'s arm joints are {list(robot.joint_names)}",
        )


__all__ = ["ArmPlan", "PLAYBACK_NAMES", "TIME_PARAMETERIZATION_NAMES", "build_space", "plan", "plan_mbm",
           "playback_setting", "resolve_goal", "time_parameterization_setting", "trajectory_free",
           "warm_up_trajectory"]
