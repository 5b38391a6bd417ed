"""The dense oracle (manip_planner.testing.dense) against oracles of its own: coal on fine grids, MuJoCo loading
an MJCF file, finite differences of the geometry's vertices."""

from __future__ import annotations

import coal
import mujoco
import numpy as np
import pytest
from arm_support import MBM
from padding_support import CoalDistance

from manip_planner import solve
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import load_mbm_problem, load_scene
from manip_planner.spaces.arm import ArmSpace
from manip_planner.testing.dense import ORACLE_TOL, DenseOracle

PANDA = load_robot("panda")


@pytest.fixture(scope="module")
def table_path():
    prob = load_mbm_problem(MBM / "table_pick.json", 2)
    space = ArmSpace(PANDA, prob.scene)
    r = solve(space, np.array(prob.start), np.array(prob.goal), seed=0)
    assert r.solved
    return space, r.path, CoalDistance(PANDA, prob.scene)


def test_the_dense_oracle_sees_what_a_grid_misses_and_its_bound_is_true(table_path):
    """Between a grid's samples: the oracle finds states below a threshold just above the 1 mrad grid's minimum,
    wherever they lie, and proves a threshold just below it, with a lower bound that is true and close."""
    space, path, coal_grid = table_path
    fine = coal_grid.path_distance(path, 0.001)
    oracle = DenseOracle(space)
    assert not oracle.check(path, padding=fine + 1e-4).ok  # some state is below it (the fine grid saw one)
    rep = oracle.check(path, padding=fine - 2e-4, tight=1e-5)
    assert rep.ok
    assert fine - 2e-4 - ORACLE_TOL <= rep.lower_bound <= fine  # a true lower bound of the minimum, and a close one


def test_the_chain_bound_holds_for_every_vertex():
    """The oracle's Lipschitz bound (m per rad along a direction) is at least every collision vertex's speed,
    by finite differences of the vertices' world positions."""
    oracle = DenseOracle(ArmSpace(PANDA, "empty"))
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(100):
        q = rng.uniform(PANDA.lower, PANDA.upper)
        u = rng.normal(size=PANDA.dof)
        u /= np.linalg.norm(u)
        h = 1e-6
        a, b = oracle._place(q), oracle._place(q + h * u)
        V = oracle._radii @ np.abs(u)
        for g, shape in enumerate(oracle.shapes):
            if not isinstance(shape, coal.ConvexBase):
                continue
            pts = np.asarray(shape.points(), dtype=float).reshape(-1, 3)
            ta, tb = oracle._tf(a, g), oracle._tf(b, g)
            wa = pts @ ta.getRotation().T + ta.getTranslation()
            wb = pts @ tb.getRotation().T + tb.getTranslation()
            speed = np.linalg.norm(wb - wa, axis=1).max() / h
            worst = max(worst, speed / V[g])
    assert 0.3 < worst <= 1.0 + 1e-4, worst


def test_the_dense_oracle_reads_an_mjcf_plane_as_a_half_space(tmp_path):
    """States MuJoCo (loading the file itself) finds behind a small drawn plane are below zero distance for the
    oracle, inside the drawn square or not; states it finds clear of the plane are not."""
    mujoco.mj_saveLastXML(str(tmp_path / "panda.xml"), mujoco.MjModel.from_xml_string(PANDA.mujoco_urdf()))
    (tmp_path / "cell.xml").write_text('<mujoco><include file="panda.xml"/><worldbody>'
                                       '<geom name="floor" type="plane" size="0.2 0.2 0.1" pos="0 0 -0.15"/>'
                                       '</worldbody></mujoco>')
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "cell.xml"))
    data = mujoco.MjData(model)
    plane = model.geom("floor").id
    moving = set(PANDA.links) - set(PANDA.static_links)
    for g in range(model.ngeom):
        mine = model.body(model.geom_bodyid[g]).name in moving
        model.geom_contype[g], model.geom_conaffinity[g] = (1, 0) if mine else (0, 1) if g == plane else (0, 0)
    adr = np.array([model.jnt_qposadr[model.joint(n).id] for n in PANDA.joint_names])
    oracle = DenseOracle(ArmSpace(PANDA, load_scene(tmp_path / "cell.xml"), padding=0.0))
    Q = np.random.default_rng(5).uniform(PANDA.lower, PANDA.upper, (1500, PANDA.dof))
    behind = clear = 0
    for q in Q:
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        depth = min((c.dist for c in data.contact[: data.ncon]), default=np.inf)
        d = oracle.distance(q)
        if depth < -1e-4:
            behind += 1
            assert d < 0, (q, depth, d)
        elif data.ncon == 0:
            clear += 1
            assert d > -ORACLE_TOL, (q, d)
    assert behind > 30 and clear > 300, (behind, clear)
