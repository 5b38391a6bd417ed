"""The planner contract (issue 2), for every planner on every space.

Planners: ``rrt-connect``, ``apf-rrt-connect`` (attraction = sample) and
``apf-rrt-connect`` with ``Attraction.SAMPLE_AND_GOAL``. Spaces: the study
maze (both study queries and random free queries) and the Panda on fixed
MotionBenchMaker dev problems (skipped only while the arm world is missing).

Every path is re-checked by an independent test at a finer resolution than the
planner's (see ``planning_support``), never by the space's own motion check.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import planning_support as ps
import pytest
from conftest import ARM_CASE_PARAMS, get_case

from manip_planner import Budget, CancelToken, Status, solve
from manip_planner.query.result import path_length

STAGES = ("raw", "shortened", "smoothed")
LENGTH_TOL = 1e-9


# --------------------------------------------------------------------------- solved queries
def test_solves_with_exact_endpoints_and_independently_valid_stages(case, planner_id):
    r = ps.run(case, planner_id, seed=7)
    assert r.status is Status.SOLVED, r.message
    assert r.verified
    start, goal = np.asarray(case.start), np.asarray(case.goal)
    assert np.array_equal(r.start, start) and np.array_equal(r.goal, goal)
    assert set(STAGES) <= set(r.paths), f"missing stages: {sorted(r.paths)}"
    for name in STAGES + ("final",):
        path = r.path if name == "final" else r.paths[name]
        assert path.ndim == 2 and path.shape[1] == case.space.dof and len(path) >= 2, name
        assert np.all(np.isfinite(path)), name
        assert np.array_equal(path[0], start), f"{name} path does not start exactly at the start"
        assert np.array_equal(path[-1], goal), f"{name} path does not end exactly at the goal"
        bad = case.check(path)
        assert bad is None, f"{name} path: segment {bad} fails the independent check ({path[bad:bad + 2]})"
    raw, short, smooth = (path_length(r.paths[s]) for s in STAGES)
    assert short <= raw + LENGTH_TOL, f"shortening lengthened the path: {raw} -> {short}"
    assert smooth <= short + LENGTH_TOL, f"smoothing lengthened the path: {short} -> {smooth}"
    assert r.length == pytest.approx(path_length(r.path))
    # the final path is the last stage's unless that stage failed verification (then it says so)
    if not np.array_equal(r.path, r.paths["smoothed"]):
        assert "verification" in r.message


def test_raw_path_is_made_of_tree_edges_no_longer_than_the_step(case, planner_id):
    r = ps.run(case, planner_id, seed=3)
    assert r.solved, r.message
    raw = r.paths["raw"]
    step = case.space.default_step_size
    if len(raw) == 2 and r.iterations == 0:
        return  # the trivial straight connection: no tree edges involved
    nodes = np.concatenate([t.nodes for t in r.trees])
    for q in raw:
        assert np.any(np.all(nodes == q, axis=1)), f"raw waypoint {q} is not a tree node"
    seg = np.linalg.norm(np.diff(raw, axis=0), axis=1)
    assert np.all(seg <= step + 1e-9), f"raw segment longer than the step {step}: {seg.max()}"


def test_trees_are_consistent(case, planner_id):
    r = ps.run(case, planner_id, seed=11)
    assert r.solved, r.message
    _check_trees(r, case.space, case.check)


def _check_trees(r, space, check=None):
    assert len(r.trees) == 2
    roots = (r.start, r.goal)
    step = space.default_step_size
    for tree, root in zip(r.trees, roots, strict=True):
        n = tree.size
        assert n >= 1
        assert tree.nodes.shape == (n, space.dof)
        assert tree.parents.shape == (n,)
        assert tree.iterations.shape == (n,)
        assert np.array_equal(tree.nodes[0], root), "tree root is not the query endpoint"
        assert tree.parents[0] == -1
        idx = np.arange(1, n)
        assert np.all(tree.parents[1:] >= 0) and np.all(tree.parents[1:] < idx), "a parent is not an earlier node"
        assert np.all(np.isfinite(tree.nodes))
        assert np.all(tree.iterations[1:] >= 1) and np.all(tree.iterations <= r.iterations)
        assert np.all(np.diff(tree.iterations) >= 0), "nodes are not in the order they were added"
        if n > 1:
            edges = np.linalg.norm(tree.nodes[1:] - tree.nodes[tree.parents[1:]], axis=1)
            assert np.all(edges <= step + 1e-9), f"tree edge longer than the step: {edges.max()}"
            assert np.all(tree.nodes >= space.lower - 1e-9) and np.all(tree.nodes <= space.upper + 1e-9)
        if check is not None and n > 1:
            # every tree edge is a motion the planner accepted: it must be free too
            sample = range(1, n) if n <= 150 else np.linspace(1, n - 1, 150).astype(int)
            for i in sample:
                edge = np.stack([tree.nodes[tree.parents[i]], tree.nodes[i]])
                assert check(edge) is None, f"tree edge {i} fails the independent check"


# --------------------------------------------------------------------------- determinism
def test_same_seed_is_bit_identical_in_process(case, planner_id):
    a = ps.run(case, planner_id, seed=5)
    b = ps.run(case, planner_id, seed=5)
    assert a.status is b.status is Status.SOLVED
    assert a.paths.keys() == b.paths.keys()
    for k in a.paths:
        assert np.array_equal(a.paths[k], b.paths[k]), f"stage {k} differs between two runs with the same seed"
    assert np.array_equal(a.path, b.path)
    assert a.iterations == b.iterations
    assert a.tree_sizes == b.tree_sizes
    for ta, tb in zip(a.trees, b.trees, strict=True):
        assert np.array_equal(ta.nodes, tb.nodes) and np.array_equal(ta.parents, tb.parents)


def test_generator_seed_equals_int_seed(maze):
    c = get_case("maze/case1")
    a = solve(c.space, c.start, c.goal, ps.planner("apf-rrt-connect"), seed=42, budget=ps.SOLVE_BUDGET)
    b = solve(c.space, c.start, c.goal, ps.planner("apf-rrt-connect"), seed=np.random.default_rng(42),
              budget=ps.SOLVE_BUDGET)
    assert np.array_equal(a.path, b.path)
    assert a.seed == 42 and b.seed is None


def test_different_seeds_generally_differ(nontrivial_case, planner_id):
    hashes = {ps.path_hash(ps.run(nontrivial_case, planner_id, seed=s).paths.get("raw")) for s in range(5)}
    assert "none" not in hashes
    assert len(hashes) >= 4, f"5 seeds gave only {len(hashes)} distinct raw paths"


def _cross_process_jobs(case_ids):
    jobs = []
    for cid in case_ids:
        case = get_case(cid)
        spec = {"kind": case.kind, "id": case.id}
        if case.kind == "arm":
            spec.update(family=case.recipe[1], pid=case.recipe[2])
        for pid in ps.PLANNERS:
            jobs.append({"case": spec, "planner": pid, "seed": 9})
    return jobs


@pytest.mark.parametrize("kind", ["maze", "arm"])
def test_same_seed_is_bit_identical_across_processes(kind):
    if kind == "maze":
        ids = ["maze/case1", "maze/case3", "maze/random0"]
    else:
        ids = list(ARM_CASE_PARAMS)
        get_case(ids[0])  # skips while the arm world is missing
    jobs = _cross_process_jobs(ids)
    here = []
    for job in jobs:
        case = get_case(job["case"]["id"])
        here.append(ps.stage_hashes(ps.run(case, job["planner"], job["seed"])))
    env = dict(os.environ, PYTHONHASHSEED="12345")  # a different hash seed must not matter
    proc = subprocess.run(
        [sys.executable, str(Path(ps.__file__)), "hashes", json.dumps(jobs)],
        capture_output=True, text=True, timeout=240, env=env, cwd=str(Path(ps.__file__).parent),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    there = json.loads(proc.stdout.strip().splitlines()[-1])
    for job, h1, h2 in zip(jobs, here, there, strict=True):
        assert h1 == h2, f"{job}: path hashes differ between processes"
    assert all(h["status"] == "solved" for h in here)


# --------------------------------------------------------------------------- budgets
#: Wall-clock room (s) a deadline test gives beyond the planner's own slack: what another process can take of a
#: 2-core machine at load 4 over a short query (time slices and wake-ups), not the planner's latency.
LOADED_WALL_S = 2.0


def _solve_impossible(imp, pid, budget, seed=0):
    t0 = time.perf_counter()
    r = solve(imp.space, imp.start, imp.goal, ps.planner(pid), seed=seed, budget=budget)
    return r, time.perf_counter() - t0


def _solve_impossible_cpu(imp, pid, budget, seed=0):
    """``(result, wall s, CPU s)``: a planner's own overrun shows in CPU time, another process's in wall time only."""
    t0, c0 = time.perf_counter(), time.process_time()
    r = solve(imp.space, imp.start, imp.goal, ps.planner(pid), seed=seed, budget=budget)
    return r, time.perf_counter() - t0, time.process_time() - c0


def test_impossible_query_is_really_impossible(impossible):
    """Guard for the budget tests: the endpoints are valid and their straight line is blocked."""
    sp = impossible.space
    assert sp.is_valid(impossible.start) and sp.is_valid(impossible.goal)
    assert not sp.is_motion_valid(impossible.start, impossible.goal)


def test_time_limit_gives_timeout_within_slack(impossible, planner_id):
    limit = 0.02
    _solve_impossible(impossible, planner_id, Budget(time_limit=limit))  # warm-up (first-use costs)
    worst = worst_cpu = 0.0
    for seed in range(3):
        r, elapsed, cpu = _solve_impossible_cpu(impossible, planner_id, Budget(time_limit=limit), seed)
        assert r.status is Status.TIMEOUT, r.status
        assert r.path is None and not r.paths
        assert r.message
        worst, worst_cpu = max(worst, elapsed), max(worst_cpu, cpu)
        _check_trees(r, impossible.space)
    # the planner's own latency (CPU time) within the slack; the wall clock within what a loaded machine adds
    assert worst_cpu < limit + impossible.slack, f"TIMEOUT after {worst_cpu:.3f} s of CPU for a {limit} s limit"
    assert worst < limit + impossible.slack + LOADED_WALL_S, f"TIMEOUT after {worst:.3f} s for a {limit} s limit"


def test_time_limit_on_a_solvable_query_is_honoured(case, planner_id):
    """A tight limit on a real query: solved or TIMEOUT, within the limit plus slack, never an invalid path."""
    limit = 0.01
    for seed in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        r = ps.run(case, planner_id, seed, Budget(time_limit=limit))
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        assert r.status in (Status.SOLVED, Status.TIMEOUT), r.status
        if r.solved:
            assert case.check(r.path) is None
        slack = 0.05 if case.kind == "maze" else 0.1
        assert cpu < limit + slack, f"{r.status} after {cpu:.3f} s of CPU for a {limit} s limit"
        assert elapsed < limit + slack + LOADED_WALL_S, f"{r.status} after {elapsed:.3f} s for a {limit} s limit"


def test_iteration_limit_is_exact(impossible, planner_id):
    for limit in (1, 37, 200):
        r, _ = _solve_impossible(impossible, planner_id, Budget(time_limit=None, max_iterations=limit))
        assert r.status is Status.ITERATION_LIMIT, r.status
        assert r.iterations == limit
        assert r.path is None
        _check_trees(r, impossible.space)


def test_check_limit(impossible, planner_id):
    limit = 500
    r, _ = _solve_impossible(impossible, planner_id, Budget(time_limit=10.0, max_checks=limit))
    assert r.status is Status.CHECK_LIMIT, r.status
    used = r.stage_counts["plan"].state_checks
    assert used >= limit
    assert used <= limit + impossible.check_slack, f"{used} state checks for a limit of {limit}"
    assert r.path is None


def test_cancel_from_another_thread(impossible, planner_id):
    # warm-up: a planner's first use compiles its kernels, which is not the latency this test is about
    _solve_impossible(impossible, planner_id, Budget(time_limit=None, max_iterations=50))
    token = CancelToken()
    delay = 0.05
    timer = threading.Timer(delay, token.cancel)
    # the planner runs on this thread: its CPU time is this thread's, not the process's (another thread of the
    # process, such as a library's worker left from an earlier test, must not count against the planner)
    t0, c0 = time.perf_counter(), time.thread_time()
    timer.start()
    try:
        # the time limit only guards against a hang if cancellation is broken
        r = solve(impossible.space, impossible.start, impossible.goal, ps.planner(planner_id), seed=0,
                  budget=Budget(time_limit=5.0, cancel=token))
    finally:
        timer.cancel()
    elapsed, cpu = time.perf_counter() - t0, time.thread_time() - c0
    assert r.status is Status.CANCELLED, r.status
    assert cpu < delay + impossible.slack, f"cancelled after {cpu:.3f} s of CPU (token set at {delay} s)"
    assert elapsed < delay + impossible.slack + LOADED_WALL_S, (
        f"cancelled after {elapsed:.3f} s (token set at {delay} s)"
    )
    assert r.path is None
    _check_trees(r, impossible.space)


def test_cancelled_before_start(impossible, planner_id):
    token = CancelToken()
    token.cancel()
    r, elapsed = _solve_impossible(impossible, planner_id, Budget(time_limit=5.0, cancel=token))
    assert r.status is Status.CANCELLED
    assert r.iterations == 0
    assert elapsed < 0.5


def test_budget_covers_post_processing(nontrivial_case, planner_id):
    """A check budget that planning exactly uses up leaves the raw path, verified, as the answer."""
    case = nontrivial_case
    full = ps.run(case, planner_id, seed=2)
    assert full.solved
    plan_checks = full.stage_counts["plan"].state_checks
    assert len(full.paths["raw"]) > 2
    r = ps.run(case, planner_id, seed=2, budget=Budget(time_limit=30.0, max_checks=plan_checks))
    assert r.status is Status.SOLVED, r.message
    assert np.array_equal(r.paths["raw"], full.paths["raw"])
    assert "shortened" not in r.paths and "smoothed" not in r.paths
    assert np.array_equal(r.path, full.paths["raw"]) and r.verified
    assert "budget" in r.message


# --------------------------------------------------------------------------- failure results
def test_failed_result_raises_for_status(impossible):
    r, _ = _solve_impossible(impossible, "rrt-connect", Budget(time_limit=None, max_iterations=5))
    from manip_planner import PlanningFailedError

    with pytest.raises(PlanningFailedError, match="iteration_limit"):
        r.raise_for_status()
    summary = r.summary()
    json.dumps(summary)  # JSON-ready even for a failure
    assert summary["status"] == "iteration_limit" and summary["path"] is None


def test_solved_summary_is_json_ready(case):
    r = ps.run(case, "apf-rrt-connect", seed=1)
    assert r.raise_for_status() is r
    doc = json.loads(json.dumps(r.summary()))
    assert doc["status"] == "solved"
    assert np.array_equal(np.array(doc["path"]), r.path)
    assert doc["lengths"]["final"] == pytest.approx(r.length)


# --------------------------------------------------------------------------- arm regressions
#: Queries on MBM box problem 1 (random valid endpoints, found by a search with the independent check)
#: whose verified path penetrated an obstacle by 0.1-0.2 mm between the verification's samples.
ARM_HARD_QUERIES = [
    ("rrt-connect", 616,
     [-2.393218382385763, -0.7285416225936583, 0.958601884797813, -2.511809780670353, -0.5888538576363143,
      3.693839902495062, 0.5872011154167796],
     [-2.2835634073603757, -1.6091147191890873, -0.8824166834097507, -0.2343798400344843, 2.659366206545529,
      0.8476090556218533, -0.05534284686803437]),
    ("rrt-connect", 207,
     [-0.3926664821181385, -0.41475293048348694, 2.2113917039000808, -1.5704782205234653, -1.3027037552601546,
      3.743607215797352, -0.5608663196968959],
     [-1.6574614123629636, 1.1736164648681955, -0.46909692406404835, -1.434238758827934, -1.9749972286069206,
      1.380313757856789, 0.607659644732256]),
]


@pytest.mark.parametrize("pid,seed,start,goal", ARM_HARD_QUERIES, ids=["box1-seed616", "box1-seed207"])
def test_arm_verified_paths_pass_the_finer_check(pid, seed, start, goal):
    case = get_case("arm/box-1")  # skips while the arm world is missing
    check = ps.ArmIndependentCheck(case.space)
    assert check.state_ok(start) and check.state_ok(goal)
    r = solve(case.space, start, goal, ps.planner(pid), seed=seed, budget=ps.SOLVE_BUDGET)
    assert r.status is Status.SOLVED and r.verified
    for name, path in list(r.paths.items()) + [("final", r.path)]:
        bad = check.first_bad_segment(path)
        assert bad is None, f"{name} path: segment {bad} penetrates an obstacle between verification samples"


def test_as_written_attraction_and_straight_connect_plan_valid_paths(maze):
    """The study's literal attraction C (target - q) and straight CONNECT steps are planner options that solve."""
    from manip_planner.planners import APFSteering, Attraction, RRTConnect, StraightSteering

    for planner in (RRTConnect(APFSteering(attraction=Attraction.AS_WRITTEN)),
                    RRTConnect(APFSteering(), connect_steering=StraightSteering())):
        r = solve(maze, (2, 2), (48, 24), planner, seed=3)
        assert r.solved and ps.maze_first_bad_segment(maze, r.path) is None


def test_as_written_attraction_grows_with_the_distance(maze):
    """C (target - q): with no repulsion, the step points straight at the target whatever its distance,
    while the force itself scales with the distance (it is not normalised before K's term is added)."""
    from manip_planner.planners import APFSteering, Attraction
    from manip_planner.spaces.base import APFParams

    steer = APFSteering(params=APFParams(1.0, 0.0, 1.0), attraction=Attraction.AS_WRITTEN)
    q = np.array([25.0, 28.0])
    for target in (np.array([27.0, 28.0]), np.array([45.0, 28.0])):
        new = steer.steer(maze, q, target, target, 1.0)
        np.testing.assert_allclose(new - q, [1.0, 0.0], atol=1e-12)
    near = APFParams(1.0, 1.0, 50.0)
    steer_k = APFSteering(params=near, attraction=Attraction.AS_WRITTEN)
    rep = maze.repulsion(q, 50.0)
    assert np.linalg.norm(rep) > 0
    d_near = steer_k.steer(maze, q, q + np.array([2.0, 0.0]), q, 1.0) - q
    d_far = steer_k.steer(maze, q, q + np.array([40.0, 0.0]), q, 1.0) - q
    # the repulsion's unit push weighs less against the larger attraction of the far target
    assert abs(d_far[1]) < abs(d_near[1])
