"""Clearance padding: what it changes (against coal's exact distances), departures, bad input, and the
MBM dev split's playback at the default padding."""

from __future__ import annotations

import numpy as np
import pytest
from arm_support import MBM
from padding_support import CoalDistance

from manip_planner import Budget, plan, solve
from manip_planner.bench.problems import problem_seed, select_problems
from manip_planner.cli import main as _main  # the command line as users run it
from manip_planner.collision.arm_checker import COLLIDES, PROVEN, UNPROVEN, ArmValidityChecker
from manip_planner.errors import InvalidParameterError, InvalidStateError, SceneFileError
from manip_planner.query.departure import DEPARTURE_SLACK, MAX_DEPARTURE
from manip_planner.query.result import Status
from manip_planner.query.solve import VERIFY_RESOLUTION_FACTOR
from manip_planner.robot.loader import load_description, load_robot
from manip_planner.scene.scene import load_mbm_problem
from manip_planner.spaces.arm import ArmSpace

PANDA = load_robot("panda")
DEFAULT_PADDING = load_description("panda").padding
#: coal and MuJoCo compute distances of the same convex shapes; they agree to well under this (m)
ORACLE_TOL = 2e-6


@pytest.fixture(scope="module")
def table():
    prob = load_mbm_problem(MBM / "table_pick.json", 2)
    return prob, CoalDistance(PANDA, prob.scene)


def _bisect(oracle: CoalDistance, q_free, q_bad, target: float, tol: float = 2e-6):
    """A state on ``q_free -> q_bad`` whose coal distance is within ``tol`` of ``target`` (m)."""
    lo, hi = 0.0, 1.0  # d(lo) > target >= d(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        q = q_free + mid * (q_bad - q_free)
        d = oracle.distance(q)
        if abs(d - target) < tol:
            return q, d
        lo, hi = (mid, hi) if d > target else (lo, mid)
    raise AssertionError("bisection did not converge")  # pragma: no cover


def _segments(prob, oracle: CoalDistance, n: int, rng, far: float = 0.02):
    """``n`` pairs (state at least ``far`` m from every obstacle, state in collision with one)."""
    s, g = np.array(prob.start), np.array(prob.goal)
    free, bad = [], []
    while len(free) < n or len(bad) < n:
        q = np.clip(s + rng.random() * (g - s) + rng.normal(0, 0.35, 7), PANDA.lower, PANDA.upper)
        d = oracle.distance(q)
        (free if d > far else bad if d < -1e-3 else []).append(q)
    return list(zip(free[:n], bad[:n], strict=True))


@pytest.mark.parametrize("padding", [0.002, 0.005, 0.01])
def test_a_state_is_valid_iff_its_exact_distance_is_at_least_the_padding(table, padding):
    prob, oracle = table
    zero = ArmValidityChecker(PANDA, prob.scene)
    checker = zero.with_padding(padding)
    rng = np.random.default_rng(7)
    delta = 5e-5  # 50 um either side of the padding
    seen = 0
    for q_free, q_bad in _segments(prob, oracle, 12, rng):
        if oracle.distance(q_bad) > -1e-3:
            continue
        q_out, d_out = _bisect(oracle, q_free, q_bad, padding + delta)
        q_in, d_in = _bisect(oracle, q_free, q_bad, padding - delta)
        if not zero.is_valid(q_in):  # a self pair collides here: not this test's concern
            continue
        seen += 1
        assert checker.is_valid(q_out), d_out
        assert not checker.is_valid(q_in), d_in
        assert list(checker.are_valid(np.array([q_out, q_in]))) == [True, False]
        assert checker.clearance_pair(q_in) == (-1.0, -1.0)
        a, _ = checker.clearance_pair(q_out)
        assert 0.0 <= a <= d_out - padding + ORACLE_TOL  # obstacle clearance is distance less padding, a lower bound
        # certification sees the padding too: a motion ending inside it is never proven
        assert checker.certify(q_free, q_in, checker.speed_profile(q_in - q_free), 1e-7, 4096) in (COLLIDES, UNPROVEN)
        assert "within the padding" in checker.explain(q_in)
    assert seen >= 6
    # random states near the obstacles: the verdict is exactly (free at zero padding and distance >= padding)
    s, g = np.array(prob.start), np.array(prob.goal)
    checked = 0
    for _ in range(600):
        q = np.clip(s + rng.random() * (g - s) + rng.normal(0, 0.3, 7), PANDA.lower, PANDA.upper)
        d = oracle.distance(q)
        if abs(d - padding) < 1e-5 or d > padding + 0.02:
            continue
        checked += 1
        assert checker.is_valid(q) == (zero.is_valid(q) and d >= padding), (d, padding)
    assert checked > 100


def test_padding_zero_is_the_unpadded_checker(table):
    prob, _ = table
    space = ArmSpace(PANDA, prob.scene, padding=0.0)
    assert space.padding == 0.0 and space.with_padding(0.0) is space
    padded = space.with_padding(0.005)
    assert padded.padding == 0.005 and padded.with_padding(0.005) is padded
    assert space.with_padding(0.005) is padded  # built once per padding
    assert padded.robot is space.robot and padded.field is space.field


def test_certified_motions_keep_the_padding_by_the_oracle(table):
    prob, oracle = table
    p = 0.005
    checker = ArmValidityChecker(PANDA, prob.scene, padding=p)
    rng = np.random.default_rng(3)
    s, g = np.array(prob.start), np.array(prob.goal)
    states = []
    while len(states) < 60:
        q = np.clip(s + rng.random() * (g - s) + rng.normal(0, 0.3, 7), PANDA.lower, PANDA.upper)
        d = oracle.distance(q)
        if p < d < p + 0.015 and checker.is_valid(q):
            states.append(q)
    proven = 0
    for i in range(len(states) - 1):
        a, b = states[i], states[i] + 0.15 * (states[i + 1] - states[i])
        if checker.certify(a, b, checker.speed_profile(b - a), 1e-7, 4096) == PROVEN:
            proven += 1
            assert oracle.path_distance(np.array([a, b]), 0.002) >= p - ORACLE_TOL
    assert proven >= 15


def _start_inside_padding(prob, oracle: CoalDistance, target: float):
    """A collision-free state at coal distance ``target`` (m), between a free state and one in collision."""
    zero = ArmValidityChecker(PANDA, prob.scene)
    for q_free, q_bad in _segments(prob, oracle, 20, np.random.default_rng(11)):
        q, d = _bisect(oracle, q_free, q_bad, target)
        if zero.is_valid(q):
            return q, d
    raise AssertionError("no start inside the padding found")  # pragma: no cover


@pytest.mark.parametrize("end", ["start", "goal"])
def test_a_start_or_goal_inside_the_padding_leaves_it_along_a_certified_departure(table, end):
    prob, oracle = table
    p = 0.005
    q_in, d0 = _start_inside_padding(prob, oracle, 0.002)
    space = ArmSpace(PANDA, prob.scene, padding=p)
    assert not space.is_valid(q_in) and space.with_padding(0.0).is_valid(q_in)
    other = np.array(prob.goal if end == "start" else prob.start)
    start, goal = (q_in, other) if end == "start" else (other, q_in)
    r = solve(space, start, goal, "apf-rrt-connect", seed=0)
    assert r.status is Status.SOLVED and r.verified, r.message
    path = r.path if end == "start" else r.path[::-1]  # departure first
    assert np.array_equal(path[0], q_in) and np.array_equal(r.start, start) and np.array_equal(r.goal, goal)
    exit_ = path[1]
    assert np.linalg.norm(exit_ - q_in) <= MAX_DEPARTURE + 1e-12
    assert oracle.distance(exit_) >= p - ORACLE_TOL
    # along the departure the robot comes at most DEPARTURE_SLACK nearer than it started, and never touches
    dep = oracle.path_distance(path[:2], 0.0005)
    assert dep >= d0 - DEPARTURE_SLACK - ORACLE_TOL and dep > 0
    # the rest keeps the padding
    assert oracle.path_distance(path[1:], 0.005) >= p - ORACLE_TOL
    # shortening and smoothing kept the departure: every stage's path has it
    for stage, stage_path in r.paths.items():
        sp = stage_path if end == "start" else stage_path[::-1]
        assert np.array_equal(sp[0], q_in) and np.array_equal(sp[1], exit_), stage
    assert f"{end} " in r.message and "leaves the padding" in r.message and "depart" in r.stage_times


def test_a_start_in_collision_is_still_refused_with_the_contacts_named(table):
    prob, oracle = table
    rng = np.random.default_rng(5)
    while True:
        q = np.clip(np.array(prob.start) + rng.normal(0, 0.4, 7), PANDA.lower, PANDA.upper)
        if oracle.distance(q) < -2e-3:
            break
    space = ArmSpace(PANDA, prob.scene, padding=0.005)
    out = plan(PANDA, prob.scene, q, np.array(prob.goal), space=space, playback=None, time_parameterization=None)
    assert out.result.status is Status.INVALID_START
    assert "start is in collision" in out.message and "obstacle" in out.message and "mm deep" in out.message




@pytest.mark.parametrize("bad", [-0.001, -1e-12, float("nan"), float("inf"), 0.5, "5 mm"])
def test_a_bad_padding_is_a_typed_error_before_any_work(table, bad):
    prob, _ = table
    with pytest.raises(InvalidParameterError, match="padding"):
        ArmSpace(PANDA, prob.scene, padding=bad)
    space = ArmSpace(PANDA, prob.scene)
    with pytest.raises(InvalidParameterError, match="padding"):
        space.with_padding(bad)
    with pytest.raises(InvalidParameterError, match="padding"):
        solve(space, np.array(prob.start), np.array(prob.goal), padding=bad)
    with pytest.raises(InvalidParameterError, match="padding"):
        plan(PANDA, prob.scene, np.array(prob.start), np.array(prob.goal), space=space, padding=bad)


def test_a_negative_padding_on_the_command_line_exits_2(capsys):
    assert _main(["plan", "--mbm", str(MBM / "box.json"), "--problem", "3", "--padding", "-0.001"]) == 2


def test_a_negative_padding_in_a_robot_file_names_the_field(tmp_path):
    lines = open(load_description("panda").source).read().splitlines()
    lines = [line for line in lines if not line.startswith("padding")]  # the file's own value
    text = "\n".join(lines).replace("[planning]\n", "[planning]\npadding = -0.002\n", 1)
    path = tmp_path / "panda.toml"
    path.write_text(text)
    with pytest.raises(SceneFileError, match="padding"):
        load_description(path)


def test_the_command_line_padding_reaches_the_plan(capsys, tmp_path):
    import json

    out = tmp_path / "plan.json"
    assert _main(["plan", "--mbm", str(MBM / "table_pick.json"), "--problem", "2", "--padding", "0.01",
                  "--playback", "none", "--json", str(out)]) == 0
    assert "padding 10 mm" in capsys.readouterr().out
    assert json.loads(out.read_text())["padding_m"] == 0.01


# ------------------------------------------------------------------ the MBM dev split at the default padding
#: The planner's iteration cap on the dev split (in place of a wall-clock budget).
DEV_ITERATIONS = 30_000


@pytest.fixture(scope="module")
def dev_runs():
    """Every MBM dev problem (7 scenes x ids 1-10), planned with the robot's default padding, time-parameterised
    and played back with PD control. The planner gets an iteration cap instead of its normal 1 s budget, so that
    a loaded machine cannot decide which problems are solved (cage#8, whose goal needs a departure, takes about
    26,000 iterations)."""
    runs = []
    for prob in select_problems("mbm", "dev"):
        space = prob.world()
        try:
            out = plan(space.robot, space.scene, np.array(prob.start), np.array(prob.goal),
                       seed=problem_seed(prob, 0), budget=Budget(time_limit=None, max_iterations=DEV_ITERATIONS),
                       space=space)
        except InvalidStateError:  # an endpoint outside the joint limits: refused before any work
            out = None
        runs.append((prob, space, out))
    return runs


def test_the_default_padding_is_the_robots_and_is_positive(dev_runs):
    assert DEFAULT_PADDING > 0
    assert all(space.padding == DEFAULT_PADDING for _, space, _ in dev_runs)


def test_playback_of_the_mbm_dev_split_touches_nothing(dev_runs):
    """All 70 dev problems, none left out: every solved one's PD playback has no obstacle contact."""
    assert len(dev_runs) == 70
    solved = [(p, s, o) for p, s, o in dev_runs if o is not None and o.result.solved]
    # the dev problems whose start and goal are in bounds and collision-free (the others are refused, as they must be)
    free = [(p, s, o) for p, s, o in dev_runs if o is not None
            and s.with_padding(0.0).is_valid(np.array(p.start)) and s.with_padding(0.0).is_valid(np.array(p.goal))]
    assert len(solved) >= len(free) - 2, [(p.name, o.result.status, o.result.message) for p, s, o in free
                                           if not o.result.solved]
    for prob, _, out in solved:
        assert out.playback is not None and not out.playback.cancelled, prob.name
        assert out.playback.obstacle_contacts == 0, (prob.name, out.playback.contacts)


def test_no_dev_path_falls_back_from_a_failed_verification(dev_runs):
    """Every path is certified, so a stage whose path fails the fine re-check is a soundness failure of the
    certifier: on the dev split it must never happen (the result's field, not only its message)."""
    fallbacks = [(p.name, o.result.verification_fallbacks) for p, _, o in dev_runs
                 if o is not None and o.result.verification_fallbacks]
    assert fallbacks == []


def test_dev_paths_keep_the_padding_by_the_oracle(dev_runs):
    """Every solved dev path keeps the default padding at every state, by the dense oracle (coal's distances and a
    Lipschitz bound between samples), and its departures keep theirs (``max(0, d - 1 mm)``, ``d`` coal's distance
    at the start or goal they leave); not just at states 0.02 rad apart."""
    from manip_planner.testing.dense import DenseOracle, departure_paddings

    checked = departures = 0
    for prob, space, out in dev_runs:
        if out is None or not out.result.solved:
            continue
        r = out.result
        oracle = DenseOracle(space)
        floors = departure_paddings(space, oracle, r.path, DEPARTURE_SLACK)
        rep = oracle.check(r.path, segment_padding=floors)
        assert rep.ok, (prob.name, rep.violation)
        checked += 1
        departures += len(floors)
    assert checked >= 60 and departures > 0, (checked, departures)


# ------------------------------------------------------------------ batch queries
def test_a_batch_query_takes_a_padding_and_refuses_a_negative_one(tmp_path):
    import json

    from manip_planner.batch import QueryFileError, plan_many, read_queries
    from manip_planner.batch.store import load_results

    good = {
        "id": "a",
        "robot": "panda",
        "scene": "shelf",
        "start": "home",
        "goal": [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8],
    }
    path = tmp_path / "q.jsonl"
    path.write_text(json.dumps({**good, "padding": -0.001}) + "\n")
    with pytest.raises(QueryFileError, match="padding"):
        read_queries(path)
    path.write_text(json.dumps({**good, "padding": True}) + "\n")
    with pytest.raises(QueryFileError, match="padding"):
        read_queries(path)
    path.write_text(json.dumps({**good, "padding": 0.01}) + "\n" + json.dumps({**good, "id": "b"}) + "\n")
    qa, qb = read_queries(path)
    assert qa.padding == 0.01 and qb.padding is None and "padding" not in qb.to_dict()
    plan_many(path, out=tmp_path / "out", engine="local", workers=1, seed=0)
    rows = {r["id"]: r for r in load_results(tmp_path / "out").to_pylist()}
    assert rows["a"]["solved"] and rows["a"]["padding_m"] == 0.01
    assert rows["b"]["solved"] and rows["b"]["padding_m"] == DEFAULT_PADDING


# ------------------------------------------------------------------ benchmark columns
def test_the_benchmark_measures_exact_and_playback_clearance(table):
    from manip_planner.bench.markdown import table_header
    from manip_planner.bench.metrics import path_and_playback_clearance

    prob, oracle = table
    space = ArmSpace(PANDA, prob.scene)
    r = solve(space, np.array(prob.start), np.array(prob.goal), seed=0)
    m = path_and_playback_clearance(space, r.path)
    # the same grid (waypoints and states space.resolution / 4 apart, the verification grid) by coal: the same
    # distance (this test compared it with coal on a 4x coarser grid, and read 4.43 mm against 5.15 mm)
    grid = space.resolution * VERIFY_RESOLUTION_FACTOR
    assert abs(m["clearance_exact_final"] - oracle.path_distance(r.path, grid)) < ORACLE_TOL
    assert m["clearance_exact_final"] >= space.padding - ORACLE_TOL
    # the sampled figure is an upper bound of the path's minimum; the dense oracle's is a proven lower one, close
    fine = oracle.path_distance(r.path, 0.001)  # the two grids are not nested: either may find the nearer state
    assert space.padding - ORACLE_TOL <= m["clearance_lower_bound_final"] <= min(fine, m["clearance_exact_final"])
    assert fine - m["clearance_lower_bound_final"] < 6e-4
    assert m["playback_contact_steps"] == 0 and 0 < m["playback_clearance"] < 0.3
    assert m["trajectory_clearance_1khz"] >= space.padding - ORACLE_TOL  # the executed trajectory, at 1 kHz
    assert "median sampled clearance (mm, upper bound)" in table_header() and "playbacks touching" in table_header()
    assert "median clearance lower bound (mm)" in table_header()
    assert "median s/rad" in table_header() and "trajectory clearance bound (mm)" in table_header()


def test_self_pairs_keep_zero_padding():
    """Without obstacles a padding changes nothing, also where two of the arm's links are nearer than it."""
    from manip_planner.scene.scene import Scene

    zero = ArmValidityChecker(PANDA, Scene("empty"))
    padded = zero.with_padding(0.01)
    rng = np.random.default_rng(2)
    qs = rng.uniform(PANDA.lower, PANDA.upper, size=(3000, PANDA.dof))
    assert np.array_equal(padded.are_valid(qs), zero.are_valid(qs))
    _, self_clearance = zero.clearances(qs)
    near = int(np.sum((self_clearance >= 0) & (self_clearance < 0.01)))
    assert near > 20  # valid states whose self clearance bound is inside the padding were compared
