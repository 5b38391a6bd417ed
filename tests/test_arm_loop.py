"""The compiled RRT-Connect loop for arm spaces agrees with the Python loop (issue 20, item 4).

The Python loop (``RRTConnect(loop="python")``) is the reference. On the same seed the compiled loop must give
the same motion verdicts, the same trees, the same raw path and the same counts; limits that are counts
(iterations, state checks) must stop both at the same iteration; and a compiled solve must not come back to
Python per extension.
"""

from __future__ import annotations

import numpy as np
import pytest
from planning_support import SHARED

import manip_planner as mp
from manip_planner.errors import InvalidParameterError
from manip_planner.planners import APFSteering, Attraction, RRTConnect, StraightSteering, arm_loop
from manip_planner.planners import arm_loop_kernel as kernel
from manip_planner.query.goals import PoseGoal
from manip_planner.query.result import Status
from manip_planner.scene.scene import load_mbm_problems
from manip_planner.spaces.arm import ArmSpace
from manip_planner.spaces.maze2d import load_maze

MBM = SHARED / "mbm" / "panda"
#: Seeded dev queries, one or two per scene (iteration-capped: the clock decides nothing).
QUERIES = (("box", 1), ("box", 2), ("bookshelf_small", 2), ("bookshelf_tall", 3), ("cage", 3), ("table_pick", 4),
           ("table_under_pick", 2))
CAP = mp.Budget(time_limit=None, max_iterations=2000)


def _problem(scene: str, pid: int):
    return next(p for p in load_mbm_problems(MBM / f"{scene}.json") if p.id == pid)


@pytest.fixture(scope="module")
def spaces():
    out = {}
    for scene, pid in QUERIES:
        p = _problem(scene, pid)
        out[(scene, pid)] = (ArmSpace(p.robot, p.scene), p)
    return out


def _run(space, p, steering, loop, budget=CAP, seed=None):
    before = space.counts()
    r = mp.solve(space, p.start, p.goal, RRTConnect(steering=steering, loop=loop), seed=p.id if seed is None else seed,
                 budget=budget, verify=False)
    return r, space.counts() - before


@pytest.mark.parametrize("steering", [APFSteering(), StraightSteering(),
                                      APFSteering(attraction=Attraction.SAMPLE_AND_GOAL),
                                      APFSteering(attraction=Attraction.AS_WRITTEN)],
                         ids=["apf", "straight", "apf-goal", "apf-as-written"])
def test_both_loops_grow_the_same_trees_and_paths(spaces, steering):
    for key, (space, p) in spaces.items():
        other = isinstance(steering, APFSteering) and steering.attraction is not Attraction.SAMPLE
        if other and key not in list(spaces)[:3]:  # the other attractions on three queries (the test's time)
            continue
        ref, ref_counts = _run(space, p, steering, "python")
        got, got_counts = _run(space, p, steering, "compiled")
        assert got.status is ref.status and got.iterations == ref.iterations, key
        assert np.array_equal(got.paths["raw"], ref.paths["raw"]) if ref.solved else got.path is None, key
        for t_ref, t_got in zip(ref.trees, got.trees, strict=True):
            assert np.array_equal(t_got.nodes, t_ref.nodes) and np.array_equal(t_got.parents, t_ref.parents), key
            assert np.array_equal(t_got.iterations, t_ref.iterations), key
        assert got_counts == ref_counts, key  # the same states, motions and exact checks


def test_the_compiled_motion_check_gives_the_validators_verdicts(spaces):
    """``_motion_free`` (the compiled loop's) against the space's ``is_motion_valid`` on random motions from
    valid states: the same verdict on every one, free and blocked ones among them."""
    space, _ = spaces[("bookshelf_small", 2)]
    world = space.compiled_world()
    c = world.certify
    rng = np.random.default_rng(7)
    starts = [q for q in space.sample_many(rng, 400) if space.is_valid(q)][:120]
    config = np.zeros(kernel.N_CONFIG, dtype=np.int64)
    config[kernel.MAX_STATES], config[kernel.MAX_EXACT] = c.max_states, c.max_exact
    real = np.zeros(kernel.N_REAL)
    real[kernel.FLOOR], real[kernel.THRESHOLD], real[kernel.PAD] = c.floor, c.threshold, c.padding
    real[kernel.TOL], real[kernel.MIN_REACH] = c.tolerance, c.min_reach
    v_link = np.empty(c.speed_radii.shape[0] + space.dof)
    counts = np.zeros(kernel.N_COUNTS, dtype=np.int64)
    verdicts = []
    for q0 in starts:
        for length in (0.1, 0.8, 2.5):
            d = rng.normal(size=space.dof)
            q1 = np.clip(q0 + length * d / np.linalg.norm(d), space.lower, space.upper)
            ref = space.is_motion_valid(q0, q1)
            got = kernel._motion_free(q0, q1, world.bounds, real, config, c.speed_radii, c.ints, c.floats, c.scratch,
                                      c.shape_ints, c.shape_floats, c.geom_link, c.stack, c.rows, v_link, counts)
            assert got == ref, (q0, q1)
            verdicts.append(ref)
    assert 0.1 < np.mean(verdicts) < 0.9, np.mean(verdicts)  # both kinds of motion were tested


@pytest.mark.parametrize("budget", [mp.Budget(time_limit=None, max_iterations=37),
                                    mp.Budget(time_limit=None, max_checks=1500)], ids=["iterations", "checks"])
def test_count_limits_stop_both_loops_at_the_same_iteration(spaces, budget):
    space, p = spaces[("cage", 3)]
    ref, _ = _run(space, p, APFSteering(), "python", budget)
    got, _ = _run(space, p, APFSteering(), "compiled", budget)
    assert ref.status in (Status.ITERATION_LIMIT, Status.CHECK_LIMIT)
    assert (got.status, got.iterations) == (ref.status, ref.iterations)
    assert [t.nodes.shape for t in got.trees] == [t.nodes.shape for t in ref.trees]


def test_the_result_does_not_depend_on_the_chunk_size(spaces, monkeypatch):
    space, p = spaces[("table_pick", 4)]
    ref, _ = _run(space, p, APFSteering(), "compiled")
    monkeypatch.setattr(arm_loop, "FIRST_CHUNK", 1)
    monkeypatch.setattr(arm_loop, "MAX_CHUNK", 1)
    got, _ = _run(space, p, APFSteering(), "compiled")
    assert ref.solved and np.array_equal(got.paths["raw"], ref.paths["raw"]) and got.iterations == ref.iterations


def test_a_pose_goal_samples_goal_roots_between_chunks_as_the_python_loop_does():
    table = ArmSpace("panda", "table")
    goal = PoseGoal((0.45, -0.2, 0.5), (0.0, 1.0, 0.0, 0.0))
    start = table.configuration("between_left")
    budget = mp.Budget(max_iterations=3000, time_limit=None)
    runs = {loop: mp.solve(table, start, goal, RRTConnect(steering=APFSteering(), loop=loop), seed=4, budget=budget)
            for loop in ("python", "compiled")}
    assert runs["python"].solved
    assert np.array_equal(runs["compiled"].paths["raw"], runs["python"].paths["raw"])
    assert [len(t.nodes) for t in runs["compiled"].trees] == [len(t.nodes) for t in runs["python"].trees]


def test_a_compiled_solve_does_not_return_to_python_per_extension(spaces, monkeypatch):
    """The profile of a compiled solve: no Python motion check or field call per extension, and one kernel
    call per chunk (far fewer than the iterations)."""
    space, p = spaces[("bookshelf_tall", 3)]
    calls = {"motion": 0, "force": 0, "chunks": 0}
    motion, force, run = type(space).is_motion_valid, type(space).apf_force, arm_loop.ArmLoop.run

    def count(name, fn):
        def wrapped(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapped

    monkeypatch.setattr(type(space), "is_motion_valid", count("motion", motion))
    monkeypatch.setattr(type(space), "apf_force", count("force", force))
    monkeypatch.setattr(arm_loop.ArmLoop, "run", count("chunks", run))
    planner = RRTConnect(steering=APFSteering(), loop="compiled")
    out = planner.solve(space, p.start, p.goal, np.random.default_rng(3), mp.Budget(time_limit=None,
                                                                                   max_iterations=2000).start())
    assert out.status is Status.SOLVED and out.iterations > 20
    assert calls["motion"] == 1 and calls["force"] == 0  # the direct start-goal motion only
    assert 1 <= calls["chunks"] <= out.iterations / 2


def test_loop_choices_are_checked_and_explained():
    with pytest.raises(InvalidParameterError, match="auto, python, compiled"):
        RRTConnect(loop="fast")
    maze = load_maze()
    start, goal = (2, 2), (48, 24)
    with pytest.raises(InvalidParameterError, match="no compiled world"):
        mp.solve(maze, start, goal, RRTConnect(loop="compiled"), seed=0)
    assert mp.solve(maze, start, goal, RRTConnect(loop="auto"), seed=0).solved  # the Python loop


def test_the_reference_field_and_uncertified_spaces_take_the_python_loop():
    p = _problem("box", 1)
    assert ArmSpace(p.robot, p.scene, field="python").compiled_world() is None
    assert ArmSpace(p.robot, p.scene, certified=False).compiled_world() is None
    assert ArmSpace(p.robot, p.scene).compiled_world() is not None


def test_a_space_that_overrides_what_the_loop_computes_takes_the_python_loop():
    """A constrained space projects and checks its constraints in ``clip`` and ``is_motion_valid``; the compiled
    loop computes neither, so such a space (or any subclass overriding one of ``COMPILED_LOOP_METHODS``) gets
    no compiled world: ``loop='auto'`` plans in Python and keeps the constraint, ``loop='compiled'`` refuses."""
    from manip_planner.api import build_space
    from manip_planner.constraints import OrientationConstraint, constrain
    from manip_planner.paths import densify
    from manip_planner.robot.loader import load_robot
    from manip_planner.scene.scene import load_scene
    from manip_planner.spaces.arm import COMPILED_LOOP_METHODS

    panda = load_robot("panda")
    plain = build_space(panda, load_scene("table"))
    assert plain.compiled_world() is not None
    level = OrientationConstraint(axis=(0.0, 0.0, 1.0), direction=(0.0, 0.0, -1.0), tolerance=0.1)
    cs = constrain(plain, level)
    assert cs.compiled_world() is None

    class Checked(ArmSpace):
        def is_motion_valid(self, q0, q1, resolution=None):
            return super().is_motion_valid(q0, q1, resolution)

    assert "is_motion_valid" in COMPILED_LOOP_METHODS
    assert Checked(panda, load_scene("table")).compiled_world() is None
    with pytest.raises(InvalidParameterError, match="COMPILED_LOOP_METHODS"):
        mp.solve(cs, cs.configuration("home"), cs.configuration("home"), RRTConnect(APFSteering(), loop="compiled"),
                 seed=0, budget=CAP)
    start = cs.configuration("home")
    goal = cs.project(start + np.array([0.8, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0]))
    r = mp.solve(cs, start, goal, "apf-rrt-connect", seed=0, budget=CAP)
    assert r.solved, r.message
    assert all(cs.satisfies(q) for q in densify(r.path, 0.01))  # the hand level at every 0.01 rad
