"""Inverse kinematics (manip_planner.query.ik): typed errors, tolerances checked by an independent FK, the
collision filter, deduplication and determinism."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from manip_planner.errors import InvalidParameterError, UnknownNameError
from manip_planner.query.goals import PoseGoal, PositionGoal
from manip_planner.query.ik import GoalRegion, IKSettings, IKSolver
from manip_planner.robot.loader import load_robot
from manip_planner.rotations import quat_to_matrix as quaternion_matrix
from manip_planner.rotations import rotation_angle
from manip_planner.spaces.arm import ArmSpace


class MujocoFK:
    """A body's world pose from MuJoCo's own import of the URDF (independent of Pinocchio)."""

    def __init__(self, robot, body: str) -> None:
        self.model = robot.mj_spec().compile()
        self.data = mujoco.MjData(self.model)
        self.body = self.model.body(body).id
        self.qadr = [self.model.joint(n).qposadr[0] for n in robot.joint_names]

    def pose(self, q):
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.xpos[self.body].copy(), self.data.xmat[self.body].reshape(3, 3).copy()


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def table_space():
    return ArmSpace("panda", "table")


def test_unknown_frame_lists_the_valid_frames(panda):
    with pytest.raises(UnknownNameError) as info:
        IKSolver(panda, "gripper")
    assert "panda_hand_tcp" in str(info.value) and "panda_link7" in str(info.value)


@pytest.mark.parametrize(
    "kwargs",
    [{"max_iterations": 0}, {"damping": 0.0}, {"max_step": -1.0}, {"tolerance_factor": 1.5}, {"tolerance_factor": 0},
     {"stage_seeds": 2.5}, {"dedup_distance": float("nan")}, {"max_solutions": True}],
)
def test_bad_settings_are_typed_errors(kwargs):
    with pytest.raises(InvalidParameterError):
        IKSettings(**kwargs)


@pytest.mark.parametrize("frame", ["panda_hand_tcp", "panda_link7"])
def test_converged_descents_are_within_tolerance_by_mujoco_fk(panda, frame):
    """Random reachable poses (FK of random configurations): every converged descent is within the goal's
    tolerances by MuJoCo's FK, and most descents from a few seeds converge."""
    solver = IKSolver(panda, frame)
    fk = MujocoFK(panda, frame)
    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(20):
        p, R = fk.pose(rng.uniform(panda.lower, panda.upper))
        goal = PoseGoal.from_pose(p, R, frame=frame)
        for _ in range(30):
            a = solver.descend(goal, rng.uniform(panda.lower, panda.upper))
            if a.converged:
                break
        if not a.converged:
            continue
        solved += 1
        assert np.all(a.q >= panda.lower) and np.all(a.q <= panda.upper)
        p_mj, R_mj = fk.pose(a.q)
        assert np.linalg.norm(p_mj - p) <= goal.position_tolerance
        assert rotation_angle(R_mj, goal.rotation) <= goal.orientation_tolerance
    assert solved >= 17


def test_position_goal_leaves_the_orientation_free(panda):
    solver = IKSolver(panda)
    fk = MujocoFK(panda, panda.ee_frame)
    goal = PositionGoal((0.4, 0.2, 0.5))
    rng = np.random.default_rng(0)
    a = next(a for a in (solver.descend(goal, rng.uniform(panda.lower, panda.upper)) for _ in range(50)) if a.converged)
    assert a.orientation_error is None
    assert np.linalg.norm(fk.pose(a.q)[0] - goal.position) <= goal.position_tolerance


def test_quaternion_convention_matches_mujoco():
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        assert np.allclose(quaternion_matrix(q), m.reshape(3, 3), atol=1e-12)


def test_region_keeps_distinct_collision_free_solutions(table_space):
    """A position just above the table: many IK solutions put the arm through the table or the crate. The
    kept ones are collision-free and pairwise farther apart than the dedup distance; the counts add up."""
    goal = PositionGoal((0.55, 0.15, 0.36))
    settings = IKSettings(stage_solutions=6, stage_seeds=200)
    region = GoalRegion(table_space, goal, np.random.default_rng(3), settings)
    res = region.stage()
    sols = res.solutions
    assert len(sols) == 6
    assert all(table_space.is_valid(q) for q in sols)
    d = np.linalg.norm(sols[:, None] - sols[None], axis=-1)[np.triu_indices(len(sols), 1)]
    assert d.min() >= settings.dedup_distance
    assert res.found == len(sols) + res.in_collision
    assert res.converged == res.found + res.duplicates
    assert res.in_collision > 0  # the filter did drop colliding solutions here
    solver = IKSolver(table_space.robot)
    assert all(goal.satisfied(*solver.frame_pose(q)) for q in sols)


def test_same_seed_same_solutions(table_space):
    goal = PoseGoal((0.45, -0.2, 0.5), (0.0, 1.0, 0.0, 0.0))
    settings = IKSettings(stage_solutions=4)
    runs = [GoalRegion(table_space, goal, np.random.default_rng(s), settings).stage().solutions for s in (5, 5, 6)]
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_lazy_calls_add_new_solutions_until_exhausted(table_space):
    goal = PoseGoal((0.45, -0.2, 0.5), (0.0, 1.0, 0.0, 0.0))
    region = GoalRegion(table_space, goal, np.random.default_rng(0), IKSettings(stage_solutions=1, max_solutions=3))
    region.stage()
    got = [q for q in (region() for _ in range(200)) if q is not None]
    assert len(got) == 2 and region.exhausted and region() is None
    assert len(region.solutions) == 3


def test_unreachable_reason_names_the_distance(table_space):
    """A pose within the reach bound that no descent reaches (0.8 m out, the hand turned back): the reason gives
    the closest error found."""
    goal = PoseGoal((0.8, 0.0, 0.433), (0.7071, 0.0, -0.7071, 0.0))
    res = GoalRegion(table_space, goal, np.random.default_rng(0), IKSettings(stage_seeds=20)).stage()
    assert len(res.solutions) == 0 and res.found == 0 and res.seeds == 20 and not res.beyond_reach
    assert 0.05 < res.best_position_error < 1.0
    assert "out of reach" in res.reason() and f"{res.best_position_error:.4f} m" in res.reason()


def test_a_target_beyond_the_reach_bound_is_refused_without_a_descent(table_space):
    """~1.6 m from the base, beyond the Panda's ~1.09 m bound from the shoulder: no configuration can reach it
    (the bound is checked by test_reach_bound_holds_for_random_configurations), so no seed is tried."""
    region = GoalRegion(table_space, PoseGoal((1.6, 0.0, 0.5)), np.random.default_rng(0), IKSettings(stage_seeds=20))
    res = region.stage()
    assert res.beyond_reach and res.seeds == 0 and res.iterations == 0 and len(res.solutions) == 0
    assert region.exhausted and region() is None
    assert "out of reach" in res.reason() and f"at least {res.reach_excess:.4f} m outside" in res.reason()


@pytest.mark.parametrize("name", ["panda", "ur5", "xarm7"])
def test_reach_bound_holds_for_random_configurations(name):
    """The reach bound is never exceeded, by MuJoCo's FK of random configurations, and is not vacuous."""
    robot = load_robot(name)
    origin, reach = IKSolver(robot).reach()
    fk = MujocoFK(robot, robot.ee_frame)
    rng = np.random.default_rng(2)
    d = np.array([np.linalg.norm(fk.pose(rng.uniform(robot.lower, robot.upper))[0] - origin) for _ in range(3000)])
    assert d.max() <= reach and d.max() > 0.75 * reach


def test_far_target_reports_a_lower_bound_on_its_distance_to_the_workspace(table_space):
    goal = PositionGoal((3.0, 0.0, 0.333))
    res = GoalRegion(table_space, goal, np.random.default_rng(0), IKSettings(stage_seeds=10)).stage()
    _, reach = IKSolver(table_space.robot).reach()
    assert res.reach_excess == pytest.approx(3.0 - reach)
    assert res.best_position_error >= res.reach_excess  # the IK's closest attempt cannot beat the bound
    assert f"at least {res.reach_excess:.4f} m outside the workspace" in res.reason()
