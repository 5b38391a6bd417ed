"""Reading a suite file: every value checked before any work, every error naming the file, line and field.

:func:`load_suite` reads the TOML (:func:`manip_planner.data.read_toml`: size cap, UTF-8, syntax
errors with their line), loads the robot and the scene, and builds a
:class:`~manip_planner.suite.schema.Suite`; a malformed file raises
:class:`~manip_planner.suite.schema.SuiteFileError` with the line from
:class:`~manip_planner.suite.field_lines.FieldLines`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TypeVar

from manip_planner.cartesian.path import parse_delta
from manip_planner.collision.contacts import ContactRules, held_geometry
from manip_planner.data import Fields, _is_finite_number, _short, input_file_problem, read_toml
from manip_planner.errors import InvalidParameterError, InvalidStateError, SceneFileError, UnknownNameError
from manip_planner.execution.playback import KinematicPlayback, PDPlayback
from manip_planner.execution.trajectory import TimeParameterization
from manip_planner.planners.spec import OLD_SPELLINGS, OURS, SETTINGS, PlannerSpec
from manip_planner.planners.spec import ZERO_ALLOWED as PLANNER_ZERO_ALLOWED
from manip_planner.query.goals import PoseGoal, PositionGoal
from manip_planner.robot.loader import Robot, available_robots, load_robot
from manip_planner.scene.scene import Scene, available_scenes, load_scene, parse_cell_sections, parse_pose
from manip_planner.suite.field_lines import FieldLines
from manip_planner.suite.schema import (
    DEFAULT_KEYS,
    EXPECTATION_FLAGS,
    EXPECTATION_UNITS,
    MAX_QUERIES,
    PLANNER_KEYS,
    PLAYBACK_KEYS,
    PLAYBACK_MODES,
    QUERY_KEYS,
    QUERY_KINDS,
    SETTING_RANGES,
    SUITE_KEYS,
    TRAJECTORY_KEYS,
    ZERO_ALLOWED,
    Expectations,
    QuerySpec,
    Suite,
    SuiteFileError,
)
from manip_planner.tasks.load import load_task

_T = TypeVar("_T")


class _Parser:
    """Builds a :class:`Suite` from the parsed TOML; every error is a :class:`SuiteFileError` with a line."""

    def __init__(self, path: Path, data: dict, text: str) -> None:
        self.path, self.data, self.text = path, data, text
        self.lines = FieldLines(text)

    def error(self, field: str, problem: str, valid: Iterable[str] | None = None) -> SuiteFileError:
        return SuiteFileError(self.path, field, problem, self.lines.line_of(field), valid)

    def located(self, exc: SceneFileError) -> SceneFileError:
        """``exc`` with the line of its field, when it is about this file."""
        if isinstance(exc, SuiteFileError) or exc.path != str(self.path):
            return exc
        return SuiteFileError(self.path, exc.field, exc.problem, self.lines.line_of(exc.field))

    def check_keys(self, f: Fields, allowed: Sequence[str], what: str) -> None:
        for key in f.table:
            if key not in allowed:
                hint = " (golden_length belongs to each query)" if key == "golden_length" else ""
                raise self.error(
                    f.field_name(key), f"unknown key in {what}{hint}; valid keys: {', '.join(allowed)}", allowed
                )

    # ------------------------------------------------------------------ parts
    def parse(self) -> Suite:
        top = Fields(self.data, self.path)
        self.check_keys(top, SUITE_KEYS, "the suite")
        name = top.text("name", self.path.stem).strip() or self.path.stem
        robot, robot_ref = self._robot(top)
        scene, scene_ref = self._scene(top)
        scene = self._cell(top, robot, scene)
        seed = self._seed(top, "seed", 0)
        planner = self._planner(top.sub("planner"))
        trajectory = self._trajectory(top.sub("trajectory"))
        playback = self._playback(top.sub("playback"))
        defaults_f = top.sub("defaults")
        self.check_keys(defaults_f, DEFAULT_KEYS, "[defaults]")
        if top.has("queries") and not isinstance(top.get("queries"), list):
            raise self.error("queries", "must be an array of tables ([[queries]])")
        tables = top.tables("queries", MAX_QUERIES)
        if not tables:
            raise self.error("queries", "is missing: a suite needs at least one [[queries]] table")
        valid_confs = sorted(set(robot.configurations) | set(scene.named_configurations(robot.name)))
        queries: list[QuerySpec] = []
        seen: dict[str, int] = {}
        for i, qf in enumerate(tables):
            q = self._query(i, qf, defaults_f, seed, robot, scene, valid_confs)
            if q.name in seen:
                raise self.error(f"queries[{i}].name", f"{q.name!r} is already the name of queries[{seen[q.name]}]; "
                                 "query names must be unique")
            seen[q.name] = i
            queries.append(q)
        return Suite(self.path, name, top.text("description", ""), robot, scene, robot_ref, scene_ref, seed,
                     planner, trajectory, playback, tuple(queries), self.text)

    def _file_ref(self, value: str) -> Path:
        p = Path(value)
        return p if p.is_absolute() else self.path.parent / p

    def _robot(self, top: Fields) -> tuple[Robot, str]:
        return self._world_part(top, "robot", load_robot, available_robots)

    def _scene(self, top: Fields) -> tuple[Scene, str]:
        return self._world_part(top, "scene", load_scene, available_scenes)

    def _cell(self, top: Fields, robot: Robot, scene: Scene) -> Scene:
        """The scene plus the suite's own ``[[allow]]`` / ``[[held]]`` tables (as in scene files), checked against
        the robot now (an unknown link or obstacle is an error naming the suite's field)."""
        try:
            allowed, held = parse_cell_sections(top, scene.obstacles)
        except SceneFileError as exc:
            raise self.located(exc) from None
        scene = replace(scene, allowed=scene.allowed + allowed, held=scene.held + held)
        for key, check in (("held", lambda: [held_geometry(robot, h) for h in scene.held]),
                           ("allow", lambda: ContactRules(robot, scene))):
            try:
                check()
            except UnknownNameError as exc:
                raise self.error(key, str(exc), exc.valid) from None
            except InvalidParameterError as exc:
                raise self.error(key, str(exc)) from None
        return scene

    def _world_part(self, top: Fields, key: str, load: Callable[[str | Path], _T],
                    available: Callable[[], list[str]]) -> tuple[_T, str]:
        """Load the suite's ``robot`` or ``scene``: a packaged name or a .toml path relative to the suite."""
        if not top.has(key):
            valid = available()
            raise self.error(key, f"is missing: name a {key} ({', '.join(valid)}) or a {key} .toml file", valid)
        ref = top.text(key)
        target: str | Path = ref
        if ref.endswith(".toml"):
            target = self._file_ref(ref)
            found = input_file_problem(target)
            if found is not None:
                problem, missing = found
                raise self.error(key, f"{key} file {target} {problem}" + (" (paths are relative to the suite's folder)"
                                                                         if missing else ""))
        try:
            return load(target), ref
        except UnknownNameError as exc:
            raise self.error(key, str(exc), exc.valid) from None

    def _seed(self, f: Fields, key: str, default: int) -> int:
        value = f.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**63:
            raise self.error(f.field_name(key), f"must be an integer in [0, 2**63), got {_short(value)}")
        return int(value)

    def _planner(self, f: Fields) -> PlannerSpec:
        """``[planner]``, parsed by :class:`~manip_planner.planners.spec.PlannerSpec` (each value's error names
        its field)."""
        self.check_keys(f, PLANNER_KEYS, "[planner]")
        name = f.text("name", "apf-rrt-connect")
        if name not in OURS:
            raise self.error(f.field_name("name"), f"unknown planner {name!r}; valid planner names: {', '.join(OURS)}",
                             list(OURS))
        settings: dict[str, object] = {}
        for key in PLANNER_KEYS[1:]:
            if not f.has(key):
                continue
            kind = SETTINGS[name].get(OLD_SPELLINGS.get(key, key))
            if kind is float:
                value: object = self._number(f, key, "rad" if key in ("step", "step_size") else "", lower=0.0,
                                             strict=key not in PLANNER_ZERO_ALLOWED)
            elif kind is bool:
                value = self._bool(f, key, True)
            else:
                value = f.get(key)
            try:
                PlannerSpec.from_settings(name, {key: value})
            except UnknownNameError as exc:
                raise self.error(f.field_name(key), str(exc), exc.valid) from None
            except InvalidParameterError as exc:
                raise self.error(f.field_name(key), str(exc)) from None
            settings[key] = value
        try:
            return PlannerSpec.from_settings(name, settings)
        except InvalidParameterError as exc:  # e.g. step and step_size both given
            raise self.error(f.prefix, str(exc)) from None

    def _trajectory(self, f: Fields) -> TimeParameterization:
        self.check_keys(f, TRAJECTORY_KEYS, "[trajectory]")
        scales: dict[str, float] = {}
        for key in TRAJECTORY_KEYS:
            if f.has(key):
                v = self._number(f, key, "a fraction of the robot's limit", lower=0.0, strict=True)
                if v > 1.0:
                    raise self.error(f.field_name(key), f"must be in (0, 1] (a fraction of the robot's limit), got {v}")
                scales[key] = v
        return TimeParameterization(
            velocity_scale=scales.get("velocity_scale", TimeParameterization.velocity_scale),
            acceleration_scale=scales.get("acceleration_scale", TimeParameterization.acceleration_scale),
        )

    def _playback(self, f: Fields) -> PDPlayback | KinematicPlayback | None:
        self.check_keys(f, PLAYBACK_KEYS, "[playback]")
        mode = f.text("mode", "pd")
        if mode not in PLAYBACK_MODES:
            raise self.error(
                f.field_name("mode"), f"must be one of {', '.join(PLAYBACK_MODES)}, got {mode!r}", PLAYBACK_MODES
            )
        modes: dict[str, PDPlayback | KinematicPlayback | None] = {"pd": PDPlayback(), "kinematic": KinematicPlayback(),
                                                                   "none": None}
        return modes[mode]

    def _number(self, f: Fields, key: str, unit: str, *, lower: float | None = None, strict: bool = False,
                upper: float | None = None) -> float:
        value = f.get(key)
        note = f" ({unit})" if unit else ""
        if not _is_finite_number(value):
            raise self.error(f.field_name(key), f"must be a finite number{note}, got {_short(value)}")
        v = float(value)
        if key in SETTING_RANGES:  # sane bounds: a tiny resolution or step would allocate or run for ever
            lower, upper = SETTING_RANGES[key]
            strict = lower == 0.0 and key not in ZERO_ALLOWED
        if lower is not None and (v <= lower if strict else v < lower):
            bound = f"> {lower:g}" if strict else f">= {lower:g}"
            raise self.error(f.field_name(key), f"must be {bound}{note}, got {value!r}")
        if upper is not None and v > upper:
            raise self.error(f.field_name(key), f"must be <= {upper:g}{note}, got {value!r}")
        return v

    def _bool(self, f: Fields, key: str, default: bool) -> bool:
        value = f.get(key, default)
        if not isinstance(value, bool):
            raise self.error(f.field_name(key), f"must be true or false, got {_short(value)}")
        return value

    def _configuration(self, f: Fields, key: str, robot: Robot, scene: Scene,
                       valid: list[str]) -> str | tuple[float, ...]:
        value = f.get(key)
        field_name = f.field_name(key)
        if isinstance(value, str):
            if value not in valid:
                raise self.error(field_name, f"unknown configuration {value!r}; valid configuration names of "
                                 f"{robot.name} in scene {scene.name!r}: {', '.join(valid) or '(none)'}", valid)
            scene_named = scene.named_configurations(robot.name)
            if value in scene_named:  # the scene's values are checked when used; check them now, before planning
                try:
                    robot.check_configuration(scene_named[value], f"configuration {value!r} of scene {scene.name!r}")
                except InvalidStateError as exc:
                    raise self.error(field_name, f"{exc} (in {scene.source})") from None
            return value
        if not isinstance(value, list):
            raise self.error(field_name, f"must be a configuration name or a list of {robot.dof} joint values (rad), "
                             f"got {_short(value)}")
        values = f.vector(key)
        try:
            q = robot.check_configuration(values, key)
        except InvalidStateError as exc:
            raise self.error(field_name, str(exc)) from None
        return tuple(float(x) for x in q)

    def _goal(self, qf: Fields, robot: Robot, scene: Scene,
              valid: list[str]) -> str | tuple[float, ...] | PoseGoal | PositionGoal:
        """A query's goal: a configuration (name or values), a scene's named pose, or an inline pose table."""
        value = qf.get("goal")
        poses = scene.named_poses(robot.name)
        if isinstance(value, str) and value in poses and value not in valid:
            return value
        if isinstance(value, dict):
            try:
                return parse_pose(Fields(value, self.path, qf.field_name("goal")))
            except SceneFileError as exc:
                raise self.located(exc) from None
            except InvalidParameterError as exc:
                raise self.error(qf.field_name("goal"), str(exc)) from None
        if isinstance(value, str) and value not in valid and poses:
            names = sorted(set(valid) | set(poses))
            raise self.error(qf.field_name("goal"), f"unknown configuration or pose {value!r}; valid names of "
                             f"{robot.name} in scene {scene.name!r}: {', '.join(names) or '(none)'}", names)
        return self._configuration(qf, "goal", robot, scene, valid)

    def _query(self, i: int, qf: Fields, defaults: Fields, seed: int, robot: Robot, scene: Scene,
               valid: list[str]) -> QuerySpec:
        self.check_keys(qf, QUERY_KEYS, f"queries[{i}]")
        kinds = [k for k in QUERY_KINDS if qf.has(k)]
        if len(kinds) != 1:
            raise self.error(f"queries[{i}]", f"give one of {', '.join(QUERY_KINDS)} (a goal, a Cartesian move such "
                             f"as 'dz=-0.1', or a task file), got {' and '.join(kinds) or 'none'}")
        if not qf.has("cartesian") and qf.has("cartesian_axes"):
            raise self.error(qf.field_name("cartesian_axes"), "applies to a cartesian query only")
        cartesian, axes, task, goal = None, "world", None, None
        if qf.has("task"):
            if qf.has("start"):
                raise self.error(qf.field_name("start"), "a task query starts where its task file says")
            ref = qf.text("task")
            try:  # a path relative to the suite file, or the name of a task in tasks/
                loaded = load_task(self._file_ref(ref) if ref.endswith(".toml") else ref)
            except SceneFileError as exc:
                raise self.located(exc) from None
            except UnknownNameError as exc:
                raise self.error(qf.field_name("task"), str(exc), exc.valid) from None
            task = Path(loaded.source)
            given: object = loaded.start
            start: str | tuple[float, ...] = (
                given if isinstance(given, str) else tuple(float(x) for x in given)  # type: ignore[attr-defined]
            )
            default_name = f"task {loaded.name}"
        else:
            start = self._configuration(qf, "start", robot, scene, valid)
            if qf.has("cartesian"):
                cartesian = qf.text("cartesian")
                try:
                    parse_delta(cartesian)
                except InvalidParameterError as exc:
                    raise self.error(qf.field_name("cartesian"), str(exc)) from None
                axes = qf.text("cartesian_axes", "world")
                if axes not in ("world", "tool"):
                    raise self.error(qf.field_name("cartesian_axes"), f"must be 'world' or 'tool', got {axes!r}",
                                     ["world", "tool"])
                default_name = f"{start} {cartesian}" if isinstance(start, str) else f"query{i}"
            else:
                goal = self._goal(qf, robot, scene, valid)
                default_name = f"{start}->{goal}" if isinstance(start, str) and isinstance(goal, str) else f"query{i}"
        name = qf.text("name", default_name).strip()
        if not name:
            raise self.error(qf.field_name("name"), "must not be empty")
        q_seed = self._seed(qf, "seed", seed) if qf.has("seed") else seed

        def pick(key: str) -> Fields | None:
            return qf if qf.has(key) else defaults if defaults.has(key) else None

        base = Expectations()
        values: dict[str, Any] = {}  # a float or a bool per field of Expectations, checked here
        for key, unit in EXPECTATION_UNITS.items():
            src = pick(key)
            if src is not None:
                values[key] = self._number(src, key, unit)
        for key in EXPECTATION_FLAGS:
            src = pick(key)
            if src is not None:
                values[key] = self._bool(src, key, False)
        if "golden_length" in values and "golden_tolerance" not in values:
            raise self.error(qf.field_name("golden_length"), "has no tolerance: add golden_tolerance (a fraction of "
                             "golden_length, e.g. 0.05 = 5 %) to this query or to [defaults]")
        expect = replace(base, **values)
        return QuerySpec(i, name, start, goal, q_seed, expect, self.lines.line_of(f"queries[{i}]"), cartesian, axes,
                         task)


def load_suite(path: str | Path) -> Suite:
    """Read and validate a suite file (its robot and scene are loaded too).

    Raises:
        SuiteFileError: a malformed suite: unknown key, robot, scene, planner or configuration (the
            valid names are listed), a bad value (a budget <= 0, a golden value without a tolerance ...);
            the message names the file, the line and the field.
        SceneFileError: a malformed robot or scene file that the suite refers to.
    """
    p = Path(path)
    try:
        data = read_toml(p)  # size cap, UTF-8 and syntax errors name the file
    except SceneFileError as exc:
        m = re.search(r"\(at line (\d+), column \d+\)", exc.problem)
        raise SuiteFileError(p, exc.field, exc.problem, int(m.group(1)) if m else None) from None
    text = p.read_bytes().decode("utf-8")
    parser = _Parser(p, data, text)
    try:
        return parser.parse()
    except SceneFileError as exc:
        located = parser.located(exc)
        if located is exc:
            raise
        raise located from None


__all__ = ["load_suite"]
