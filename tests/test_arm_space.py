"""ArmSpace: bounds and names, discrete and certified motion checks (resolution, bisection order, counts,
refinement near obstacles), no hidden state, and agreement of planned motions with the finer independent checks."""

from __future__ import annotations

import numpy as np
import pytest

from arm_support import MBM, CoalCheck
from manip_planner.errors import OutOfBoundsError, StateDimensionError, UnknownNameError
from manip_planner.query.solve import VERIFY_RESOLUTION_FACTOR
from manip_planner.scene.scene import Obstacle, Scene, load_mbm_problem, load_scene
from manip_planner.spaces.base import PlanningSpace
from manip_planner.spaces.arm import ArmSpace


@pytest.fixture(scope="module")
def shelf():
    return ArmSpace("panda", load_scene("shelf"))


@pytest.fixture(scope="module")
def bookshelf():
    return ArmSpace("panda", load_mbm_problem(MBM / "bookshelf_small.json", 2).scene)


def test_space_interface_and_names(shelf):
    assert isinstance(shelf, PlanningSpace)
    assert shelf.dof == 7 and shelf.name == "panda/shelf"
    np.testing.assert_allclose(shelf.lower, shelf.robot.lower)
    q = shelf.configuration("home")
    q[3] = 0.5
    with pytest.raises(OutOfBoundsError, match="panda_joint4"):
        shelf.validate_state(q, "goal")
    with pytest.raises(StateDimensionError):
        shelf.configuration([0.0] * 6)
    with pytest.raises(UnknownNameError) as info:
        shelf.configuration("nowhere")
    assert "home" in str(info.value) and "low_left" in str(info.value)
    np.testing.assert_allclose(shelf.configuration("low_left"), shelf.scene.configurations["panda"]["low_left"])


def _recording(checker, monkeypatch, name):
    calls = []
    original = getattr(checker, name)

    def spy(qs):
        calls.append(np.array(qs, copy=True))
        return original(qs)

    monkeypatch.setattr(checker, name, spy)
    return calls


def test_discrete_motion_checks_every_resolution_step_in_bisection_order(monkeypatch):
    space = ArmSpace("panda", Scene("empty"), certified=False)
    q0 = space.configuration("home")
    q1 = q0 + np.array([0.4, 0, 0, 0, 0, 0, 0])
    ends = _recording(space.checker, monkeypatch, "is_valid")
    interior = _recording(space.checker, monkeypatch, "all_valid")
    c0 = space.counts().state_checks
    assert space.is_motion_valid(q0, q1)
    n = int(np.ceil(0.4 / space.resolution))
    assert space.counts().state_checks - c0 == n  # the end state and n - 1 interior states
    np.testing.assert_allclose(ends[0], q1)  # end state first
    np.testing.assert_allclose(interior[0][0], 0.5 * (q0 + q1))  # then the midpoint
    assert sum(len(c) for c in interior) == n - 1


def test_a_colliding_motion_stops_early(shelf):
    q0 = shelf.configuration("home")
    q1 = shelf.configuration("mid_left")
    n = int(np.ceil(np.linalg.norm(q1 - q0) / shelf.resolution))
    discrete = ArmSpace("panda", shelf.scene, certified=False)
    c0 = discrete.counts().state_checks
    assert not discrete.is_motion_valid(q0, q1)
    assert discrete.counts().state_checks - c0 < n
    # the certified check bounds the whole grid at once, but sends few states to MuJoCo
    n0 = shelf.checker.narrow_checks
    assert not shelf.is_motion_valid(q0, q1)
    assert shelf.checker.narrow_checks - n0 < n


def _clearance_along(robot, scene, q0, q1, n=60):
    from manip_planner.collision.mujoco import ProximityModel

    pm = ProximityModel(robot, scene, radius=1.0)
    return min(float(pm.query(q0 + t * (q1 - q0)).dist.min()) for t in np.linspace(0, 1, n))


def test_motions_near_obstacles_are_refined():
    empty = ArmSpace("panda", Scene("empty"))
    robot = empty.robot
    q0 = empty.configuration("home")
    q1 = q0 + np.array([0.3, 0, 0, 0, 0, 0, 0])
    p = robot.ee_pose(0.5 * (q0 + q1))[0]

    def scene(offset):
        return Scene.from_primitives([Obstacle.sphere(tuple(p + [0, 0, -offset]), 0.05)])

    lo, hi = 0.0, 0.5  # the sphere below the hand, 3 mm from the swept robot at its closest
    for _ in range(25):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _clearance_along(robot, scene(mid), q0, q1) < 0.003 else (lo, mid)
    far = ArmSpace(robot, scene(0.6), padding=0.0)  # the refinement at zero padding; 3 mm is inside the default
    near = ArmSpace(robot, scene(hi), padding=0.0)
    checks = {}
    for key, space in (("empty", empty), ("far", far), ("near", near)):
        assert space.is_valid(q0) and space.is_valid(q1)
        c0 = space.counts().state_checks
        assert space.is_motion_valid(q0, q1)
        checks[key] = space.counts().state_checks - c0
    assert checks["far"] == checks["empty"] >= 2, checks  # both ends at least; free space needs few more
    assert checks["near"] > checks["far"], checks
    # an explicit fine resolution checks exactly that grid
    c0 = near.counts().state_checks
    fine = near.resolution * VERIFY_RESOLUTION_FACTOR
    assert near.is_motion_valid(q0, q1, fine)
    assert near.counts().state_checks - c0 == int(np.ceil(0.3 / fine))


def _random_motions(space, rng, count, step):
    out = []
    while len(out) < count:
        q0 = space.sample(rng)
        if not space.is_valid(q0):
            continue
        d = rng.normal(size=space.dof)
        q1 = space.clip(q0 + step * d / np.linalg.norm(d))
        out.append((q0, q1))
    return out


def test_planned_motions_pass_the_finer_checks(bookshelf):
    """Motions the planning check accepts also pass the 4x finer check and an exact-mesh (coal) check at 10x."""
    rng = np.random.default_rng(11)
    motions = _random_motions(bookshelf, rng, 1500, bookshelf.default_step_size)
    accepted = [(a, b) for a, b in motions if bookshelf.is_motion_valid(a, b)]
    assert len(accepted) > 300
    fine = bookshelf.resolution * VERIFY_RESOLUTION_FACTOR
    failures = sum(not bookshelf.is_path_valid(np.stack([a, b]), fine) for a, b in accepted)
    assert failures == 0
    coal = CoalCheck(bookshelf.robot, bookshelf.scene)
    near = [(a, b) for a, b in accepted if bookshelf.clearance_pairs(a, 0.05) or bookshelf.clearance_pairs(b, 0.05)]
    for a, b in near[:40]:
        assert coal.first_bad_state(np.stack([a, b]), bookshelf.resolution / 10) is None


def test_verdicts_do_not_depend_on_what_was_checked_before(bookshelf):
    """No state passes between calls: a fresh space gives the same verdicts, in any order."""
    rng = np.random.default_rng(5)
    motions = _random_motions(bookshelf, rng, 150, 0.4)
    first = [bookshelf.is_motion_valid(a, b) for a, b in motions]
    fresh = ArmSpace(bookshelf.robot, bookshelf.scene)
    backwards = [fresh.is_motion_valid(a, b) for a, b in reversed(motions)][::-1]
    assert first == backwards
    assert 10 < sum(first) < len(first)


def test_states_outside_the_joint_limits_are_invalid():
    space = ArmSpace("panda", Scene("empty"))
    q = space.configuration("home")
    assert space.is_valid(q)
    q[3] = 0.3  # above panda_joint4's upper limit (-0.0698)
    assert not space.is_valid(q)
    assert not space.is_motion_valid(space.configuration("home"), q)
    assert not space.states_valid(np.stack([space.configuration("home"), q]))


def test_a_custom_checker_is_honoured():
    base = ArmSpace("panda", Scene("empty")).checker

    class NoPositiveJoint1:
        """Wraps the arm checker; states with q[0] > 0 are invalid."""

        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def is_valid(self, q):
            return q[0] <= 0.0 and self.inner.is_valid(q)

    space = ArmSpace("panda", Scene("empty"), certified=False, checker=NoPositiveJoint1(base))
    q = space.configuration("home")
    assert space.is_valid(q)
    q[0] = 0.5
    assert not space.is_valid(q)
    assert not space.is_motion_valid(space.configuration("home"), q)
