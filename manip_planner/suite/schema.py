"""The suite format: its keys and their ranges, and the parsed suite, queries, expectations and planner.

A suite names a robot, a scene, the planner and its settings, and a list of queries; each query is a
start and a goal plus what must hold (:class:`Expectations`). A new expectation is one entry in
:data:`EXPECTATION_UNITS` (and :data:`SETTING_RANGES`), one field of :class:`Expectations` and one
check in :mod:`manip_planner.suite.evaluate`. Units: s, rad, m.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from manip_planner.errors import SceneFileError, UnknownNameError
from manip_planner.execution.playback import MAX_TRACKING_ERROR
from manip_planner.planners.spec import OLD_SPELLINGS, OURS, SETTING_BOUNDS, SETTINGS, PlannerSpec

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.query.goals import PoseGoal, PositionGoal
    from manip_planner.execution.playback import KinematicPlayback, PDPlayback
    from manip_planner.robot.loader import Robot
    from manip_planner.scene.scene import Scene
    from manip_planner.execution.trajectory import TimeParameterization

#: Top-level keys of a suite file.
SUITE_KEYS = ("name", "description", "robot", "scene", "seed", "planner", "trajectory", "playback", "defaults", "queries",
              "allow", "held")
#: Allowed range (inclusive; a lower bound of 0 is exclusive where the value must be positive) of the
#: numeric settings of a suite. The resolution and the step size have lower bounds because their
#: cost grows as 1/value: at a resolution of 1e-6 rad one query's checks take about 45 s, and
#: 1e-9 tried to allocate 35 GiB.
SETTING_RANGES: dict[str, tuple[float, float]] = {
    "budget": (0.0, 3600.0),
    "resolution": (1e-3, 1.0),
    "step": SETTING_BOUNDS["step"],
    "step_size": SETTING_BOUNDS["step"],
    "max_tracking_error": (0.0, 3.2),
    "golden_length": (0.0, 1e4),
    "golden_tolerance": (0.0, 10.0),
    "min_clearance": (0.0, 1.0),
    "limit_tolerance": (0.0, 1.0),
    "goal_weight": (0.0, 1e3),
    "padding": (0.0, 0.2),
}

#: Keys of ``[planner]``: ``name`` and the settings of :mod:`manip_planner.planners.spec` (which apply to which
#: planner is its business), and the old spelling ``step_size`` of ``step``.
PLANNER_KEYS = ("name", *dict.fromkeys(k for name in OURS for k in SETTINGS[name]), *OLD_SPELLINGS)
#: Keys of ``[trajectory]``.
TRAJECTORY_KEYS = ("velocity_scale", "acceleration_scale")
#: Keys of ``[playback]``.
PLAYBACK_KEYS = ("mode",)
#: Playback modes.
PLAYBACK_MODES = ("pd", "kinematic", "none")
#: What a query must satisfy (per query, or for every query in ``[defaults]`` except ``golden_length``).
EXPECTATION_KEYS = (
    "budget", "resolution", "min_clearance", "limit_tolerance", "max_tracking_error", "allow_contacts",
    "golden_length", "golden_tolerance", "padding",
)
#: The unit (or meaning) of each numeric expectation, as error messages give it, in the order they are checked.
EXPECTATION_UNITS: dict[str, str] = {
    "budget": "s",
    "resolution": "rad",
    "max_tracking_error": "rad",
    "golden_length": "rad",
    "golden_tolerance": "a fraction of golden_length, e.g. 0.05 = 5 %",
    "min_clearance": "m",
    "limit_tolerance": "a fraction of the limit, e.g. 0.01 = 1 %",
    "padding": "m",
}
#: The true-or-false expectations.
EXPECTATION_FLAGS = ("allow_contacts",)
#: Numeric settings that may be 0 (for the others a lower bound of 0 in :data:`SETTING_RANGES` is exclusive).
ZERO_ALLOWED = ("min_clearance", "limit_tolerance", "goal_weight", "padding")
#: Keys of ``[defaults]``.
DEFAULT_KEYS = tuple(k for k in EXPECTATION_KEYS if k != "golden_length")
#: Keys of a ``[[queries]]`` table.
QUERY_KEYS = ("name", "start", "goal", "seed") + EXPECTATION_KEYS + ("cartesian", "cartesian_axes", "task")
#: What a query does: plan to a goal, follow a Cartesian move, or run a task file (one of them).
QUERY_KINDS = ("goal", "cartesian", "task")
#: Most queries in one suite.
MAX_QUERIES = 1000
#: ``golden_tolerance`` written by ``--update-golden`` next to a new golden value that has no tolerance.
DEFAULT_GOLDEN_TOLERANCE = 0.05
#: Decimals of the golden lengths written by :func:`record_golden` (rad).
GOLDEN_DECIMALS = 4


class SuiteFileError(SceneFileError):
    """A malformed suite file. The message names the file, the line (when known) and the field.

    Attributes:
        line: 1-based line of the field in the file, or ``None``.
        valid: the valid names or keys, when the error is about an unknown one.
    """

    def __init__(self, path: object, field: str, problem: str, line: int | None = None,
                 valid: Iterable[str] | None = None) -> None:
        super().__init__(path, field, problem)
        self.line = line
        self.valid = None if valid is None else list(valid)
        if line is not None:
            self.args = (f"{self.path}:{line}: field {field!r}: {problem}",)


@dataclass(frozen=True)
class Expectations:
    """What one query must satisfy (units: s, rad, m).

    Attributes:
        budget: time limit of planning and post-processing together, s (> 0).
        resolution: the final path is checked collision-free at its waypoints and at states at most
            this far apart along each segment, rad (Euclidean, joint space); ``None``: the robot's
            planning resolution x ``VERIFY_RESOLUTION_FACTOR`` (the planner's own verification grid).
        min_clearance: smallest allowed distance between the moving links and any obstacle along
            the path (checked at the same states), m; 0 checks nothing beyond collision-freedom.
        limit_tolerance: allowed relative excess of a trajectory sample over a joint velocity or
            acceleration limit (0.01 = 1 %).
        max_tracking_error: largest allowed ``|q - q_ref|`` in the MuJoCo playback, rad.
        allow_contacts: accept contacts (robot-obstacle or self) during the playback.
        golden_length: recorded length of the final path, rad (joint space); ``None``: not checked.
        golden_tolerance: allowed relative deviation from ``golden_length`` (0.05 = 5 %).
        padding: the distance the planned path keeps from the obstacles, m (a planning setting, not a
            check; ``None``: the robot's ``[planning] padding``); see :meth:`ArmSpace.with_padding`.
    """

    budget: float = 2.0
    resolution: float | None = None
    min_clearance: float = 0.0
    limit_tolerance: float = 0.0
    max_tracking_error: float = MAX_TRACKING_ERROR
    allow_contacts: bool = False
    golden_length: float | None = None
    golden_tolerance: float | None = None
    padding: float | None = None


@dataclass(frozen=True)
class QuerySpec:
    """One query of a suite.

    Attributes:
        index: position in the file's ``queries`` (0-based).
        name: unique name (the JUnit test case name).
        start: a configuration name, or joint values (rad).
        goal: the same, a named pose of the scene, or a :class:`~manip_planner.query.goals.PoseGoal` /
            :class:`~manip_planner.query.goals.PositionGoal` given inline; ``None`` for a Cartesian move or a task.
        seed: seed of the query's randomness.
        expect: what must hold.
        line: 1-based line of the query's ``[[queries]]`` header (``None`` if unknown).
        cartesian: a Cartesian move from ``start`` (``"dz=-0.1"``, :func:`manip_planner.cartesian.parse_delta`)
            instead of a goal; ``cartesian_axes``: ``"world"`` or ``"tool"``.
        task: a task file (:mod:`manip_planner.tasks.load`) run instead of a goal (its own start, scene and stages).
    """

    index: int
    name: str
    start: str | tuple[float, ...]
    goal: "str | tuple[float, ...] | PoseGoal | PositionGoal | None"
    seed: int
    expect: Expectations
    line: int | None = None
    cartesian: str | None = None
    cartesian_axes: str = "world"
    task: Path | None = None

    @property
    def kind(self) -> str:
        """``"goal"``, ``"cartesian"`` or ``"task"``."""
        return "cartesian" if self.cartesian is not None else "task" if self.task is not None else "goal"


@dataclass(frozen=True, eq=False)
class Suite:
    """A parsed, validated suite file.

    Attributes:
        path: the file.
        name: suite name (default: the file's stem).
        description: free text.
        robot, scene: the loaded robot and scene.
        robot_ref, scene_ref: what the file says (a name or a path relative to the file).
        seed: seed of the queries without their own.
        planner: the planner and its settings.
        trajectory: time-parameterisation settings.
        playback: playback settings, ``None`` for no playback (and no playback checks).
        queries: the queries, in file order.
        text: the file's text as read (the golden update edits it).
    """

    path: Path
    name: str
    description: str
    robot: "Robot"
    scene: "Scene"
    robot_ref: str
    scene_ref: str
    seed: int
    planner: PlannerSpec
    trajectory: "TimeParameterization"
    playback: "PDPlayback | KinematicPlayback | None"
    queries: tuple[QuerySpec, ...]
    text: str = field(repr=False, default="")

    def query(self, name: str) -> QuerySpec:
        """The query named ``name``.

        Raises:
            UnknownNameError: no such query (the names are listed).
        """
        for q in self.queries:
            if q.name == name:
                return q
        raise UnknownNameError(f"query of suite {self.name!r}", name, [q.name for q in self.queries])


__all__ = [
    "DEFAULT_GOLDEN_TOLERANCE",
    "EXPECTATION_KEYS",
    "Expectations",
    "PlannerSpec",
    "QuerySpec",
    "Suite",
    "SuiteFileError",
]
