"""RoboPlan's RRT-Connect (and its path shortcutter) as a reference planner on an arm space.

RoboPlan (PyPI ``roboplan``; C++ on Pinocchio and coal, with Python bindings) plans with its own collision
checker, as raw OMPL does with its own motion validator: a RoboPlan ``Scene`` built once per arm space
(:func:`roboplan_scene`) from

* the robot's prepared URDF (:attr:`Robot.urdf_xml`: the fixed joints baked in, so the scene's joints are
  exactly the arm's, in state order) and an SRDF written here that keeps exactly the robot's checked self pairs
  (:attr:`Robot.self_pairs`: every other link pair disabled);
* the space's obstacles (boxes, cylinders, spheres, capsules) grown by the space's padding: a box's half sizes,
  a cylinder's radius and half length, a sphere's or a capsule's radius (each a superset of the obstacle's
  padding ball sum); pairs of obstacles are not checked. Meshes, planes, held objects and allowed contacts
  have no RoboPlan counterpart here: such a space raises :class:`~manip_planner.errors.InvalidParameterError`.

Its motions are checked every ``space.resolution`` (rad) of joint-space distance
(``collision_check_step_size``), the step our planners check at. Success is judged by the benchmark's
independent check, the same for every planner (:func:`manip_planner.bench.metrics.evaluate`).

One RoboPlan plan gives up to two measured variants (:data:`VARIANTS`):

``roboplan-rrtconnect``
    RRT-Connect's raw path.
``roboplan-rrtconnect-shortcut``
    The raw path after RoboPlan's ``PathShortcutter`` (its defaults: 100 iterations), in the benchmark's
    ``simplify`` / ``simplified`` columns, as OMPL's ``PathSimplifier`` is.

Clock: the plan time covers ``RRT.plan`` (its own start and goal checks included) up to the path in hand; the
scene and planner construction is set-up, recorded apart as ``settings["setup_s"]`` (the scene is built once
per space and reused). The time limit is RoboPlan's ``max_planning_time``; the node cap is lifted (10^6) so the
clock, not the tree size, ends a failed plan, as for the other planners. ``RRT.setRngSeed`` seeds a run.
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from manip_planner.bench.ompl_adapter import Outcome
from manip_planner.errors import InvalidParameterError, MissingExtraError
from manip_planner.extras import install_hint, is_importable
from manip_planner.query.result import CheckCounts, Status
from manip_planner.rotations import quat_to_matrix

RAW, SHORTCUT = "roboplan-rrtconnect", "roboplan-rrtconnect-shortcut"
#: The measured RoboPlan variants, in report order.
VARIANTS = (RAW, SHORTCUT)
#: RoboPlan's planning group written into the SRDF: the arm's joints.
GROUP = "arm"
#: Node cap of a plan (both trees): high enough that the time limit ends a failed plan.
MAX_NODES = 1_000_000
#: Shapes of the scene that the RoboPlan scene reproduces.
SUPPORTED_SHAPES = ("box", "cylinder", "sphere", "capsule")


class RoboPlanUnavailableError(MissingExtraError):
    """RoboPlan's Python bindings are not installed (they come with the ``bench`` extra)."""


INSTALL_HINT = f"install the bench extra: {install_hint('bench')} (PyPI package roboplan>=0.7)"


def roboplan_available() -> bool:
    """True when ``import roboplan.rrt`` would find the bindings (nothing is imported)."""
    return is_importable("roboplan")


def _require():
    try:
        from roboplan import core, rrt
    except ImportError as exc:
        raise RoboPlanUnavailableError(
            f"the RoboPlan planners need RoboPlan's bindings ({exc}); {INSTALL_HINT}"
        ) from None
    return core, rrt


def srdf_for(robot) -> str:
    """An SRDF for RoboPlan: the group :data:`GROUP` of the arm joints, and every link pair that the robot does not
    check (:attr:`Robot.self_pairs`) disabled."""
    checked = {frozenset(p) for p in robot.self_pairs}
    frames = sorted({f.name for f in robot.model.frames if f.type == pin.FrameType.BODY})
    lines = [f'<robot name="{robot.name}">', f'  <group name="{GROUP}">']
    lines += [f'    <joint name="{j}"/>' for j in robot.joint_names]
    lines.append("  </group>")
    for i, a in enumerate(frames):
        for b in frames[i + 1 :]:
            if frozenset((a, b)) not in checked:
                lines.append(f'  <disable_collisions link1="{a}" link2="{b}" reason="not checked"/>')
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _pose(pos, quat_wxyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(quat_wxyz)
    T[:3, 3] = pos
    return np.asfortranarray(T)


_SCENES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def roboplan_scene(space):
    """The RoboPlan ``Scene`` of an arm space (robot, obstacles grown by ``space.padding``), built once per space.

    Raises:
        RoboPlanUnavailableError: RoboPlan is not installed.
        InvalidParameterError: the space has something RoboPlan's scene does not reproduce here (a mesh or plane
            obstacle, a held object, allowed contacts), or is not an arm space.
    """
    core, _ = _require()
    if space in _SCENES:
        return _SCENES[space]
    robot, scene = getattr(space, "robot", None), getattr(space, "scene", None)
    if robot is None or scene is None:
        raise InvalidParameterError(f"the RoboPlan planners need an arm space, not {type(space).__name__}")
    if scene.held or scene.allowed:
        raise InvalidParameterError("the RoboPlan planners do not model held objects or allowed contacts")
    bad = sorted({o.type for o in scene.obstacles if o.type not in SUPPORTED_SHAPES})
    if bad:
        raise InvalidParameterError(
            f"the RoboPlan planners support {', '.join(SUPPORTED_SHAPES)} obstacles; this scene has {', '.join(bad)}"
        )
    pad = float(space.padding)
    desc = core.loadUrdfSceneDescriptionFromXml(robot.urdf_xml, [])
    rp = core.Scene(f"{robot.name}-{scene.name}", desc)
    rp.importSrdf(srdf_for(robot))
    color = np.array([0.5, 0.5, 0.5, 1.0])
    names: list[str] = []
    for k, o in enumerate(scene.obstacles):
        T, name = _pose(o.pos, o.quat_wxyz), f"obstacle_{k}"
        names.append(name)
        if o.type == "box":
            hx, hy, hz = (2.0 * (h + pad) for h in o.half_extents)
            rp.addBoxGeometry(name, "universe", core.Box(hx, hy, hz), T, color)
        elif o.type == "cylinder":
            rp.addCylinderGeometry(name, "universe", core.Cylinder(o.radius + pad, o.length + 2.0 * pad), T, color)
        elif o.type == "sphere":
            rp.addSphereGeometry(name, "universe", core.Sphere(o.radius + pad), T, color)
        else:  # a capsule: its cylinder part and its two end spheres
            rp.addCylinderGeometry(name, "universe", core.Cylinder(o.radius + pad, o.length), T, color)
            for sign in (-1.0, 1.0):
                Te = T.copy()
                Te[:3, 3] = T[:3, 3] + sign * 0.5 * o.length * T[:3, 2]
                names.append(f"{name}_{int(sign)}")
                rp.addSphereGeometry(names[-1], "universe", core.Sphere(o.radius + pad), Te, color)
    if len(names) > 1:  # obstacles never move: RoboPlan would check them against each other
        rp.setCollisions([(a, b) for i, a in enumerate(names) for b in names[i + 1 :]], False)
    _SCENES[space] = rp
    return rp


def run_roboplan(
    space,
    start: np.ndarray,
    goal: np.ndarray,
    seed: int,
    time_limit: float,
    variants: Sequence[str] = VARIANTS,
    planner_range: float | None = None,
) -> list[Outcome]:
    """Plan once with RoboPlan's RRT-Connect and return one :class:`Outcome` per requested variant.

    Args:
        space: an arm space (its robot, obstacles, padding and resolution build the RoboPlan scene).
        start, goal: the query (validated ``(dof,)`` arrays, rad).
        seed: the run's seed (``RRT.setRngSeed``; the shortcutter's seed too).
        time_limit: s for planning (``max_planning_time``) plus the shortcut.
        variants: which of :data:`VARIANTS` to report.
        planner_range: RRT's ``max_connection_distance`` (rad); ``None`` keeps RoboPlan's default (3.0).

    Raises:
        RoboPlanUnavailableError, InvalidParameterError: see :func:`roboplan_scene`; unknown variants.
    """
    core, rrt = _require()
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise InvalidParameterError(f"unknown RoboPlan variants {unknown}; valid: {', '.join(VARIANTS)}")
    t0 = time.perf_counter()
    scene = roboplan_scene(space)
    opts = rrt.RRTOptions()
    opts.group_name = GROUP
    opts.rrt_connect = True
    opts.max_nodes = MAX_NODES
    opts.collision_check_step_size = float(space.resolution)
    opts.max_planning_time = float(time_limit)
    if planner_range is not None:
        opts.max_connection_distance = float(planner_range)
    planner = rrt.RRT(scene, opts)
    planner.setRngSeed(int(seed) % 0x7FFFFFFF)
    names = list(space.robot.joint_names)
    q0 = core.JointConfiguration(names, np.asarray(start, dtype=float))
    q1 = core.JointConfiguration(names, np.asarray(goal, dtype=float))
    setup = time.perf_counter() - t0
    status, message, raw = Status.SOLVED, "", None
    t1 = time.perf_counter()
    try:
        path = planner.plan(q0, q1)
        raw = np.array([np.asarray(p, dtype=float) for p in path.positions])
    except RuntimeError as exc:
        text = str(exc)
        status = Status.INVALID_START if "Start" in text else Status.INVALID_GOAL if "Goal" in text else Status.TIMEOUT
        message = f"RoboPlan: {text}"
    plan_time = time.perf_counter() - t1
    settings = {"range": float(opts.max_connection_distance), "resolution": float(space.resolution),
                "padding": float(space.padding), "setup_s": round(setup, 6)}
    out: dict[str, Outcome] = {}
    for variant in variants:
        o = Outcome(variant, status=status.value, message=message, extra={"settings": dict(settings)})
        o.stage_times["plan"], o.stage_counts["plan"] = plan_time, CheckCounts()
        if raw is not None:
            o.paths["raw"] = raw
            o.path = raw
        out[variant] = o
    if raw is not None and SHORTCUT in out:
        o = out[SHORTCUT]
        t2 = time.perf_counter()
        shortcutter = core.PathShortcutter(
            scene, core.PathShortcuttingOptions(group_name=GROUP, max_step_size=float(space.resolution),
                                                seed=int(seed) % 0x7FFFFFFF)
        )
        short = shortcutter.shortcut(path)
        o.stage_times["simplify"] = time.perf_counter() - t2  # the benchmark's columns of a reference's post-pass
        o.stage_counts["simplify"] = CheckCounts()
        o.paths["simplified"] = o.path = np.array([np.asarray(p, dtype=float) for p in short.positions])
    return [out[v] for v in VARIANTS if v in out]


__all__ = [
    "GROUP",
    "INSTALL_HINT",
    "RAW",
    "RoboPlanUnavailableError",
    "SHORTCUT",
    "VARIANTS",
    "roboplan_available",
    "roboplan_scene",
    "run_roboplan",
    "srdf_for",
]
