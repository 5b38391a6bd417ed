"""The script entry point: plan(...) / plan_mbm(...) end to end, checked independently (coal, exact meshes)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from arm_support import MBM, CoalCheck, dense
from manip_planner.api import ArmPlan, plan, plan_mbm
from manip_planner.errors import NonFiniteStateError, OutOfBoundsError, StateDimensionError, UnknownNameError
from manip_planner.execution.playback import KinematicPlayback
from manip_planner.query.result import Status
from manip_planner.scene.scene import Obstacle, Scene
from manip_planner.spaces.arm import ArmSpace

FINE = 0.05 / 10  # rad: the independent check samples 10x finer than the planning resolution


def _check_independently(out: ArmPlan) -> None:
    assert out.solved and out.result.verified
    path = out.path
    np.testing.assert_array_equal(path[0], out.result.start)
    np.testing.assert_array_equal(path[-1], out.result.goal)
    coal = CoalCheck(out.robot, out.scene)
    assert coal.first_bad_state(path, FINE) is None
    # every stage's path the planner returned is free too
    for name, p in out.result.paths.items():
        assert coal.first_bad_state(p, 4 * FINE) is None, name
    traj = out.trajectory
    assert traj is not None and out.trajectory_valid
    assert coal.first_bad_state(dense(traj.positions, 4 * FINE), 4 * FINE) is None
    v, a = traj.limit_ratios(out.robot.velocity_limits, out.robot.acceleration_limits)
    assert v <= 1.01 and a <= 1.02
    assert out.playback is not None and out.playback.collision_free


@pytest.mark.parametrize(
    "family, pid, planner",
    [("box", 3, "apf-rrt-connect"), ("bookshelf_small", 1, "apf-rrt-connect"), ("table_pick", 2, "rrt-connect"),
     ("cage", 3, "apf-rrt-connect")],
)
def test_mbm_dev_problems_with_the_panda(family, pid, planner):
    out = plan_mbm(MBM / f"{family}.json", pid, planner, seed=0, time_limit=2.0)
    assert out.status is Status.SOLVED, out.message
    _check_independently(out)
    assert out.result.planner == planner


@pytest.mark.parametrize("scene, start, goal", [("table", "home", "front_low"), ("shelf", "home", "mid_right"), ("cage", "home", "outside_left")])
def test_scene_problems_with_the_ur5(scene, start, goal):
    out = plan("ur5", scene, start, goal, seed=1, time_limit=2.0)
    assert out.status is Status.SOLVED, out.message
    _check_independently(out)


def test_plan_returns_everything_and_a_json_summary():
    out = plan(robot="panda", scene="shelf", start="home", goal="low_left", planner="apf-rrt-connect", seed=0, time_limit=2.0)
    assert isinstance(out.space, ArmSpace) and out.robot.name == "panda" and out.scene.name == "shelf"
    assert {"plan", "time_parameterize", "trajectory_check", "playback"} <= set(out.timings)
    assert out.trajectory.duration > 0
    s = json.loads(json.dumps(out.summary(), default=float))
    assert s["status"] == "solved" and len(s["path"]) == len(out.path)
    assert s["playback"]["contacts"] == [] and s["playback"]["max_tracking_error"] < 0.02
    assert s["trajectory"]["duration_s"] == pytest.approx(out.trajectory.duration)


def test_objects_built_by_hand_give_the_same_result():
    scene = Scene.from_primitives([Obstacle.box((0.45, 0.0, 0.3), (0.03, 0.3, 0.3), name="wall")], name="wall")
    space = ArmSpace("panda", scene)
    start = [-1.0, 0.5, 0.0, -1.8, 0.0, 2.0, 0.785]
    goal = [1.0, 0.5, 0.0, -1.8, 0.0, 2.0, 0.785]
    a = plan(space=space, start=start, goal=goal, seed=3, playback=KinematicPlayback())
    b = plan("panda", scene, start, goal, seed=3, playback=None)
    assert a.solved and b.solved and b.playback is None
    np.testing.assert_array_equal(a.result.raw_path, b.result.raw_path)


def test_bad_input_is_a_typed_error_or_a_status():
    with pytest.raises(UnknownNameError, match="ur5"):
        plan("kuka", "empty", "home", "home")
    with pytest.raises(UnknownNameError, match="shelf"):
        plan("panda", "kitchen", "home", "home")
    with pytest.raises(UnknownNameError, match="low_left"):
        plan("panda", "shelf", "home", "top_shelf")
    with pytest.raises(StateDimensionError):
        plan("panda", "empty", "home", [0.0] * 6)
    with pytest.raises(NonFiniteStateError):
        plan("panda", "empty", "home", [0.0, np.nan, 0, -2, 0, 2, 0])
    with pytest.raises(OutOfBoundsError, match="panda_joint4"):
        plan("panda", "empty", "home", [0.0, 0.0, 0.0, 0.5, 0.0, 2.0, 0.0])
    scene = Scene.from_primitives([Obstacle.sphere((0.3, 0.0, 0.6), 0.15, name="ball")])
    out = plan("panda", scene, "home", "ready")
    assert out.status is Status.INVALID_START and "ball" in out.message and out.path is None


def test_invalid_mbm_problems_are_reported_not_dropped():
    collide = plan_mbm(MBM / "cage.json", 1)
    assert collide.status is Status.INVALID_GOAL and "Cube1" in collide.message
    limits = plan_mbm(MBM / "table_under_pick.json", 3)
    assert limits.status is Status.INVALID_GOAL and "panda_joint4" in limits.message
    with pytest.raises(UnknownNameError):
        plan_mbm(MBM / "box.json", 0)


def test_planning_keeps_its_limit_and_the_trajectory_stage_its_own_budget():
    """Planning and post-processing stop by the query's limit; the trajectory stage (proof of the blends and
    the straight parts, then timing) runs on its own budget and gives a proven trajectory."""
    from manip_planner.api import plan as _plan
    from manip_planner.execution.trajectory import TimeParameterization

    _plan("panda", "shelf", "home", "mid_right", seed=0, playback=None)  # warm-up: imports and model caches
    for limit in (0.05, 0.2):
        out = _plan("panda", "shelf", "home", "mid_right", seed=3, time_limit=limit, playback=None)
        planning = sum(out.timings.get(k, 0.0) for k in ("plan", "shortened", "smoothed", "verify"))
        assert planning <= limit + 0.05, (limit, out.timings)
        stage = out.timings.get("trajectory_check", 0.0) + out.timings.get("time_parameterize", 0.0)
        assert stage <= TimeParameterization().budget + 0.05, (limit, out.timings)
        if out.result.solved:
            assert out.trajectory_status is Status.SOLVED and out.trajectory_valid is True, out.message


def test_plan_mbm_passes_on_every_keyword_option_of_plan():
    """PlanOptions (plan_mbm's typed **kwargs) names plan's keyword-only options, all but ``space`` (its own)."""
    import inspect

    from manip_planner.api import PlanOptions

    keyword_only = {n for n, p in inspect.signature(plan).parameters.items() if p.kind is p.KEYWORD_ONLY}
    assert set(PlanOptions.__annotations__) == keyword_only - {"space"}
