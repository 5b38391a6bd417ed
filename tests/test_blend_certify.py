"""The executed trajectory is proven to keep the padding: blends proven by reaches, straight parts by the
certified validator, departures at their own floor - checked against coal's exact distances."""

from __future__ import annotations

import numpy as np
import pytest
from arm_support import MBM
from padding_support import CoalDistance

from manip_planner import Budget, plan
from manip_planner.bench.problems import problem_seed, select_problems
from manip_planner.collision.certify import PROVEN
from manip_planner.execution.blend_certify import certify_blend, certify_path, cone_profile
from manip_planner.execution.trajectory import TimeParameterization, clean_path
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import load_mbm_problem
from manip_planner.spaces.arm import ArmSpace

PANDA = load_robot("panda")
#: coal and MuJoCo compute distances of the same convex shapes; they agree to well under this (m)
ORACLE_TOL = 2e-6


def _on_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1) < 1e-9


#: Dev problems planned for the oracle test: cage#8's goal lies within the padding (a departure).
ORACLE_PROBLEMS = ("mbm/bookshelf_small/1", "mbm/box/1", "mbm/table_under_pick/7", "mbm/cage/8")
#: Their planning budget, in RRT iterations rather than seconds, so that a loaded machine cannot decide the
#: outcome (with their seeds they solve in 13, 11, 19 and 25,597 iterations; cage#8 takes 3.4 s idle, and
#: timed out at a 10 s limit beside two CPU-bound processes and a second test worker).
ORACLE_ITERATIONS = 50_000


@pytest.fixture(scope="module")
def planned():
    """:data:`ORACLE_PROBLEMS`, planned and timed by plan() with its defaults but an iteration budget (cage#8 is
    here for its departure, not for its planning time)."""
    out = []
    for prob in select_problems("mbm", "dev"):
        if prob.name not in ORACLE_PROBLEMS:
            continue
        space = prob.world()
        res = plan(space.robot, space.scene, np.array(prob.start), np.array(prob.goal), seed=problem_seed(prob, 0),
                   budget=Budget(time_limit=None, max_iterations=ORACLE_ITERATIONS), space=space, playback=None)
        assert res.result.solved, (prob.name, res.message)
        out.append((prob, space, res))
    return out


def test_the_executed_trajectory_keeps_the_padding_by_coal_at_1khz(planned):
    """At every 1 kHz sample the executed trajectory is at least the padding from every obstacle by coal, except
    on a departure's own straight part, where it keeps the departure's floor; the certificate's bound is true."""
    assert len(planned) == len(ORACLE_PROBLEMS)
    departures = 0
    for prob, space, res in planned:
        assert res.trajectory_status.value == "solved" and res.trajectory_valid is True, (prob.name, res.message)
        traj = res.trajectory
        assert traj.corners_blended >= 0.8 * traj.corners, (prob.name, traj.summary())
        oracle = CoalDistance(PANDA, space.scene)
        pos = traj.sample(1000.0).positions
        dist = np.array([oracle.distance(q) for q in pos])
        pts = clean_path(res.path)
        floor = np.full(len(pos), space.padding)
        start_floor, goal_floor = res.certificate.floors
        if start_floor is not None:
            floor[_on_segment(pos, pts[0], pts[1])] = start_floor
            departures += 1
        if goal_floor is not None:
            last = _on_segment(pos, pts[-2], pts[-1])
            floor[last] = np.minimum(floor[last], goal_floor)
            departures += 1
        assert np.all(dist >= floor - ORACLE_TOL), (prob.name, float(np.min(dist - floor)))
        assert dist.min() >= res.certificate.clearance_bound - ORACLE_TOL, prob.name
    assert departures == 1  # cage#8's goal: the departure floor was exercised


def test_a_blend_through_an_obstacle_is_refused():
    """A corner whose blend's midpoint is a state in collision (coal): the blend is not proven, and the
    certificate gives that corner a shorter blend (or none)."""
    prob = load_mbm_problem(MBM / "table_pick.json", 2)
    space = ArmSpace(PANDA, prob.scene)
    oracle = CoalDistance(PANDA, prob.scene)
    rng = np.random.default_rng(0)
    s, g = np.array(prob.start), np.array(prob.goal)
    refused = 0
    for _ in range(2000):
        x = np.clip(s + rng.random() * (g - s) + rng.normal(0, 0.35, 7), PANDA.lower, PANDA.upper)
        if oracle.distance(x) > -1e-3:
            continue
        d = rng.normal(size=7)
        d /= np.linalg.norm(d)
        c = x - 0.05 * d
        if not space.is_valid(c):
            continue
        e = rng.normal(size=7)
        e -= (e @ d) * d
        e /= np.linalg.norm(e)
        theta = np.radians(45.0)
        u_in, u_out = np.cos(theta) * e - np.sin(theta) * d, np.cos(theta) * e + np.sin(theta) * d
        length = 2 * 0.05 / np.sin(theta)  # the blend's midpoint c + l sin(theta) / 2 d is x
        mid = c - length * u_in + 2 * length * u_in * 0.5 + length * (u_out - u_in) * 0.25
        assert np.allclose(mid, x)
        status, states = certify_blend(space.checker, c, u_in, u_out, length)
        assert status != PROVEN and states >= 1
        path = np.stack([c - 2 * length * u_in, c, c + 2 * length * u_out])
        if np.all(path >= PANDA.lower) and np.all(path <= PANDA.upper):
            cert = certify_path(space, path, TimeParameterization(max_blend=length))
            assert cert.blends[1] < length
        refused += 1
        if refused == 5:
            break
    assert refused == 5


def _blend(length, u_in, u_out, t):
    return 2 * length * u_in * t + length * (u_out - u_in) * t * t


def test_the_cone_profile_bounds_every_chord_of_a_blend():
    """The chord from q(t) to q(t') of a blend is 2 l (t' - t) w with |w| <= the cone profile's bound."""
    rng = np.random.default_rng(3)
    space = ArmSpace(PANDA, load_mbm_problem(MBM / "box.json", 1).scene)
    for _ in range(200):
        u_in, u_out = rng.normal(size=7), rng.normal(size=7)
        u_in /= np.linalg.norm(u_in)
        u_out /= np.linalg.norm(u_out)
        bound = cone_profile(space.checker, u_in, u_out)[-7:]
        length = rng.uniform(0.01, 0.3)
        t0, t1 = np.sort(rng.random(2))
        w = (_blend(length, u_in, u_out, t1) - _blend(length, u_in, u_out, t0)) / (2 * length * (t1 - t0))
        assert np.all(np.abs(w) <= bound + 1e-12)


def test_a_space_without_the_certified_validator_gets_no_blends_and_says_so():
    prob = load_mbm_problem(MBM / "box.json", 1)
    space = ArmSpace(PANDA, prob.scene, certified=False)
    path = np.stack([np.array(prob.start), 0.5 * (np.array(prob.start) + np.array(prob.goal)) + 0.05,
                     np.array(prob.goal)])
    cert = certify_path(space, path)
    assert np.all(cert.blends == 0.0) and "no blends" in cert.message


class _OnlyWholeSegments:
    """A space whose motion proofs give up on everything but the given whole segments (as a bisection can
    give up on a part of a segment near a tangent state while the whole segment is proven)."""

    def __init__(self, space, segments: list[tuple[np.ndarray, np.ndarray]]) -> None:
        self._space, self._segments = space, segments

    def __getattr__(self, name):
        return getattr(self._space, name)

    def is_motion_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        whole = any(np.array_equal(a, p) and np.array_equal(b, q) for p, q in self._segments)
        return whole and self._space.is_motion_valid(a, b)

    def with_padding(self, padding: float):
        return _OnlyWholeSegments(self._space.with_padding(padding), self._segments)


def test_a_straight_part_is_proven_by_its_whole_segment_when_its_own_proof_gives_up(planned):
    """Each straight part lies on a segment of the path: a segment proven free proves its parts, so a part
    whose own proof gives up does not fail the executed path (mbm/bookshelf_tall/96 of the eval split was
    such a case); when the segment is not proven either, the part fails and is named."""
    prob, space, res = planned[0]
    pts = clean_path(res.path)
    segments = [(pts[k], pts[k + 1]) for k in range(len(pts) - 1)]
    cert = certify_path(_OnlyWholeSegments(space, segments), res.path)
    assert np.count_nonzero(cert.blends) >= 1, prob.name  # some straight parts are strict parts of a segment
    assert cert.proven is True and cert.failed_parts == (), (prob.name, cert.message)
    refused = certify_path(_OnlyWholeSegments(space, segments[1:]), res.path)  # the first segment unprovable
    assert refused.proven is False and refused.failed_parts[:1] == (0,), refused.message
