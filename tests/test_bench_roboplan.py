"""RoboPlan's RRT-Connect as a reference planner of the benchmark (manip_planner.bench.roboplan_adapter).

RoboPlan comes with the bench extra (installed in CI; a skip fails CI, see tests/conftest.py).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from manip_planner.bench import groups, runner
from manip_planner.bench.problems import select_problems
from manip_planner.errors import InvalidParameterError, UnknownNameError
from manip_planner.planners.spec import parse_our_planner, parse_planner, parse_planners
from manip_planner.scene.obstacle import Obstacle
from manip_planner.scene.scene import Scene

pytest.importorskip("roboplan.rrt")
from manip_planner.bench import roboplan_adapter as rpa  # noqa: E402
from manip_planner.spaces.arm import ArmSpace  # noqa: E402

RAW, SHORT = rpa.RAW, rpa.SHORTCUT


@pytest.fixture(scope="module")
def table_pick():
    prob = select_problems("mbm/table_pick", "dev", count=1)[0]
    return prob, prob.world()


def _ball_space(padding: float, radius: float, offset: float) -> tuple[ArmSpace, np.ndarray]:
    """The Panda at ``home`` and one sphere ``offset`` m from its hand along x."""
    from manip_planner.cartesian.plan import frame_pose

    home = ArmSpace("panda", "empty").configuration("home")
    hand = frame_pose(ArmSpace("panda", "empty").robot, home)[0]
    ball = Obstacle("sphere", tuple(hand + np.array([offset, 0.0, 0.0])), radius=radius)
    return ArmSpace("panda", Scene("ball", (ball,)), padding=padding), home


def _hit(space: ArmSpace, q: np.ndarray) -> bool:
    scene = rpa.roboplan_scene(space)
    return bool(scene.hasCollisions(scene.toFullJointPositions(rpa.GROUP, q)))


def test_the_srdf_disables_exactly_the_pairs_the_robot_does_not_check(table_pick):
    _, space = table_pick
    robot = space.robot
    text = rpa.srdf_for(robot)
    disabled = {frozenset((a.split('"')[1], a.split('"')[3])) for a in text.splitlines() if "disable_collisions" in a}
    bodies = sorted({f.name for f in robot.model.frames if f.type.name == "BODY"})
    every = {frozenset(p) for p in itertools.combinations(bodies, 2)}
    checked = {frozenset(p) for p in robot.self_pairs}
    assert checked and checked <= every
    assert disabled == every - checked
    for j in robot.joint_names:
        assert f'<joint name="{j}"/>' in text


def test_obstacles_are_grown_by_the_padding():
    """A ball of radius r at padding p is what a ball of radius r + p is at no padding, for RoboPlan's checker;
    across the paddings tried the verdict changes (the ball is 12 cm from the hand), as our checker's does."""
    verdicts = []
    for pad in (0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.12):
        grown, q = _ball_space(pad, 0.02, 0.12)
        bigger, _ = _ball_space(0.0, 0.02 + pad, 0.12)
        assert _hit(grown, q) == _hit(bigger, q), pad
        assert _hit(grown, q) == (not grown.is_valid(q)), pad
        verdicts.append(_hit(grown, q))
    assert verdicts[0] is False and verdicts[-1] is True


def test_a_plan_gives_both_variants_from_one_tree_and_our_check_passes_them(table_pick):
    prob, space = table_pick
    start, goal = np.array(prob.start), np.array(prob.goal)
    raw, short = rpa.run_roboplan(space, start, goal, seed=3, time_limit=5.0)
    assert (raw.planner, short.planner) == (RAW, SHORT)
    assert raw.solved and short.solved
    assert np.array_equal(raw.paths["raw"], short.paths["raw"])
    assert raw.stage_times["plan"] == short.stage_times["plan"]
    for o in (raw, short):
        assert np.allclose(o.path[0], start) and np.allclose(o.path[-1], goal)
    length = [float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) for p in (raw.path, short.path)]
    assert length[1] <= length[0] + 1e-9
    assert "simplify" in short.stage_times and "simplify" not in raw.stage_times
    assert raw.extra["settings"]["resolution"] == space.resolution


def test_the_same_seed_gives_the_same_path(table_pick):
    prob, space = table_pick
    a = rpa.run_roboplan(space, np.array(prob.start), np.array(prob.goal), seed=11, time_limit=5.0, variants=(RAW,))
    b = rpa.run_roboplan(space, np.array(prob.start), np.array(prob.goal), seed=11, time_limit=5.0, variants=(RAW,))
    assert np.array_equal(a[0].path, b[0].path)


def test_a_start_in_collision_is_refused_by_status():
    space, q = _ball_space(0.0, 0.05, 0.0)  # a ball around the hand
    assert not space.is_valid(q)
    (o,) = rpa.run_roboplan(space, q, space.configuration("ready") + 0.3, seed=0, time_limit=1.0, variants=(RAW,))
    assert o.status == "invalid_start" and o.path is None and "RoboPlan" in o.message


def test_what_the_scene_cannot_hold_is_refused():
    mesh = Obstacle("mesh", (0.5, 0.0, 0.5), vertices=((0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)))
    space = ArmSpace("panda", Scene("mesh", (mesh,)))
    with pytest.raises(InvalidParameterError, match="mesh"):
        rpa.roboplan_scene(space)
    with pytest.raises(InvalidParameterError, match="unknown RoboPlan variants"):
        rpa.run_roboplan(_ball_space(0.0, 0.02, 0.12)[0], np.zeros(7), np.zeros(7), 0, 1.0, variants=("roboplan-rrt",))


def test_specs_groups_and_the_runner_know_the_roboplan_planners():
    spec = parse_planner("roboplan-rrtconnect(range=1.5,padding=0)")
    assert spec.is_roboplan and spec.is_reference and not spec.is_ompl and spec.number("range") == 1.5
    with pytest.raises(UnknownNameError, match="range"):
        parse_planner("roboplan-rrtconnect(validator=ours)")  # the valid settings are listed
    with pytest.raises(UnknownNameError):
        parse_our_planner("roboplan-rrtconnect")
    with pytest.raises(InvalidParameterError, match="RoboPlan planner"):
        spec.build()
    specs = parse_planners("roboplan-rrtconnect,roboplan-rrtconnect-shortcut,ompl-rrtconnect,apf-rrt-connect")
    got = [tuple(s.kind for s in g) for g in groups.planner_groups(specs)]
    assert got == [(RAW, SHORT), ("ompl-rrtconnect",), ("apf-rrt-connect",)]
    with pytest.raises(InvalidParameterError, match="arm problems"):
        runner.run_benchmark(select_problems("maze", "dev", count=1), "roboplan-rrtconnect", progress=False,
                             workers=0)


def test_missing_roboplan_is_a_clear_error_naming_the_extra(monkeypatch):
    monkeypatch.setattr(rpa, "roboplan_available", lambda: False)
    with pytest.raises(rpa.RoboPlanUnavailableError, match=r"manip_planner\[bench\]"):
        runner.run_benchmark(select_problems("mbm/box", "dev", count=1), "roboplan-rrtconnect", progress=False,
                             workers=0)


def test_the_benchmark_judges_roboplan_by_its_independent_check(tmp_path):
    probs = select_problems("mbm/table_pick", "dev", count=1)
    res = runner.run_benchmark(probs, "roboplan-rrtconnect,roboplan-rrtconnect-shortcut", seeds=1, time_limit=2.0,
                               workers=0, out=tmp_path, progress=False, command="pytest")
    by = {r["planner"]: r for r in res.records}
    assert set(by) == {RAW, SHORT}
    for r in by.values():
        assert r["valid_independent"] is not None and r["time_total_s"] > 0
    assert by[SHORT]["time_simplify_s"] is not None and by[RAW]["time_simplify_s"] is None
    assert by[SHORT]["length_final"] <= by[RAW]["length_final"] + 1e-9
