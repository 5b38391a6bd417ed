"""Playback in MuJoCo: a planned trajectory executes without touching obstacles; a bad one is caught."""

from __future__ import annotations

import numpy as np
import pytest

from manip_planner import solve
from manip_planner.execution.playback import KinematicPlayback, PDPlayback, Player
from manip_planner.scene.scene import load_scene
from manip_planner.execution.trajectory import time_parameterize
from manip_planner.spaces.arm import ArmSpace


@pytest.fixture(scope="module")
def table():
    space = ArmSpace("panda", load_scene("table"))
    start, goal = space.configuration("home"), space.configuration("between_left")
    result = solve(space, start, goal, "apf-rrt-connect", seed=0)
    assert result.solved
    robot = space.robot
    traj = time_parameterize(result.path, robot.velocity_limits, robot.acceleration_limits)
    return space, result, traj


def test_pd_playback_of_a_solved_problem_touches_nothing(table):
    space, result, traj = table
    report = Player(space.robot, space.scene, PDPlayback()).play(traj)
    assert report.mode == "pd" and report.collision_free
    assert report.obstacle_contacts == 0 and not [c for c in report.contacts if c.with_obstacle]
    assert report.max_tracking_error < 0.02  # rad
    assert report.final_error < 1e-3
    assert report.positions.shape == report.reference.shape == (len(report.times), 7)
    assert report.times[-1] >= traj.duration
    summary = report.summary()
    assert summary["contacts"] == [] and summary["max_tracking_error"] == report.max_tracking_error


def test_kinematic_playback_follows_exactly(table):
    space, _, traj = table
    report = Player(space.robot, space.scene, KinematicPlayback()).play(traj)
    assert report.max_tracking_error == 0.0 and report.collision_free


def test_a_trajectory_through_an_obstacle_is_reported(table):
    space, _, _ = table
    start, goal = space.configuration("home"), space.configuration("between_left")
    assert not space.is_motion_valid(start, goal)
    robot = space.robot
    straight = time_parameterize(np.stack([start, goal]), robot.velocity_limits, robot.acceleration_limits)
    report = Player(robot, space.scene, KinematicPlayback()).play(straight)
    assert not report.collision_free and report.obstacle_contacts > 0
    hit = [c for c in report.contacts if c.with_obstacle]
    assert hit and any("obstacle" in c.geom1 or "obstacle" in c.geom2 for c in hit)
    pd = Player(robot, space.scene, PDPlayback()).play(straight)
    assert not pd.collision_free


def test_effort_limits_bound_the_servo_command_but_not_gravity_compensation(monkeypatch):
    """What the module docstring says: the servo force (PD + feed-forward) is clamped at the URDF's
    effort limit; gravity compensation is a passive force outside that limit. Checked on MuJoCo's
    own per-step forces for a trajectory 20x over the acceleration limits (so the servos saturate)."""
    import xml.etree.ElementTree as ET

    import mujoco

    import manip_planner.execution.playback as playback_mod
    from manip_planner.robot.loader import load_robot
    from manip_planner.execution.trajectory import stop_and_go

    robot = load_robot("panda")
    joints = {j.get("name"): j for j in ET.fromstring(robot.urdf_xml).iter("joint")}
    effort = np.array([float(joints[n].find("limit").get("effort")) for n in robot.joint_names])  # the URDF's
    player = Player(robot, load_scene("empty"))
    dofs = player._dof_adr
    q0 = robot.configurations["home"]
    q1 = q0 + np.array([1.0, 0, 0, 0.5, 0, 0, 0])
    traj = stop_and_go(np.array([q0, q1]), robot.velocity_limits, 20 * robot.acceleration_limits)
    forces, gravity = [], []
    real_step = mujoco.mj_step

    def step(m, d, *args):
        real_step(m, d, *args)
        forces.append(d.qfrc_actuator[dofs].copy())
        gravity.append(d.qfrc_gravcomp[dofs].copy())

    monkeypatch.setattr(playback_mod.mujoco, "mj_step", step)
    report = player.play(traj)
    assert len(forces) == len(report.times)
    ratio = np.abs(np.array(forces)) / effort
    assert ratio.max() <= 1.0 + 1e-9  # the whole servo command stays within the effort limit
    assert ratio.max() >= 1.0 - 1e-9  # and this trajectory does reach it: the clamp is what bounds it
    grav = np.abs(np.array(gravity)).max(axis=0)
    assert grav[3] > 0.1 * effort[3]  # gravity compensation is applied, outside the actuator force
    assert not player.model.jnt_actgravcomp[player.model.dof_jntid[dofs]].any()
