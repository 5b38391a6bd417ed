"""Whether a plan meets a query's expectations: the reasons, one line each, why it does not.

The checks themselves are the ``find_*`` functions of :mod:`manip_planner.testing` (the lower layer);
this module applies them with a query's :class:`~manip_planner.suite.schema.Expectations` and the
golden length.
"""

from __future__ import annotations

from manip_planner.api import ArmPlan
from manip_planner.cartesian.plan import CartesianPlan
from manip_planner.paths import path_length
from manip_planner.query.solve import VERIFY_RESOLUTION_FACTOR
from manip_planner.suite.schema import Expectations
from manip_planner.tasks.run import TaskResult
from manip_planner.testing import (
    find_clearance_violations,
    find_limit_violations,
    find_path_violations,
    find_playback_violations,
    path_clearance,
)


def evaluate_plan(plan: ArmPlan | CartesianPlan, expect: Expectations, *, check_golden: bool = True,
                  metrics: dict[str, float] | None = None) -> list[str]:
    """The reasons (one line each) why ``plan`` does not meet ``expect``; ``[]`` when it does.

    An unsolved plan (or a Cartesian move not followed to its end) gives one reason (its status and message)
    and nothing else is checked. A Cartesian move's timed trajectory must also stay within 1 mm / 0.01 rad of
    its line. Measured values are added to ``metrics`` when given.
    """
    metrics = {} if metrics is None else metrics
    res = plan.result
    metrics["planning_time"] = float(sum(v for k, v in res.stage_times.items() if k != "verify"))
    if isinstance(plan, CartesianPlan):
        metrics["fraction"] = plan.fraction
        if not plan.move.completed:
            return [f"cartesian: {plan.reason.value} at {100 * plan.fraction:.1f}% of the move: {plan.move.message}"]
        if plan.trajectory is not None:
            metrics.update(max_position_error=plan.max_position_error, max_orientation_error=plan.max_orientation_error)
            if not plan.pose_ok:
                return [f"cartesian: the trajectory leaves the line by {1000 * plan.max_position_error:.2f} mm, "
                        f"{plan.max_orientation_error:.4f} rad (> 1 mm, 0.01 rad)"]
    elif not plan.solved:
        msg = plan.message or res.message
        if plan.status.value == "timeout":
            msg = f"not solved within the budget of {expect.budget:g} s" + (f" ({msg})" if msg else "")
        return [f"{plan.status.value}: {msg}" if msg else plan.status.value]
    reasons: list[str] = []
    space = plan.space
    resolution = expect.resolution if expect.resolution is not None else space.resolution * VERIFY_RESOLUTION_FACTOR
    metrics["resolution"] = resolution
    if metrics["planning_time"] > expect.budget:
        reasons.append(f"budget: planning took {metrics['planning_time']:.3f} s > {expect.budget:g} s")
    reasons += [f"path: {v}" for v in find_path_violations(space, plan.path, resolution)]
    goal = res.goal_report
    if goal is not None and goal.position_error is not None:  # a pose or position goal: the end must be on it
        metrics["goal_position_error"] = goal.position_error
        if goal.orientation_error is not None:
            metrics["goal_orientation_error"] = goal.orientation_error
        if not goal.within_tolerance:
            reasons.append(f"goal: final pose error {goal.position_error:.2e} m, {goal.orientation_error} rad "
                           "exceeds the goal's tolerance")
    if expect.min_clearance > 0:
        found = find_clearance_violations(space, plan.path, expect.min_clearance, resolution)
        reasons += [f"clearance: {v}" for v in found]
        if found:
            rep = path_clearance(space, plan.path, expect.min_clearance, resolution)
            metrics["min_clearance"] = rep.distance
    traj = plan.trajectory
    if traj is None:
        reasons.append("trajectory: none was computed")
    else:
        robot = space.robot
        vr, ar = traj.limit_ratios(robot.velocity_limits, robot.acceleration_limits)
        metrics.update(max_velocity_ratio=vr, max_acceleration_ratio=ar, duration=traj.duration)
        reasons += [f"limits: {v}" for v in find_limit_violations(robot, traj, expect.limit_tolerance)]
    if plan.playback is not None:
        pb = plan.playback
        if isinstance(plan, CartesianPlan) and plan.trajectory_valid is False:
            reasons.append("trajectory: the timed move is not collision-free")
        metrics.update(max_tracking_error=pb.max_tracking_error,
                       playback_contact_steps=float(pb.obstacle_contacts + pb.self_contacts))
        reasons += [str(v) for v in find_playback_violations(pb, expect.max_tracking_error,
                                                             allow_contacts=expect.allow_contacts,
                                                             joint_names=space.robot.joint_names)]
    if check_golden and expect.golden_length is not None:
        golden, tol = expect.golden_length, float(expect.golden_tolerance or 0.0)
        dev = abs(res.length - golden) / golden
        if dev > tol:
            reasons.append(f"golden: path length {res.length:.4f} rad differs from the golden {golden:.4f} rad by "
                           f"{100 * dev:.1f} % (tolerance {100 * tol:.1f} %)")
    return reasons


def evaluate_task(result: TaskResult, expect: Expectations, *, check_golden: bool = True,
                  metrics: dict[str, float] | None = None) -> list[str]:
    """The reasons why a task's result does not meet ``expect``: a failed stage (named), the combined
    trajectory's limits, the playback's contacts and tracking error, the golden length (the stages' joint
    path lengths summed, rad)."""
    metrics = {} if metrics is None else metrics
    metrics["planning_time"] = result.time
    if not result.solved:
        stage = result.stage(str(result.failed))
        return [f"stage {stage.name!r} ({stage.kind}) failed: {stage.message}"]
    reasons: list[str] = []
    robot = result.space.robot  # type: ignore[union-attr]
    traj = result.trajectory
    if traj is not None:
        vr, ar = traj.limit_ratios(robot.velocity_limits, robot.acceleration_limits)
        metrics.update(max_velocity_ratio=vr, max_acceleration_ratio=ar, duration=traj.duration)
        reasons += [f"limits: {v}" for v in find_limit_violations(robot, traj, expect.limit_tolerance)]
    for s in result.stages:
        if s.path is not None and len(s.path) >= 2 and s.detail is not None:
            reasons += [f"stage {s.name!r}: path: {v}" for v in find_path_violations(s.detail.space, s.path)]
    if result.playback is not None:
        pb = result.playback
        metrics.update(max_tracking_error=pb.max_tracking_error, playback_contact_steps=float(pb.obstacle_contacts))
        reasons += [str(v) for v in find_playback_violations(pb, expect.max_tracking_error,
                                                             allow_contacts=expect.allow_contacts,
                                                             joint_names=robot.joint_names)]
    length = task_length(result)
    if check_golden and expect.golden_length is not None:
        golden, tol = expect.golden_length, float(expect.golden_tolerance or 0.0)
        dev = abs(length - golden) / golden
        if dev > tol:
            reasons.append(f"golden: the stages' path length {length:.4f} rad differs from the golden {golden:.4f} "
                           f"rad by {100 * dev:.1f} % (tolerance {100 * tol:.1f} %)")
    return reasons


def task_length(result: TaskResult) -> float:
    """The joint-space length of every stage's path, summed, rad."""
    return float(sum(path_length(s.path) for s in result.stages if s.path is not None and len(s.path) >= 2))


__all__ = ["evaluate_plan", "evaluate_task", "task_length"]
