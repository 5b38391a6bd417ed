"""Arm scenes: obstacles (boxes, cylinders, spheres, capsules, convex meshes) and named configurations.

Four sources give a :class:`Scene`:

* a TOML file in ``scenes/`` with ``kind = "arm"`` (:func:`load_scene`);
* an MJCF file (``load_scene("cell.xml")``): its static geoms (:mod:`manip_planner.scene.mjcf`);
* one problem of a MotionBenchMaker JSON file (:func:`load_mbm_problem`);
* a list of primitives built in Python (:meth:`Scene.from_primitives`).

Scene file format (lengths in m, angles in rad, world frame = the robot's base frame)::

    kind = "arm"
    description = "free text"

    [[obstacles]]
    name = "table_top"          # optional; need not be unique
    type = "box"                # "box", "cylinder", "sphere", "capsule" or "mesh"
    pos = [x, y, z]             # centre
    quat_wxyz = [w, x, y, z]    # optional orientation, default identity; normalised on load
    half_extents = [hx, hy, hz] # box only, each > 0
    radius = r                  # cylinder and sphere, > 0
    length = l                  # cylinder and capsule: full length along the local z axis, > 0
                                # (a capsule's cylinder part; its caps add r at each end)
    vertices = [[x, y, z], ...] # mesh only: points in the obstacle's frame (m); the obstacle is
                                # their convex hull (MuJoCo collides a mesh through its hull)

    [configurations.panda]      # named configurations, per robot (rad, the robot's arm joints)
    start_low = [q1, ..., q7]

    [poses.panda]               # optional: named end-effector goals, per robot (m, rad, world frame)
    above_table = { position = [x, y, z], quat_wxyz = [w, x, y, z] }
    # optional keys: frame (a frame of the robot; default its end effector),
    # position_tolerance (m, default 0.001), orientation_tolerance (rad, default 0.01);
    # without quat_wxyz the goal is a position (any orientation). A pose name may be
    # given wherever a goal configuration name is (plan(), --goal, suites).

    [queries]                   # optional: standard start/goal pairs, per robot
    panda = [["home", "start_low"], ...]

    [[allow]]                   # optional: allowed contacts (see manip_planner.scene.cell)
    link = "gripper"            # a link, a group ("gripper", "arm") or a held object's name
    obstacle = "cube"           # every obstacle of this name
    near = "goal"               # optional, with within: only within `within` rad of this configuration
    within = 0.3

    [[held]]                    # optional: a primitive held by a link (see manip_planner.scene.cell)
    link = "panda_hand"         # the carrying link
    type = "box"                # the obstacle fields; pos / quat_wxyz in the link's body frame
    pos = [0.0, 0.0, 0.15]
    half_extents = [0.03, 0.03, 0.03]
    touch = ["panda_hand", "panda_leftfinger", "panda_rightfinger"]  # optional (default: see scene/cell.py)

The robot's own named configurations (``home`` ...) are usable in every scene.
MotionBenchMaker obstacles use the same fields (``type``, ``pos``,
``quat_wxyz``, ``half_extents``, ``radius``, ``length``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from manip_planner.scene.cell import HELD_TYPES, AllowedContact, HeldObject
from manip_planner.data import MAX_FILE_BYTES, Fields, check_input_file, data_dir, loads_json, read_toml, resolve
from manip_planner.errors import InvalidParameterError, SceneFileError, UnknownNameError, as_vec3, as_vec4
from manip_planner.query.goals import (
    DEFAULT_ORIENTATION_TOLERANCE,
    DEFAULT_POSITION_TOLERANCE,
    PoseGoal,
    PositionGoal,
)
from manip_planner.scene.obstacle import (
    MAX_EXTENT_M,
    MAX_OBSTACLES,
    SHAPES,
    SIZE_FIELDS,
    Obstacle,
    hull_vertices,
)
from manip_planner.scene.mjcf import mjcf_obstacles


@dataclass(frozen=True)
class Scene:
    """Obstacles plus named configurations.

    Attributes:
        name: label for reports.
        obstacles: the primitives.
        configurations: ``robot name -> {configuration name -> joint values (rad)}``.
        queries: ``robot name -> ((start name, goal name), ...)``: standard queries.
        description: free text.
        source: where the scene came from (file path, ``file#problem``, or ``"python"``).
        poses: ``robot name -> {pose name -> PoseGoal or PositionGoal}``: named task-space goals.
        allowed: allowed contacts (:class:`~manip_planner.scene.cell.AllowedContact`).
        held: objects held by links (:class:`~manip_planner.scene.cell.HeldObject`), in their links' frames.
    """

    name: str
    obstacles: tuple[Obstacle, ...] = ()
    configurations: Mapping[str, Mapping[str, tuple[float, ...]]] = field(default_factory=dict)
    queries: Mapping[str, tuple[tuple[str, str], ...]] = field(default_factory=dict)
    description: str = ""
    source: str = "python"
    poses: Mapping[str, Mapping[str, PoseGoal | PositionGoal]] = field(default_factory=dict)
    allowed: tuple[AllowedContact, ...] = ()
    held: tuple[HeldObject, ...] = ()

    def named_configurations(self, robot: str) -> dict[str, tuple[float, ...]]:
        """This scene's named configurations for ``robot`` (may be empty)."""
        return dict(self.configurations.get(robot, {}))

    def named_poses(self, robot: str) -> dict[str, PoseGoal | PositionGoal]:
        """This scene's named poses for ``robot`` (may be empty)."""
        return dict(self.poses.get(robot, {}))

    def allow(self, link: str, obstacle: str, *, near: str | None = None, within: float | None = None) -> "Scene":
        """A copy of this scene in which ``link`` (a link, ``"gripper"``, ``"arm"`` or a held object's name) may touch
        the obstacles named ``obstacle``; with ``near`` / ``within`` only within ``within`` rad of that named
        configuration (see :mod:`manip_planner.scene.cell`). Names are checked against the robot when a space is built.

        Raises:
            UnknownNameError: no obstacle is named ``obstacle`` (the message lists the names).
        """
        names = {o.name for o in self.obstacles if o.name}
        if obstacle not in names:
            raise UnknownNameError("obstacle of an allowed contact", obstacle, names)

        return dataclasses.replace(self, allowed=self.allowed + (AllowedContact(link, obstacle, near, within),))

    @classmethod
    def from_primitives(
        cls,
        primitives: Iterable[Obstacle | Mapping[str, object]],
        name: str = "custom",
        configurations: Mapping[str, Mapping[str, Sequence[float]]] | None = None,
        queries: Mapping[str, Sequence[tuple[str, str]]] | None = None,
        description: str = "",
    ) -> "Scene":
        """A scene from :class:`Obstacle` objects or dicts with the file format's fields.

        Raises:
            SceneFileError: a malformed primitive (the message names its index and field).
        """
        obstacles = []
        for i, p in enumerate(primitives):
            if isinstance(p, Obstacle):
                obstacles.append(p)
            else:
                obstacles.append(_obstacle(Fields(p, "<primitives>", f"obstacles[{i}]")))
        confs = {r: {k: tuple(float(x) for x in v) for k, v in c.items()} for r, c in (configurations or {}).items()}
        qs = {r: tuple((str(a), str(b)) for a, b in v) for r, v in (queries or {}).items()}
        return cls(name, tuple(obstacles), confs, qs, description, "python")


def _obstacle(f: Fields) -> Obstacle:
    """Parse one obstacle table; errors name the file and the field."""
    kind = f.text("type")
    if kind not in SHAPES:
        raise f.error("type", f"must be one of {', '.join(SHAPES)}, got {kind!r}")
    name = f.text("name", "")
    pos = f.vector("pos", 3)
    if max(abs(v) for v in pos) > MAX_EXTENT_M:
        raise f.error("pos", f"must lie within {MAX_EXTENT_M:g} m of the origin on every axis, got {pos}")
    quat = f.vector("quat_wxyz", 4, [1.0, 0.0, 0.0, 0.0])
    if sum(v * v for v in quat) < 1e-18:
        raise f.error("quat_wxyz", "must not be zero")
    vertices: tuple[tuple[float, float, float], ...] | None = None
    half_extents: tuple[float, float, float] | None = None
    scalars: dict[str, float] = {}
    for key in SIZE_FIELDS:
        if key not in SHAPES[kind]:
            if f.has(key):
                raise f.error(key, f"does not apply to a {kind} (it needs {', '.join(SHAPES[kind])})")
            continue
        if key == "vertices":
            try:
                vertices = hull_vertices(f.get(key))
            except InvalidParameterError as exc:
                raise f.error(key, str(exc)) from None
        elif key == "half_extents":
            he = f.vector(key, 3)
            if min(he) <= 0 or max(he) > MAX_EXTENT_M:
                raise f.error(key, f"must all be in (0, {MAX_EXTENT_M:g}] m, got {he}")
            half_extents = as_vec3(he)
        else:
            v = f.number(key)
            if not 0 < v <= MAX_EXTENT_M:
                raise f.error(key, f"must be in (0, {MAX_EXTENT_M:g}] m, got {v}")
            scalars[key] = v
    return Obstacle(kind, as_vec3(pos), as_vec4(quat), half_extents=half_extents, radius=scalars.get("radius"),
                    length=scalars.get("length"), name=name, vertices=vertices)


# ----------------------------------------------------------------------------- TOML scenes
def available_scenes() -> list[str]:
    """Names of the arm scenes in ``scenes/`` (files with ``kind = "arm"``)."""
    out = []
    for p in sorted(data_dir("scenes").glob("*.toml")):
        try:
            kind = read_toml(p).get("kind")
        except SceneFileError:
            continue
        if kind == "arm":
            out.append(p.stem)
    return out


def load_scene(name_or_path: str | Path) -> Scene:
    """Load an arm scene by name (``"shelf"``), path to a ``.toml`` file, or path to an MJCF ``.xml`` file
    (its static collision geoms, see :mod:`manip_planner.scene.mjcf`).

    Raises:
        UnknownNameError: no arm scene of that name (the message lists the valid names).
        SceneFileError: a malformed file; the message names the file and the field.
    """
    text = str(name_or_path)
    if text.endswith(".xml"):
        path = Path(name_or_path)
        obstacles, description = mjcf_obstacles(path)
        return Scene(path.stem, obstacles, description=description, source=str(path))
    if not text.endswith(".toml") and text not in available_scenes():
        raise UnknownNameError("scene", text, available_scenes())
    path = resolve("scenes", name_or_path)
    top = Fields(read_toml(path), path)
    kind = top.text("kind", "")
    if kind != "arm":
        raise top.error("kind", f"is {kind!r}; an arm scene file has kind = 'arm'")
    obstacles = tuple(_obstacle(f) for f in top.tables("obstacles", MAX_OBSTACLES))
    confs: dict[str, dict[str, tuple[float, ...]]] = {}
    ct = top.sub("configurations")
    for robot in ct.table:
        rt = ct.sub(robot)
        confs[robot] = {k: tuple(rt.vector(k)) for k in rt.table}
    queries: dict[str, tuple[tuple[str, str], ...]] = {}
    qt = top.sub("queries")
    for robot in qt.table:
        value = qt.get(robot)
        if not isinstance(value, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(s, str) for s in p) for p in value
        ):
            raise qt.error(robot, f"must be a list of [start, goal] name pairs, got {value!r}")
        queries[robot] = tuple((a, b) for a, b in value)
    poses: dict[str, dict[str, PoseGoal | PositionGoal]] = {}
    pt = top.sub("poses")
    for robot in pt.table:
        rt = pt.sub(robot)
        poses[robot] = {k: parse_pose(rt.sub(k)) for k in rt.table}
        clash = sorted(set(poses[robot]) & set(confs.get(robot, {})))
        if clash:
            raise pt.error(robot, f"names {clash} are both a pose and a configuration; a name must be one of them")
    allowed, held = parse_cell_sections(top, obstacles)
    return Scene(path.stem, obstacles, confs, queries, top.text("description", ""), str(path), poses, allowed, held)


def parse_cell_sections(top: Fields, obstacles: tuple[Obstacle, ...]) -> tuple[tuple[AllowedContact, ...],
                                                                             tuple[HeldObject, ...]]:
    """The ``[[allow]]`` and ``[[held]]`` tables of a scene (or suite) file; errors name the file and field."""
    allowed = tuple(_allowed(f, obstacles) for f in top.tables("allow", MAX_OBSTACLES))
    held = tuple(_held(f) for f in top.tables("held", 64))
    return allowed, held


def _allowed(f: Fields, obstacles: tuple[Obstacle, ...]) -> AllowedContact:
    """Parse one ``[[allow]]`` table; the obstacle name must exist (errors name the file and field)."""
    f.only("link", "obstacle", "near", "within")
    names = sorted({o.name for o in obstacles if o.name})
    obstacle = f.text("obstacle")
    if obstacle not in names:
        raise f.error("obstacle", f"no obstacle is named {obstacle!r}; obstacle names: {', '.join(names) or '(none)'}")
    near = f.text("near") if f.has("near") else None
    within = f.number("within") if f.has("within") else None
    if (near is None) != (within is None):
        raise f.error("within" if near is not None else "near", "near and within go together")
    if within is not None and not within > 0:
        raise f.error("within", f"must be > 0 rad, got {within}")
    return AllowedContact(f.text("link"), obstacle, near, within)


def _held(f: Fields) -> HeldObject:
    """Parse one ``[[held]]`` table: ``link``, optional ``touch``, and an obstacle's fields in the link frame."""
    touch = f.get("touch", None)
    if touch is not None and (not isinstance(touch, list) or not all(isinstance(t, str) for t in touch)):
        raise f.error("touch", f"must be a list of link names, got {touch!r}")
    link = f.text("link")

    if f.has("type") and f.get("type") not in HELD_TYPES:
        raise f.error("type", f"a held object is one of {', '.join(HELD_TYPES)}, got {f.get('type')!r}")
    shape = _obstacle(Fields({k: v for k, v in f.table.items() if k not in ("link", "touch")}, f.path, f.prefix))
    return HeldObject(shape, link, None if touch is None else tuple(touch))


#: Keys of a named pose.
POSE_KEYS = ("position", "quat_wxyz", "frame", "position_tolerance", "orientation_tolerance")


def parse_pose(f: Fields) -> PoseGoal | PositionGoal:
    """Parse one pose table (``position``, optional ``quat_wxyz``, ``frame``, tolerances); errors name the file and field."""
    f.only(*POSE_KEYS)
    position = as_vec3(f.vector("position", 3))
    frame = f.text("frame") if f.has("frame") else None
    tolerances: dict[str, float] = {}
    for key in ("position_tolerance", "orientation_tolerance"):
        if f.has(key):
            v = f.number(key)
            if not v > 0:
                raise f.error(key, f"must be > 0, got {v}")
            tolerances[key] = v
    position_tolerance = tolerances.get("position_tolerance", DEFAULT_POSITION_TOLERANCE)
    if f.has("quat_wxyz"):
        quat = f.vector("quat_wxyz", 4)
        if sum(v * v for v in quat) < 1e-18:
            raise f.error("quat_wxyz", "must not be zero")
        try:
            return PoseGoal(position, as_vec4(quat), frame=frame, position_tolerance=position_tolerance,
                            orientation_tolerance=tolerances.get("orientation_tolerance",
                                                                 DEFAULT_ORIENTATION_TOLERANCE))
        except InvalidParameterError as exc:  # a bound of the goal (1 km, a tolerance's range)
            raise f.error(_pose_field(exc), str(exc)) from None
    if "orientation_tolerance" in tolerances:
        raise f.error("orientation_tolerance", "needs quat_wxyz (a position goal has no orientation)")
    try:
        return PositionGoal(position, frame=frame, position_tolerance=position_tolerance)
    except InvalidParameterError as exc:
        raise f.error(_pose_field(exc), str(exc)) from None


def _pose_field(exc: InvalidParameterError) -> str:
    """The pose field an error of :class:`PoseGoal` / :class:`PositionGoal` is about."""
    return next((k for k in ("position_tolerance", "orientation_tolerance") if k in str(exc)), "position")


# ----------------------------------------------------------------------------- MBM problems
@dataclass(frozen=True)
class MBMProblem:
    """One MotionBenchMaker problem.

    Attributes:
        scene: its obstacles, with configurations ``start`` and ``goal`` for its robot.
        start, goal: joint positions, rad, in ``joint_names`` order.
        joint_names: the joints of ``start`` and ``goal``.
        robot: the robot the problem is for (``"panda"``).
        id: the problem's id in its file; ``split``: ``"dev"`` or ``"eval"``.
        family: the MBM scene family (``"box"``, ``"cage"`` ...).
    """

    scene: Scene
    start: tuple[float, ...]
    goal: tuple[float, ...]
    joint_names: tuple[str, ...]
    robot: str
    id: int
    split: str
    family: str


def load_mbm_problems(path: str | Path) -> list[MBMProblem]:
    """Every problem of one MotionBenchMaker JSON file, in file order.

    Raises:
        SceneFileError: unreadable or malformed file (the message names the problem and field).
    """
    path = check_input_file(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise SceneFileError(path, "(file)", f"cannot be read: {exc.strerror}") from None
    if size > 8 * MAX_FILE_BYTES:
        raise SceneFileError(path, "(file)", f"is {size} bytes; the limit is {8 * MAX_FILE_BYTES}")
    try:
        raw = loads_json(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SceneFileError(path, "(file)", f"cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise SceneFileError(path, "(file)", "is not UTF-8 text") from None
    except RecursionError:
        raise SceneFileError(path, "(syntax)", "is nested too deeply") from None
    except ValueError as exc:  # JSONDecodeError, or an integer too long to convert
        raise SceneFileError(path, "(syntax)", str(exc)[:300]) from None
    top = Fields(raw, path)
    robot = top.text("robot", "panda")
    family = top.text("scene", path.stem)
    joints = top.get("joint_names")
    if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints) or not joints:
        raise top.error("joint_names", f"must be a list of joint names, got {joints!r}")
    n = len(joints)
    out = []
    for p in top.tables("problems"):
        pid = p.number("id")
        if pid != int(pid):
            raise p.error("id", f"must be an integer, got {pid}")
        start, goal = tuple(p.vector("start", n)), tuple(p.vector("goal", n))
        obstacles = tuple(_obstacle(f) for f in p.tables("obstacles", MAX_OBSTACLES))
        scene = Scene(
            name=f"{family}#{int(pid)}",
            obstacles=obstacles,
            configurations={robot: {"start": start, "goal": goal}},
            queries={robot: (("start", "goal"),)},
            description=f"MotionBenchMaker {family} problem {int(pid)}",
            source=f"{path}#{int(pid)}",
        )
        out.append(MBMProblem(scene, start, goal, tuple(joints), robot, int(pid), p.text("split", ""), family))
    return out


def load_mbm_problem(path: str | Path, problem: int) -> MBMProblem:
    """Problem ``problem`` (its ``id``) of a MotionBenchMaker JSON file.

    Raises:
        UnknownNameError: no problem with that id (the message lists the ids).
    """
    problems = load_mbm_problems(path)
    for p in problems:
        if p.id == problem:
            return p
    raise UnknownNameError(f"problem id in {Path(path).name}", problem, [str(p.id) for p in problems])


#: The grasp target of MotionBenchMaker scene families whose goals touch it (obstacle name).
MBM_GRASP_TARGETS = {"cage": "Cube1"}


def allow_goal_contact(problem: "MBMProblem", within: float, target: str | None = None) -> "MBMProblem":
    """``problem`` with its gripper allowed to touch the grasp target within ``within`` rad of its goal.

    Args:
        within: rad (> 0): the contact is allowed at states ``q`` with ``||q - goal||_2 <= within``.
        target: the obstacle's name (default: the family's, :data:`MBM_GRASP_TARGETS`).

    Raises:
        InvalidParameterError: a bad ``within``, or a family without a known target and no ``target``.
        UnknownNameError: no obstacle of the problem has that name (the message lists them).
    """
    if target is None:
        if problem.family not in MBM_GRASP_TARGETS:
            raise InvalidParameterError(f"MotionBenchMaker family {problem.family!r} has no known grasp target "
                                        f"(known: {', '.join(MBM_GRASP_TARGETS)}); name one")
        target = MBM_GRASP_TARGETS[problem.family]
    names = {o.name for o in problem.scene.obstacles if o.name}
    if target not in names:
        raise UnknownNameError(f"obstacle of {problem.scene.name}", target, names)
    rule = AllowedContact("gripper", target, near="goal", within=within)
    scene = dataclasses.replace(problem.scene, allowed=problem.scene.allowed + (rule,))
    return dataclasses.replace(problem, scene=scene)


__all__ = [
    "MBM_GRASP_TARGETS",
    "allow_goal_contact",
    "MBMProblem",
    "Obstacle",
    "POSE_KEYS",
    "SHAPES",
    "hull_vertices",
    "Scene",
    "available_scenes",
    "load_mbm_problem",
    "load_mbm_problems",
    "load_scene",
    "parse_cell_sections",
    "parse_pose",
]
