"""Soundness, round three (issue 22): each hole a review found, as a test that failed before its fix.

Every test here compares the planner's verdict with an oracle that does not share its code: MuJoCo loading
the user's own MJCF file, coal's distances, or the geometry written out in the test.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from manip_planner.collision.arm_checker import PROVEN, ArmValidityChecker
from manip_planner.robot.loader import load_robot
from manip_planner.scene.scene import load_scene

PANDA = load_robot("panda")


# ----------------------------------------------------------------------------- hole 1: MJCF planes
PLANE_CELL = """<mujoco model="plane_cell">
  <include file="panda.xml"/>
  <worldbody>
    <geom name="small_floor" type="plane" size="0.3 0.3 0.1" pos="0 0 -0.15"/>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def plane_cell(tmp_path_factory):
    """An MJCF cell: the Panda (MuJoCo's MJCF of its prepared URDF) and a plane drawn 0.6 m wide, 15 cm below it."""
    folder = tmp_path_factory.mktemp("plane")
    mujoco.mj_saveLastXML(str(folder / "panda.xml"), mujoco.MjModel.from_xml_string(PANDA.mujoco_urdf()))
    (folder / "cell.xml").write_text(PLANE_CELL)
    return folder / "cell.xml"


def _below_plane(model, data, adr, q) -> bool:
    """MuJoCo loading the cell itself: does some robot geom touch the plane (an infinite half-space) at ``q``?"""
    data.qpos[adr] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    return any(d < 0 for d in data.contact.dist[: data.ncon])


def test_an_mjcf_plane_blocks_the_whole_half_space_behind_it(plane_cell):
    """MuJoCo collides a plane as a half-space whatever its drawn size: no state we call valid may put a
    link behind it, also far outside the drawn 0.6 m square (that was 8 of 5,570 valid states before)."""
    model = mujoco.MjModel.from_xml_path(str(plane_cell))
    data = mujoco.MjData(model)
    plane = model.geom("small_floor").id
    links = set(PANDA.links) - set(PANDA.static_links)
    for g in range(model.ngeom):  # robot geoms against the plane only
        robot_geom = model.body(model.geom_bodyid[g]).name in links
        model.geom_contype[g], model.geom_conaffinity[g] = (1, 0) if robot_geom else (0, 1) if g == plane else (0, 0)
    adr = np.array([model.jnt_qposadr[model.joint(n).id] for n in PANDA.joint_names])
    checker = ArmValidityChecker(PANDA, load_scene(plane_cell))
    Q = np.random.default_rng(22).uniform(PANDA.lower, PANDA.upper, (6000, PANDA.dof))
    valid = checker.are_valid(Q)
    behind = np.array([_below_plane(model, data, adr, q) for q in Q])
    assert behind.sum() > 100  # the sample does reach behind the plane, inside and outside its drawn square
    assert not np.any(valid & behind), np.flatnonzero(valid & behind)[:5]


# ----------------------------------------------------------------------------- hole 2: two held objects
def _two_held_space():
    """A rod in the hand and a bar on the elbow (link 3): MuJoCo collides the two (different links)."""
    import dataclasses

    from manip_planner.scene.cell import HeldObject
    from manip_planner.scene.scene import Obstacle, Scene
    from manip_planner.spaces.arm import ArmSpace

    scene = dataclasses.replace(Scene("empty"), held=(
        HeldObject(Obstacle.box((0.0, 0.0, 0.15), (0.03, 0.03, 0.1)), "panda_hand", name="rod"),
        HeldObject(Obstacle.box((0.0, 0.0, 0.0), (0.25, 0.04, 0.04)), "panda_link3", name="bar")))
    return ArmSpace(PANDA, scene)


def _held_pair_touches(checker, q) -> bool:
    names = [c.geom1 + " " + c.geom2 for c in checker.narrow.contacts(q)]
    return any("held object 0" in n and "held object 1" in n for n in names)


def test_two_held_objects_on_different_links_are_checked_against_each_other():
    """MuJoCo collides two held objects carried by different links; no state we call valid (broad phase
    clear or not) may have them touching, and no certified motion may pass through such a state."""
    space = _two_held_space()
    ch = space.checker
    Q = np.random.default_rng(1).uniform(PANDA.lower, PANDA.upper, (6000, PANDA.dof))
    valid = ch.are_valid(Q)
    touching = np.array([_held_pair_touches(ch, q) for q in Q])
    assert touching.sum() > 50
    states_ok = not np.any(valid & touching)
    # certification: a motion between two states free by MuJoCo through a held-held contact is never proven
    rng = np.random.default_rng(2)
    crossings = proven = 0
    for qm in Q[touching & np.array([_only_held(ch, q) for q in Q])]:
        for _ in range(60):
            dq = rng.normal(size=PANDA.dof)
            dq *= 0.4 / np.linalg.norm(dq)
            q0, q1 = qm - dq, qm + dq
            if ch.narrow.is_free(q0) and ch.narrow.is_free(q1) and np.all(np.abs(q0 - q1) < 1):
                crossings += 1
                proven += ch.certify(q0, q1, ch.speed_profile(q1 - q0), 1e-7, 4096) == PROVEN
                break
    assert crossings >= 8 and proven == 0 and states_ok, (crossings, proven, int(np.sum(valid & touching)))


def _only_held(checker, q) -> bool:
    """Every contact at ``q`` is the held-held pair."""
    names = [c.geom1 + " " + c.geom2 for c in checker.narrow.contacts(q)]
    return all("held object 0" in n and "held object 1" in n for n in names)


# ----------------------------------------------------------------------------- hole 4: prismatic joints
SLIDER_ARM = """<mujoco model="slider">
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom name="base_geom" type="cylinder" size="0.06 0.04" pos="0 0 0.04"/>
      <body name="turret" pos="0 0 0.08">
        <joint name="turn" axis="0 0 1" range="-3 3"/>
        <geom name="turret_geom" type="box" size="0.05 0.05 0.05"/>
        <body name="carriage" pos="0.1 0 0">
          <joint name="slide" type="slide" axis="1 0 0" range="0 1.2"/>
          <geom name="carriage_geom" type="box" size="0.04 0.04 0.04"/>
          <body name="wrist" pos="0.1 0 0">
            <joint name="bend" axis="0 1 0" range="-1.5 1.5"/>
            <geom name="wrist_geom" type="box" size="0.08 0.02 0.02" pos="0.08 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def slider_arm(tmp_path_factory):
    """A revolute turret carrying a 1.2 m prismatic slide carrying a revolute wrist."""
    folder = tmp_path_factory.mktemp("slider")
    (folder / "slider.xml").write_text(SLIDER_ARM)
    (folder / "slider.toml").write_text("""name = "slider"
mjcf = "slider.xml"
arm_joints = ["turn", "slide", "bend"]
end_effector = "wrist"
acceleration_limits = [3, 3, 3]
velocity_limits = [1.5, 0.5, 2.0]
[configurations]
home = [0.0, 0.2, 0.0]
""")
    return load_robot(folder / "slider.toml")


def test_the_chain_speed_bound_holds_with_a_prismatic_joint_below_a_revolute_one(slider_arm):
    """The chain bound (m per unit of motion, every point of a link, over any motion) is at least the speed of
    every covering sphere's centre, measured by finite differences of its position (the lever arm of the turret
    includes the slide's travel)."""
    from manip_planner.collision.broadphase.model import SphereBroadPhase
    from manip_planner.scene.scene import Scene

    robot = slider_arm
    try:
        bp = SphereBroadPhase(robot, Scene("empty"))
    except Exception as exc:  # refusing such a chain with a typed error is sound too
        from manip_planner.errors import ManipPlannerError

        assert isinstance(exc, ManipPlannerError), exc
        return
    rng = np.random.default_rng(4)
    link_of_sphere = np.array([bp.link_of_geom[int(g)] for g in bp.sphere_geom])
    worst = 0.0
    for _ in range(300):
        q = rng.uniform(robot.lower, robot.upper)
        u = rng.normal(size=robot.dof)
        u /= np.linalg.norm(u)
        h = 1e-6
        speed = np.linalg.norm(bp.sphere_centres(q + h * u) - bp.sphere_centres(q), axis=1) / h
        bound = bp.speed_profile(u)[link_of_sphere]
        worst = max(worst, float(np.max(speed / np.maximum(bound, 1e-12))))
    assert worst <= 1.0 + 1e-4, worst


# ----------------------------------------------------------------------------- hole 6: mesh box pad
def test_the_broad_phase_box_of_a_mesh_holds_mujocos_vertices_far_from_its_frame():
    """MuJoCo stores mesh vertices in single precision, so their rounding grows with the coordinates: the box
    that stands for a mesh must hold every vertex MuJoCo collides, also for a mesh whose vertices lie 200 m from
    its frame's origin (the frame moved back near the robot)."""
    from manip_planner.collision.broadphase.model import pack_scene
    from manip_planner.collision.mujoco import CollisionChecker
    from manip_planner.scene.scene import Obstacle, Scene

    rng = np.random.default_rng(6)
    offset = np.array([200.0, -150.0, 120.0])
    obstacles = []
    for i in range(20):
        verts = offset + rng.uniform(-0.1, 0.1, (12, 3))
        obstacles.append(Obstacle.mesh(tuple(0.5 * rng.uniform(-1, 1, 3) - offset), verts.tolist(), name=f"m{i}"))
    scene = Scene.from_primitives(obstacles)
    code, R, p, size, _ = pack_scene(scene)
    ch = CollisionChecker(PANDA, scene, self_collision=False)
    m, d = ch.model, ch.data
    mujoco.mj_kinematics(m, d)
    worst = -np.inf
    for g in np.flatnonzero(ch.index.obstacle_index >= 0):
        o = int(ch.index.obstacle_index[g])
        mesh = m.geom_dataid[g]
        a, n = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        world = d.geom_xpos[g] + np.asarray(m.mesh_vert[a : a + n], dtype=float) @ d.geom_xmat[g].reshape(3, 3).T
        local = (world - p[o]) @ R[o]  # in the box's frame
        worst = max(worst, float(np.max(np.abs(local) - size[o])))
    assert worst <= 0.0, worst


# ----------------------------------------------------------------------------- hole 3: non-moving links per piece
def test_links_that_do_not_move_are_checked_on_every_piece_of_a_scoped_motion():
    """The elbow rests in a post, allowed near two configurations that differ only in the last joint. A motion
    from one to the other moves the wrist alone; between the two scopes the elbow's contact is not allowed, so
    the motion collides there and must not be proven (each piece's start is valid only under its own mask)."""

    from manip_planner.scene.scene import Obstacle, Scene
    from manip_planner.spaces.arm import ArmSpace

    qa = np.array(PANDA.configurations["home"], dtype=float)
    qb = qa.copy()
    qb[6] = qa[6] - 1.5 if qa[6] - 1.5 > PANDA.lower[6] else qa[6] + 1.5
    elbow, _ = PANDA.link_poses(qa)["panda_link4"]
    scene = Scene.from_primitives([Obstacle.box(tuple(elbow), (0.03, 0.03, 0.03), name="post")],
                                  configurations={"panda": {"a": tuple(qa), "b": tuple(qb)}})
    scene = scene.allow("arm", "post", near="a", within=0.3).allow("arm", "post", near="b", within=0.3)
    space = ArmSpace(PANDA, scene)
    ch = space.checker
    mid = 0.5 * (qa + qb)
    assert space.is_valid(qa) and space.is_valid(qb) and not space.is_valid(mid)
    assert ch.certify(qa, qb, ch.speed_profile(qb - qa), 1e-7, 4096) != PROVEN
    assert not space.is_motion_valid(qa, qb)


# ----------------------------------------------------------------------------- hole 7: loud verification
class _CornerCutter:
    """A post-processing pass that cuts straight through the shelf (a path the fine check must refuse)."""

    stage = "cut"

    def apply(self, space, path, clock):
        return np.array([path[0], path[-1]])


def test_a_stage_path_that_fails_verification_is_reported_in_a_field_not_only_the_message():
    from manip_planner import solve
    from manip_planner.postprocess.pipeline import Pipeline
    from manip_planner.spaces.arm import ArmSpace

    space = ArmSpace(PANDA, load_scene("shelf"))
    start, goal = space.configuration("home"), space.configuration("mid_right")
    assert not space.is_motion_valid(start, goal)  # the straight cut is not free
    r = solve(space, start, goal, "apf-rrt-connect", Pipeline((_CornerCutter(),)), seed=0)
    assert r.solved and r.verified
    assert r.verification_fallbacks == ("cut",)
    assert r.path is r.paths["raw"]
    assert r.summary()["verification_fallbacks"] == ["cut"]
    clean = solve(space, start, goal, "apf-rrt-connect", seed=0)
    assert clean.solved and clean.verification_fallbacks == ()


def test_a_departure_that_fails_verification_is_verification_failed_without_a_path(monkeypatch):
    """The branch that catches a departure failing the fine check (it is certified, so the fault is put in):
    the result is VERIFICATION_FAILED, carries no path, and names the departure in a field."""
    from manip_planner import Budget, solve
    from manip_planner.query import departure
    from manip_planner.query.result import Status
    from manip_planner.spaces.arm import ArmSpace

    space = ArmSpace(PANDA, load_scene("shelf"), padding=0.03)
    start, goal = space.configuration("home"), space.configuration("mid_right")
    assert space.with_padding(0.0).is_valid(goal) and not space.is_valid(goal), "the goal must lie in the padding"
    assert space.is_valid(start)
    budget = Budget(time_limit=60.0)  # room for a loaded machine: the test is about the result, not the time
    ok = solve(space, start, goal, "apf-rrt-connect", seed=0, budget=budget)
    assert ok.solved and ok.verification_fallbacks == (), ok.message
    monkeypatch.setattr(departure, "departure_passes", lambda space, dep, resolution: False)
    r = solve(space, start, goal, "apf-rrt-connect", seed=0, budget=budget)
    assert r.status is Status.VERIFICATION_FAILED and r.path is None and not r.verified
    assert "departure" in r.message and r.verification_fallbacks == ("goal departure",)


# ----------------------------------------------------------------------------- hole 5: GJK's tolerance
def _reference_distances(checker_model_owner, q, robot_geoms, obstacle_geoms):
    """Converged distances (MuJoCo at 500 iterations and a 1e-12 tolerance) of every robot / obstacle pair, m."""
    m, d = checker_model_owner.model, checker_model_owner.data
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    ft = np.zeros(6)
    return min(mujoco.mj_geomDistance(m, d, g, o, 0.5, ft) for g in robot_geoms for o in obstacle_geoms)


def test_every_collision_model_states_its_gjk_settings():
    """MuJoCo's ccd_tolerance and ccd_iterations are set on purpose, not left to MuJoCo's defaults: the tight ones
    on the checker whose verdicts count, the field's own stated ones on the APF's margin model."""
    from manip_planner.collision.distance_bound import (
        CCD_ITERATIONS,
        CCD_TOLERANCE,
        FIELD_CCD_ITERATIONS,
        FIELD_CCD_TOLERANCE,
    )
    from manip_planner.collision.mujoco import CollisionChecker, ProximityModel
    from manip_planner.scene.scene import load_scene as scene_by_name

    shelf = scene_by_name("shelf")
    m = CollisionChecker(PANDA, shelf).model
    assert (m.opt.ccd_tolerance, m.opt.ccd_iterations) == (CCD_TOLERANCE, CCD_ITERATIONS)
    m = ProximityModel(PANDA, shelf, radius=0.05).model
    assert (m.opt.ccd_tolerance, m.opt.ccd_iterations) == (FIELD_CCD_TOLERANCE, FIELD_CCD_ITERATIONS)


def test_a_gjk_that_stops_early_never_makes_a_state_valid_at_the_padding():
    """With MuJoCo's GJK cut to 3 iterations (it then over-states distances, by up to centimetres), the checker at a
    3 mm padding still calls no state valid whose converged distance is below the padding (today its exact
    distances are the compiled GJK's dual lower bound, which states its own bound)."""
    import sys
    from pathlib import Path

    from manip_planner.collision.mujoco import CollisionChecker
    from manip_planner.scene.scene import load_mbm_problem
    from manip_planner.spaces.arm import ArmSpace

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from arm_support import MBM

    prob = load_mbm_problem(MBM / "table_pick.json", 2)
    space = ArmSpace(PANDA, prob.scene, padding=0.003)
    ch = space.checker
    ch.narrow.model.opt.ccd_iterations = 3
    ref = CollisionChecker(PANDA, prob.scene, self_collision=False)
    ref.model.opt.ccd_iterations, ref.model.opt.ccd_tolerance = 500, 1e-12
    idx = ref.index
    robot_geoms = [g for g in range(ref.model.ngeom) if idx.link_index[g] >= 0
                   and PANDA.links[int(idx.link_index[g])] not in PANDA.static_links]
    obstacle_geoms = [g for g in range(ref.model.ngeom) if idx.obstacle_index[g] >= 0]
    rng = np.random.default_rng(9)
    s, g = np.array(prob.start), np.array(prob.goal)
    wrong = near = 0
    for _ in range(300):  # pairs of a free and a colliding state, bisected to states 0-3 mm from the obstacles
        a = np.clip(s + rng.random() * (g - s) + rng.normal(0, 0.3, 7), PANDA.lower, PANDA.upper)
        b = np.clip(a + rng.normal(0, 0.3, 7), PANDA.lower, PANDA.upper)
        if not ref.is_free(a) or ref.is_free(b):
            continue
        for _ in range(30):
            mid = 0.5 * (a + b)
            if ref.is_free(mid) and _reference_distances(ref, mid, robot_geoms, obstacle_geoms) >= 0.003:
                a = mid
            elif ref.is_free(mid):
                near += 1
                wrong += ch.is_valid(mid)
                break
            else:
                b = mid
    assert near > 30 and wrong == 0, (near, wrong)
