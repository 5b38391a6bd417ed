"""The contract every shipped robot meets: a valid home, a sound sphere broad phase, APF links that move,
and planning that works (the same checks for the Panda, the UR5 and the xArm7)."""

from __future__ import annotations

import numpy as np
import pytest

import manip_planner as mp
from manip_planner.collision.broadphase.model import SphereBroadPhase
from manip_planner.collision.mujoco import CollisionChecker
from manip_planner.robot.loader import available_robots, load_robot
from manip_planner.scene.scene import Obstacle, Scene

ROBOTS = ["panda", "ur5", "xarm7"]


def _cell(robot) -> Scene:
    """Boxes and a sphere around the arm, clear of its home configuration, at places it can reach."""
    p = robot.ee_pose(robot.configurations["home"])[0]
    return Scene.from_primitives([
        Obstacle.box((p[0] + 0.25, p[1], 0.15), (0.05, 0.3, 0.15)),
        Obstacle.box((0.0, p[1] + 0.45, 0.35), (0.4, 0.05, 0.35)),
        Obstacle.sphere((p[0], p[1] - 0.35, p[2]), 0.08),
        Obstacle.cylinder((-0.4, -0.2, 0.3), 0.06, 0.6),
    ], name="contract-cell")


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


def test_shipped_robots_are_listed():
    assert set(ROBOTS) <= set(available_robots())


def test_home_is_valid_alone_and_in_the_cell(robot):
    home = robot.configurations["home"]
    for scene in (Scene("empty"), _cell(robot)):
        checker = CollisionChecker(robot, scene)
        assert checker.is_free(home), checker.explain(home)


def test_apf_links_have_geometry_and_move(robot):
    links = robot.description.apf.links
    assert links and set(links) <= set(robot.moving_links)


def test_broad_phase_never_calls_a_colliding_state_free(robot):
    """3,000 random states: every state the spheres call clear is free by MuJoCo at zero margin, and no state
    whose obstacle bound is positive has a robot-obstacle contact; the obstacle bound clears a fair share of
    the states without one (the check is not vacuous). (The UR5's self bound is never positive: two of its
    checked self pairs' spheres always overlap, so its states all go to MuJoCo.)"""
    scene = _cell(robot)
    bp, mj = SphereBroadPhase(robot, scene), CollisionChecker(robot, scene)
    Q = np.random.default_rng(5).uniform(robot.lower, robot.upper, (3000, robot.dof))
    obstacle, self_ = bp.clearances(Q)
    clear = (obstacle > 0) & (self_ > 0)
    free = np.array([mj.is_free(q) for q in Q])
    assert not np.any(clear & ~free), np.flatnonzero(clear & ~free)[:5]
    hits = np.array([any("obstacle" in c.geom1 + c.geom2 for c in mj.contacts(q)) for q in Q])
    assert not np.any((obstacle > 0) & hits)
    assert hits.sum() > 50 and (obstacle > 0).sum() > 0.3 * (~hits).sum(), (hits.sum(), (obstacle > 0).sum())


def test_planning_works(robot):
    """From home to a reachable configuration on the far side of the box in front of the arm."""
    scene = _cell(robot)
    checker = CollisionChecker(robot, scene)
    rng = np.random.default_rng(11)
    home = robot.configurations["home"]
    goal = None
    for _ in range(2000):
        q = rng.uniform(robot.lower, robot.upper)
        if checker.is_free(q) and np.linalg.norm(q - home) > 2.0:
            goal = q
            break
    assert goal is not None
    out = mp.plan(robot, scene, "home", goal, seed=0, time_limit=5.0, playback=None)
    assert out.result.status is mp.Status.SOLVED, out.result.message
    path = out.path
    np.testing.assert_allclose(path[0], home)
    np.testing.assert_allclose(path[-1], goal)
    dense = np.vstack([a + t * (b - a) for a, b in zip(path[:-1], path[1:]) for t in np.linspace(0, 1, 40)])
    assert all(checker.is_free(q) for q in dense)
    assert out.trajectory is not None and out.trajectory.duration > 0
