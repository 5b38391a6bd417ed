"""Tasks: a robot in a scene doing a sequence of stages, each starting where the last ended.

Stage kinds:

* :class:`MoveStage`: a planned motion (``plan``: APF-RRT-Connect, shortening, smoothing) to a goal (a
  configuration name or joint values, a scene's named pose, or a goal object);
* :class:`CartesianStage`: a Cartesian move (``plan_cartesian``: ``"dz=-0.1"`` along the world's or the
  tool's axes);
* :class:`AttachStage`: the link takes an obstacle of the scene (:meth:`ArmSpace.attach`); no motion;
* :class:`DetachStage`: the held object is put down where it is (:meth:`ArmSpace.detach`); no motion.

A motion stage's ``allow`` names obstacles the gripper may touch during it (the grasp contact of an
approach, or of the retreat after a place); a held object's contact with its carrier's links is
allowed by the attach itself. :func:`pick_and_place` builds the usual eight stages.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from manip_planner.errors import InvalidParameterError, check_positive

#: Stage kinds, as the task file names them.
STAGE_KINDS = ("move", "cartesian", "attach", "detach")


def _name(value: object, what: str) -> str:
    if not isinstance(value, str) or not value:
        raise InvalidParameterError(f"{what} must be a non-empty string, got {value!r}")
    return value


def _allow(value: object) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, (tuple, list)):
        raise InvalidParameterError(f"allow must be a list of obstacle names, got {value!r}")
    return tuple(_name(v, "an allowed obstacle") for v in value)


@dataclass(frozen=True)
class MoveStage:
    """A planned motion to ``goal``.

    Attributes:
        name: the stage's name (in results and messages).
        goal: a configuration name, joint values (rad), a scene's named pose, or a goal object.
        planner: planner name or spec (``"apf-rrt-connect"``).
        time_limit: seconds for the stage.
        allow: obstacles the gripper may touch during the stage.
    """

    name: str
    goal: object
    planner: str = "apf-rrt-connect"
    time_limit: float = 5.0
    allow: tuple[str, ...] = ()
    kind = "move"

    def __post_init__(self) -> None:
        _name(self.name, "a stage name")
        check_positive("time_limit", self.time_limit)
        object.__setattr__(self, "allow", _allow(self.allow))


@dataclass(frozen=True)
class CartesianStage:
    """A Cartesian move of the end effector (or ``frame``).

    Attributes:
        move: ``"dz=-0.1"`` (dx dy dz m, rx ry rz rad).
        axes: ``"world"`` or ``"tool"`` (the moving frame's own axes).
        frame: the frame (``None``: the end effector).
        allow: obstacles the gripper may touch during the stage.
    """

    name: str
    move: str
    axes: str = "world"
    frame: str | None = None
    allow: tuple[str, ...] = ()
    kind = "cartesian"

    def __post_init__(self) -> None:
        _name(self.name, "a stage name")
        _name(self.move, f"stage {self.name!r}: move")
        if self.axes not in ("world", "tool"):
            raise InvalidParameterError(f"stage {self.name!r}: axes must be 'world' or 'tool', got {self.axes!r}")
        object.__setattr__(self, "allow", _allow(self.allow))


@dataclass(frozen=True)
class AttachStage:
    """``link`` takes the scene's obstacle ``object`` (held from here on)."""

    name: str
    object: str
    link: str = "panda_hand"
    kind = "attach"

    def __post_init__(self) -> None:
        _name(self.name, "a stage name")
        _name(self.object, f"stage {self.name!r}: object")
        _name(self.link, f"stage {self.name!r}: link")


@dataclass(frozen=True)
class DetachStage:
    """The held ``object`` stays where it is, an obstacle again."""

    name: str
    object: str
    kind = "detach"

    def __post_init__(self) -> None:
        _name(self.name, "a stage name")
        _name(self.object, f"stage {self.name!r}: object")


Stage = MoveStage | CartesianStage | AttachStage | DetachStage


@dataclass(frozen=True)
class Task:
    """A robot, a scene, a start and the stages.

    Attributes:
        robot, scene: names or paths (a scene path relative to the task file is resolved by the loader).
        start: a configuration name or joint values, rad.
        stages: the stages, in order (names unique).
        padding: m, for every stage (``None``: the robot's).
        seed: seed of the planned stages (stage ``i`` uses ``seed + i``).
        name: the task's name.
    """

    robot: str
    scene: str
    start: object
    stages: tuple[Stage, ...]
    padding: float | None = None
    seed: int = 0
    name: str = "task"
    source: str = field(default="python", compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stages", tuple(self.stages))
        if not self.stages:
            raise InvalidParameterError("a task needs at least one stage")
        for s in self.stages:
            if not isinstance(s, (MoveStage, CartesianStage, AttachStage, DetachStage)):
                raise InvalidParameterError(
                    f"a stage must be a MoveStage, CartesianStage, AttachStage or DetachStage, got {s!r}"
                )
        names = [s.name for s in self.stages]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InvalidParameterError(f"stage names must be unique; repeated: {', '.join(dup)}")
        if self.padding is not None:
            check_positive("padding", self.padding, allow_zero=True)


def pick_and_place(
    robot: str,
    scene: str,
    start: object,
    obj: str,
    pre_grasp: object,
    pre_place: object,
    *,
    approach: str = "dz=0.08",
    lift: str = "dz=0.03",
    retreat: str = "dz=-0.1",
    place: str = "dz=-0.06",
    release: str = "dz=-0.08",
    link: str = "panda_hand",
    **task: object,
) -> Task:
    """The eight stages of a pick and place: move to ``pre_grasp``, Cartesian approach along the tool
    (the gripper may touch ``obj``), attach, lift (world), retreat along the tool, transport to
    ``pre_place``, place (world), detach, release along the tool (the gripper may still touch ``obj``)."""
    stages = (
        MoveStage("pre-grasp", pre_grasp),
        CartesianStage("approach", approach, axes="tool", allow=(obj,)),
        AttachStage("grasp", obj, link),
        CartesianStage("lift", lift),
        CartesianStage("retreat", retreat, axes="tool"),
        MoveStage("transport", pre_place),
        CartesianStage("place", place),
        DetachStage("release", obj),
        CartesianStage("withdraw", release, axes="tool", allow=(obj,)),
    )
    return Task(robot, scene, start, stages, **task)  # type: ignore[arg-type]


__all__ = [
    "STAGE_KINDS",
    "AttachStage",
    "CartesianStage",
    "DetachStage",
    "MoveStage",
    "Stage",
    "Task",
    "pick_and_place",
]
