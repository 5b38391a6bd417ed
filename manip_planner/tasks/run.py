"""Running a task: each stage from where the last ended; per-stage results, one trajectory, one playback.

:func:`run_task` checks the whole task before any work (robot, scene, start, every goal name, every
object an attach, detach or ``allow`` names, every Cartesian move's syntax), then runs the stages in order:

* ``move``: :func:`manip_planner.api.plan` in the current space (held objects included), seeded
  ``task.seed + i``, without playback;
* ``cartesian``: :func:`manip_planner.cartesian.plan.plan_cartesian`; the stage fails unless the whole
  move is followed (its partial result is kept in the stage);
* ``attach`` / ``detach``: the space changes (:meth:`ArmSpace.attach` at the current configuration,
  :meth:`ArmSpace.detach` leaving the object where it is).

A failed stage ends the task: :attr:`TaskResult.failed` names it and the stages before it are kept. The
combined trajectory is the stages' trajectories one after the other (each at rest at its ends), sampled
at 1 kHz; the playback runs each motion stage in MuJoCo in that stage's scene (its held object carried,
its allowed contacts allowed) and joins the reports.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from manip_planner.api import ArmPlan, build_space, plan
from manip_planner.cartesian.path import parse_delta
from manip_planner.cartesian.plan import DEFAULT_PLAYBACK, DEFAULT_TIMING, CartesianPlan, plan_cartesian
from manip_planner.errors import InvalidParameterError, InvalidStateError, UnknownNameError, check_real_coordinates
from manip_planner.execution.playback import KinematicPlayback, PDPlayback, PlaybackReport, Player
from manip_planner.execution.trajectory import TimeParameterization, Trajectory
from manip_planner.query.goals import GoalSet, JointGoal
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import Scene, load_scene
from manip_planner.spaces.arm import ArmSpace
from manip_planner.tasks.spec import AttachStage, CartesianStage, DetachStage, MoveStage, Task

#: Rate (Hz) of the combined trajectory's samples.
TASK_SAMPLE_RATE = 1000.0


@dataclass(frozen=True)
class StageResult:
    """One stage's outcome.

    Attributes:
        name, kind: the stage's.
        solved: whether it did what it had to.
        start, end: configurations (rad) where it began and ended (``end`` is ``start`` for attach/detach
            and for a failure).
        path: its joint waypoints ``(N, dof)`` (``None`` for attach/detach or a failed move).
        trajectory: its timed motion (``None`` without motion).
        scene: the scene it ran in (held objects and allowed contacts included).
        held: names of the objects held during it.
        detail: the :class:`ArmPlan` or :class:`CartesianPlan` (``None`` for attach/detach).
        message: what went wrong, or what to know.
        time: seconds.
    """

    name: str
    kind: str
    solved: bool
    start: np.ndarray
    end: np.ndarray
    path: np.ndarray | None
    trajectory: Trajectory | None
    scene: Scene = field(repr=False)
    held: tuple[str, ...] = ()
    detail: ArmPlan | CartesianPlan | None = field(default=None, repr=False)
    message: str = ""
    time: float = 0.0

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = {
            "name": self.name,
            "kind": self.kind,
            "solved": self.solved,
            "message": self.message,
            "time_s": self.time,
            "held": list(self.held),
            "start": self.start.tolist(),
            "end": self.end.tolist(),
            "path": None if self.path is None else self.path.tolist(),
            "duration_s": None if self.trajectory is None else self.trajectory.duration,
        }
        if isinstance(self.detail, CartesianPlan):
            out.update(
                reason=self.detail.reason.value,
                fraction=self.detail.fraction,
                max_position_error_m=self.detail.max_position_error,
                max_orientation_error_rad=self.detail.max_orientation_error,
            )
        return out


@dataclass(frozen=True)
class TaskResult:
    """A task's outcome: the stages run (up to and including a failed one), the combined trajectory and playback.

    Attributes:
        task: the task.
        stages: one :class:`StageResult` per stage run.
        failed: the name of the stage that failed, ``None`` when every stage succeeded.
        trajectory: the stages' trajectories one after another (1 kHz samples), ``None`` without motion.
        playback: the motion stages played in MuJoCo one after another, ``None`` if not asked for.
        playbacks: the per-stage reports (stage name, report).
        space: the space at the end (what is held, where the objects are).
    """

    task: Task
    stages: tuple[StageResult, ...]
    failed: str | None
    trajectory: Trajectory | None
    playback: PlaybackReport | None
    playbacks: tuple[tuple[str, PlaybackReport], ...] = ()
    space: ArmSpace | None = field(default=None, repr=False)

    @property
    def solved(self) -> bool:
        return self.failed is None

    @property
    def time(self) -> float:
        return float(sum(s.time for s in self.stages))

    def stage(self, name: str) -> StageResult:
        for s in self.stages:
            if s.name == name:
                return s
        raise UnknownNameError("stage", name, [s.name for s in self.stages])

    def summary(self) -> dict[str, object]:
        return {
            "kind": "task",
            "name": self.task.name,
            "solved": self.solved,
            "failed": self.failed,
            "robot": self.task.robot,
            "scene": self.task.scene,
            "time_s": self.time,
            "stages": [s.summary() for s in self.stages],
            "trajectory": None
            if self.trajectory is None
            else {"duration_s": self.trajectory.duration, "samples": int(len(self.trajectory.times))},
            "playback": None if self.playback is None else self.playback.summary(),
        }


def _check(task: Task, space: ArmSpace) -> None:
    """Every name the stages use, before any work (objects present when a stage needs them)."""
    obstacles = {o.name for o in space.scene.obstacles if o.name}
    held: set[str] = {h.name for h in space.scene.held}
    configs = set(space.named_configurations())
    poses = set(space.scene.named_poses(space.robot.name))
    for s in task.stages:
        where = f"stage {s.name!r}"
        if isinstance(s, MoveStage):
            g = s.goal
            if isinstance(g, str) and g not in configs and g not in poses:
                raise UnknownNameError(f"{space.robot.name} configuration or pose ({where})", g, configs | poses)
            if not isinstance(g, (str, GoalSet, JointGoal)) and not hasattr(g, "position"):
                check_real_coordinates(g, f"{where} goal")
                space.validate_state(g, f"{where} goal")
        if isinstance(s, CartesianStage):
            parse_delta(s.move)
        if isinstance(s, (MoveStage, CartesianStage)):
            for name in s.allow:
                if name not in obstacles:
                    raise UnknownNameError(f"obstacle ({where}: allow)", name, obstacles)
        if isinstance(s, AttachStage):
            if s.object not in obstacles:
                raise UnknownNameError(f"obstacle to attach ({where})", s.object, obstacles)
            if s.link not in space.robot.links:
                raise UnknownNameError(f"{space.robot.name} link ({where})", s.link, space.robot.links)
            obstacles.discard(s.object)
            held.add(s.object)
        if isinstance(s, DetachStage):
            if s.object not in held:
                raise UnknownNameError(f"held object ({where})", s.object, held)
            held.discard(s.object)
            obstacles.add(s.object)


def _allowing(space: ArmSpace, allow: tuple[str, ...]) -> ArmSpace:
    """``space`` in which the gripper may touch the obstacles ``allow`` (a new space; ``space`` if none)."""
    if not allow:
        return space
    scene = space.scene
    for name in allow:
        scene = scene.allow("gripper", name)
    return build_space(space.robot, scene).with_padding(space.padding)


def _join(trajectories: list[Trajectory], rate: float) -> Trajectory | None:
    """The trajectories one after another, sampled at ``rate`` Hz (each begins where the last ended, at rest)."""
    if not trajectories:
        return None
    times, pos, vel, acc = [], [], [], []
    t0 = 0.0
    for k, tr in enumerate(trajectories):
        s = tr.sample(rate)
        skip = 0 if k == 0 else 1  # the first sample repeats the last one's end
        times.append(s.times[skip:] + t0)
        pos.append(s.positions[skip:])
        vel.append(s.velocities[skip:])
        acc.append(s.accelerations[skip:])
        t0 += tr.duration
    return Trajectory(np.concatenate(times), np.concatenate(pos), np.concatenate(vel), np.concatenate(acc), "task")


def _join_reports(reports: list[PlaybackReport]) -> PlaybackReport | None:
    if not reports:
        return None
    times, t0 = [], 0.0
    contacts = []
    for r in reports:
        times.append(r.times + t0)
        contacts += [type(c)(c.time + t0, c.geom1, c.geom2, c.dist, c.with_obstacle, c.allowed) for c in r.contacts]
        if len(r.times):
            t0 += float(r.times[-1]) + (float(r.times[1] - r.times[0]) if len(r.times) > 1 else 0.0)
    return PlaybackReport(
        reports[0].mode,
        np.concatenate(times),
        np.concatenate([r.positions for r in reports]),
        np.concatenate([r.reference for r in reports]),
        max(r.max_tracking_error for r in reports),
        reports[-1].final_error,
        tuple(contacts),
        sum(r.obstacle_contacts for r in reports),
        sum(r.self_contacts for r in reports),
        sum(r.allowed_contacts for r in reports),
        any(r.cancelled for r in reports),
    )


def run_task(
    task: Task,
    *,
    playback: PDPlayback | KinematicPlayback | None = DEFAULT_PLAYBACK,
    time_parameterization: TimeParameterization = DEFAULT_TIMING,
) -> TaskResult:
    """Run ``task`` (see the module docstring).

    Raises:
        UnknownNameError: an unknown robot, scene, configuration, pose, obstacle, link or held object (listed).
        InvalidStateError, InvalidParameterError, SceneFileError: a bad start, goal, move or file, before any work.
    """
    if not isinstance(task, Task):
        raise InvalidParameterError(
            f"task must be a Task (see manip_planner.tasks.load_task), got {type(task).__name__}"
        )
    robot = load_robot(task.robot)
    space = build_space(robot, load_scene(task.scene))
    if task.padding is not None:
        space = space.with_padding(task.padding)
    if not isinstance(task.start, str):
        check_real_coordinates(task.start, "start")
    q = space.configuration(task.start, "start")
    _check(task, space)
    results: list[StageResult] = []
    failed = None
    for i, st in enumerate(task.stages):
        t0 = time.perf_counter()
        held = tuple(h.name for h in space.scene.held)
        if isinstance(st, (AttachStage, DetachStage)):
            try:
                space = (
                    space.attach(st.object, st.link, at=q)
                    if isinstance(st, AttachStage)
                    else space.detach(st.object, at=q)
                )
                ok, msg = True, ""
            except (
                InvalidParameterError,
                InvalidStateError,
            ) as exc:  # HeldObjectCollisionError is an InvalidStateError
                ok, msg = False, str(exc)
            results.append(
                StageResult(
                    st.name, st.kind, ok, q, q, None, None, space.scene, held, None, msg, time.perf_counter() - t0
                )
            )
        else:
            sp = _allowing(space, st.allow)
            detail: ArmPlan | CartesianPlan
            if isinstance(st, MoveStage):
                planned = plan(
                    space=sp,
                    start=q,
                    goal=st.goal,
                    planner=st.planner,
                    seed=task.seed + i,
                    time_limit=st.time_limit,
                    playback=None,
                    time_parameterization=time_parameterization,
                )
                ok = planned.solved
                msg = "" if ok else f"{planned.status.value}: {planned.message or planned.result.message}"
                path, detail = planned.path, planned
            else:
                move = plan_cartesian(
                    space=sp,
                    start=q,
                    move=st.move,
                    frame=st.frame,
                    in_frame=st.axes == "tool",
                    playback=None,
                    time_parameterization=time_parameterization,
                )
                ok = move.completed
                msg = (
                    move.message
                    if ok
                    else (
                        f"{move.reason.value} at {100 * move.fraction:.1f}% of the move: "
                        f"{move.move.message or move.message}"
                    )
                )
                path, detail = move.path, move
            end = np.asarray(path[-1]) if ok and path is not None else q
            results.append(
                StageResult(
                    st.name,
                    st.kind,
                    ok,
                    q,
                    end,
                    path,
                    detail.trajectory if ok else None,
                    sp.scene,
                    held,
                    detail,
                    msg,
                    time.perf_counter() - t0,
                )
            )
            q = end
        if not results[-1].solved:
            failed = st.name
            break
    motions = [(r.name, r.trajectory, r.scene) for r in results if r.solved and r.trajectory is not None]
    trajectory = _join([m[1] for m in motions], TASK_SAMPLE_RATE)
    reports: list[tuple[str, PlaybackReport]] = []
    if playback is not None:
        for name, traj, scene in motions:
            reports.append((name, Player(robot, scene, playback).play(traj)))
    return TaskResult(
        task, tuple(results), failed, trajectory, _join_reports([r for _, r in reports]), tuple(reports), space
    )


__all__ = ["TASK_SAMPLE_RATE", "StageResult", "TaskResult", "run_task"]
