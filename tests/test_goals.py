"""Goal objects through solve(), plan(), the CLI and scene files: pose goals end within tolerance
(checked by MuJoCo's FK), unreachable goals are INVALID_GOAL with the reason, same seed same path,
typed errors for bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_ik import MujocoFK

from manip_planner.api import plan
from manip_planner.cli import main as _main  # the command line as users run it
from manip_planner.errors import InvalidParameterError, SceneFileError, UnknownNameError
from manip_planner.planners import Tree
from manip_planner.query.budget import Budget
from manip_planner.query.goals import GoalSet, JointGoal, PoseGoal, PositionGoal
from manip_planner.query.ik import IKSettings
from manip_planner.query.result import Status
from manip_planner.query.solve import solve
from manip_planner.rotations import matrix_to_quat as matrix_quaternion
from manip_planner.rotations import quat_to_matrix as quaternion_matrix
from manip_planner.rotations import rotation_angle
from manip_planner.scene.scene import load_scene
from manip_planner.spaces.arm import ArmSpace
from manip_planner.spaces.maze2d import load_maze


@pytest.fixture(scope="module")
def table():
    return ArmSpace("panda", "table")


@pytest.fixture(scope="module")
def fk(table):
    return MujocoFK(table.robot, table.robot.ee_frame)


# ----------------------------------------------------------------------------- goal objects
@pytest.mark.parametrize("tol", [0, 0.0, -1e-3, float("nan"), float("inf"), True, "1"])
def test_tolerances_must_be_positive_numbers(tol):
    with pytest.raises(InvalidParameterError):
        PoseGoal((0.5, 0, 0.5), position_tolerance=tol)
    with pytest.raises(InvalidParameterError):
        PoseGoal((0.5, 0, 0.5), orientation_tolerance=tol)
    with pytest.raises(InvalidParameterError):
        PositionGoal((0.5, 0, 0.5), position_tolerance=tol)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"position": (0, 0)},
        {"position": (0, np.nan, 0)},
        {"position": (0, 0, 0), "quaternion": (0, 0, 0, 0)},
        {"position": (0, 0, 0), "frame": ""},
        {"position": "abc"},
    ],
)
def test_malformed_pose_goals_are_typed_errors(kwargs):
    with pytest.raises(InvalidParameterError):
        PoseGoal(**kwargs)


def test_quaternion_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q) * np.sign(q[0])
        assert np.allclose(matrix_quaternion(quaternion_matrix(q)), q, atol=1e-12)
    assert PoseGoal((0, 0, 0), (2.0, 0, 0, 0)).quaternion == (1.0, 0.0, 0.0, 0.0)  # normalised


def test_empty_goal_set_is_an_error():
    with pytest.raises(InvalidParameterError):
        GoalSet(())


def test_multi_root_tree():
    t = Tree(np.zeros(2))
    a = t.add(np.ones(2), 0)
    r = t.add_root(np.full(2, 5.0))
    b = t.add(np.full(2, 4.0), r)
    assert t.roots == [0, r] and t.root_of(a) == 0 and t.root_of(b) == 1
    assert np.array_equal(t.path_to_root(b), [[4.0, 4.0], [5.0, 5.0]])
    assert np.array_equal(t.root, np.zeros(2))


# ----------------------------------------------------------------------------- solve()
def test_joint_goal_object_plans_exactly_like_the_array(table):
    q0, q1 = table.configuration("home"), table.configuration("between_left")
    a = solve(table, q0, q1, seed=3)
    b = solve(table, q0, JointGoal("between_left"), seed=3)
    assert a.solved and b.solved and np.array_equal(a.path, b.path) and a.goal_report is None


def test_random_reachable_poses_end_within_tolerance(table, fk):
    """FK of random collision-free configurations as pose goals: every solved plan's last state is within
    1 mm and 0.01 rad of the pose by MuJoCo's FK, and is collision-free; nearly all are solved."""
    rng = np.random.default_rng(11)
    start = table.configuration("home")
    solved = tried = 0
    while tried < 10:
        q = rng.uniform(table.lower, table.upper)
        if not table.is_valid(q):
            continue
        tried += 1
        p, R = fk.pose(q)
        goal = PoseGoal.from_pose(p, R)
        res = solve(table, start, goal, seed=tried, budget=Budget(time_limit=5.0))
        assert res.status in (Status.SOLVED, Status.TIMEOUT), res.message
        if not res.solved:
            continue
        solved += 1
        end = res.path[-1]
        p_mj, R_mj = fk.pose(end)
        assert np.linalg.norm(p_mj - goal.position) <= 1e-3
        assert rotation_angle(R_mj, goal.rotation) <= 0.01
        rep = res.goal_report
        assert rep.within_tolerance and rep.position_error <= 1e-3 and rep.orientation_error <= 0.01
        assert abs(rep.position_error - np.linalg.norm(p_mj - goal.position)) < 1e-9  # both FKs agree
        assert np.array_equal(end, res.goal) and table.is_valid(end)
        assert 0 <= rep.reached < rep.candidates and rep.candidates >= len(rep.ik.solutions) >= 1
        assert "ik" in res.stage_times and res.stage_times["ik"] > 0
    assert solved >= 9


def test_position_goal(table, fk):
    res = solve(table, table.configuration("home"), PositionGoal((0.6, 0.0, 0.64)), seed=0)
    assert res.solved and res.goal_report.orientation_error is None
    assert np.linalg.norm(fk.pose(res.path[-1])[0] - (0.6, 0.0, 0.64)) <= 1e-3


def test_unreachable_pose_is_invalid_goal_with_the_distance(table):
    """Beyond the reach bound: INVALID_GOAL at once, whatever the budget or the machine's load (a 1 ms budget
    too: the bound is a proof, not a search that could run out of time)."""
    for budget in (None, Budget(time_limit=1e-3)):
        res = solve(table, table.configuration("home"), PoseGoal((1.8, 0.0, 0.5)), seed=0, budget=budget)
        assert res.status is Status.INVALID_GOAL and res.path is None
        ik = res.goal_report.ik
        assert ik.found == 0 and ik.seeds == 0 and ik.beyond_reach and ik.reach_excess > 0.5
        assert "out of reach" in res.message
        assert f"at least {ik.reach_excess:.4f} m outside the workspace" in res.message


def test_a_pose_within_reach_that_ik_cannot_reach_is_invalid_goal_after_its_seeds(table):
    res = solve(table, table.configuration("home"), PoseGoal((0.8, 0.0, 0.433), (0.7071, 0.0, -0.7071, 0.0)), seed=0,
                budget=Budget(time_limit=None, max_iterations=100), ik=IKSettings(stage_seeds=30))
    assert res.status is Status.INVALID_GOAL and res.path is None
    ik = res.goal_report.ik
    assert ik.found == 0 and ik.seeds == 30 and not ik.beyond_reach and ik.best_position_error > 0.05
    assert "distance to the workspace" in res.message and f"{ik.seeds} seeds" in res.message


def test_pose_inside_an_obstacle_is_invalid_goal_with_the_collision_count(table):
    """The hand's centre inside the crate: IK solutions exist, every one collides."""
    # every seed of the IK stage must run: a budget with headroom for a loaded machine
    res = solve(table, table.configuration("home"), PositionGoal((0.6, 0.0, 0.42)), seed=0,
                budget=Budget(time_limit=30.0))
    assert res.status is Status.INVALID_GOAL
    ik = res.goal_report.ik
    assert ik.found > 0 and ik.in_collision == ik.found and len(ik.solutions) == 0
    assert (
        f"{ik.found} distinct IK solutions" in res.message and f"{ik.in_collision} of them in collision" in res.message
    )


def test_same_seed_same_ik_solutions_and_path(table):
    goal = PoseGoal((0.45, -0.2, 0.5), (0.0, 1.0, 0.0, 0.0))
    start = table.configuration("between_left")
    runs = [solve(table, start, goal, seed=s, budget=Budget(max_iterations=5000, time_limit=None)) for s in (4, 4, 9)]
    assert runs[0].solved and runs[1].solved
    assert np.array_equal(runs[0].goal_report.ik.solutions, runs[1].goal_report.ik.solutions)
    assert np.array_equal(runs[0].path, runs[1].path)
    assert not np.array_equal(runs[0].goal_report.ik.solutions, runs[2].goal_report.ik.solutions)


def test_goal_set_reaches_a_valid_member(table):
    inside = table.configuration("between_left").copy()
    inside[1] = 1.2  # arm down through the table
    assert not table.is_valid(inside)
    res = solve(table, table.configuration("home"), GoalSet((inside, "between_right")), seed=0)
    assert res.solved and res.goal_report.in_collision == 1
    assert np.array_equal(res.path[-1], table.configuration("between_right"))
    none = solve(table, table.configuration("home"), GoalSet((inside,)), seed=0)
    assert none.status is Status.INVALID_GOAL and "all 1 goal configurations are in collision" in none.message


def test_task_goals_need_an_arm_and_a_known_frame(table):
    with pytest.raises(InvalidParameterError):
        solve(load_maze("maze_2d"), (2, 2), PositionGoal((1, 1, 0)))
    with pytest.raises(UnknownNameError, match="panda_hand_tcp"):
        solve(table, table.configuration("home"), PoseGoal((0.5, 0, 0.5), frame="tool0"))


# ----------------------------------------------------------------------------- plan(), scene files
def test_plan_to_a_named_pose(fk):
    p = plan("panda", "table", "home", "above_table", seed=0, playback=None)
    assert p.solved and p.trajectory_valid
    goal = load_scene("table").named_poses("panda")["above_table"]
    p_mj, R_mj = fk.pose(p.path[-1])
    assert np.linalg.norm(p_mj - goal.position) <= 1e-3 and rotation_angle(R_mj, goal.rotation) <= 0.01
    s = p.summary()
    assert s["goal_report"]["within_tolerance"] is True and s["goal_report"]["ik"]["solutions"] >= 1
    assert "ik" in s["timings"]


def test_unknown_goal_name_lists_configurations_and_poses():
    with pytest.raises(UnknownNameError) as info:
        plan("panda", "table", "home", "above_tabel", playback=None, time_parameterization=None)
    assert "above_table" in str(info.value) and "between_left" in str(info.value)


def _scene(tmp_path, body: str):
    path = tmp_path / "s.toml"
    path.write_text('kind = "arm"\n' + body)
    return path


@pytest.mark.parametrize(
    "body, field",
    [
        ('[poses.panda]\nx = { position = [0.5, 0, 0.5], position_tolerance = 0 }\n',
         "poses.panda.x.position_tolerance"),
        ('[poses.panda]\nx = { position = [0.5, 0, 0.5], quat = [1, 0, 0, 0] }\n', "poses.panda.x.quat"),
        ('[poses.panda]\nx = { position = [0.5, 0] }\n', "poses.panda.x.position"),
        ('[poses.panda]\nx = { position = [0.5, 0, 0.5], orientation_tolerance = 0.1 }\n',
         "poses.panda.x.orientation_tolerance"),
        ('[poses.panda]\nx = { position = [0.5, 0, 0.5], quat_wxyz = [0, 0, 0, 0] }\n', "poses.panda.x.quat_wxyz"),
        ('[configurations.panda]\nx = [0, 0, 0, -1, 0, 1, 0]\n[poses.panda]\nx = { position = [0.5, 0, 0.5] }\n',
         "poses.panda"),
    ],
)
def test_malformed_named_poses_name_the_file_and_field(tmp_path, body, field):
    path = _scene(tmp_path, body)
    with pytest.raises(SceneFileError) as info:
        load_scene(path)
    assert info.value.field == field and str(path) in str(info.value)


def test_named_pose_fields(tmp_path):
    path = _scene(
        tmp_path,
        '[poses.panda]\na = { position = [0.5, 0, 0.5], quat_wxyz = [0, 2, 0, 0], frame = "panda_link7", '
        "position_tolerance = 0.002, orientation_tolerance = 0.05 }\nb = { position = [0.4, 0, 0.4] }\n",
    )
    poses = load_scene(path).named_poses("panda")
    assert poses["a"] == PoseGoal((0.5, 0, 0.5), (0, 1, 0, 0), "panda_link7", 0.002, 0.05)
    assert poses["b"] == PositionGoal((0.4, 0, 0.4))


# ----------------------------------------------------------------------------- CLI


def test_cli_goal_pose_writes_the_goal_report(tmp_path, capsys):
    out = tmp_path / "p.json"
    code = _main(
        ["plan", "--scene", "table", "--goal-pose", "0.45,-0.2,0.5,0,1,0,0", "--playback", "none", "--json", str(out)]
    )
    assert code == 0
    assert "IK solutions tried" in capsys.readouterr().out
    rep = json.loads(out.read_text())["goal_report"]
    assert rep["within_tolerance"] and rep["position_error_m"] <= 1e-3 and rep["orientation_error_rad"] <= 0.01


def test_cli_goal_position_and_frame():
    argv = ["plan", "--scene", "table", "--goal-position", "0.6 0 0.7", "--frame", "panda_link7", "--playback", "none"]
    assert _main(argv) == 0


@pytest.mark.parametrize(
    "argv",
    [
        ["--goal-pose", "0.45,-0.2,0.5,0,1,0"],          # 6 numbers
        ["--goal-pose", "0.45,-0.2,0.5,0,1,0,x"],        # not a number
        ["--goal-pose", "0.45,-0.2,0.5,0,0,0,0"],        # zero quaternion
        ["--goal-pose", "0.45,-0.2,nan,0,1,0,0"],
        ["--goal-position", "0.5,0"],
        ["--goal", "home", "--goal-pose", "0.45,-0.2,0.5,0,1,0,0"],
        ["--goal", "home", "--frame", "panda_link7"],
        ["--goal-position", "0.5,0,0.5", "--orientation-tolerance", "0.1"],
        ["--goal-position", "0.5,0,0.5", "--position-tolerance", "0"],
        ["--goal-pose", "0.45,-0.2,0.5,0,1,0,0", "--frame", "nope"],
        [],
    ],
)
def test_cli_malformed_goals_exit_2(argv):
    assert _main(["plan", "--scene", "table", "--playback", "none", *argv]) == 2


def test_cli_unreachable_pose_exits_3(capsys):
    assert _main(["plan", "--scene", "table", "--goal-position", "2,0,0.5", "--playback", "none"]) == 3
    assert "out of reach" in capsys.readouterr().out


# ----------------------------------------------------------------------------- suites
def test_suite_queries_may_give_pose_goals(tmp_path):
    from manip_planner.suite import load_suite, run_suite

    path = tmp_path / "cell.toml"
    path.write_text(
        'robot = "panda"\nscene = "table"\n[playback]\nmode = "none"\n'
        '[[queries]]\nstart = "home"\ngoal = "above_table"\n'
        '[[queries]]\nname = "inline"\nstart = "home"\n'
        'goal = { position = [0.6, 0.0, 0.64], position_tolerance = 0.002 }\n'
    )
    suite = load_suite(path)
    assert suite.queries[0].goal == "above_table" and suite.queries[0].name == "home->above_table"
    assert suite.queries[1].goal == PositionGoal((0.6, 0.0, 0.64), position_tolerance=0.002)
    report = run_suite(suite)
    assert report.passed, [o.reasons for o in report.outcomes]
    for o in report.outcomes:
        assert o.metrics["goal_position_error"] <= 2e-3


@pytest.mark.parametrize("goal, field", [('{ position = [0.6, 0.0] }', "queries[0].goal.position"),
                                         ('{ position = [0.6, 0, 0.6], tol = 1 }', "queries[0].goal.tol"),
                                         ('"above_tabel"', "queries[0].goal")])
def test_suite_bad_pose_goals_name_the_line_and_field(tmp_path, goal, field):
    from manip_planner.suite import SuiteFileError, load_suite

    path = tmp_path / "cell.toml"
    path.write_text(f'robot = "panda"\nscene = "table"\n[[queries]]\nstart = "home"\ngoal = {goal}\n')
    with pytest.raises(SuiteFileError) as info:
        load_suite(path)
    assert info.value.field == field and info.value.line == 5


# ----------------------------------------------------------------------------- the goal region in the planner
def _boxed_maze():
    """A 50 x 30 map with a closed box around (40, 15): a goal inside it is valid but unreachable from (5, 15)."""
    from manip_planner.spaces.maze2d import Maze2D, Rectangle

    walls = [Rectangle(35, 10, 45, 11), Rectangle(35, 19, 45, 20), Rectangle(35, 10, 36, 20), Rectangle(44, 10, 45, 20),
             Rectangle(20, 0, 21, 22)]
    return Maze2D(rectangles=walls)


def test_goal_roots_and_lazy_samples_let_the_planner_reach_another_goal():
    """The first goal root is sealed in a box; a root added later by the sampler is reachable: the path
    ends exactly at that root, and the output names it. Without the sampler the planner cannot solve it."""
    from manip_planner.planners import make_planner

    maze = _boxed_maze()
    start, sealed, reachable = np.array([5.0, 15.0]), np.array([40.0, 15.0]), np.array([40.0, 25.0])
    assert maze.is_valid(sealed) and maze.is_valid(reachable)
    calls = []

    def sampler(reached):
        calls.append(len(reached))
        return reachable if len(calls) == 3 else None

    planner = make_planner("rrt-connect")
    out = planner.solve(maze, start, sealed, np.random.default_rng(0), Budget(max_iterations=5000).start(),
                        goal_sampler=sampler, goal_sample_interval=10)
    assert out.status is Status.SOLVED and out.goal_index == 1 and out.goal_roots == 2
    assert np.array_equal(out.path[-1], reachable) and np.array_equal(out.path[0], start)
    assert maze.is_path_valid(out.path)
    assert calls[0] >= 1 and len(calls) >= 3  # the sampler saw the start tree's nodes
    alone = planner.solve(maze, start, sealed, np.random.default_rng(0), Budget(max_iterations=2000).start())
    assert not alone.status.solved
    via_roots = planner.solve(maze, start, sealed, np.random.default_rng(0), Budget(max_iterations=5000).start(),
                              goal_roots=[reachable])
    assert (
        via_roots.status is Status.SOLVED
        and via_roots.goal_index == 1
        and np.array_equal(via_roots.path[-1], reachable)
    )
