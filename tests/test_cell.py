"""Robot cells (issue 12, items 1-3): static pairs, allowed contacts, held objects.

Oracles: MuJoCo's raw contact list at zero margin on a model without any rule (for
allowed contacts: filtered here by hand-written link and obstacle names, not by the
library's masks), coal on the held primitive placed by Pinocchio, and fine grids.
"""

from __future__ import annotations

import dataclasses
import warnings

import coal
import mujoco
import numpy as np
import pinocchio as pin
import pytest
from arm_support import MBM
from planning_support import ArmIndependentCheck

from manip_planner import solve
from manip_planner.collision.arm_checker import PROVEN
from manip_planner.collision.contacts import cover_primitive, held_world_pose, link_group
from manip_planner.collision.mujoco import CollisionChecker
from manip_planner.errors import HeldObjectCollisionError, InvalidParameterError, SceneFileError, UnknownNameError
from manip_planner.query.budget import Budget
from manip_planner.robot.loader import load_robot
from manip_planner.scene.cell import AllowedContact, HeldObject, StaticContactWarning
from manip_planner.scene.scene import Obstacle, Scene, allow_goal_contact, load_mbm_problem, load_scene
from manip_planner.spaces.arm import ArmSpace

GRIPPER = {"panda_hand", "panda_leftfinger", "panda_rightfinger"}  # written out: the oracle does not use link_group


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _table_cell() -> Scene:
    return Scene.from_primitives([
        Obstacle.box((0.3, 0.0, -0.05), (0.8, 0.8, 0.05), name="table"),  # top at z = 0
        Obstacle.box((0.55, 0.0, 0.15), (0.1, 0.1, 0.15), name="crate"),
    ], name="table0")


# ----------------------------------------------------------------------------- static pairs
def test_a_panda_on_a_table_at_z0_plans_with_a_warning(panda):
    with pytest.warns(StaticContactWarning, match=r"panda_link0 - obstacle 0 \(table\)"):
        space = ArmSpace(panda, _table_cell())
    (c,) = space.checker.static_contacts
    assert -1e-4 < c.dist < 0.0  # the base hull really reaches below z = 0 (32 um)
    home = space.configuration("home")
    goal = np.array([0.8, 0.3, 0.0, -2.0, 0.0, 2.2, 0.8])
    assert space.is_valid(home) and space.explain(home) == ""
    # the broad phase, the APF's proximity model and the certification ignore the static pair too
    assert space.checker.broad.clearance(home)[0] > 0.0
    base = panda.links.index("panda_link0")
    assert base not in space.field.proximity_model(0.3).query(home).links
    assert space.checker.certify(home, goal, space.checker.speed_profile(goal - home), 1e-7, 4096) == PROVEN
    r = solve(space, home, np.array([-0.9, 0.4, 0.0, -2.0, 0.0, 2.4, 0.8]), "apf-rrt-connect", seed=0,
              budget=Budget(time_limit=10.0))
    assert r.status.name == "SOLVED"
    assert ArmIndependentCheck(space).first_bad_segment(r.path) is None


def test_the_cli_prints_the_static_pair_warning(tmp_path, capsys):
    from manip_planner.cli import main

    f = tmp_path / "table0.toml"
    f.write_text('kind = "arm"\n[[obstacles]]\nname = "table"\ntype = "box"\npos = [0.3, 0.0, -0.05]\n'
                 'half_extents = [0.8, 0.8, 0.05]\n')
    code = main(["plan", "--scene", str(f), "--start", "home", "--goal", "0.8,0.3,0,-2.0,0,2.2,0.8",
                 "--playback", "none"])
    out = capsys.readouterr().out
    assert code == 0
    assert "warning: static pairs in contact" in out and "panda_link0" in out and "table" in out


# ----------------------------------------------------------------------------- allowed contacts
def _oracle(mj: CollisionChecker, scene: Scene, q: np.ndarray, allowed_here: bool) -> bool:
    """Free at ``q`` by MuJoCo's raw contacts, dropping gripper-Cube1 contacts when ``allowed_here``."""
    m, d = mj.model, mj.data
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    for i in range(d.ncon):
        c = d.contact[i]
        if c.dist >= 0:
            continue
        names = []
        for g in (int(c.geom1), int(c.geom2)):
            gname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if gname.startswith("obstacle:"):
                names.append(("obstacle", scene.obstacles[int(gname.split(":")[1])].name))
            else:
                names.append(("link", m.body(int(m.geom_bodyid[g])).name))
        kinds = {k: n for k, n in names}
        if allowed_here and kinds.get("obstacle") == "Cube1" and kinds.get("link") in GRIPPER:
            continue
        return False
    return True


def _states_near(goal, rng, n, sigma):
    return goal + rng.normal(scale=sigma, size=(n, len(goal)))


def test_the_gripper_group_is_the_hand_and_its_fingers(panda):
    assert set(link_group(panda, "gripper")) == GRIPPER
    assert set(link_group(load_robot("ur5"), "gripper")) == {"wrist_3_link", "ee_link"}


@pytest.mark.parametrize("scoped", [False, True], ids=["everywhere", "near-goal"])
def test_an_allowed_pair_flips_exactly_the_states_whose_only_contacts_it_allows(panda, scoped):
    prob = load_mbm_problem(MBM / "cage.json", 1)
    goal = np.array(prob.goal)
    rule = AllowedContact("gripper", "Cube1", "goal", 0.1) if scoped else AllowedContact("gripper", "Cube1")
    plain = ArmSpace(panda, prob.scene, padding=0.0)  # the oracle is MuJoCo at zero margin
    ruled = ArmSpace(panda, dataclasses.replace(prob.scene, allowed=(rule,)), padding=0.0)
    mj = CollisionChecker(panda, prob.scene)
    rng = np.random.default_rng(12)
    qs = np.concatenate([rng.uniform(panda.lower, panda.upper, (1500, 7)), _states_near(goal, rng, 1500, 0.04),
                         _states_near(goal, rng, 1500, 0.02)])
    qs = np.clip(qs, panda.lower, panda.upper)
    flipped = inside = 0
    for q in qs:
        here = (not scoped) or np.linalg.norm(q - goal) <= 0.1
        inside += here
        before, after = plain.is_valid(q), ruled.is_valid(q)
        assert before == _oracle(mj, prob.scene, q, False)
        assert after == _oracle(mj, prob.scene, q, here), q
        flipped += after != before
        assert after or not before  # allowing never invalidates
    assert flipped >= 100 and (not scoped or 0 < inside < len(qs))
    # batch entry points agree with the single-state one
    single = [ruled.is_valid(q) for q in qs[:300]]
    assert np.array_equal(ruled.checker.are_valid(qs[:300]), single)
    assert ruled.checker.all_valid(qs[:300]) == all(single)
    ok = qs[:300][np.array(single)]
    assert ruled.checker.all_valid(ok) and len(ok) > 10


def _grid_with_crossings(a, b, centre, radius, spacing):
    """``t`` of a ``spacing`` grid on ``a -> b``, plus points 1e-7 either side of where it crosses the ball."""
    ts = list(np.linspace(0, 1, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1))
    d, e = b - a, a - centre
    A, B, C = d @ d, 2 * e @ d, e @ e - radius**2
    disc = B * B - 4 * A * C
    if disc > 0:
        for t in ((-B - disc**0.5) / (2 * A), (-B + disc**0.5) / (2 * A)):
            ts += [t + dt for dt in (-1e-7, 1e-7) if 0 < t + dt < 1]
    return np.sort(ts)


def test_certified_motions_honour_the_near_goal_scope(panda):
    """Motions around a cage goal (many cross the scope's boundary): every motion proven free is free by the
    oracle (gripper-Cube1 allowed only within 0.1 rad of the goal) on a 1 mrad grid plus both sides of each
    crossing; motions that touch the cube outside the scope are refused."""
    prob = load_mbm_problem(MBM / "cage.json", 1)
    goal = np.array(prob.goal)
    ruled = ArmSpace(panda, dataclasses.replace(prob.scene, allowed=(AllowedContact("gripper", "Cube1", "goal", 0.1),)))
    mj = CollisionChecker(panda, prob.scene)
    ch = ruled.checker
    rng = np.random.default_rng(3)
    proven = crossing = refused_touching = 0
    for _ in range(300):
        a = goal + rng.normal(scale=0.03, size=7)
        b = goal + rng.normal(scale=0.06, size=7)
        if not ruled.is_valid(a):
            continue
        outcome = ch.certify(a, b, ch.speed_profile(b - a), 1e-7, 4096)
        grid = a + _grid_with_crossings(a, b, goal, 0.1, 1e-3)[:, None] * (b - a)
        inside = np.linalg.norm(grid - goal, axis=1) <= 0.1
        ok = all(_oracle(mj, prob.scene, q, h) for q, h in zip(grid, inside, strict=True))
        if outcome == PROVEN:
            proven += 1
            crossing += bool(inside.any() and not inside.all())
            assert ok
        elif not ok:
            refused_touching += 1
    assert proven >= 20 and crossing >= 15 and refused_touching >= 30, (proven, crossing, refused_touching)


def test_the_apf_ignores_allowed_pairs(panda):
    prob = load_mbm_problem(MBM / "cage.json", 1)
    goal = np.array(prob.goal)
    ruled = ArmSpace(panda, dataclasses.replace(prob.scene, allowed=(AllowedContact("gripper", "Cube1"),)))
    plain = ArmSpace(panda, prob.scene)
    cube = [i for i, o in enumerate(prob.scene.obstacles) if o.name == "Cube1"]
    gripper = [panda.links.index(name) for name in GRIPPER]
    p = ruled.field.proximity_model(0.1).query(goal, ruled.checker.allowed_mask(goal))
    assert not any(link in gripper and o in cube for link, o in zip(p.links, p.obstacles, strict=True))
    assert ruled.clearance_pairs(goal, 0.1) < plain.clearance_pairs(goal, 0.1)


def test_cage_goals_refused_today_plan_as_grasp_goals(panda):
    from manip_planner.api import plan_mbm

    mj_cache = {}
    for pid in (1, 2, 4):
        bare = plan_mbm(MBM / "cage.json", pid, seed=0, playback=None, budget=Budget(time_limit=5.0))
        assert bare.result.status.name == "INVALID_GOAL" and "Cube1" in bare.message
        # an iteration cap, not a time limit: problem 1 needs about 9,100 iterations, 8-10 s on a loaded machine
        grasp = plan_mbm(MBM / "cage.json", pid, seed=0, playback=None,
                         budget=Budget(time_limit=None, max_iterations=40_000), goal_contact=0.5)
        assert grasp.result.status.name == "SOLVED", grasp.result.message
        prob = load_mbm_problem(MBM / "cage.json", pid)
        mj = mj_cache.setdefault(pid, CollisionChecker(panda, prob.scene))
        goal = np.array(prob.goal)
        path = grasp.path
        assert np.allclose(path[-1], goal)
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / 0.005)))
            for q in a + np.linspace(0, 1, n + 1)[:, None] * (b - a):
                assert _oracle(mj, prob.scene, q, np.linalg.norm(q - goal) <= 0.5)


# ----------------------------------------------------------------------------- held objects
PARCEL = Obstacle.box((0.0, 0.0, 0.15), (0.03, 0.03, 0.05), name="parcel")  # beyond the fingertips


def test_cover_spheres_contain_the_primitive():
    rng = np.random.default_rng(0)
    for shape in (
        PARCEL,
        Obstacle.box((0.1, 0, 0), (0.2, 0.01, 0.05), quat_wxyz=(0.9, 0.1, 0.3, 0.0)),
        Obstacle.cylinder((0, 0.1, 0), 0.04, 0.3, quat_wxyz=(0.7, 0.7, 0, 0)),
        Obstacle.sphere((0, 0, 1), 0.05),
    ):
        c, r = cover_primitive(shape)
        # points of the primitive (its surface and inside), sampled in its own frame
        w, x, y, z = shape.quat_wxyz
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        u = rng.uniform(-1, 1, (20000, 3))
        if shape.type == "box":
            u[:2000] = np.sign(u[:2000])  # corners
            local = u * np.asarray(shape.half_extents)
        elif shape.type == "cylinder":
            ang = rng.uniform(0, 2 * np.pi, 20000)
            rad = shape.radius * np.sqrt(rng.uniform(0, 1, 20000))
            rad[:5000] = shape.radius
            local = np.c_[rad * np.cos(ang), rad * np.sin(ang), u[:, 2] * 0.5 * shape.length]
        else:
            local = shape.radius * u / np.linalg.norm(u, axis=1)[:, None]
        pts = local @ R.T + np.asarray(shape.pos)
        d = np.linalg.norm(pts[:, None, :] - c[None], axis=2) - r[None]
        assert d.min(axis=1).max() <= 1e-12


def test_a_held_box_makes_the_plan_go_around_the_shelf(panda):
    bare = ArmSpace(panda, "shelf")
    held = bare.attach(PARCEL, "panda_hand", at="home")
    assert bare.scene.held == () and len(held.scene.held) == 1  # attach returned a new space
    qa, qb = bare.configuration("home"), bare.configuration("mid_right")
    oracle = _HeldOracle(panda, held.scene)
    r0 = solve(bare, qa, qb, "apf-rrt-connect", seed=0, budget=Budget(time_limit=10.0))
    assert r0.status.name == "SOLVED"
    assert not oracle.path_free(r0.path)  # the bare arm's path drives the parcel into the shelf
    r1 = solve(held, qa, qb, "apf-rrt-connect", seed=0, budget=Budget(time_limit=20.0))
    assert r1.status.name == "SOLVED"
    assert oracle.path_free(r1.path)
    # the APF repels the parcel too: near the shelf its geom has rows, carried by the hand
    gid = held.field.proximity_model(0.1).model.geom("held:0").id
    rows = [held.field.proximity_model(0.1).query(q) for q in r1.path]
    assert any((p.geoms == gid).any() for p in rows)
    assert all((p.links[p.geoms == gid] == panda.links.index("panda_hand")).all() for p in rows)


class _HeldOracle:
    """Independent check of a path with a held box: MuJoCo zero margin (no broad phase) on a fine grid, and coal
    for the box (placed by Pinocchio) against every obstacle."""

    def __init__(self, robot, scene) -> None:
        self.robot, self.scene = robot, scene
        self.mj = CollisionChecker(robot, scene)
        (self.h,) = scene.held
        self.box = coal.Box(*(2.0 * np.asarray(self.h.shape.half_extents)))
        self.obs = []
        for o in scene.obstacles:
            w, x, y, z = o.quat_wxyz
            T = coal.Transform3s(pin.Quaternion(w, x, y, z).toRotationMatrix(), np.asarray(o.pos))
            self.obs.append((coal.Box(*(2.0 * np.asarray(o.half_extents))), T))
        self.gid = self.mj.model.geom("held:0").id

    def state_free(self, q) -> bool:
        if not self.mj.is_free(q):
            return False
        p, R = held_world_pose(self.robot, q, self.h)
        # MuJoCo's held geom sits where Pinocchio puts it
        assert np.allclose(self.mj.data.geom_xpos[self.gid], p, atol=1e-9)
        T = coal.Transform3s(R, p)
        for shape, To in self.obs:
            req, res = coal.CollisionRequest(), coal.CollisionResult()
            if coal.collide(self.box, T, shape, To, req, res):
                return False
        return True

    def path_free(self, path, spacing=0.005) -> bool:
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
            for q in a + np.linspace(0, 1, n + 1)[:, None] * (b - a):
                if not self.state_free(q):
                    return False
        return True


def test_held_objects_and_allowed_pairs_keep_the_broad_phase_and_certification_sound(panda):
    """Random states: a positive sphere bound implies MuJoCo-free (held box + allowed pair); random motions
    proven free are free on a 2 mrad grid by MuJoCo."""
    prob = load_mbm_problem(MBM / "cage.json", 2)
    scene = dataclasses.replace(prob.scene, allowed=(AllowedContact("gripper", "Cube1"),),
                                held=(HeldObject(Obstacle.box((0.0, 0.0, 0.16), (0.02, 0.04, 0.06)), "panda_hand"),))
    space = ArmSpace(panda, scene)
    ch = space.checker
    assert ch.broad.n_held == 1
    mask = ch.allowed_mask(np.zeros(7))
    rng = np.random.default_rng(5)
    qs = rng.uniform(panda.lower, panda.upper, (20000, 7))
    a, b = ch.broad.clearances(qs, 0.0)
    broad_free = (a > 0) & (b > 0)
    assert broad_free.sum() > 1000
    for q in qs[broad_free][:4000]:
        assert ch.narrow.is_free(q, mask)
    # and next to the free/colliding boundary (both sides, ~1e-7 rad), where a loose bound would show
    from test_broadphase import _boundary_states

    class Masked:
        def is_free(self, q):
            return ch.narrow.is_free(q, mask)

    edge = _boundary_states(Masked(), rng, panda.lower, panda.upper, 80)
    a, b = ch.broad.clearances(edge, 0.0)
    for q in edge[(a > 0) & (b > 0)]:
        assert ch.narrow.is_free(q, mask)
    proven = 0
    for _ in range(150):
        q0 = rng.uniform(panda.lower, panda.upper)
        if not space.is_valid(q0):
            continue
        q1 = np.clip(q0 + rng.normal(scale=0.3, size=7), panda.lower, panda.upper)
        if ch.certify(q0, q1, ch.speed_profile(q1 - q0), 1e-7, 4096) != PROVEN:
            continue
        proven += 1
        n = int(np.ceil(np.linalg.norm(q1 - q0) / 2e-3))
        for q in q0 + np.linspace(0, 1, n + 1)[:, None] * (q1 - q0):
            assert ch.narrow.is_free(q, mask)
    assert proven >= 20


def test_the_held_object_is_checked_against_the_arm_but_not_the_links_it_may_touch(panda):
    bare = ArmSpace(panda, "empty")
    home = bare.configuration("home")
    # a box through the fingers: the fingers and the hand may touch it (the default)
    grip = Obstacle.box((0.0, 0.0, 0.09), (0.01, 0.05, 0.02))
    held = bare.attach(grip, "panda_hand", at=home)
    assert held.is_valid(home)
    # the same box may not touch the fingers when only the hand may touch it
    with pytest.raises(HeldObjectCollisionError, match="panda_(left|right)finger"):
        bare.attach(grip, "panda_hand", at=home, touch=("panda_hand",))
    # a held object that reaches back to the elbow makes states invalid (self pair held object - link)
    long_rod = Obstacle.box((0.0, 0.0, -0.25), (0.02, 0.02, 0.2))
    with pytest.raises(HeldObjectCollisionError):
        bare.attach(long_rod, "panda_hand", at=home)


def test_attach_by_name_moves_the_obstacle_into_the_hand_and_detach_puts_it_back(panda):
    prob = load_mbm_problem(MBM / "cage.json", 3)
    scene = dataclasses.replace(prob.scene, allowed=(AllowedContact("gripper", "Cube1"),))
    space = ArmSpace(panda, scene)
    goal = np.array(prob.goal)
    held = space.attach("Cube1", "panda_hand", at=goal)
    assert "Cube1" not in [o.name for o in held.scene.obstacles] and "Cube1" in [o.name for o in space.scene.obstacles]
    assert held.scene.allowed == ()  # the rule named an obstacle that is now held
    cube = next(o for o in prob.scene.obstacles if o.name == "Cube1")
    p, R = held_world_pose(panda, goal, held.scene.held[0])
    assert np.allclose(p, cube.pos, atol=1e-9)
    back = held.detach("Cube1", at=goal)
    again = next(o for o in back.scene.obstacles if o.name == "Cube1")
    assert np.allclose(again.pos, cube.pos, atol=1e-9) and back.scene.held == ()
    assert np.allclose(np.abs(np.dot(again.quat_wxyz, cube.quat_wxyz)), 1.0, atol=1e-9)


def test_playback_and_the_recording_include_the_held_object(panda, tmp_path):
    from manip_planner.execution.playback import KinematicPlayback, Player

    held = ArmSpace(panda, "empty").attach(PARCEL, "panda_hand", at="home")
    player = Player(panda, held.scene, KinematicPlayback())
    assert player.model.geom("held:0").id >= 0
    # a whole recording of a held plan carries it (a child of the hand's entity, so it moves with the hand)
    from manip_planner.viz.arm import record_arm_result
    from manip_planner.viz.reading import read_recording
    from manip_planner.viz.targets import RecordingTarget

    r = solve(held, held.configuration("home"), held.configuration("left"), "apf-rrt-connect", seed=0,
              budget=Budget(time_limit=5.0))
    info = record_arm_result(r, panda, held.scene, target=RecordingTarget.file(tmp_path / "plan.rrd"))
    entity = "arm/robot/panda_hand/attached/held0"
    assert entity in info.entities
    shape = held.scene.held[0].shape  # its pose in the hand's frame
    box = read_recording(tmp_path / "plan.rrd")[entity]
    assert np.allclose(box.column("Boxes3D:centers")[0], [shape.pos], atol=1e-6)
    assert np.allclose(box.column("Boxes3D:half_sizes")[0], [shape.half_extents], atol=1e-6)


# ----------------------------------------------------------------------------- files and bad input
def test_a_scene_file_declares_allowed_contacts_and_held_objects(tmp_path, panda):
    f = tmp_path / "cell.toml"
    f.write_text('''kind = "arm"
[[obstacles]]
name = "cube"
type = "box"
pos = [0.5, 0.0, 0.3]
half_extents = [0.03, 0.03, 0.03]
[configurations.panda]
grasp = [0.0, 0.3, 0.0, -2.0, 0.0, 2.3, 0.8]
[[allow]]
link = "gripper"
obstacle = "cube"
near = "grasp"
within = 0.2
[[held]]
link = "panda_hand"
name = "tool"
type = "cylinder"
pos = [0.0, 0.0, 0.14]
radius = 0.015
length = 0.06
''')
    scene = load_scene(f)
    assert scene.allowed == (AllowedContact("gripper", "cube", "grasp", 0.2),)
    assert (
        scene.held[0].link == "panda_hand" and scene.held[0].shape.type == "cylinder" and scene.held[0].name == "tool"
    )
    space = ArmSpace(panda, scene)
    assert space.checker.broad.n_held == 1 and space.checker.rules.scope_radii == (0.2,)


@pytest.mark.parametrize("body, field", [
    ('[[allow]]\nlink = "gripper"\nobstacle = "nope"\n', "allow[0].obstacle"),
    ('[[allow]]\nlink = "gripper"\nobstacle = "cube"\nnear = "home"\n', "allow[0].within"),
    ('[[allow]]\nlink = "gripper"\nobstacle = "cube"\nnear = "home"\nwithin = -1\n', "allow[0].within"),
    ('[[allow]]\nlink = "gripper"\nobstacle = "cube"\nnaer = "home"\n', "allow[0].naer"),
    ('[[held]]\nlink = "panda_hand"\ntype = "box"\npos = [0, 0, 0]\n', "held[0].half_extents"),
    ('[[held]]\nlink = "panda_hand"\ntouch = "panda_hand"\ntype = "sphere"\npos = [0, 0, 0]\nradius = 0.1\n',
     "held[0].touch"),
])
def test_malformed_cell_sections_name_the_file_and_field(tmp_path, body, field):
    f = tmp_path / "bad.toml"
    f.write_text('kind = "arm"\n[[obstacles]]\nname = "cube"\ntype = "box"\npos = [0.5, 0, 0.3]\n'
                 'half_extents = [0.03, 0.03, 0.03]\n' + body)
    with pytest.raises(SceneFileError) as e:
        load_scene(f)
    assert e.value.field == field and str(f) in str(e.value)


def test_unknown_names_in_cell_rules_are_typed_errors_listing_the_valid_names(panda):
    scene = Scene.from_primitives([Obstacle.box((0.5, 0, 0.3), (0.03, 0.03, 0.03), name="cube")])
    with pytest.raises(UnknownNameError, match="panda_hand.*gripper|gripper.*panda_hand"):
        ArmSpace(panda, dataclasses.replace(scene, allowed=(AllowedContact("panda_thumb", "cube"),)))
    with pytest.raises(UnknownNameError, match="cube"):
        ArmSpace(panda, dataclasses.replace(scene, allowed=(AllowedContact("gripper", "mug"),)))
    with pytest.raises(UnknownNameError, match="home"):
        ArmSpace(panda, dataclasses.replace(scene, allowed=(AllowedContact("gripper", "cube", "grasp", 0.1),)))
    space = ArmSpace(panda, scene)
    with pytest.raises(UnknownNameError, match="panda_hand"):
        space.attach(PARCEL, "panda_palm")
    with pytest.raises(UnknownNameError, match="cube"):
        space.attach("mug", "panda_hand", at="home")
    with pytest.raises(InvalidParameterError, match="at"):
        space.attach("cube", "panda_hand")
    with pytest.raises(InvalidParameterError, match="does not move"):
        space.attach(PARCEL, "panda_link0")
    with pytest.raises(UnknownNameError, match="panda_leftfinger"):
        space.attach(PARCEL, "panda_hand", touch=("panda_thumb",))
    with pytest.raises(UnknownNameError, match="panda_hand"):  # a scene that declares it, built directly
        ArmSpace(panda, dataclasses.replace(scene, held=(HeldObject(PARCEL, "panda_palm"),)))
    with pytest.raises(UnknownNameError, match="parcel|none"):
        space.detach("parcel")
    with pytest.raises(InvalidParameterError):
        AllowedContact("gripper", "cube", "home", None)
    with pytest.raises(InvalidParameterError):
        allow_goal_contact(load_mbm_problem(MBM / "box.json", 1), 0.3)


def test_scene_allow_returns_a_new_scene(panda):
    prob = load_mbm_problem(MBM / "cage.json", 1)
    ruled = prob.scene.allow("gripper", "Cube1", near="goal", within=0.2)
    assert prob.scene.allowed == () and ruled.allowed == (AllowedContact("gripper", "Cube1", "goal", 0.2),)
    assert ArmSpace(panda, ruled).is_valid(np.array(prob.goal))
    with pytest.raises(UnknownNameError, match="Cube1"):
        prob.scene.allow("gripper", "Cube2")


def test_no_warning_without_static_contacts(panda):
    with warnings.catch_warnings():
        warnings.simplefilter("error", StaticContactWarning)
        ArmSpace(panda, "shelf")


def _suite_text(extra: str) -> str:
    return ('name = "cell"\nrobot = "panda"\nscene = "shelf"\n' + extra +
            '\n[[queries]]\nname = "q"\nstart = "home"\ngoal = "mid_right"\nbudget = 20.0\n')


def test_a_suite_declares_held_objects_and_allowed_contacts(tmp_path):
    from manip_planner.suite import load_suite

    f = tmp_path / "s.toml"
    f.write_text(_suite_text('[[held]]\nlink = "panda_hand"\nname = "parcel"\ntype = "box"\npos = [0.0, 0.0, 0.15]\n'
                             'half_extents = [0.03, 0.03, 0.05]\n[[allow]]\nlink = "parcel"\nobstacle = "back"\n'))
    suite = load_suite(f)
    assert [h.name for h in suite.scene.held] == ["parcel"]
    assert suite.scene.allowed == (AllowedContact("parcel", "back"),)
    rules = ArmSpace(suite.robot, suite.scene).checker.rules
    back = [i for i, o in enumerate(suite.scene.obstacles) if o.name == "back"]
    assert rules.global_mask[len(suite.robot.links), back].all() and rules.global_mask.sum() == len(back)


@pytest.mark.parametrize("extra, field", [
    ('[[held]]\nlink = "panda_palm"\ntype = "sphere"\npos = [0, 0, 0.1]\nradius = 0.02\n', "held"),
    ('[[allow]]\nlink = "panda_thumb"\nobstacle = "back"\n', "allow"),
    ('[[allow]]\nlink = "gripper"\nobstacle = "lamp"\n', "allow[0].obstacle"),
])
def test_a_suite_with_bad_cell_tables_is_refused_naming_the_field(tmp_path, extra, field):
    from manip_planner.suite import SuiteFileError, load_suite

    f = tmp_path / "s.toml"
    f.write_text(_suite_text(extra))
    with pytest.raises(SuiteFileError) as e:
        load_suite(f)
    assert e.value.field == field and str(f) in str(e.value)


def test_the_cli_plans_a_cage_grasp_goal_with_allow_goal_contact(capsys):
    from manip_planner.cli import main

    args = ["plan", "--mbm", str(MBM / "cage.json"), "--problem", "2", "--playback", "none", "--time-limit", "10"]
    assert main(args) == 3  # the goal touches the cube: in collision
    assert "Cube1" in capsys.readouterr().out
    assert main(args + ["--allow-goal-contact", "0.5"]) == 0
    assert "solved" in capsys.readouterr().out
    assert main(args + ["--allow-goal-contact", "-1"]) == 2
    assert "within" in capsys.readouterr().err


def test_playback_counts_allowed_contacts_apart_from_collisions():
    """A cage grasp goal executed: the fingers' contact with the cube near the goal is allowed (counted apart);
    the same motion in the scene without the rule is a collision."""
    import dataclasses

    from manip_planner.api import plan_mbm
    from manip_planner.execution.playback import KinematicPlayback, Player

    out = plan_mbm(MBM / "cage.json", 2, seed=0, time_limit=10.0, playback=KinematicPlayback(), goal_contact=0.5)
    assert out.result.solved and out.playback is not None
    report = out.playback
    assert report.obstacle_contacts == 0 and report.collision_free
    assert report.allowed_contacts > 0
    assert any(c.allowed and "Cube1" in (c.geom1 + c.geom2) for c in report.contacts)
    assert all(c.allowed for c in report.contacts if c.with_obstacle)
    bare = dataclasses.replace(out.scene, allowed=())
    strict = Player(out.robot, bare, KinematicPlayback()).play(out.trajectory)
    assert strict.obstacle_contacts == report.allowed_contacts and strict.allowed_contacts == 0
    assert not strict.collision_free
