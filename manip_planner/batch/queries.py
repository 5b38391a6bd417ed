"""Batch queries: the schema, and reading and checking a query file (JSONL or Parquet).

One query is one JSON object (one line of a ``.jsonl`` file, or one row of a
``.parquet`` file with the same columns; a column ``scene``, ``start`` or
``goal`` of a Parquet file may hold JSON text)::

    {"id": "shelf-17",                       # unique string or integer
     "robot": "panda",                       # a robot name
     "scene": "shelf",                       # a scene name, a .toml path (relative to the query file),
                                             #   or {"name": ..., "obstacles": [...], "configurations": {...}}
     "start": "home",                        # a named configuration or joint values, rad
     "goal": [0.1, -0.5, 0, -2.0, 0, 1.6, 0.8],
     "planner": "apf-rrt-connect(step=0.5)", # optional; the benchmark's planner syntax
     "time_limit": 1.0,                      # optional; s, all stages of the query
     "padding": 0.005}                       # optional; m kept from obstacles (default: the robot's)

The planner spec is parsed by :func:`manip_planner.planners.spec.parse_planners`
(the syntax of ``manip-planner bench --planners``), restricted to one of our
planners. Every check that does not need a built world runs here, before any
planning: names, files, primitives, joint counts, finiteness, duplicate ids.
Joint limits and collisions are the worker's business (they give a row with
status ``invalid_start`` / ``invalid_goal``, not an error).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from manip_planner.atomic import atomic_open
from manip_planner.data import loads_json
from manip_planner.errors import InvalidParameterError, ManipPlannerError, SceneFileError, UnknownNameError
from manip_planner.planners.spec import OURS, parse_planners
from manip_planner.query.budget import MAX_TIME_LIMIT_S
from manip_planner.robot.loader import available_robots
from manip_planner.scene.scene import Scene, available_scenes, load_scene

#: Keys a query may have.
QUERY_KEYS = ("id", "robot", "scene", "start", "goal", "planner", "time_limit", "padding")
#: Keys of an inline scene.
INLINE_SCENE_KEYS = ("name", "obstacles", "configurations")
#: A scene may also be ``{"file": path}`` or ``{"name": scene name}``.
#: Most bad queries one error lists.
MAX_REPORTED_ERRORS = 20
#: The planner of a query that names none.
DEFAULT_PLANNER = "apf-rrt-connect"
#: The budget of a query that gives none, s.
DEFAULT_TIME_LIMIT = 1.0


class QueryFileError(SceneFileError):
    """A malformed query. The message names the file, the line (1-based; the row for Parquet) and the field."""

    def __init__(self, path: object, line: int | None, field: str, problem: str) -> None:
        super().__init__(path, field, problem)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        self.args = (f"{where}: field {field!r}: {problem}",)


class QueryFileErrors(QueryFileError):
    """Several malformed queries: the message lists each (up to :data:`MAX_REPORTED_ERRORS`) and the total.

    Attributes:
        errors: every :class:`QueryFileError` found (the first one gives ``line`` and ``field``).
    """

    def __init__(self, errors: Sequence[QueryFileError]) -> None:
        first = errors[0]
        super().__init__(first.path, first.line, first.field, first.problem)
        self.errors = list(errors)
        shown = [str(e) for e in self.errors[:MAX_REPORTED_ERRORS]]
        more = len(self.errors) - len(shown)
        self.args = (f"{len(self.errors)} bad queries:\n  " + "\n  ".join(shown)
                     + (f"\n  ... and {more} more" if more else ""),)


def _raise_collected(errors: Sequence[QueryFileError]) -> None:
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise QueryFileErrors(errors)


class DuplicateQueryIdError(InvalidParameterError):
    """Two queries share an id (the message names both lines)."""


@dataclass(frozen=True)
class Query:
    """One checked batch query (picklable; plain data only, so it travels cheaply to workers).

    Attributes:
        id: unique label.
        robot: robot name.
        scene: ``{"name": str}``, ``{"file": absolute path}`` or ``{"name", "obstacles", "configurations"}``.
        start, goal: a configuration name or joint values (rad) as a tuple.
        planner: the planner spec text, as :func:`~manip_planner.planners.spec.parse_planners` reads it.
        time_limit: s, for all stages together.
        padding: m kept from the obstacles, or ``None`` for the robot's ``[planning] padding``.
    """

    id: str
    robot: str
    scene: Mapping[str, object]
    start: str | tuple[float, ...]
    goal: str | tuple[float, ...]
    planner: str = DEFAULT_PLANNER
    time_limit: float = DEFAULT_TIME_LIMIT
    padding: float | None = None

    @property
    def world_key(self) -> str:
        """Queries with the same key run in the same world (robot + scene)."""
        return f"{self.robot}|{scene_key(self.scene)}"

    @property
    def scene_label(self) -> str:
        """A short name of the scene, for the results."""
        if "file" in self.scene:
            return Path(str(self.scene["file"])).stem
        return str(self.scene.get("name", "inline"))

    def to_dict(self) -> dict[str, object]:
        """The query in the file format (inline scenes inline, files by absolute path)."""
        return {
            "id": self.id, "robot": self.robot, "scene": dict(self.scene),
            "start": self.start if isinstance(self.start, str) else list(self.start),
            "goal": self.goal if isinstance(self.goal, str) else list(self.goal),
            "planner": self.planner, "time_limit": self.time_limit,
            **({} if self.padding is None else {"padding": self.padding}),
        }


def scene_key(scene: Mapping[str, object]) -> str:
    """A stable key of a scene spec: its name, its file, or a hash of its inline contents."""
    if "file" in scene:
        return f"file:{scene['file']}"
    if "obstacles" not in scene:
        return f"name:{scene['name']}"
    text = json.dumps(scene, sort_keys=True, separators=(",", ":"))
    return "inline:" + hashlib.sha256(text.encode()).hexdigest()[:24]


# ----------------------------------------------------------------------------- checking
class _Checker:
    """Checks raw query dicts; caches what it has loaded (robots, scenes, planner specs)."""

    def __init__(self, source: str, base: Path, default_planner: str, default_time_limit: float) -> None:
        self.source, self.base = source, base
        self.default_planner, self.default_time_limit = default_planner, default_time_limit
        self.robots = available_robots()
        self.scenes = available_scenes()
        self._robot_cache: dict[str, object] = {}
        self._scene_cache: dict[str, tuple[dict[str, object], Scene]] = {}
        self._planner_cache: dict[str, str] = {}

    def error(self, line: int | None, field: str, problem: str) -> QueryFileError:
        return QueryFileError(self.source, line, field, problem)

    def robot(self, name: str):
        robot = self._robot_cache.get(name)
        if robot is None:
            from manip_planner.robot.loader import load_robot

            robot = self._robot_cache[name] = load_robot(name)
        return robot

    def check(self, raw: object, line: int | None) -> Query:
        if not isinstance(raw, dict):
            raise self.error(line, "(query)", f"must be a JSON object, got {type(raw).__name__}")
        for key in raw:
            if key not in QUERY_KEYS:
                raise self.error(line, str(key), f"is not a query key; valid keys: {', '.join(QUERY_KEYS)}")
        for key in ("id", "robot", "scene", "start", "goal"):
            if key not in raw or raw[key] is None:
                raise self.error(line, key, "is missing")
        qid = raw["id"]
        if isinstance(qid, bool) or not isinstance(qid, (str, int)) or (isinstance(qid, str) and not qid.strip()):
            raise self.error(line, "id", f"must be a non-empty string or an integer, got {qid!r}")
        robot_name = raw["robot"]
        if not isinstance(robot_name, str) or robot_name not in self.robots:
            raise self.error(line, "robot", f"unknown robot {robot_name!r}; valid robots: {', '.join(self.robots)}")
        scene, scene_obj = self._scene(raw["scene"], line)
        robot = self.robot(robot_name)
        named = set(robot.configurations) | set(scene_obj.named_configurations(robot_name))
        start = self._configuration(raw["start"], "start", line, len(robot.joint_names), named)
        goal = self._configuration(raw["goal"], "goal", line, len(robot.joint_names), named)
        planner = self._planner(raw.get("planner", self.default_planner), line)
        tl = raw.get("time_limit", self.default_time_limit)
        if (isinstance(tl, bool) or not isinstance(tl, (int, float)) or not math.isfinite(tl)
                or not 0 < tl <= MAX_TIME_LIMIT_S):
            raise self.error(line, "time_limit",
                             f"must be a number of seconds > 0 and <= {MAX_TIME_LIMIT_S:g}, got {tl!r}")
        pad = raw.get("padding")
        if pad is not None:
            from manip_planner.collision.arm_checker import check_padding

            if isinstance(pad, bool):
                raise self.error(line, "padding", f"must be a number of metres, got {pad!r}")
            try:
                pad = check_padding(pad)
            except InvalidParameterError as exc:
                raise self.error(line, "padding", f"{exc} (m)") from None
        return Query(str(qid), robot_name, scene, start, goal, planner, float(tl), pad)

    def _scene(self, value: object, line: int | None) -> tuple[dict[str, object], Scene]:
        if isinstance(value, dict) and len(value) == 1 and isinstance(value.get("file", value.get("name")), str):
            value = str(value.get("file", value.get("name")))  # {"file": path} or {"name": scene}
        inline: tuple[list[Mapping[str, object]], str, dict[str, dict[str, Sequence[float]]]] | None = None
        if isinstance(value, str):
            if value.endswith(".toml"):
                path = Path(value)
                path = path if path.is_absolute() else (self.base / path)
                spec: dict[str, object] = {"file": str(path.resolve())}
            elif value in self.scenes:
                spec = {"name": value}
            else:
                raise self.error(line, "scene", f"unknown scene {value!r}; valid scenes: {', '.join(self.scenes)} "
                                 "(or a .toml path, or an inline {\"obstacles\": [...]} object)")
        elif isinstance(value, dict):
            for key in value:
                if key not in INLINE_SCENE_KEYS:
                    raise self.error(line, f"scene.{key}", f"is not a scene key; valid keys: {', '.join(INLINE_SCENE_KEYS)}")
            if not isinstance(value.get("obstacles"), list):
                raise self.error(line, "scene.obstacles", "must be a list of primitives")
            name = value.get("name", "inline")
            if not isinstance(name, str):
                raise self.error(line, "scene.name", f"must be a string, got {name!r}")
            confs = value.get("configurations", {})
            if not isinstance(confs, dict) or not all(isinstance(c, dict) for c in confs.values()):
                raise self.error(line, "scene.configurations", "must map robot names to {name: joint values}")
            spec = {"name": name, "obstacles": value["obstacles"], "configurations": confs}
            # JSON values, checked by Scene.from_primitives (a bad one is a typed error below)
            inline = (value["obstacles"], name, confs)
        else:
            raise self.error(line, "scene", f"must be a scene name, a .toml path or an object, got {value!r}")
        key = scene_key(spec)
        if key in self._scene_cache:  # the first spec object of this scene is shared (memory)
            return self._scene_cache[key]
        try:
            if inline is not None:
                obstacles, scene_name, configurations = inline
                obj = Scene.from_primitives(obstacles, name=scene_name, configurations=configurations)
            else:
                obj = load_scene(str(spec.get("file", spec.get("name"))))
        except SceneFileError as exc:
            raise self.error(line, f"scene.{exc.field}" if "obstacles" in spec else "scene", str(exc)) from None
        except (InvalidParameterError, TypeError, ValueError) as exc:
            raise self.error(line, "scene", str(exc)) from None
        except UnknownNameError as exc:
            raise self.error(line, "scene", str(exc)) from None
        self._scene_cache[key] = (spec, obj)
        return spec, obj

    def _configuration(self, value: object, what: str, line: int | None, dof: int, named: set[str]):
        if isinstance(value, str):
            if value not in named:
                raise self.error(line, what, f"unknown configuration {value!r}; valid names: {', '.join(sorted(named))}")
            return value
        if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise self.error(line, what, f"must be a configuration name or a list of {dof} numbers (rad), got {value!r}")
        if len(value) != dof:
            raise self.error(line, what, f"has {len(value)} joint values; the robot has {dof} arm joints")
        if not all(math.isfinite(v) for v in value):
            raise self.error(line, what, f"must be finite, got {value!r}")
        return tuple(float(v) for v in value)

    def _planner(self, value: object, line: int | None) -> str:
        if not isinstance(value, str):
            raise self.error(line, "planner", f"must be a planner spec string, got {value!r}")
        if value in self._planner_cache:
            return self._planner_cache[value]

        try:
            specs = parse_planners(value)
        except ManipPlannerError as exc:
            raise self.error(line, "planner", str(exc)) from None
        if len(specs) != 1:
            raise self.error(line, "planner", f"must name one planner, got {len(specs)}")
        if specs[0].kind not in OURS:
            raise self.error(line, "planner", f"batch runs our planners only ({', '.join(OURS)}), got {specs[0].kind!r}")
        self._planner_cache[value] = specs[0].label
        return specs[0].label


def check_queries(
    raws: Iterable[object],
    *,
    source: str = "<queries>",
    base: str | Path = ".",
    lines: Sequence[int] | None = None,
    default_planner: str = DEFAULT_PLANNER,
    default_time_limit: float = DEFAULT_TIME_LIMIT,
    prior_errors: Sequence[QueryFileError] = (),
) -> list[Query]:
    """Check raw query dicts (or :class:`Query` objects) and return them as queries.

    Every query is checked; the bad ones are reported together (:class:`QueryFileErrors`).

    Args:
        raws: dicts in the file format, or queries.
        source: the file they came from (for messages).
        base: folder that relative ``.toml`` scene paths are relative to.
        lines: the line (or row) of each, for messages; default 1, 2, ...
        prior_errors: errors already found in the file (lines that are not JSON), reported with these.

    Raises:
        QueryFileError: a malformed query (file, line and field named); :class:`QueryFileErrors` for several.
        DuplicateQueryIdError: two queries with the same id.
        InvalidParameterError: no query at all.
    """
    checker = _Checker(source, Path(base), default_planner, default_time_limit)
    out: list[Query] = []
    seen: dict[str, int] = {}
    errors: list[QueryFileError] = list(prior_errors)
    for i, raw in enumerate(raws):
        line = lines[i] if lines is not None else i + 1
        try:
            q = checker.check(raw.to_dict() if isinstance(raw, Query) else raw, line)
        except QueryFileError as exc:
            errors.append(exc)
            continue
        if q.id in seen:
            raise DuplicateQueryIdError(f"{source}: query id {q.id!r} on line {line} repeats line {seen[q.id]}")
        seen[q.id] = line
        out.append(q)
    _raise_collected(sorted(errors, key=lambda e: e.line or 0))
    if not out:
        raise InvalidParameterError(f"{source}: holds no query")
    return out


def read_queries(path: str | Path, **kwargs: object) -> list[Query]:
    """The checked queries of a ``.jsonl`` (one JSON object a line; blank lines skipped) or ``.parquet`` file.

    Raises:
        QueryFileError, DuplicateQueryIdError: see :func:`check_queries`; an unreadable file or bad JSON.
    """
    path = Path(path)
    if not path.is_file():
        raise QueryFileError(path, None, "(file)", "does not exist or is not a file")
    raws: list[object] = []
    lines: list[int] = []
    bad: list[QueryFileError] = []
    if path.suffix == ".parquet":
        from manip_planner.extras import require_extra

        require_extra("batch", "reading a Parquet query file", ("pyarrow",))
        import pyarrow.parquet as pq

        try:
            rows = pq.read_table(path).to_pylist()
        except Exception as exc:  # pyarrow raises ArrowInvalid and OSError subclasses
            raise QueryFileError(path, None, "(file)", f"is not a readable Parquet file: {exc}") from None
        for i, row in enumerate(rows, start=1):
            try:
                for key in ("scene", "start", "goal"):
                    if isinstance(row.get(key), str) and row[key][:1] in "[{":
                        try:
                            row[key] = loads_json(row[key])
                        except (ValueError, RecursionError) as exc:
                            raise QueryFileError(path, i, key, f"is not valid JSON: {exc}") from None
            except QueryFileError as exc:
                bad.append(exc)
                continue
            raws.append({k: v for k, v in row.items() if v is not None})
            lines.append(i)
    else:
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise QueryFileError(path, None, "(file)", f"cannot be read as UTF-8 text: {exc}") from None
        for i, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                raws.append(loads_json(line))
            except (ValueError, RecursionError) as exc:
                bad.append(QueryFileError(path, i, "(syntax)", f"is not valid JSON: {str(exc)[:200]}"))
                continue
            lines.append(i)
    if not raws:
        _raise_collected(bad)
    return check_queries(raws, source=str(path), base=path.parent, lines=lines, prior_errors=bad,
                         **kwargs)  # type: ignore[arg-type]


def file_hash(path: str | Path) -> str:
    """sha256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def queries_hash(queries: Sequence[Query]) -> str:
    """sha256 of the queries' canonical JSON (for queries that come from no file), hex."""
    h = hashlib.sha256()
    for q in queries:
        h.update(json.dumps(q.to_dict(), sort_keys=True, separators=(",", ":")).encode())
        h.update(b"\n")
    return h.hexdigest()


def write_queries(path: str | Path, queries: Sequence[Query]) -> Path:
    """Write queries as JSONL, atomically (:func:`manip_planner.atomic.atomic_open`).

    Raises:
        OutputError: ``path`` cannot be written (a device, a FIFO, a full disk ...).
    """
    path = Path(path)
    with atomic_open(path, "w") as fh:
        for q in queries:
            fh.write(json.dumps(q.to_dict(), separators=(",", ":")) + "\n")
    return path


__all__ = [
    "DEFAULT_PLANNER",
    "DEFAULT_TIME_LIMIT",
    "DuplicateQueryIdError",
    "Query",
    "MAX_REPORTED_ERRORS",
    "QueryFileError",
    "QueryFileErrors",
    "check_queries",
    "file_hash",
    "queries_hash",
    "read_queries",
    "scene_key",
    "write_queries",
]
