"""The compiled GJK distances and the compiled certification against independent oracles.

The 10^6-pair run is ``benchmarks/gjk_crosscheck.py`` (``results/gjk/``); this is a smaller sample of the
same generator (``tests/gjk_support.py``).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from arm_support import MBM
from gjk_support import sample

from manip_planner.collision.arm_checker import ArmValidityChecker
from manip_planner.collision.broadphase.exact import exact_tables, flatten_shapes
from manip_planner.collision.broadphase.gjk import BOX, MESH, PLANE, SPHERE, shape_distance
from manip_planner.collision.certify import COLLIDES, PROVEN, UNPROVEN
from manip_planner.collision.mujoco import CollisionChecker
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import load_mbm_problem

#: Largest amount the lower bound may exceed coal's distance: coal's default GJK (tolerance 1e-10) itself
#: falls short on curved shapes (ellipsoids), below its Nesterov variant and MuJoCo; measured: 1.9e-8 m on 10^6
#: pairs (results/gjk/gjk_crosscheck.md), and on the 10^5 re-checked pairs (results/gjk/recheck_100k) the lower
#: bound never rose above the larger of coal and MuJoCo.
ORACLE_SLACK_COAL = 3e-8
#: Largest gap between the lower bound and coal on separated pairs (GJK's iteration cap on curved shapes).
TIGHTNESS = 1e-5


@pytest.fixture(scope="module")
def pairs():
    return sample(4000, seed=7)


def test_lower_bound_never_exceeds_the_oracles(pairs):
    lo = pairs["lower"]
    coal_d = np.maximum(pairs["coal"], 0.0)  # the distance is 0 when shapes overlap
    mj_d = np.maximum(pairs["mj"], 0.0)
    assert np.max(lo - coal_d) <= ORACLE_SLACK_COAL
    assert np.max(lo - mj_d) <= 2e-6  # MuJoCo's ccd_tolerance is 1e-6
    assert np.max(lo - np.maximum(coal_d, mj_d)) <= 1e-10
    # and the upper bound is a pair of points: never below coal's distance by more than coal's error
    sep = coal_d > 1e-6
    assert np.min(pairs["upper"][sep] - coal_d[sep]) >= -1e-6


def test_lower_bound_is_tight_and_sees_overlap(pairs):
    lo, co, mj = pairs["lower"], pairs["coal"], pairs["mj"]
    sep = (co > 1e-9) & (mj > 1e-9)
    assert sep.sum() > 1000 and (co < 0).sum() > 1000  # both kinds are in the sample
    assert np.max(co[sep] - lo[sep]) <= TIGHTNESS
    over = (co < -1e-9) & (mj < -1e-9)
    assert not np.any(lo[over] > 0.0)
    touching = sep & (co < 1e-4)
    assert touching.sum() > 100 and np.all(lo[touching] > co[touching] - TIGHTNESS)


def test_half_space_and_degenerate_cases():
    eye, z3 = np.eye(3), np.zeros(3)
    verts = np.zeros((1, 3))
    # a sphere of radius 0.1 at height 0.3 above the plane z = 0
    lo, up = shape_distance(SPHERE, eye, np.array([0.0, 0.0, 0.3]), np.array([0.1, 0, 0]), 0, 0, PLANE, eye, z3, z3, 0,
                            0, verts)
    assert abs(lo - 0.2) < 1e-11 and abs(up - 0.2) < 1e-11
    # a unit box below the plane: inside the half-space, distance negative
    lo, _ = shape_distance(BOX, eye, np.array([0.0, 0.0, -2.0]), np.ones(3), 0, 0, PLANE, eye, z3, z3, 0, 0, verts)
    assert lo < 0.0
    # two coincident boxes overlap
    lo, up = shape_distance(BOX, eye, z3, np.ones(3), 0, 0, BOX, eye, z3, np.ones(3), 0, 0, verts)
    assert lo <= 0.0 and up <= 0.0
    # a one-vertex "mesh" (a point) against a box, exact
    pt = np.array([[3.0, 0.0, 0.0]])
    lo, up = shape_distance(MESH, eye, z3, z3, 0, 1, BOX, eye, z3, np.ones(3), 0, 0, pt)
    assert abs(lo - 2.0) < 1e-9 and abs(up - 2.0) < 1e-9


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def shelf_checker(panda):
    scene = load_mbm_problem(MBM / "bookshelf_small.json", 2).scene
    return ArmValidityChecker(panda, scene, padding=0.003), scene


def test_exact_tables_match_mujoco_on_the_robot(panda, shelf_checker):
    """The packed shapes are placed as MuJoCo places them: every refined pair's bound lies within MuJoCo's
    tolerance below ``mj_geomDistance`` and is a lower bound of it."""
    ch, _ = shelf_checker
    m, d = ch.narrow.model, ch.narrow.data
    rng = np.random.default_rng(3)
    ft = np.zeros(6)
    checked = 0
    for _ in range(60):
        q = rng.uniform(panda.lower, panda.upper)
        G, n_obs = len(ch.broad.geoms), len(ch.scene.obstacles)
        obs, slf = np.empty((G, n_obs)), np.empty((G, G))
        ints, floats, scratch, _ = ch.broad.packed_model()
        exact_tables(q, ints, floats, scratch, *flatten_shapes(ch.shapes), G, 0.0, 0.0, 0.05, 0.05, obs, slf)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        for i, j in zip(*np.nonzero(obs < 0.05), strict=True):
            ref = mujoco.mj_geomDistance(m, d, int(ch._pair_geoms[i]), int(ch._obstacle_geoms[j]), 1.0, ft)
            if ref > 1e-6:
                assert ref - 2e-6 <= obs[i, j] <= ref + 2e-6, (i, j, obs[i, j], ref)
                checked += 1
    assert checked > 20


def test_certified_motions_agree_with_a_fine_mujoco_oracle(panda, shelf_checker):
    """Proven motions are free under MuJoCo at a fine resolution (zero padding, a padded checker's proof implies
    it), and a motion through an obstacle is never proven."""
    ch, scene = shelf_checker
    mj = CollisionChecker(panda, scene)
    rng = np.random.default_rng(11)
    outcomes = {PROVEN: 0, COLLIDES: 0, UNPROVEN: 0}
    for _ in range(150):
        a = rng.uniform(panda.lower, panda.upper)
        if not ch.is_valid(a):
            continue
        b = np.clip(a + rng.normal(size=panda.dof) * 0.25, panda.lower, panda.upper)
        out = ch.certify(a, b, ch.speed_profile(b - a), 1e-7, 4096)
        outcomes[out] += 1
        if out == PROVEN:
            for t in np.linspace(0.0, 1.0, 201):
                assert mj.is_free(a + t * (b - a))
    assert outcomes[PROVEN] > 20 and outcomes[COLLIDES] + outcomes[UNPROVEN] > 5


def test_certification_is_deterministic(panda, shelf_checker):
    ch, _ = shelf_checker
    rng = np.random.default_rng(5)
    motions = [(rng.uniform(panda.lower, panda.upper), rng.uniform(panda.lower, panda.upper)) for _ in range(40)]
    first = [ch.certify(a, b, ch.speed_profile(b - a), 1e-7, 4096) for a, b in motions]
    again = [ch.certify(a, b, ch.speed_profile(b - a), 1e-7, 4096) for a, b in motions]
    assert first == again


@pytest.mark.parametrize("padding", [0.0, 0.003])
def test_compiled_verdicts_are_mujocos(panda, padding):
    """States the spheres leave undecided are decided by exact distances: the same verdict as MuJoCo at zero
    margin plus the padding rule on ``mj_geomDistance`` (pairs within 2 um of the padding aside), and fewer
    states reach MuJoCo than the spheres leave undecided."""
    scene = load_mbm_problem(MBM / "cage.json", 3).scene
    ch = ArmValidityChecker(panda, scene, padding=padding)
    mj = CollisionChecker(panda, scene)
    m, d = mj.model, mj.data
    rng = np.random.default_rng(17)
    Q = rng.uniform(panda.lower, panda.upper, (3000, panda.dof))
    a, b = ch.broad.clearances(Q, 0.0)
    undecided = np.flatnonzero(~((a > 0) & (b > 0)))
    n0 = ch.narrow_checks
    got = ch.are_valid(Q)
    assert ch.narrow_checks - n0 < 0.5 * len(undecided)
    ft = np.zeros(6)
    og = [int(g) for g in ch._obstacle_geoms]
    slot_links = ch.broad.packed_model()[3]
    moving = [int(ch._pair_geoms[i]) for i in range(len(ch.broad.geoms)) if ch.broad.links_packed.moving[slot_links[i]]]
    compared = 0
    for i in undecided.tolist():
        free = mj.is_free(Q[i])
        if free and padding > 0.0:
            dists = [mujoco.mj_geomDistance(m, d, g, o, 1.0, ft) for g in moving for o in og]
            if min(abs(x - padding) for x in dists) < 2e-6:
                continue
            free = min(dists) >= padding
        assert got[i] == free, (i, got[i], free)
        compared += 1
    assert compared > 200


def test_a_mesh_box_contains_mujocos_single_precision_vertices(panda):
    """The broad phase's box around a mesh obstacle contains the vertices MuJoCo collides (rounded to single
    precision about the mesh's centre of mass), also far from the mesh frame's origin (issue 22, hole 6)."""
    from manip_planner.collision.broadphase.model import pack_scene
    from manip_planner.scene.obstacle import Obstacle
    from manip_planner.scene.scene import Scene

    rng = np.random.default_rng(2)
    for offset in (0.0, 40.0, 300.0):
        pts = rng.normal(size=(40, 3)) * 0.1 + offset
        ob = Obstacle.mesh((0.5 - offset, 0.3 - offset, 0.4 - offset), pts, quat_wxyz=(0.9, 0.1, 0.3, 0.2))
        scene = Scene(name="mesh", obstacles=(ob,))
        kind, R, p, size, _ = pack_scene(scene)
        mj = CollisionChecker(panda, scene)
        m, d = mj.model, mj.data
        mujoco.mj_kinematics(m, d)
        g = int(np.flatnonzero(mj.index.obstacle_index >= 0)[0])
        mid = int(m.geom_dataid[g])
        v = np.asarray(m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]], dtype=float)
        world = d.geom_xpos[g] + v @ np.asarray(d.geom_xmat[g]).reshape(3, 3).T
        local = (world - p[0]) @ R[0]
        assert np.all(np.abs(local) <= size[0]), (offset, float((np.abs(local) - size[0]).max()))
