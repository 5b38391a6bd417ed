"""Rerun recordings of arm results: scene, robot, trees and paths in task space, the executed motion, APF forces.

Trees and paths are drawn where the end effector is at their joint-space states (Pinocchio's forward
kinematics, :class:`~manip_planner.viz.robot.ArmKinematics`); the robot's links move with the
executed motion, and shapes a link carries (:func:`log_attached_shape`) move with it. The entity
layout is documented at :func:`record_arm_result`.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, TypedDict, Unpack

import numpy as np
import pinocchio as pin
import rerun as rr
import rerun.blueprint as rrb

from manip_planner.errors import InvalidParameterError, UnknownNameError, check_positive
from manip_planner.paths import densify
from manip_planner.query.goals import PoseGoal, PositionGoal
from manip_planner.query.result import PlanResult, Status
from manip_planner.robot.loader import Robot
from manip_planner.rotations import matrices_to_quats_xyzw
from manip_planner.scene.scene import Obstacle, Scene
from manip_planner.viz.common import (
    GOAL_COLOR,
    GOAL_TREE_COLOR,
    PATH_COLORS,
    START_COLOR,
    START_TREE_COLOR,
    TIME_TIMELINE,
    entity_path,
    growth_range,
    iteration_column,
    last_iteration,
    log_path,
    log_tree,
    packed_colors,
    result_trees,
    summary_markdown,
)
from manip_planner.viz.obstacles import log_scene, obstacle_shapes
from manip_planner.viz.robot import ArmKinematics, log_robot_geometry, log_robot_motion
from manip_planner.viz.targets import RecordingInfo, RecordingTarget, open_recording, recording_info

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.api import ArmPlan
    from manip_planner.execution.playback import PlaybackReport
    from manip_planner.spaces.arm import ArmSpace

#: A pose relative to a link: a ``(4, 4)`` homogeneous matrix, or ``(position (3,) m, quaternion (w, x, y, z))``.
Pose = np.ndarray | tuple[Sequence[float], Sequence[float]]
#: Colour of shapes carried by a link (RGBA).
ATTACHED_COLOR = (230, 160, 40, 255)


def _pose_matrix(pose: Pose) -> np.ndarray:
    """``pose`` as a ``(4, 4)`` homogeneous matrix (rotation orthonormal, finite)."""
    if isinstance(pose, tuple) and len(pose) == 2:
        position, quat = (np.asarray(v, dtype=float) for v in pose)
        if position.shape != (3,) or quat.shape != (4,) or not np.linalg.norm(quat) > 1e-9:
            raise InvalidParameterError(f"a pose is (position (3,), quaternion w, x, y, z (4,)), got {pose!r}")
        M = np.eye(4)
        M[:3, :3] = pin.Quaternion(*(quat / np.linalg.norm(quat))).toRotationMatrix()  # (w, x, y, z)
        M[:3, 3] = position
    else:
        M = np.asarray(pose, dtype=float)
        if M.shape != (4, 4) or not np.allclose(M[:3, :3] @ M[:3, :3].T, np.eye(3), atol=1e-6):
            raise InvalidParameterError(f"a pose matrix must be (4, 4) with an orthonormal rotation, got {pose!r}")
    if not np.all(np.isfinite(M)):
        raise InvalidParameterError(f"a pose must be finite, got {pose!r}")
    return M


def log_attached_shape(
    rec: rr.RecordingStream,
    robot: Robot,
    link: str,
    pose: Pose,
    obstacle: Obstacle,
    *,
    root: str = "arm",
    name: str = "shape",
) -> str:
    """Draw ``obstacle`` carried by ``link``: it moves with the link's transforms of :func:`log_robot_motion`.

    Args:
        link: a link with collision geometry (``robot.links``) or any other Pinocchio frame that
            moves with one of them (e.g. the end-effector frame).
        pose: where the obstacle's frame sits in the frame of ``link`` (m); the obstacle itself
            stays at its own ``pos`` / ``quat_wxyz`` in that frame.
        obstacle: a box, cylinder or sphere (:class:`manip_planner.scene.scene.Obstacle`).
        name: the entity's last part (unique per link).

    Returns the entity ``root/robot/<link with geometry>/attached/<name>`` (a static Transform3D and the shape).

    Raises:
        UnknownNameError: ``link`` is no frame of the robot, or moves with no link that has geometry.
        InvalidParameterError: a malformed pose.
    """
    M = _pose_matrix(pose)
    host = link
    if link not in robot.links:  # re-express the pose in a link with geometry on the same joint
        model = robot.model
        if not model.existFrame(link):
            raise UnknownNameError("link or frame", link, robot.links)
        frame = model.frames[model.getFrameId(link)]
        hosts = [name for name in robot.links if robot.link_joint[name] == int(frame.parentJoint)]
        if not hosts:
            raise UnknownNameError(f"link with geometry moving with frame {link!r}", link, robot.links)
        host = hosts[0]
        host_frame = model.frames[model.getFrameId(host, pin.BODY)]
        M = (host_frame.placement.inverse() * frame.placement).homogeneous @ M
    e = entity_path(root, "robot", host, "attached", name)
    placement = rr.Transform3D(translation=M[:3, 3], quaternion=rr.Quaternion(xyzw=matrices_to_quats_xyzw(M[:3, :3])))
    rec.log(e, placement,
            obstacle_shapes([obstacle], ATTACHED_COLOR), static=True)
    return e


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
    space: ArmSpace,
    result: PlanResult,
    nodes: Sequence[tuple[int, int]],
    *,
    root: str = "arm",
    kin: ArmKinematics,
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
    e = entity_path(root, "apf/force")
    n = len(v)
    rec.send_columns(e, indexes=[iteration_column(iters), rr.TimeColumn(TIME_TIMELINE, duration=np.zeros(n))],
                     columns=rr.Arrows3D.columns(vectors=v.astype(np.float32), origins=np.asarray(origins, np.float32),
                                                 colors=np.concatenate([packed_colors(c, 1) for c in colors]),
                                                 radii=np.full(n, 0.003, np.float32)))
    return e


def log_arm_result(
    rec: rr.RecordingStream,
    result: PlanResult,
    robot: Robot,
    scene: Scene,
    *,
    times: np.ndarray | None = None,
    positions: np.ndarray | None = None,
    playback: PlaybackReport | None = None,
    space: ArmSpace | None = None,
    force_nodes: int | Sequence[tuple[int, int]] | None = None,
    root: str = "arm",
    trace_step: float = 0.02,
    attached: Sequence[tuple[str, Pose, Obstacle]] = (),
    stage_status: Mapping[str, Status | None] | None = None,
) -> list[str]:
    """Log an arm result under ``root``; returns the entities logged.

    Args:
        result: the query's :class:`PlanResult` (joint-space trees and paths, rad).
        robot: its :class:`manip_planner.robot.loader.Robot`; scene: its :class:`manip_planner.scene.scene.Scene`.
        times, positions: the executed motion, ``(T,)`` s and ``(T, dof)`` rad; without it
            (and without ``playback``) the robot is drawn at the start configuration.
        playback: a :class:`manip_planner.execution.playback.PlaybackReport` (MuJoCo execution): its
            ``times`` and ``positions`` are the motion, and ``reference`` gives the tracking error.
        space: the :class:`~manip_planner.spaces.arm.ArmSpace`, needed only for ``force_nodes``.
        force_nodes: APF force arrows at these ``(tree, node)`` indices, or at this many nodes
            spread over both trees.
        root: entity root.
        trace_step: joint-space step (rad, Euclidean, :func:`manip_planner.paths.densify`) of the
            dense end-effector traces of the paths.
        attached: shapes carried by links, ``(link, pose in the link frame, obstacle)``; see
            :func:`log_attached_shape`.
        stage_status: statuses of the stages after planning (``trajectory``, ``playback``; ``None``: not
            run), shown in the summary, whose headline is the first failure (:func:`record_arm` passes them).

    Entity layout under ``root``::

        root/world/{boxes,cylinders,capsules,spheres,meshes}   the scene's obstacles (m, world frame)
        root/robot/<link>                       Transform3D per motion step (time) + one at iteration 0
        root/robot/<link>/geom<i>               collision mesh (Asset3D, STL) or primitive, static
        root/robot/<link>/attached/<name>       a shape carried by the link (``held<i>``: the scene's held
                                                objects; ``shape<i>``: ``attached``), static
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
        RecordingError: a mesh is missing.
    """
    check_positive("trace_step", trace_step)
    if playback is not None and positions is None:
        times, positions = np.asarray(playback.times), np.asarray(playback.positions)
    kin = ArmKinematics(robot)
    out = [root]
    rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    out += log_scene(rec, scene, root)
    out += log_robot_geometry(rec, robot, root)
    for i, held in enumerate(getattr(scene, "held", ())):  # the cell's held objects (pose in the link frame)
        out.append(log_attached_shape(rec, robot, held.link, np.eye(4), held.shape, root=root, name=f"held{i}"))
    for i, (link, pose, obstacle) in enumerate(attached):
        out.append(log_attached_shape(rec, robot, link, pose, obstacle, root=root, name=f"shape{i}"))
    last = last_iteration(result)
    for name, q, color in (("start", result.start, START_COLOR), ("goal", result.goal, GOAL_COLOR)):
        if not np.all(np.isfinite(q)):  # a task-space goal without an IK solution
            continue
        e = entity_path(root, name)
        pos = kin.ee_positions(np.asarray(q, dtype=float)[None])
        rec.log(e, rr.Points3D(pos, colors=[color], radii=0.015, labels=[name]), static=True)
        out.append(e)
    target = None if result.goal_report is None else result.goal_report.goal
    if isinstance(target, (PoseGoal, PositionGoal)):  # a pose or position goal: its target, with axes for a pose
        e = entity_path(root, "goal_pose")
        p = np.asarray(target.position, dtype=float)
        rec.log(e, rr.Points3D([p], colors=[GOAL_COLOR], radii=0.01, labels=["target"]), static=True)
        if isinstance(target, PoseGoal):
            axes = rr.Arrows3D(origins=[p] * 3, vectors=0.08 * np.asarray(target.rotation).T,
                               colors=[(230, 60, 60), (60, 200, 60), (60, 90, 230)])
            rec.log(entity_path(root, "goal_pose", "axes"), axes, static=True)
        out.append(e)
    for tname, tree, color in result_trees(result):
        if tree.size == 0:
            continue
        e = entity_path(root, "tree", tname)
        log_tree(rec, e, tree, color, points=kin.ee_positions(tree.nodes), radius=0.0015, at_time_zero=True)
        out.append(e)
    for stage, path in result.paths.items():
        if len(path) == 0:
            continue
        e = entity_path(root, "path", stage)
        log_path(rec, e, kin.ee_positions(path), PATH_COLORS.get(stage, (0, 0, 0)), iteration=last,
                 radius=0.005 if stage == "smoothed" else 0.003, line=kin.ee_positions(densify(path, trace_step)),
                 at_time_zero=True)
        out.append(e)
    if positions is None:
        times, positions = np.zeros(1), np.asarray(result.start, dtype=float)[None]
    out += log_robot_motion(rec, robot, np.asarray(times), np.asarray(positions), root=root, iteration=last + 1,
                            kin=kin)
    reference = getattr(playback, "reference", None)
    if reference is not None and len(reference) == len(positions):
        e = entity_path(root, "playback/tracking_error")
        err = np.max(np.abs(np.asarray(positions) - np.asarray(reference)), axis=1)
        rec.log(e, rr.SeriesLines(names=["max |q - q_ref| (rad)"]), static=True)
        rec.send_columns(e, indexes=[rr.TimeColumn(TIME_TIMELINE, duration=np.asarray(times, dtype=float))],
                         columns=rr.Scalars.columns(scalars=err))
        out.append(e)
    if force_nodes is not None and space is not None and result.trees:
        nodes = _pick_force_nodes(result, force_nodes) if isinstance(force_nodes, int) else list(force_nodes)
        forces = log_apf_forces(rec, space, result, nodes, root=root, kin=kin)
        if forces:
            out.append(forces)
    e = entity_path(root, "summary")
    rec.log(e, rr.TextDocument(summary_markdown(result, f"{robot.name} in {scene.name}", stage_status),
                               media_type="text/markdown"),
            static=True)
    out.append(e)
    return out


def arm_blueprint(root: str = "arm") -> rrb.Blueprint:
    """A 3D view of scene, robot, trees and paths (history up to the cursor), the joint plot and the summary."""
    ranges = [
        growth_range(),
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


class ArmLogOptions(TypedDict, total=False):
    """The keyword options of :func:`log_arm_result` that :func:`record_arm_result` passes on."""

    times: np.ndarray | None
    positions: np.ndarray | None
    playback: PlaybackReport | None
    space: ArmSpace | None
    force_nodes: int | Sequence[tuple[int, int]] | None
    trace_step: float
    attached: Sequence[tuple[str, Pose, Obstacle]]
    stage_status: Mapping[str, Status | None] | None


#: The keyword options of :func:`log_arm_result` that :func:`record_arm_result` passes on.
_LOG_OPTIONS = frozenset(inspect.signature(log_arm_result).parameters) - {"rec", "result", "robot", "scene", "root"}


def record_arm_result(
    result: PlanResult,
    robot: Robot,
    scene: Scene,
    *,
    target: RecordingTarget,
    root: str = "arm",
    **options: Unpack[ArmLogOptions],
) -> RecordingInfo:
    """Write an arm result to ``target``: :func:`log_arm_result` (its arguments, its layout) in a recording of
    its own, with the arm's blueprint.

    Raises:
        UnknownNameError: an option :func:`log_arm_result` does not take (before anything is written).
        RecordingError: the file cannot be written, the viewer cannot be reached, a mesh is missing.
    """
    for name in options:
        if name not in _LOG_OPTIONS:
            raise UnknownNameError("option of record_arm_result", name, sorted(_LOG_OPTIONS))
    t0 = time.perf_counter()
    with open_recording(target, arm_blueprint(root), name=f"{robot.name}/{scene.name}") as rec:
        entities = log_arm_result(rec, result, robot, scene, root=root, **options)
    return recording_info(target, entities, t0)


def record_arm(
    plan: ArmPlan,
    *,
    target: RecordingTarget,
    force_nodes: int | Sequence[tuple[int, int]] | None = None,
    root: str = "arm",
    trace_step: float = 0.02,
    attached: Sequence[tuple[str, Pose, Obstacle]] = (),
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
                             root=root, trace_step=trace_step, attached=attached,
                             stage_status={"trajectory": getattr(plan, "trajectory_status", None),
                                           "playback": getattr(plan, "playback_status", None)})


__all__ = [
    "ATTACHED_COLOR",
    "Pose",
    "arm_blueprint",
    "log_apf_forces",
    "log_arm_result",
    "log_attached_shape",
    "record_arm",
    "record_arm_result",
]
