"""Whether a plan meets a query's expectations: the reasons, one line each, why it does not.

The checks themselves are the ``find_*`` functions of :mod:`manip_planner.testing` (the lower layer);
this module applies them with a query's :class:`~manip_planner.suite.schema.Expectations` and the
golden length.
"""

from __future__ import annotations

from manip_planner.api import ArmPlan
from manip_planner.query.solve import VERIFY_RESOLUTION_FACTOR
from manip_planner.suite.schema import Expectations
from manip_planner.testing import (
    find_clearance_violations,
    find_limit_violations,
    find_path_violations,
    find_playback_violations,
    path_clearance,
)


def evaluate_plan(plan: ArmPlan, expect: Expectations, *, check_golden: bool = True,
                  metrics: dict[str, float] | None = None) -> list[str]:
    """The reasons (one line each) why ``plan`` does not meet ``expect``; ``[]`` when it does.

    An unsolved plan gives one reason (its status and message) and nothing else is checked.
    Measured values are added to ``metrics`` when given.
    """
    metrics = {} if metrics is None else metrics
    res = plan.result
    metrics["planning_time"] = float(sum(v for k, v in res.stage_times.items() if k != "verify"))
    if not plan.solved:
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


__all__ = ["evaluate_plan"]
