"""Rerun recordings of tasks: the whole task on one timeline, the objects it moves shown where they are.

Entity layout under ``root``::

    root/world/...                      the scene's obstacles except the objects the task moves (static)
    root/robot/<link>[/geom<i>]         the robot's geometry and its motion (the playback, else the trajectory)
    root/objects/<name>                 each object the task attaches: a shape whose Transform3D follows the
                                        carrying link while it is held (forward kinematics of the executed
                                        motion) and stays where it was put otherwise
    root/path/<stage>                   the end effector's trace of each motion stage
    root/stage                          the running stage's name per step (TextLog)
    root/summary                        TextDocument: the stages, their status, the playback's contacts
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np
import rerun as rr

from manip_planner.rotations import matrices_to_quats_xyzw, quat_to_matrix
from manip_planner.scene.obstacle import Obstacle
from manip_planner.tasks.run import TaskResult
from manip_planner.tasks.spec import AttachStage
from manip_planner.viz.arm import ATTACHED_COLOR, arm_blueprint
from manip_planner.viz.common import TIME_TIMELINE, entity_path
from manip_planner.viz.obstacles import log_scene, obstacle_shapes
from manip_planner.viz.robot import ArmKinematics, log_robot_geometry, log_robot_motion
from manip_planner.viz.targets import RecordingInfo, RecordingTarget, open_recording, recording_info

#: Steps of the motion between two logged object poses.
OBJECT_STRIDE = 5


def _segments(result: TaskResult) -> list[tuple[str, np.ndarray, np.ndarray, Any]]:
    """Per motion stage: its name, its times on the task's timeline (s), joint positions, and its scene."""
    out: list[tuple[str, np.ndarray, np.ndarray, Any]] = []
    t0 = 0.0
    by_name = {s.name: s for s in result.stages}
    if result.playbacks:
        for name, rep in result.playbacks:
            out.append((name, rep.times + t0, rep.positions, by_name[name].scene))
            dt = float(rep.times[1] - rep.times[0]) if len(rep.times) > 1 else 0.0
            t0 += float(rep.times[-1]) + dt if len(rep.times) else 0.0
        return out
    for s in result.stages:
        if s.solved and s.trajectory is not None:
            tr = s.trajectory
            out.append((s.name, tr.times + t0, tr.positions, s.scene))
            t0 += tr.duration
    return out


def _object_pose(kin: ArmKinematics, scene, name: str, qs: np.ndarray) -> tuple[Obstacle, np.ndarray, np.ndarray]:
    """The object's shape (centred, in its own frame) and its world positions / rotations at ``qs``."""
    for held in scene.held:
        if held.name == name:
            link = kin.robot.links.index(held.link)
            p, R, _ = kin.link_poses(qs)
            r_local = np.asarray(quat_to_matrix(held.shape.quat_wxyz))
            pos = p[:, link] + np.einsum("nij,j->ni", R[:, link], np.asarray(held.shape.pos))
            rot = np.einsum("nij,jk->nik", R[:, link], r_local)
            return held.shape, pos, rot
    for o in scene.obstacles:
        if o.name == name:
            n = len(qs)
            return (
                o,
                np.repeat(np.asarray(o.pos, float)[None], n, 0),
                np.repeat(np.asarray(quat_to_matrix(o.quat_wxyz))[None], n, 0),
            )
    raise KeyError(name)


def log_task(rec: rr.RecordingStream, result: TaskResult, root: str = "arm") -> list[str]:
    """Log a task's result under ``root`` (layout in the module docstring); returns the entities logged."""
    robot = result.space.robot if result.space is not None else None
    if robot is None:
        raise ValueError("a task result without its space cannot be recorded")
    segments = _segments(result)
    moved = [s.object for s in result.task.stages if isinstance(s, AttachStage)]
    kin = ArmKinematics(robot)
    out = [root]
    rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    first_scene = result.stages[0].scene
    still = dataclasses.replace(
        first_scene, obstacles=tuple(o for o in first_scene.obstacles if o.name not in moved), held=()
    )
    out += log_scene(rec, still, root)
    out += log_robot_geometry(rec, robot, root)
    if segments:
        times = np.concatenate([t for _, t, _, _ in segments])
        positions = np.concatenate([q for _, _, q, _ in segments])
        out += log_robot_motion(rec, robot, times, positions, root=root, iteration=1, kin=kin)
    for name in dict.fromkeys(moved):
        e = entity_path(root, "objects", name)
        shape = None
        for _, t, qs, scene in segments:
            idx = np.unique(np.r_[np.arange(0, len(qs), OBJECT_STRIDE), len(qs) - 1])
            obj, pos, rot = _object_pose(kin, scene, name, qs[idx])
            if shape is None:
                centred = dataclasses.replace(obj, pos=(0.0, 0.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0))
                rec.log(e, obstacle_shapes([centred], ATTACHED_COLOR), static=True)
                shape = obj
            rec.send_columns(
                e,
                indexes=[rr.TimeColumn(TIME_TIMELINE, duration=t[idx])],
                columns=rr.Transform3D.columns(translation=pos, quaternion=matrices_to_quats_xyzw(rot)),
            )
        out.append(e)
    for name, _, qs, _ in segments:
        e = entity_path(root, "path", name)
        rec.log(e, rr.LineStrips3D([kin.ee_positions(qs[:: max(1, len(qs) // 200)])], radii=0.003), static=True)
        out.append(e)
    e = entity_path(root, "stage")
    for name, t, _, _ in segments:
        rec.set_time(TIME_TIMELINE, duration=float(t[0]))
        rec.log(e, rr.TextLog(f"stage {name}"))
    out.append(e)
    lines = [f"# {result.task.name}: {'solved' if result.solved else 'failed at ' + str(result.failed)}", ""]
    lines += [f"- {s.name} ({s.kind}): {'ok' if s.solved else 'FAILED'} {s.message}" for s in result.stages]
    if result.playback is not None:
        pb = result.playback
        lines += [
            "",
            f"playback ({pb.mode}): obstacle contact steps {pb.obstacle_contacts}, allowed contact steps "
            f"{pb.allowed_contacts}, max tracking error {pb.max_tracking_error:.2e} rad",
        ]
    e = entity_path(root, "summary")
    rec.log(e, rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)
    out.append(e)
    return out


def record_task(result: TaskResult, *, target: RecordingTarget, root: str = "arm") -> RecordingInfo:
    """Write a task's recording to ``target`` (file, spawned or running viewer).

    Raises:
        RecordingError: the file cannot be written, the viewer cannot be reached, a mesh is missing.
    """
    t0 = time.perf_counter()
    with open_recording(target, arm_blueprint(root), name=result.task.name) as rec:
        entities = log_task(rec, result, root)
    return recording_info(target, entities, t0)


__all__ = ["OBJECT_STRIDE", "log_task", "record_task"]
