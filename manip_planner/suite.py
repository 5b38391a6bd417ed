"""Regression suites: the motions a robot cell must keep able to do, checked headless in CI.

A suite file (TOML, documented in ``docs/suites.md`` and at the top of the
example suites in ``scenes/suites/``) names a robot, a scene, the planner and
its settings, and a list of queries. Each query is a start and a goal (named
configurations or joint values, rad) plus what must hold:

* it is solved within its time ``budget`` (s, planning and post-processing);
* the final path is collision-free at ``resolution`` (rad) and keeps
  ``min_clearance`` (m) from every obstacle;
* the trajectory keeps to the joint velocity and acceleration limits (within
  ``limit_tolerance``, a fraction);
* its MuJoCo playback has no contact, and its tracking error stays under
  ``max_tracking_error`` (rad);
* optionally, the final path length (rad, joint space) stays within
  ``golden_tolerance`` (a fraction) of ``golden_length``.

:func:`load_suite` parses and validates a file (every error names the file,
the line and the field, and lists the valid names or keys);
:func:`run_suite` runs it deterministically (fixed seeds, a fresh planning
space per query) and returns a :class:`SuiteReport`; :func:`junit_xml` /
:func:`write_junit` turn a report into JUnit XML; :func:`record_golden`
rewrites only the golden values' text in the file.
"""

from __future__ import annotations

import copy
import os
import re
import tempfile
import time
import tomllib
import traceback
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

from manip_planner.data import Fields, _is_finite_number, _short, read_toml
from manip_planner.errors import (
    InvalidParameterError,
    InvalidStateError,
    ManipPlannerError,
    SceneFileError,
    UnknownNameError,
)
from manip_planner.planner_spec import OLD_SPELLINGS, OURS, SETTINGS, ZERO_ALLOWED, PlannerSpec

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.api import ArmPlan
    from manip_planner.budget import CancelToken
    from manip_planner.playback import KinematicPlayback, PDPlayback
    from manip_planner.robots import Robot
    from manip_planner.scenes import Scene
    from manip_planner.trajectory import TimeParameterization

# ----------------------------------------------------------------------------------------- the format
#: Top-level keys of a suite file.
SUITE_KEYS = ("name", "description", "robot", "scene", "seed", "planner", "trajectory", "playback", "defaults", "queries")
#: Allowed range (inclusive; a lower bound of 0 is exclusive where the value must be positive) of the
#: numeric settings of a suite. The resolution and the step size have lower bounds because their
#: cost grows as 1/value: at a resolution of 1e-6 rad one query's checks take about 45 s, and
#: 1e-9 tried to allocate 35 GiB.
SETTING_RANGES: dict[str, tuple[float, float]] = {
    "budget": (0.0, 3600.0),
    "resolution": (1e-3, 1.0),
    "step": (1e-3, 3.2),
    "step_size": (1e-3, 3.2),
    "max_tracking_error": (0.0, 3.2),
    "golden_length": (0.0, 1e4),
    "golden_tolerance": (0.0, 10.0),
    "min_clearance": (0.0, 1.0),
    "limit_tolerance": (0.0, 1.0),
    "goal_weight": (0.0, 1e3),
}

#: Keys of ``[planner]``: ``name`` and the settings of :mod:`manip_planner.planner_spec` (which apply to which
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
    "golden_length", "golden_tolerance",
)
#: Keys of ``[defaults]``.
DEFAULT_KEYS = tuple(k for k in EXPECTATION_KEYS if k != "golden_length")
#: Keys of a ``[[queries]]`` table.
QUERY_KEYS = ("name", "start", "goal", "seed") + EXPECTATION_KEYS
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
    """

    budget: float = 2.0
    resolution: float | None = None
    min_clearance: float = 0.0
    limit_tolerance: float = 0.0
    max_tracking_error: float = 0.02
    allow_contacts: bool = False
    golden_length: float | None = None
    golden_tolerance: float | None = None


@dataclass(frozen=True)
class QuerySpec:
    """One query of a suite.

    Attributes:
        index: position in the file's ``queries`` (0-based).
        name: unique name (the JUnit test case name).
        start: a configuration name, or joint values (rad).
        goal: the same, a named pose of the scene, or a :class:`~manip_planner.goals.PoseGoal` /
            :class:`~manip_planner.goals.PositionGoal` given inline.
        seed: seed of the query's randomness.
        expect: what must hold.
        line: 1-based line of the query's ``[[queries]]`` header (``None`` if unknown).
    """

    index: int
    name: str
    start: str | tuple[float, ...]
    goal: "str | tuple[float, ...] | PoseGoal | PositionGoal"
    seed: int
    expect: Expectations
    line: int | None = None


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


# ------------------------------------------------------------------------------ where things are in the text
@dataclass(frozen=True)
class _Entry:
    """A key or a table header in the text: its first and last line (0-based) and, for a one-line value,
    the columns of the value text (comment and trailing blanks excluded)."""

    line: int
    end_line: int
    span: tuple[int, int] | None
    indent: str


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


class TomlLayout:
    """Where each key and table of a TOML text is: a line-level index for messages and golden updates.

    ``tomllib`` gives no positions; this scanner follows the TOML grammar closely enough to find
    every top-level key of every table (strings, multi-line strings and arrays, comments, quoted
    and dotted keys, arrays of tables). Keys inside inline tables are not indexed.

    Fields are named like :class:`manip_planner.data.Fields` names them: ``"robot"``,
    ``"planner.name"``, ``"queries[2].goal"``.
    """

    def __init__(self, text: str) -> None:
        self.lines = text.split("\n")
        self.entries: dict[str, _Entry] = {}
        self._arrays: dict[str, int] = {}
        self._scan()

    def line_of(self, field: str) -> int | None:
        """1-based line of ``field``, else of its nearest enclosing table that is in the text, else ``None``."""
        name = field
        while name:
            e = self.entries.get(name)
            if e is not None:
                return e.line + 1
            cut = max(name.rfind("."), name.rfind("["))
            name = name[:cut] if cut > 0 else ""
        return None

    # ------------------------------------------------------------------ scanning
    def _scan(self) -> None:
        table = ""
        i, n = 0, len(self.lines)
        while i < n:
            line = self.lines[i].rstrip("\r")
            body = line.lstrip(" \t")
            indent = line[: len(line) - len(body)]
            if not body or body.startswith("#"):
                i += 1
                continue
            if body.startswith("[["):
                segs, _ = self._key(body, 2)
                if segs:
                    parent = self._resolve(segs)
                    count = self._arrays.get(parent, 0)
                    self._arrays[parent] = count + 1
                    table = f"{parent}[{count}]"
                    self.entries[table] = _Entry(i, i, None, indent)
            elif body.startswith("["):
                segs, _ = self._key(body, 1)
                if segs:
                    table = self._resolve(segs)
                    self.entries.setdefault(table, _Entry(i, i, None, indent))
            else:
                segs, pos = self._key(body, 0)
                if segs and pos < len(body) and body[pos] == "=":
                    col = len(indent) + pos + 1
                    end, span = self._value(i, col)
                    name = ".".join(segs)
                    self.entries[f"{table}.{name}" if table else name] = _Entry(i, end, span, indent)
                    i = end
            i += 1

    def _resolve(self, segs: list[str]) -> str:
        """The field path of a dotted table name, with the index of each array of tables it goes through."""
        path = ""
        for k, seg in enumerate(segs):
            path = f"{path}.{seg}" if path else seg
            if path in self._arrays and k < len(segs) - 1:
                path = f"{path}[{self._arrays[path] - 1}]"
        return path

    @staticmethod
    def _key(body: str, pos: int) -> tuple[list[str], int]:
        """Parse a (dotted, possibly quoted) key from ``body[pos:]``; returns its segments and the position
        after it (and after ``]`` / ``]]`` for headers, blanks skipped)."""
        segs: list[str] = []
        n = len(body)
        while True:
            while pos < n and body[pos] in " \t":
                pos += 1
            if pos >= n:
                return [], pos
            c = body[pos]
            if c in "\"'":
                end = pos + 1
                while end < n and body[end] != c:
                    end += 2 if (c == '"' and body[end] == "\\") else 1
                if end >= n:
                    return [], pos
                segs.append(body[pos + 1: end])
                pos = end + 1
            else:
                m = _BARE_KEY.match(body, pos)
                if not m:
                    return [], pos
                segs.append(m.group(0))
                pos = m.end()
            while pos < n and body[pos] in " \t":
                pos += 1
            if pos < n and body[pos] == ".":
                pos += 1
                continue
            while pos < n and body[pos] == "]":
                pos += 1
                while pos < n and body[pos] in " \t":
                    pos += 1
            return segs, pos

    def _value(self, i: int, col: int) -> tuple[int, tuple[int, int] | None]:
        """Find where the value starting at line ``i``, column ``col`` ends: ``(last line, one-line span)``."""
        depth, mode, start = 0, "", None
        j, pos = i, col
        while j < len(self.lines):
            line = self.lines[j].rstrip("\r")
            k, n, comment = pos, len(line), None
            while k < n:
                c = line[k]
                if not mode:
                    if c == "#":
                        comment = k
                        break
                    if start is None and j == i and c not in " \t":
                        start = k
                    if line.startswith('"""', k) or line.startswith("'''", k):
                        mode = "B" if c == '"' else "L"
                        k += 3
                        continue
                    if c in "\"'":
                        mode = "b" if c == '"' else "l"
                    elif c in "[{":
                        depth += 1
                    elif c in "]}":
                        depth -= 1
                elif mode in "bB" and c == "\\":
                    k += 2
                    continue
                elif mode in "bl" and c == ('"' if mode == "b" else "'"):
                    mode = ""
                elif mode in "BL" and line.startswith('"""' if mode == "B" else "'''", k):
                    quote = line[k]
                    run = len(line[k:]) - len(line[k:].lstrip(quote))  # up to two quotes may end the content
                    mode = ""
                    k += run
                    continue
                k += 1
            if mode in "bl":
                mode = ""  # a one-line string cannot continue (tomllib would have refused the file)
            if not mode and depth <= 0:
                if j != i or start is None:
                    return j, None
                end = len(line[: comment if comment is not None else n].rstrip(" \t"))
                return j, (start, end)
            j, pos = j + 1, 0
        return len(self.lines) - 1, None


# -------------------------------------------------------------------------------------------- parsing
class _Parser:
    """Builds a :class:`Suite` from the parsed TOML; every error is a :class:`SuiteFileError` with a line."""

    def __init__(self, path: Path, data: dict, text: str) -> None:
        self.path, self.data, self.text = path, data, text
        self.layout = TomlLayout(text)

    def error(self, field: str, problem: str, valid: Iterable[str] | None = None) -> SuiteFileError:
        return SuiteFileError(self.path, field, problem, self.layout.line_of(field), valid)

    def located(self, exc: SceneFileError) -> SceneFileError:
        """``exc`` with the line of its field, when it is about this file."""
        if isinstance(exc, SuiteFileError) or exc.path != str(self.path):
            return exc
        return SuiteFileError(self.path, exc.field, exc.problem, self.layout.line_of(exc.field))

    def check_keys(self, f: Fields, allowed: Sequence[str], what: str) -> None:
        for key in f.table:
            if key not in allowed:
                hint = " (golden_length belongs to each query)" if key == "golden_length" else ""
                raise self.error(f._name(key), f"unknown key in {what}{hint}; valid keys: {', '.join(allowed)}", allowed)

    # ------------------------------------------------------------------ parts
    def parse(self) -> Suite:
        top = Fields(self.data, self.path)
        self.check_keys(top, SUITE_KEYS, "the suite")
        name = top.text("name", self.path.stem).strip() or self.path.stem
        robot, robot_ref = self._robot(top)
        scene, scene_ref = self._scene(top)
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

    def _robot(self, top: Fields) -> tuple["Robot", str]:
        from manip_planner.robots import available_robots, load_robot

        return self._world_part(top, "robot", load_robot, available_robots)

    def _scene(self, top: Fields) -> tuple["Scene", str]:
        from manip_planner.scenes import available_scenes, load_scene

        return self._world_part(top, "scene", load_scene, available_scenes)

    def _world_part(self, top: Fields, key: str, load, available) -> tuple[object, str]:
        """Load the suite's ``robot`` or ``scene``: a packaged name or a .toml path relative to the suite."""
        if not top.has(key):
            valid = available()
            raise self.error(key, f"is missing: name a {key} ({', '.join(valid)}) or a {key} .toml file", valid)
        ref = top.text(key)
        target: str | Path = ref
        if ref.endswith(".toml"):
            target = self._file_ref(ref)
            if not target.is_file():
                raise self.error(key, f"no {key} file {target} (paths are relative to the suite's folder)")
        try:
            return load(target), ref
        except UnknownNameError as exc:
            raise self.error(key, str(exc), exc.valid) from None

    def _seed(self, f: Fields, key: str, default: int) -> int:
        value = f.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**63:
            raise self.error(f._name(key), f"must be an integer in [0, 2**63), got {_short(value)}")
        return int(value)

    def _planner(self, f: Fields) -> PlannerSpec:
        """The ``[planner]`` table, parsed by :class:`~manip_planner.planner_spec.PlannerSpec` (each value's
        error names its field)."""
        self.check_keys(f, PLANNER_KEYS, "[planner]")
        name = f.text("name", "apf-rrt-connect")
        if name not in OURS:
            raise self.error(f._name("name"), f"unknown planner {name!r}; valid planner names: {', '.join(OURS)}",
                             list(OURS))
        settings: dict[str, object] = {}
        for key in PLANNER_KEYS[1:]:
            if not f.has(key):
                continue
            kind = SETTINGS[name].get(OLD_SPELLINGS.get(key, key))
            if kind is float:
                value: object = self._number(f, key, "rad" if key in ("step", "step_size") else "", lower=0.0,
                                             strict=key not in ZERO_ALLOWED)
            elif kind is bool:
                value = self._bool(f, key, True)
            else:
                value = f.get(key)
            try:
                PlannerSpec.from_settings(name, {key: value})
            except UnknownNameError as exc:
                raise self.error(f._name(key), str(exc), exc.valid) from None
            except InvalidParameterError as exc:
                raise self.error(f._name(key), str(exc)) from None
            settings[key] = value
        try:
            return PlannerSpec.from_settings(name, settings)
        except InvalidParameterError as exc:  # e.g. step and step_size both given
            raise self.error(f.prefix, str(exc)) from None

    def _trajectory(self, f: Fields) -> "TimeParameterization":
        from manip_planner.trajectory import TimeParameterization

        self.check_keys(f, TRAJECTORY_KEYS, "[trajectory]")
        kwargs = {}
        for key in TRAJECTORY_KEYS:
            if f.has(key):
                v = self._number(f, key, "a fraction of the robot's limit", lower=0.0, strict=True)
                if v > 1.0:
                    raise self.error(f._name(key), f"must be in (0, 1] (a fraction of the robot's limit), got {v}")
                kwargs[key] = v
        return TimeParameterization(**kwargs)

    def _playback(self, f: Fields) -> "PDPlayback | KinematicPlayback | None":
        from manip_planner.playback import KinematicPlayback, PDPlayback

        self.check_keys(f, PLAYBACK_KEYS, "[playback]")
        mode = f.text("mode", "pd")
        if mode not in PLAYBACK_MODES:
            raise self.error(f._name("mode"), f"must be one of {', '.join(PLAYBACK_MODES)}, got {mode!r}", PLAYBACK_MODES)
        return {"pd": PDPlayback(), "kinematic": KinematicPlayback(), "none": None}[mode]

    def _number(self, f: Fields, key: str, unit: str, *, lower: float | None = None, strict: bool = False,
                upper: float | None = None) -> float:
        value = f.get(key)
        note = f" ({unit})" if unit else ""
        if not _is_finite_number(value):
            raise self.error(f._name(key), f"must be a finite number{note}, got {_short(value)}")
        v = float(value)
        if key in SETTING_RANGES:  # sane bounds: a tiny resolution or step would allocate or run for ever
            lower, upper = SETTING_RANGES[key]
            strict = lower == 0.0 and key not in ("min_clearance", "limit_tolerance", "goal_weight")
        if lower is not None and (v <= lower if strict else v < lower):
            bound = f"> {lower:g}" if strict else f">= {lower:g}"
            raise self.error(f._name(key), f"must be {bound}{note}, got {value!r}")
        if upper is not None and v > upper:
            raise self.error(f._name(key), f"must be <= {upper:g}{note}, got {value!r}")
        return v

    def _bool(self, f: Fields, key: str, default: bool) -> bool:
        value = f.get(key, default)
        if not isinstance(value, bool):
            raise self.error(f._name(key), f"must be true or false, got {_short(value)}")
        return value

    def _configuration(self, f: Fields, key: str, robot: "Robot", scene: "Scene",
                       valid: list[str]) -> str | tuple[float, ...]:
        value = f.get(key)
        field_name = f._name(key)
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

    def _goal(self, qf: Fields, robot: "Robot", scene: "Scene", valid: list[str]):
        """A query's goal: a configuration (name or values), a scene's named pose, or an inline pose table."""
        from manip_planner.scenes import parse_pose

        value = qf.get("goal")
        poses = scene.named_poses(robot.name)
        if isinstance(value, str) and value in poses and value not in valid:
            return value
        if isinstance(value, dict):
            try:
                return parse_pose(Fields(value, self.path, qf._name("goal")))
            except SceneFileError as exc:
                raise self.located(exc) from None
            except InvalidParameterError as exc:
                raise self.error(qf._name("goal"), str(exc)) from None
        if isinstance(value, str) and value not in valid and poses:
            names = sorted(set(valid) | set(poses))
            raise self.error(qf._name("goal"), f"unknown configuration or pose {value!r}; valid names of "
                             f"{robot.name} in scene {scene.name!r}: {', '.join(names) or '(none)'}", names)
        return self._configuration(qf, "goal", robot, scene, valid)

    def _query(self, i: int, qf: Fields, defaults: Fields, seed: int, robot: "Robot", scene: "Scene",
               valid: list[str]) -> QuerySpec:
        self.check_keys(qf, QUERY_KEYS, f"queries[{i}]")
        start = self._configuration(qf, "start", robot, scene, valid)
        goal = self._goal(qf, robot, scene, valid)
        default_name = f"{start}->{goal}" if isinstance(start, str) and isinstance(goal, str) else f"query{i}"
        name = qf.text("name", default_name).strip()
        if not name:
            raise self.error(qf._name("name"), "must not be empty")
        q_seed = self._seed(qf, "seed", seed) if qf.has("seed") else seed

        def pick(key: str) -> Fields | None:
            return qf if qf.has(key) else defaults if defaults.has(key) else None

        base = Expectations()
        values: dict[str, object] = {}
        positive = {"budget": "s", "resolution": "rad", "max_tracking_error": "rad", "golden_length": "rad",
                    "golden_tolerance": "a fraction of golden_length, e.g. 0.05 = 5 %"}
        nonneg = {"min_clearance": "m", "limit_tolerance": "a fraction of the limit, e.g. 0.01 = 1 %"}
        for key, unit in {**positive, **nonneg}.items():
            src = pick(key)
            if src is not None:
                values[key] = self._number(src, key, unit, lower=0.0, strict=key in positive)
        src = pick("allow_contacts")
        if src is not None:
            values["allow_contacts"] = self._bool(src, "allow_contacts", False)
        if "golden_length" in values and "golden_tolerance" not in values:
            raise self.error(qf._name("golden_length"), "has no tolerance: add golden_tolerance (a fraction of "
                             "golden_length, e.g. 0.05 = 5 %) to this query or to [defaults]")
        expect = replace(base, **values)
        return QuerySpec(i, name, start, goal, q_seed, expect, self.layout.line_of(f"queries[{i}]"))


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


# -------------------------------------------------------------------------------------------- running
@dataclass
class QueryOutcome:
    """What running one query gave.

    Attributes:
        query: the query.
        status: the plan's status (``"solved"``, ``"timeout"``, ``"invalid_goal"`` ...), ``"error"`` when
            it raised, or ``"not_run"`` when the suite was cancelled before it.
        reasons: why it failed, one line each (empty when it passed).
        length: final path length, rad (``None`` when unsolved).
        seconds: wall-clock time of the query (planning, checks and playback), s.
        timings: seconds per stage (the plan's stages, plus ``"checks"``).
        metrics: measured values: ``planning_time`` s, ``resolution`` rad, ``min_clearance`` m (when
            checked and below the bound's radius), ``max_velocity_ratio``, ``max_acceleration_ratio``,
            ``duration`` s, ``max_tracking_error`` rad, ``playback_contact_steps``.
        error: the query raised an exception (``reasons`` holds it) rather than failing a check.
        details: the traceback of an unexpected exception (not a :class:`ManipPlannerError`), else "".
        plan: the :class:`~manip_planner.api.ArmPlan` (kept as :func:`run_suite`'s ``keep_plans`` says).
    """

    query: QuerySpec
    status: str
    reasons: list[str] = field(default_factory=list)
    length: float | None = None
    seconds: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    error: bool = False
    plan: "ArmPlan | None" = None
    details: str = ""

    @property
    def name(self) -> str:
        return self.query.name

    @property
    def passed(self) -> bool:
        return self.status == "solved" and not self.reasons

    @property
    def run(self) -> bool:
        return self.status != "not_run"


@dataclass
class SuiteReport:
    """The outcomes of a suite run, in file order.

    Attributes:
        suite: the suite.
        outcomes: one per query run (or skipped because of a cancel).
        seconds: wall-clock time of the run, s.
        cancelled: the run was cancelled (Ctrl-C) before its end.
        started: when the run started (UTC).
    """

    suite: Suite
    outcomes: list[QueryOutcome]
    seconds: float = 0.0
    cancelled: bool = False
    started: datetime = field(default_factory=lambda: datetime.now(timezone.utc))

    @property
    def passed(self) -> bool:
        """True when every query ran and passed."""
        return not self.cancelled and all(o.passed for o in self.outcomes)

    @property
    def failed(self) -> list[QueryOutcome]:
        """The queries that ran and failed (a check, or an error)."""
        return [o for o in self.outcomes if o.run and not o.passed]

    def counts(self) -> dict[str, int]:
        """``{"queries", "passed", "failed", "errors", "not_run"}``."""
        return {
            "queries": len(self.outcomes),
            "passed": sum(o.passed for o in self.outcomes),
            "failed": sum(o.run and not o.passed and not o.error for o in self.outcomes),
            "errors": sum(o.error for o in self.outcomes),
            "not_run": sum(not o.run for o in self.outcomes),
        }


def evaluate_plan(plan: "ArmPlan", expect: Expectations, *, check_golden: bool = True,
                  metrics: dict[str, float] | None = None) -> list[str]:
    """The reasons (one line each) why ``plan`` does not meet ``expect``; ``[]`` when it does.

    An unsolved plan gives one reason (its status and message) and nothing else is checked.
    Measured values are added to ``metrics`` when given.
    """
    from manip_planner.query import VERIFY_RESOLUTION_FACTOR
    from manip_planner.testing import (
        find_clearance_violations,
        find_limit_violations,
        find_path_violations,
        find_playback_violations,
        path_clearance,
    )

    metrics = {} if metrics is None else metrics
    res = plan.result
    metrics["planning_time"] = float(sum(v for k, v in res.stage_times.items() if k != "verify"))
    if not res.solved:
        msg = plan.message or res.message
        if res.status.value == "timeout":
            msg = f"not solved within the budget of {expect.budget:g} s" + (f" ({msg})" if msg else "")
        return [f"{res.status.value}: {msg}" if msg else res.status.value]
    reasons: list[str] = []
    space = plan.space
    resolution = expect.resolution if expect.resolution is not None else space.resolution * VERIFY_RESOLUTION_FACTOR
    metrics["resolution"] = resolution
    if metrics["planning_time"] > expect.budget:
        reasons.append(f"budget: planning took {metrics['planning_time']:.3f} s > {expect.budget:g} s")
    reasons += [f"path: {v}" for v in find_path_violations(space, plan.path, resolution)]
    goal = res.goal_report
    if goal is not None and goal.position_error is not None:  # a pose or position goal: the end must be on it
        metrics["goal_position_error"] = goal.position_error
        if goal.orientation_error is not None:
            metrics["goal_orientation_error"] = goal.orientation_error
        if not goal.within_tolerance:
            reasons.append(f"goal: final pose error {goal.position_error:.2e} m, {goal.orientation_error} rad "
                           "exceeds the goal's tolerance")
    if expect.min_clearance > 0:
        found = find_clearance_violations(space, plan.path, expect.min_clearance, resolution)
        reasons += [f"clearance: {v}" for v in found]
        if found:
            rep = path_clearance(space, plan.path, expect.min_clearance, resolution)
            metrics["min_clearance"] = rep.distance
    traj = plan.trajectory
    if traj is None:
        reasons.append("trajectory: none was computed")
    else:
        robot = space.robot
        vr, ar = traj.limit_ratios(robot.velocity_limits, robot.acceleration_limits)
        metrics.update(max_velocity_ratio=vr, max_acceleration_ratio=ar, duration=traj.duration)
        reasons += [f"limits: {v}" for v in find_limit_violations(robot, traj, expect.limit_tolerance)]
    if plan.playback is not None:
        pb = plan.playback
        metrics.update(max_tracking_error=pb.max_tracking_error,
                       playback_contact_steps=float(pb.obstacle_contacts + pb.self_contacts))
        reasons += [str(v) for v in find_playback_violations(pb, expect.max_tracking_error,
                                                             allow_contacts=expect.allow_contacts,
                                                             joint_names=space.robot.joint_names)]
    if check_golden and expect.golden_length is not None:
        golden, tol = expect.golden_length, float(expect.golden_tolerance or 0.0)
        dev = abs(res.length - golden) / golden
        if dev > tol:
            reasons.append(f"golden: path length {res.length:.4f} rad differs from the golden {golden:.4f} rad by "
                           f"{100 * dev:.1f} % (tolerance {100 * tol:.1f} %)")
    return reasons


def run_query(suite: Suite, query: QuerySpec, *, cancel: "CancelToken | None" = None, check_golden: bool = True,
              keep_plan: bool = True) -> QueryOutcome:
    """Plan, check and play back one query of ``suite``, headless.

    Each query plans in a fresh :class:`~manip_planner.worlds.arm.ArmSpace` with its fixed seed, so
    its outcome does not depend on which queries ran before it.

    Args:
        cancel: a token that stops the query (status ``"cancelled"``).
        check_golden: compare the path length with the golden value (off while recording new ones).
        keep_plan: keep the :class:`~manip_planner.api.ArmPlan` in the outcome.
    """
    from manip_planner.api import plan as plan_query
    from manip_planner.budget import Budget
    from manip_planner.worlds.arm import ArmSpace

    t0 = time.perf_counter()
    outcome = QueryOutcome(query, "error")
    outcome.metrics["seed"] = float(query.seed)
    try:
        space = ArmSpace(suite.robot, suite.scene)
        plan = plan_query(
            suite.robot, suite.scene, _configuration_arg(query.start), _configuration_arg(query.goal),
            suite.planner.build(space), seed=query.seed, budget=Budget(time_limit=query.expect.budget, cancel=cancel),
            postprocess=suite.planner.pipeline(), space=space, time_parameterization=suite.trajectory,
            playback=suite.playback,
        )
        outcome.status = plan.status.value
        outcome.timings = dict(plan.timings)
        outcome.length = float(plan.result.length) if plan.path is not None else None
        if cancel is not None and cancel.cancelled:  # stop now: the checks below take time
            outcome.status = "cancelled"
            outcome.reasons = ["cancelled: the suite was cancelled while this query ran"]
            outcome.seconds = time.perf_counter() - t0
            return outcome
        t1 = time.perf_counter()
        outcome.reasons = evaluate_plan(plan, query.expect, check_golden=check_golden, metrics=outcome.metrics)
        outcome.timings["checks"] = time.perf_counter() - t1
        if keep_plan:
            outcome.plan = plan
    except Exception as exc:  # noqa: BLE001 - one broken query must not stop the suite; the report names it
        outcome.status, outcome.error = "error", True
        outcome.reasons = [f"error: {type(exc).__name__}: {exc}"]
        if not isinstance(exc, ManipPlannerError):  # an unexpected exception: keep the traceback for the report
            outcome.details = traceback.format_exc()
    outcome.seconds = time.perf_counter() - t0
    return outcome


def _configuration_arg(value: object) -> object:
    return list(value) if isinstance(value, tuple) else value


def run_suite(
    suite: Suite,
    *,
    only: Sequence[str] | None = None,
    progress: Callable[[QueryOutcome], None] | None = None,
    cancel: "CancelToken | None" = None,
    check_golden: bool = True,
    keep_plans: str = "failed",
) -> SuiteReport:
    """Run the queries of ``suite`` in file order (see :func:`run_query`).

    Args:
        only: run only the queries with these names (file order kept).
        progress: called with each outcome as soon as it is known (the command prints a line).
        cancel: a token that stops the run; the query in progress ends ``"cancelled"`` and the rest
            are reported ``"not_run"``.
        check_golden: compare path lengths with the golden values.
        keep_plans: which plans the outcomes keep: ``"all"``, ``"failed"`` (for recordings) or ``"none"``.

    Raises:
        UnknownNameError: a name in ``only`` is not a query of the suite (the names are listed).
        InvalidParameterError: a bad ``keep_plans``.
    """
    if keep_plans not in ("all", "failed", "none"):
        raise InvalidParameterError(f"keep_plans must be 'all', 'failed' or 'none', got {keep_plans!r}")
    queries = list(suite.queries)
    if only:
        wanted = {suite.query(n).name for n in only}
        queries = [q for q in queries if q.name in wanted]
    report = SuiteReport(suite, [])
    t0 = time.perf_counter()
    for q in queries:
        if report.cancelled or (cancel is not None and cancel.cancelled):
            report.cancelled = True
            report.outcomes.append(QueryOutcome(q, "not_run", ["not run: the suite was cancelled"]))
            continue
        try:
            out = run_query(suite, q, cancel=cancel, check_golden=check_golden, keep_plan=keep_plans != "none")
        except KeyboardInterrupt:  # a hard stop after a cancel (see commands.cancel_on_sigint): keep the report
            if cancel is None or not cancel.cancelled:
                raise
            out = QueryOutcome(q, "cancelled", ["cancelled: the suite was cancelled while this query ran"])
        if keep_plans == "failed" and out.passed:
            out.plan = None
        if out.status == "cancelled":
            report.cancelled = True
        report.outcomes.append(out)
        if progress is not None:
            progress(out)
    report.seconds = time.perf_counter() - t0
    return report


# ---------------------------------------------------------------------------------------------- JUnit
def _fmt_metric(key: str, value: float) -> str:
    if key == "seed":
        return str(int(value))
    if key in ("playback_contact_steps",):
        return str(int(value))
    return f"{value:.6g}"


def junit_xml(report: SuiteReport) -> ET.ElementTree:
    """The report as a JUnit XML tree: ``<testsuites>`` with one ``<testsuite>`` and one ``<testcase>`` per
    query (a failed check is a ``<failure>``, an exception an ``<error>``, a query not run ``<skipped>``)."""
    suite = report.suite
    counts = report.counts()
    totals = {
        "name": suite.name,
        "tests": str(counts["queries"]),
        "failures": str(counts["failed"]),
        "errors": str(counts["errors"]),
        "skipped": str(counts["not_run"]),
        "time": f"{report.seconds:.3f}",
    }
    root = ET.Element("testsuites", totals)
    ts = ET.SubElement(root, "testsuite", {**totals, "timestamp": report.started.strftime("%Y-%m-%dT%H:%M:%S")})
    props = ET.SubElement(ts, "properties")
    for k, v in (("suite_file", str(suite.path)), ("robot", suite.robot.name), ("scene", suite.scene.name),
                 ("planner", suite.planner.kind), ("seed", str(suite.seed))):
        ET.SubElement(props, "property", {"name": k, "value": v})
    classname = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"manip_planner.suite.{suite.name}")
    for o in report.outcomes:
        tc = ET.SubElement(ts, "testcase", {"name": o.name, "classname": classname, "time": f"{o.seconds:.3f}"})
        if not o.run:
            ET.SubElement(tc, "skipped", {"message": o.reasons[0] if o.reasons else "not run"})
        elif o.error:
            el = ET.SubElement(tc, "error", {"message": o.reasons[0], "type": "error"})
            el.text = "\n".join(o.reasons + ([o.details] if o.details else []))
        elif not o.passed:
            kind = o.reasons[0].split(":", 1)[0] if o.reasons else o.status
            el = ET.SubElement(tc, "failure", {"message": o.reasons[0] if o.reasons else o.status, "type": kind})
            el.text = "\n".join(o.reasons)
        lines = [f"status: {o.status}", f"start: {o.query.start}", f"goal: {o.query.goal}"]
        if o.length is not None:
            lines.append(f"length_rad: {o.length:.6f}")
        lines += [f"{k}: {_fmt_metric(k, v)}" for k, v in o.metrics.items()]
        lines += [f"time_{k}_s: {v:.4f}" for k, v in o.timings.items()]
        ET.SubElement(tc, "system-out").text = "\n".join(lines)
    ET.indent(root)
    return ET.ElementTree(root)


def write_junit(report: SuiteReport, path: str | Path) -> Path:
    """Write :func:`junit_xml` of ``report`` to ``path`` (UTF-8, with an XML declaration)."""
    from manip_planner.atomic import atomic_open

    p = Path(path)
    with atomic_open(p, "wb") as fh:
        junit_xml(report).write(fh, encoding="utf-8", xml_declaration=True)
    return p


# --------------------------------------------------------------------------------------------- golden
@dataclass(frozen=True)
class GoldenChange:
    """One golden value written by :func:`record_golden`: the query, the old value (``None``: added), the new
    one (rad), and whether a ``golden_tolerance`` line was added with it."""

    query: str
    old: float | None
    new: float
    added_tolerance: bool = False


def _golden_text(value: float) -> str:
    return f"{value:.{GOLDEN_DECIMALS}f}"


def rewrite_golden(text: str, lengths: Mapping[int, float], *, path: str | Path = "<suite>",
                   default_tolerance: float = DEFAULT_GOLDEN_TOLERANCE) -> tuple[str, list[GoldenChange]]:
    """Set ``golden_length`` of the queries ``lengths`` names (by index) in a suite's text.

    Only the value text of an existing ``golden_length = ...`` key changes (its comment stays); a query
    without one gets a ``golden_length`` line after its ``goal`` value (same indentation and line ending),
    plus ``golden_tolerance = default_tolerance`` when neither the query nor ``[defaults]`` has a
    tolerance. Every other byte of the text is kept. The result is parsed again and compared with the
    original data, so an edit that would change anything else is refused.

    Raises:
        SuiteFileError: the text cannot be edited safely (e.g. a query written as an inline table).
    """
    data = tomllib.loads(text)
    layout = TomlLayout(text)
    lines = list(layout.lines)
    queries = data.get("queries") or []
    has_default_tol = "golden_tolerance" in (data.get("defaults") or {})
    inserts: list[tuple[int, list[str]]] = []
    changes: list[GoldenChange] = []
    expected = copy.deepcopy(data)
    for i, value in sorted(lengths.items()):
        if not 0 <= i < len(queries) or not isinstance(queries[i], dict):
            raise SuiteFileError(path, f"queries[{i}]", "no such query table")
        q = queries[i]
        name = str(q.get("name", f"queries[{i}]"))
        new_text = _golden_text(value)
        new = float(new_text)
        old = q.get("golden_length")
        entry = layout.entries.get(f"queries[{i}].golden_length")
        added_tol = False
        if old is not None:
            if entry is None or entry.span is None:
                raise SuiteFileError(path, f"queries[{i}].golden_length", "cannot be found as a one-line "
                                     "'golden_length = <number>' in a [[queries]] table; edit it by hand",
                                     layout.line_of(f"queries[{i}]"))
            a, b = entry.span
            raw = lines[entry.line]
            lines[entry.line] = raw[:a] + new_text + raw[b:]
        else:
            anchor = layout.entries.get(f"queries[{i}].goal")
            if anchor is None:
                raise SuiteFileError(path, f"queries[{i}]", "cannot add golden_length: write the query as a "
                                     "[[queries]] table with a 'goal = ...' line", layout.line_of(f"queries[{i}]"))
            cr = "\r" if lines[anchor.end_line].endswith("\r") else ""
            new_lines = [f"{anchor.indent}golden_length = {new_text}{cr}"]
            if "golden_tolerance" not in q and not has_default_tol:
                new_lines.append(f"{anchor.indent}golden_tolerance = {default_tolerance:g}{cr}")
                expected["queries"][i]["golden_tolerance"] = float(f"{default_tolerance:g}")
                added_tol = True
            inserts.append((anchor.end_line, new_lines))
        expected["queries"][i]["golden_length"] = new
        changes.append(GoldenChange(name, None if old is None else float(old), new, added_tol))
    for after, new_lines in sorted(inserts, reverse=True):
        lines[after + 1: after + 1] = new_lines
    out = "\n".join(lines)
    try:
        reparsed = tomllib.loads(out)
    except tomllib.TOMLDecodeError as exc:  # pragma: no cover - a scanner bug
        raise SuiteFileError(path, "(golden update)", f"the edited text would not parse ({exc}); file left unchanged") from None
    if reparsed != expected:  # pragma: no cover - a scanner bug
        raise SuiteFileError(path, "(golden update)", "the edit would change more than the golden values; file left unchanged")
    return out, changes


def record_golden(suite: Suite, report: SuiteReport, *,
                  default_tolerance: float = DEFAULT_GOLDEN_TOLERANCE) -> list[GoldenChange]:
    """Write the path lengths of the queries of ``report`` that passed (ignoring their old golden value)
    into ``suite``'s file as their new ``golden_length``; see :func:`rewrite_golden`.

    Queries that failed keep their old value. The file is replaced atomically; when no value changes it
    is not touched.

    Raises:
        SuiteFileError: the file changed since it was read, or cannot be edited safely.
    """
    current = suite.path.read_bytes().decode("utf-8")
    if current != suite.text:
        raise SuiteFileError(suite.path, "(file)", "changed since the suite was read; run again")
    lengths = {o.query.index: float(o.length) for o in report.outcomes if o.passed and o.length is not None}
    if not lengths:
        return []
    text, changes = rewrite_golden(current, lengths, path=suite.path, default_tolerance=default_tolerance)
    changes = [c for c in changes if c.old is None or c.old != c.new or c.added_tolerance]
    if text != current:
        _replace_file(suite.path, text)
    return changes


def _replace_file(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8, newlines as they are) to ``path`` atomically, keeping its permissions."""
    from manip_planner.atomic import write_text

    write_text(path, text, newline="")


def recording_name(outcome: QueryOutcome) -> str:
    """File name of a query's recording: ``<index>_<name>.rrd`` with unsafe characters replaced."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", outcome.name).strip("._") or "query"
    return f"{outcome.query.index:02d}_{safe[:80]}.rrd"


__all__ = [
    "DEFAULT_GOLDEN_TOLERANCE",
    "EXPECTATION_KEYS",
    "Expectations",
    "GoldenChange",
    "PlannerSpec",
    "QueryOutcome",
    "QuerySpec",
    "Suite",
    "SuiteFileError",
    "SuiteReport",
    "TomlLayout",
    "evaluate_plan",
    "junit_xml",
    "load_suite",
    "record_golden",
    "recording_name",
    "rewrite_golden",
    "run_query",
    "run_suite",
    "write_junit",
]
