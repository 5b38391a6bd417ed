"""The bench's trajectory stage: every planner's final path gets the trajectory :func:`manip_planner.plan` would
execute, and its figures (timing time, proof time, duration, s/rad, a true clearance lower bound)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from manip_planner.execution.blend_certify import certify_path
from manip_planner.execution.trajectory import TimeParameterization, Trajectory, time_parameterize
from manip_planner.spaces.base import PlanningSpace


def time_parameterizer(space: PlanningSpace) -> Callable | None:
    """The trajectory stage for ``space``'s final paths, as :func:`manip_planner.plan` runs it (blends chosen
    and the executed path proven free, :func:`manip_planner.execution.blend_certify.certify_path`; then
    timed within the robot's limits, :func:`manip_planner.execution.trajectory.time_parameterize`);
    ``None`` for spaces without such limits (the maze). The stage returns ``(trajectory, record columns)``:
    ``time_param_s`` (the timing alone), ``trajectory_check_s`` (the proof), ``trajectory_duration_s``,
    ``trajectory_s_per_rad``, ``trajectory_proven``, ``trajectory_clearance_bound_m`` (a true lower bound on the
    executed path's clearance, departures included) and the corners blended."""
    robot = getattr(space, "robot", None)
    if robot is None or getattr(robot, "velocity_limits", None) is None or not hasattr(space, "checker"):
        return None

    settings = TimeParameterization()

    def stage(sp: PlanningSpace, path: np.ndarray) -> tuple[Trajectory, dict[str, object]]:
        t0 = time.perf_counter()
        proof = certify_path(sp, path, settings)
        t1 = time.perf_counter()
        traj = time_parameterize(path, robot.velocity_limits, robot.acceleration_limits, settings, proof.blends)
        t2 = time.perf_counter()
        length = float(np.linalg.norm(np.diff(np.asarray(path, dtype=float), axis=0), axis=1).sum())
        return traj, {
            "time_param_s": t2 - t1, "trajectory_check_s": t1 - t0, "trajectory_duration_s": traj.duration,
            "trajectory_s_per_rad": traj.duration / length if length > 0 else None,
            "trajectory_proven": proof.proven, "trajectory_clearance_bound_m": proof.clearance_bound,
            "trajectory_method": traj.method, "trajectory_corners": traj.corners,
            "trajectory_corners_blended": traj.corners_blended, "trajectory_message": proof.message,
        }

    return stage


__all__ = ["time_parameterizer"]
