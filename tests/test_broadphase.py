"""The sphere broad phase: soundness against MuJoCo, true lower bounds against coal, speed bounds,
and the numba kernels' forward kinematics against MuJoCo's."""

from __future__ import annotations

import coal
import mujoco
import numpy as np
import pytest
from arm_support import MBM

from manip_planner.collision.broadphase.model import SphereBroadPhase
from manip_planner.collision.mujoco import CollisionChecker
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import Scene, load_mbm_problem, load_scene

SCENES = [("mbm", fam, pid) for fam, pid in (
    ("bookshelf_small", 1), ("bookshelf_tall", 2), ("bookshelf_thin", 3), ("box", 4), ("cage", 5),
    ("table_pick", 6), ("table_under_pick", 7))] + [("file", "shelf", 0), ("file", "table", 0)]


def _scene(kind, name, pid):
    return load_mbm_problem(MBM / f"{name}.json", pid).scene if kind == "mbm" else load_scene(name)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _boundary_states(checker, rng, lower, upper, n_pairs):
    """States within ~1e-7 rad of the free/colliding boundary (both sides), by bisection between random pairs."""
    out = []
    while len(out) < 2 * n_pairs:
        a, b = rng.uniform(lower, upper), rng.uniform(lower, upper)
        fa, fb = checker.is_free(a), checker.is_free(b)
        if fa == fb:
            continue
        free, hit = (a, b) if fa else (b, a)
        for _ in range(24):
            mid = 0.5 * (free + hit)
            if checker.is_free(mid):
                free = mid
            else:
                hit = mid
        out.extend([free, hit])
    return np.array(out)


@pytest.mark.parametrize("case", SCENES, ids=[c[1] for c in SCENES])
def test_broad_phase_never_calls_a_colliding_state_free(panda, case):
    """>= 10^5 states over the scenes (random and next to the boundary): broad-valid implies MuJoCo-valid."""
    scene = _scene(*case)
    bp = SphereBroadPhase(panda, scene)
    mj = CollisionChecker(panda, scene)
    rng = np.random.default_rng(abs(hash(case[1])) % 2**32)
    random = rng.uniform(panda.lower, panda.upper, (11_000, panda.dof))
    boundary = _boundary_states(mj, rng, panda.lower, panda.upper, 60)
    states = np.concatenate([random, boundary])
    a, b = bp.clearances(states, 0.0)
    said_free = np.flatnonzero((a > 0) & (b > 0))
    unsound = [i for i in said_free if not mj.is_free(states[i])]
    assert unsound == []
    assert len(said_free) > 0.3 * len(states)  # the broad phase decides many states, or it is no use


def _coal_shape(m, g):
    t = m.geom_type[g]
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        k = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]].astype(float)
        return coal.Convex.convexHull([np.array(x) for x in v], False, "")
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return coal.Box(*(2 * m.geom_size[g]))
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return coal.Cylinder(m.geom_size[g][0], 2 * m.geom_size[g][1])
    return coal.Sphere(m.geom_size[g][0])


def test_sphere_bounds_are_lower_bounds_of_the_hull_distances(panda):
    """Against coal on the convex hulls MuJoCo collides: obstacle and self bounds never exceed the true distance."""
    scene = load_mbm_problem(MBM / "bookshelf_thin.json", 3).scene
    bp = SphereBroadPhase(panda, scene)
    mj = CollisionChecker(panda, scene)
    m, d = mj.model, mj.data
    shapes = [_coal_shape(m, g) for g in range(m.ngeom)]
    link = mj.index.link_index
    moving = [g for g in range(m.ngeom) if link[g] >= 0 and panda.links[link[g]] not in panda.static_links]
    robot_geoms = [g for g in range(m.ngeom) if link[g] >= 0]
    obstacles = [g for g in range(m.ngeom) if mj.index.obstacle_index[g] >= 0]
    allowed = set(panda.self_pairs)
    self_pairs = [(g, h) for g in robot_geoms for h in robot_geoms
                  if g < h and tuple(sorted((panda.links[link[g]], panda.links[link[h]]))) in allowed]
    req = coal.DistanceRequest()
    req.enable_signed_distance = True

    def dist(g, h):
        t1 = coal.Transform3s(d.geom_xmat[g].reshape(3, 3).copy(), d.geom_xpos[g].copy())
        t2 = coal.Transform3s(d.geom_xmat[h].reshape(3, 3).copy(), d.geom_xpos[h].copy())
        return coal.distance(shapes[g], t1, shapes[h], t2, req, coal.DistanceResult())

    rng = np.random.default_rng(3)
    tight = 0
    for _ in range(300):
        q = rng.uniform(panda.lower, panda.upper)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        a, b = bp.clearance(q)
        true_obs = min(dist(g, o) for g in moving for o in obstacles)
        true_self = min(dist(g, h) for g, h in self_pairs)
        # a positive bound is a proof of at least that distance; a penetration (true < 0) gets a bound <= 0
        assert a <= max(true_obs, 0.0) + 1e-9
        assert b <= max(true_self, 0.0) + 1e-9
        tight += true_obs - a < 0.02
    assert tight > 100  # the bounds are useful, not merely low


def test_kernel_places_links_as_mujoco_does(panda):
    """Sphere centres from the numba forward kinematics match MuJoCo's body poses applied to the body-frame centres."""
    bp = SphereBroadPhase(panda, Scene("empty"))
    m = panda.mj_spec().compile()
    d = mujoco.MjData(m)
    sp = bp.spheres
    order = np.lexsort((sp.geom, sp.link_index))
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(panda.lower, panda.upper)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        bodies = [m.body(panda.links[k]).id for k in sp.link_index[order]]
        expect = np.array(
            [d.xpos[b] + d.xmat[b].reshape(3, 3) @ c for b, c in zip(bodies, sp.centers[order], strict=True)]
        )
        np.testing.assert_allclose(bp.sphere_centres(q), expect, atol=1e-12)


def test_link_speed_bounds_hold_for_every_vertex(panda):
    """``speed_profile(u)[l]`` bounds the speed of every hull vertex of link ``l`` along ``u`` (m per rad)."""
    bp = SphereBroadPhase(panda, Scene("empty"))
    m = panda.mj_spec().compile()
    d = mujoco.MjData(m)
    link_of = {m.body(name).id: i for i, name in enumerate(panda.links)}
    rng = np.random.default_rng(2)
    eps = 1e-6
    worst = 0.0
    for _ in range(60):
        q = rng.uniform(panda.lower, panda.upper)
        u = rng.normal(size=panda.dof)
        u /= np.linalg.norm(u)
        v = bp.speed_profile(u)
        pts = []
        for x in (q, q + eps * u):
            d.qpos[:] = x
            mujoco.mj_kinematics(m, d)
            per = []
            for g in range(m.ngeom):
                R, p = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
                if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                    k = m.geom_dataid[g]
                    local = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]].astype(float)
                else:  # a box: its corners
                    local = (
                        np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * m.geom_size[g]
                    )
                per.append(local @ R.T + p)
            pts.append(per)
        for g in range(m.ngeom):
            li = link_of[int(m.geom_bodyid[g])]
            speed = np.linalg.norm(pts[1][g] - pts[0][g], axis=1).max() / eps
            assert speed <= v[li] * (1 + 1e-6) + 1e-6, (panda.links[li], speed, v[li])
            if v[li] > 0:
                worst = max(worst, speed / v[li])
    assert worst > 0.3  # bounds that are not absurdly loose


def test_reach_is_a_true_bound_along_the_ray(panda):
    """From a free state, the reach along a direction is never past the first contact on that ray, bracketed from
    both sides by the dense oracle (coal's distances with a Lipschitz bound: every state before ``lo`` proven
    free, a state in contact at ``hi``, ``hi - lo <= 1e-6`` rad), for exact-sphere and exact-distance reaches
    alike; rays are followed up to 3 rad, past the joint limits (contact is geometry), so no ray that hits within
    that is skipped; and the reach is not absurdly short of the contact."""
    from manip_planner.collision.arm_checker import ArmValidityChecker
    from manip_planner.spaces.arm import ArmSpace
    from manip_planner.testing.dense import DenseOracle

    scene = load_mbm_problem(MBM / "box.json", 4).scene
    checker = ArmValidityChecker(panda, scene)
    mj = CollisionChecker(panda, scene)
    oracle = DenseOracle(ArmSpace(panda, scene, padding=0.0))
    rng = np.random.default_rng(8)
    ratios, missed = [], 0
    while len(ratios) + missed < 80:
        q = rng.uniform(panda.lower, panda.upper)
        if not mj.is_free(q) or oracle.distance(q) <= 1e-4:
            continue
        u = rng.normal(size=panda.dof)
        u /= np.linalg.norm(u)
        profile = checker.speed_profile(u)
        r = checker.broad.reach(q, profile, floor=0.0)
        if r < 0:  # spheres touch: the exact reach
            r = checker.exact_reach(q, profile)
        lo, hi = oracle.first_contact(q, q + 3.0 * u, tol=1e-6)
        if hi == np.inf:  # proven free for 3 rad: any reach up to that is true
            missed += 1
            assert lo == pytest.approx(3.0)
            continue
        assert hi - lo <= 1e-6 and lo > 0
        assert r <= hi, f"reach {r} beyond the first contact in [{lo}, {hi}] rad"
        ratios.append(r / hi)
    assert len(ratios) >= 40, (len(ratios), missed)
    # a useful bound (a reach of 0 would pass the first assert); measured: median about 0.08 on random rays,
    # which is what clearance over the fastest point's speed gives when the ray does not head for the obstacle
    assert np.median(ratios) > 0.03
