"""MuJoCo collision checking: known free / colliding states, pair filtering, margins, counts, cost."""

from __future__ import annotations

import time
from collections import Counter

import mujoco
import numpy as np
import pytest

from arm_support import MBM
from manip_planner.collision.mujoco import CollisionChecker, ProximityModel
from manip_planner.errors import OutOfBoundsError
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import Obstacle, Scene, load_mbm_problems


@pytest.fixture(scope="module", params=["panda", "ur5", "xarm7"])
def robot(request):
    return load_robot(request.param)


def _ee(robot, q):
    return robot.ee_pose(q)[0]


def test_known_free_and_colliding_configurations(robot):
    home = robot.configurations["home"]
    p = _ee(robot, home)
    free = CollisionChecker(robot, Scene.from_primitives([Obstacle.box((p[0], p[1] + 1.5, 0.3), (0.1, 0.1, 0.3))]))
    blocked = CollisionChecker(robot, Scene.from_primitives([Obstacle.sphere(tuple(p), 0.05)]))
    assert free.is_free(home)
    assert not blocked.is_free(home)
    assert any("obstacle 0" in (c.geom1, c.geom2) for c in blocked.contacts(home))


def test_self_collision_of_an_allowed_pair_is_found(robot):
    checker = CollisionChecker(robot, Scene("empty"))
    rng = np.random.default_rng(3)
    found = None
    for _ in range(2000):
        q = rng.uniform(robot.lower, robot.upper)
        if not checker.is_free(q):
            found = q
            break
    assert found is not None
    pairs = {tuple(sorted((c.geom1, c.geom2))) for c in checker.contacts(found)}
    assert pairs and pairs <= set(robot.self_pairs)


def test_obstacle_obstacle_overlaps_are_not_tested(robot):
    home = robot.configurations["home"]
    far = [Obstacle.box((-1.0, -1.0, 0.5), (0.2, 0.2, 0.2)), Obstacle.sphere((-1.0, -1.0, 0.6), 0.2)]
    checker = CollisionChecker(robot, Scene.from_primitives(far))
    assert checker.is_free(home)
    assert checker.model.ngeom == len(_robot_geoms(robot)) + 2


def _robot_geoms(robot):
    m = robot.mj_spec().compile()
    return list(range(m.ngeom))


def test_a_base_inside_an_obstacle_is_reported_but_is_no_collision(robot):
    # neither the base nor the plinth can move: the pair is no planning constraint (issue 12)
    base = next(iter(robot.static_links))
    scene = Scene.from_primitives([Obstacle.box((0.0, 0.0, 0.02), (0.05, 0.05, 0.02), name="plinth")])
    checker = CollisionChecker(robot, scene)
    assert checker.static_contacts and base in (checker.static_contacts[0].geom1, checker.static_contacts[0].geom2)
    home = robot.configurations["home"]
    # only moving links can make a state collide (the UR5's shoulder does reach into this plinth)
    assert all(base not in (c.geom1, c.geom2) for c in checker.contacts(home))
    assert checker.is_free(home) == (not checker.contacts(home))


def test_checks_are_counted(robot):
    checker = CollisionChecker(robot, Scene("empty"))
    for _ in range(5):
        checker.is_free(robot.configurations["home"])
    assert checker.checks == 5


def test_mbm_validity_matches_the_measured_facts():
    """README facts: all 700 starts valid, 626 problems with both ends valid, 70 cage goals in the target
    cube (fingers at 0.04 m), 4 table goals above panda_joint4's limit."""
    robot = load_robot("panda")
    counts = Counter()
    for f in sorted(MBM.glob("*.json")):
        for p in load_mbm_problems(f):
            checker = CollisionChecker(robot, p.scene)
            ok = True
            for which, q in (("start", p.start), ("goal", p.goal)):
                try:
                    robot.check_configuration(q)
                except OutOfBoundsError:
                    counts[f"{which} out of limits {p.family}"] += 1
                    ok = False
                    continue
                if not checker.is_free(np.asarray(q)):
                    counts[f"{which} colliding {p.family}"] += 1
                    ok = False
            counts["both valid"] += ok
    assert counts["both valid"] == 626
    assert counts["goal colliding cage"] == 70
    assert counts["goal out of limits table_pick"] + counts["goal out of limits table_under_pick"] == 4
    assert not any(k.startswith("start") for k in counts)


def test_proximity_model_reports_distances_normals_and_points():
    robot = load_robot("panda")
    home = robot.configurations["home"]
    p = _ee(robot, home)
    centre = p + np.array([0.0, 0.12, 0.0])
    r = 0.03
    scene = Scene.from_primitives([Obstacle.sphere(tuple(centre), r)])
    pm = ProximityModel(robot, scene, radius=0.15)
    prox = pm.query(home)
    assert prox.size >= 1
    m, d = pm.model, pm.data  # after the query, its kinematics are those of home
    sphere_geom = m.geom("obstacle:0").id
    fromto = np.zeros(6)
    for i in range(prox.size):
        g = int(prox.geoms[i])
        assert robot.links[prox.links[i]] == mujoco.mj_id2name(m, 1, m.geom_bodyid[g])
        true = mujoco.mj_geomDistance(m, d, g, sphere_geom, 1.0, fromto)
        assert prox.dist[i] == pytest.approx(true, abs=1e-4)
        # the robot point is dist + r from the centre, and "away" points from the sphere to it
        assert np.linalg.norm(prox.points[i] - centre) == pytest.approx(prox.dist[i] + r, abs=2e-3)
        assert np.dot(prox.away[i], prox.points[i] - centre) > 0
        assert np.linalg.norm(prox.away[i]) == pytest.approx(1.0)
    assert ProximityModel(robot, scene, radius=0.01).query(home).size == 0


def _min_time(fn, reps=7):
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _mujoco_tests_pair(m, g1, g2):
    """MuJoCo's broad-phase filter for two geoms (mj_collision's rules), from the compiled model."""
    b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
    if not (m.geom_contype[g1] & m.geom_conaffinity[g2] or m.geom_contype[g2] & m.geom_conaffinity[g1]):
        return False
    w1, w2 = m.body_weldid[b1], m.body_weldid[b2]
    if w1 == w2:  # the same rigid group (includes both welded to the world)
        return False
    if not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT):
        p1, p2 = m.body_weldid[m.body_parentid[w1]], m.body_weldid[m.body_parentid[w2]]
        if (w1 == p2 and w1 != 0) or (w2 == p1 and w2 != 0):
            return False
    signature = (min(b1, b2) << 16) + max(b1, b2)
    return signature not in set(m.exclude_signature)


def test_mujoco_tests_exactly_the_checked_self_pairs(robot):
    m = CollisionChecker(robot, Scene("empty")).model
    tested = set()
    for g1 in range(m.ngeom):
        for g2 in range(g1 + 1, m.ngeom):
            if _mujoco_tests_pair(m, g1, g2):
                names = sorted(mujoco.mj_id2name(m, 1, m.geom_bodyid[g]) for g in (g1, g2))
                tested.add(tuple(names))
    assert tested == set(robot.self_pairs)
