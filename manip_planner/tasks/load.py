"""Task files (TOML), beside scenes and suites; every value checked before any work.

Format (``tasks/pick_place.toml`` is an example)::

    name = "pick parcel"            # optional
    robot = "panda"                 # a robot name or description path
    scene = "pick_place"            # a scene name, or a path relative to this file
    start = "home"                  # a configuration name or joint values (rad)
    padding = 0.003                 # optional, m
    seed = 0                        # optional: stage i plans with seed + i

    [[stages]]
    kind = "move"                   # move | cartesian | attach | detach
    name = "pre-grasp"              # unique
    goal = "pre_grasp"              # move: a configuration or named pose, or joint values
    # goal_pose = { position = [x, y, z], quat_wxyz = [w, x, y, z] }   (instead of goal)
    time_limit = 5.0                # move: s (optional)
    planner = "apf-rrt-connect"     # move (optional)
    allow = ["parcel"]              # move, cartesian: obstacles the gripper may touch (optional)

    [[stages]]
    kind = "cartesian"
    name = "approach"
    move = "dz=0.08"                # dx dy dz (m), rx ry rz (rad)
    axes = "tool"                   # world (default) | tool
    frame = "panda_hand_tcp"        # optional (default: the end effector)

    [[stages]]
    kind = "attach"                 # attach: object (an obstacle of the scene), link (default panda_hand)
    name = "grasp"
    object = "parcel"
    link = "panda_hand"

    [[stages]]
    kind = "detach"                 # detach: object (the held object's name)
    name = "release"
    object = "parcel"
"""

from __future__ import annotations

from pathlib import Path

from manip_planner.data import Fields, check_input_file, read_toml, resolve
from manip_planner.errors import InvalidParameterError, SceneFileError
from manip_planner.query.goals import DEFAULT_ORIENTATION_TOLERANCE, DEFAULT_POSITION_TOLERANCE, PoseGoal
from manip_planner.tasks.spec import STAGE_KINDS, AttachStage, CartesianStage, DetachStage, MoveStage, Stage, Task

_KEYS = {
    "move": ("kind", "name", "goal", "goal_pose", "time_limit", "planner", "allow"),
    "cartesian": ("kind", "name", "move", "axes", "frame", "allow"),
    "attach": ("kind", "name", "object", "link"),
    "detach": ("kind", "name", "object"),
}


def _configuration(f: Fields, key: str) -> object:
    value = f.get(key)
    if isinstance(value, str):
        return value
    return f.vector(key)


def _stage(f: Fields) -> Stage:
    kind = f.text("kind")
    if kind not in STAGE_KINDS:
        raise f.error("kind", f"must be one of {', '.join(STAGE_KINDS)}, got {kind!r}")
    f.only(*_KEYS[kind])
    name = f.text("name")
    raw = f.get("allow", []) if kind in ("move", "cartesian") else []
    if not isinstance(raw, list) or not all(isinstance(a, str) for a in raw):
        raise f.error("allow", "must be a list of obstacle names")
    allow = tuple(str(a) for a in raw)
    if kind == "move":
        if f.has("goal") == f.has("goal_pose"):
            raise f.error(
                "goal", "give goal (a configuration or named pose, or joint values) or goal_pose, one of them"
            )
        if f.has("goal"):
            goal = _configuration(f, "goal")
        else:
            g = f.sub("goal_pose").only("position", "quat_wxyz", "position_tolerance", "orientation_tolerance")
            p = g.vector("position", 3)
            w = g.vector("quat_wxyz", 4, [1.0, 0.0, 0.0, 0.0])
            goal = PoseGoal(
                (p[0], p[1], p[2]),
                (w[0], w[1], w[2], w[3]),
                position_tolerance=g.number("position_tolerance", DEFAULT_POSITION_TOLERANCE, positive=True),
                orientation_tolerance=g.number("orientation_tolerance", DEFAULT_ORIENTATION_TOLERANCE, positive=True),
            )
        return MoveStage(
            name, goal, f.text("planner", "apf-rrt-connect"), f.number("time_limit", 5.0, positive=True), allow
        )
    if kind == "cartesian":
        frame = f.text("frame") if f.has("frame") else None
        return CartesianStage(name, f.text("move"), f.text("axes", "world"), frame, allow)
    if kind == "attach":
        return AttachStage(name, f.text("object"), f.text("link", "panda_hand"))
    return DetachStage(name, f.text("object"))


def load_task(path: str | Path) -> Task:
    """Read a task file (a path, or the name of a file in ``tasks/``).

    Raises:
        SceneFileError: a malformed file; the message names the file and the field (``stages[2].move`` ...).
        UnknownNameError / MissingFileError: no such task (the shipped ones are listed).
    """
    p = resolve("tasks", path)
    check_input_file(p)
    top = Fields(read_toml(p), p).only("name", "robot", "scene", "start", "padding", "seed", "stages")
    scene = top.text("scene")
    local = p.parent / scene
    if scene.endswith((".toml", ".xml")) and local.is_file():
        scene = str(local)
    seed = top.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise top.error("seed", f"must be an integer >= 0, got {seed!r}")
    stages = [_stage(s) for s in top.tables("stages", max_items=200)]
    if not stages:
        raise top.error("stages", "is missing or empty: a task needs at least one [[stages]] table")
    try:
        return Task(
            top.text("robot", "panda"),
            scene,
            _configuration(top, "start") if top.has("start") else "home",
            tuple(stages),
            top.number("padding") if top.has("padding") else None,
            seed,
            top.text("name", p.stem),
            source=str(p),
        )
    except InvalidParameterError as exc:
        raise SceneFileError(p, "stages", str(exc)) from None


__all__ = ["load_task"]
