"""Benchmark problem sources: named queries that a benchmark runs, with the world each needs.

A :class:`Problem` is a start and a goal in one world. The world itself is not
held: a problem carries a picklable factory (``world()``) so that benchmark
worker processes build it themselves, once per world (``world_key``).

Sources (the ``--problems`` names of ``manip-planner bench``):

``maze``
    The four cases of the 2D study (:data:`manip_planner.bench.maze_study.CASES`),
    each with its own APF gains. They are fixed by the study and not tuned here,
    so they belong to every split.
``maze-random``
    100 random queries in the same maze (drawn once from a fixed seed; both
    endpoints free, the straight segment between them blocked). Ids 1-10 are
    the ``dev`` split, 11-100 ``eval``, as in MotionBenchMaker.
``mbm``
    The MotionBenchMaker Panda problems (``../shared/mbm/panda/*.json``):
    7 scenes x 100, ``dev`` = ids 1-10, ``eval`` = 11-100.
``scenes``
    The standard queries of the project's own arm scenes (``scenes/*.toml``
    with ``kind = "arm"``), for every robot a scene names (Panda, UR5). They
    belong to every split.

A source may be narrowed to one scene with ``source/scene`` (``mbm/box``).
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from manip_planner.bench.maze_study import CASES
from manip_planner.errors import InvalidParameterError, UnknownNameError
from manip_planner.robot.loader import available_robots, load_robot
from manip_planner.scene.scene import Scene, available_scenes, load_mbm_problems, load_scene
from manip_planner.spaces.arm import ArmSpace
from manip_planner.spaces.base import APFParams, PlanningSpace
from manip_planner.spaces.maze2d import Maze2D, load_maze

#: Splits a benchmark can select. ``all`` takes every problem.
SPLITS = ("dev", "eval", "all")
#: Problem sources, in the order ``--problems`` documents them.
SOURCES = ("maze", "maze-random", "mbm", "scenes")
#: Split label of problems that belong to every split (fixed study cases, hand-made scene queries).
EVERY_SPLIT = "any"

#: Number of maze-random queries, their dev ids, and the seed they are drawn with.
MAZE_RANDOM_COUNT = 100
MAZE_RANDOM_DEV_IDS = range(1, 11)
MAZE_RANDOM_SEED = 20240605


@dataclass(frozen=True)
class Problem:
    """One benchmark query.

    Attributes:
        name: unique label, ``source/scene/id`` (``mbm/box/11``, ``maze/maze-cases/1``).
        scene: the scene the per-scene tables group by (``box``, ``maze-cases`` ...).
        source: the source it came from (one of :data:`SOURCES`).
        split: ``dev``, ``eval`` or :data:`EVERY_SPLIT`.
        world: picklable factory of the planning space.
        world_key: problems with the same key share one built world.
        start, goal: the query (space units: rad, map units).
        id: the problem's number within its scene.
        robot: the robot's name for arm problems, ``None`` for the maze.
        apf: APF gains this problem prescribes to the improved planner (the maze
            cases do), or ``None`` for the space's defaults.
    """

    name: str
    scene: str
    source: str
    split: str
    world: Callable[[], PlanningSpace] = field(repr=False, compare=False)
    world_key: str
    start: tuple[float, ...]
    goal: tuple[float, ...]
    id: int = 0
    robot: str | None = None
    apf: APFParams | None = None

    def in_split(self, split: str) -> bool:
        return split == "all" or self.split in (split, EVERY_SPLIT)


# ----------------------------------------------------------------------------- world factories
@functools.lru_cache(maxsize=4)
def _maze(name: str = "maze_2d") -> Maze2D:
    return load_maze(name)


def maze_world(name: str = "maze_2d") -> Maze2D:
    """The maze scene ``name`` (cached per process: the maze is immutable in use)."""
    return _maze(name)


@functools.lru_cache(maxsize=8)
def _mbm_file(path: str) -> dict:
    """The problems of one MBM file by id (parsed once per process)."""
    return {p.id: p for p in load_mbm_problems(path)}


def mbm_world(path: str, problem_id: int) -> ArmSpace:
    """The arm space of MotionBenchMaker problem ``problem_id`` of the file ``path``."""
    p = _mbm_file(path)[problem_id]
    return _arm_space(p.robot, p.scene)


def scene_world(robot: str, scene: str) -> ArmSpace:
    """The arm space of ``robot`` in the project scene ``scene``."""
    return _arm_space(robot, load_scene(scene))


def _arm_space(robot: str, scene: Scene) -> ArmSpace:
    """An :class:`~manip_planner.spaces.arm.ArmSpace` with the robot's defaults."""
    return ArmSpace(robot, scene)


# ----------------------------------------------------------------------------- sources
def maze_cases() -> list[Problem]:
    """The four study cases (every split)."""
    return [
        Problem(
            name=f"maze/maze-cases/{c.number}",
            scene="maze-cases",
            source="maze",
            split=EVERY_SPLIT,
            world=functools.partial(maze_world, "maze_2d"),
            world_key="maze:maze_2d",
            start=tuple(map(float, c.start)),
            goal=tuple(map(float, c.goal)),
            id=c.number,
            apf=c.apf,
        )
        for c in CASES
    ]


def maze_random(count: int = MAZE_RANDOM_COUNT, seed: int = MAZE_RANDOM_SEED) -> list[Problem]:
    """``count`` random queries in ``maze_2d``: free endpoints, blocked straight segment.

    Drawn from ``seed`` with rejection; the set depends only on the seed and the maze file.
    """
    maze = maze_world("maze_2d")
    rng = np.random.default_rng(seed)
    out: list[Problem] = []
    while len(out) < count:
        a, b = maze.sample(rng), maze.sample(rng)
        a, b = np.round(a, 3), np.round(b, 3)
        if not (maze.are_valid(np.stack([a, b])).all()):
            continue
        if maze.distance(a, b) < 10.0 or maze.motions_valid(a[None], b[None])[0]:
            continue
        i = len(out) + 1
        out.append(
            Problem(
                name=f"maze-random/maze-random/{i}",
                scene="maze-random",
                source="maze-random",
                split="dev" if i in MAZE_RANDOM_DEV_IDS else "eval",
                world=functools.partial(maze_world, "maze_2d"),
                world_key="maze:maze_2d",
                start=tuple(map(float, a)),
                goal=tuple(map(float, b)),
                id=i,
            )
        )
    return out


def default_mbm_dir() -> Path:
    """Where the MotionBenchMaker Panda files are: ``$MANIP_PLANNER_MBM_DIR``, else ``../shared/mbm/panda``
    from the working directory, else from the source tree's top."""
    env = os.environ.get("MANIP_PLANNER_MBM_DIR")
    if env:
        return Path(env)
    candidates = [Path.cwd().parent / "shared" / "mbm" / "panda",
                  Path(__file__).resolve().parents[3] / "shared" / "mbm" / "panda"]
    for c in candidates:
        if c.is_dir():
            return c
    return candidates[0]


def mbm_scenes(mbm_dir: str | Path | None = None) -> list[str]:
    """The MBM scene names (file stems) in ``mbm_dir``."""
    d = Path(mbm_dir) if mbm_dir is not None else default_mbm_dir()
    return sorted(p.stem for p in d.glob("*.json"))


def mbm_problems(mbm_dir: str | Path | None = None, scenes: Iterable[str] | None = None) -> list[Problem]:
    """The MotionBenchMaker problems of ``scenes`` (all scenes by default), in scene and id order."""
    d = Path(mbm_dir) if mbm_dir is not None else default_mbm_dir()
    if not d.is_dir():
        raise InvalidParameterError(
            f"no MotionBenchMaker folder at {d}; pass --mbm-dir or set MANIP_PLANNER_MBM_DIR"
        )
    names = mbm_scenes(d) if scenes is None else list(scenes)
    out: list[Problem] = []
    for scene in names:
        path = d / f"{scene}.json"
        if not path.is_file():
            raise UnknownNameError("MBM scene", scene, mbm_scenes(d))
        for p in _mbm_file(str(path)).values():
            out.append(
                Problem(
                    name=f"mbm/{p.family}/{p.id}",
                    scene=p.family,
                    source="mbm",
                    split=p.split,
                    world=functools.partial(mbm_world, str(path), p.id),
                    world_key=f"mbm:{path}#{p.id}",
                    start=tuple(p.start),
                    goal=tuple(p.goal),
                    id=p.id,
                    robot=p.robot,
                )
            )
    return out


def scene_problems(scenes: Iterable[str] | None = None) -> list[Problem]:
    """The standard queries of the project's arm scenes, per robot that a scene names."""
    names = available_scenes() if scenes is None else list(scenes)
    out: list[Problem] = []
    for scene_name in names:
        scene = load_scene(scene_name)
        for robot_name, queries in sorted(scene.queries.items()):
            if robot_name not in available_robots():
                continue
            robot = load_robot(robot_name)
            named = {**{k: tuple(v) for k, v in robot.configurations.items()}, **scene.named_configurations(robot_name)}
            for i, (a, b) in enumerate(queries, start=1):
                for what, conf in (("start", a), ("goal", b)):
                    if conf not in named:
                        raise UnknownNameError(f"{robot_name} configuration in scene {scene_name} ({what})",
                                               conf, named)
                label = f"{robot_name}-{scene_name}"
                out.append(
                    Problem(
                        name=f"scenes/{label}/{i}",
                        scene=label,
                        source="scenes",
                        split=EVERY_SPLIT,
                        world=functools.partial(scene_world, robot_name, scene_name),
                        world_key=f"scene:{robot_name}:{scene_name}",
                        start=tuple(map(float, named[a])),
                        goal=tuple(map(float, named[b])),
                        id=i,
                        robot=robot_name,
                    )
                )
    return out


def _source_problems(source: str, mbm_dir: str | Path | None) -> list[Problem]:
    if source == "maze":
        return maze_cases()
    if source == "maze-random":
        return maze_random()
    if source == "mbm":
        return mbm_problems(mbm_dir)
    if source == "scenes":
        return scene_problems()
    raise UnknownNameError("problem source", source, SOURCES)


def parse_sources(text: str | Sequence[str]) -> list[tuple[str, str | None]]:
    """``"mbm/box,maze"`` -> ``[("mbm", "box"), ("maze", None)]``; unknown sources raise."""
    items = text.split(",") if isinstance(text, str) else list(text)
    out = []
    for item in items:
        item = item.strip()
        if not item:
            continue
        source, _, scene = item.partition("/")
        if source not in SOURCES:
            raise UnknownNameError("problem source", source, SOURCES)
        out.append((source, scene or None))
    if not out:
        raise InvalidParameterError(f"--problems names no source; valid sources: {', '.join(SOURCES)}")
    return out


def select_problems(
    sources: str | Sequence[str],
    split: str = "eval",
    scenes: Sequence[str] | None = None,
    count: int | None = None,
    mbm_dir: str | Path | None = None,
) -> list[Problem]:
    """The problems of ``sources`` in ``split``, optionally only ``scenes``, at most ``count`` per scene.

    Raises (before any planning):
        UnknownNameError: an unknown source, split or scene (the message lists the valid names).
        InvalidParameterError: a bad count, a missing MBM folder, or an empty selection.
    """
    if split not in SPLITS:
        raise UnknownNameError("split", split, SPLITS)
    if count is not None and (isinstance(count, bool) or int(count) != count or count < 1):
        raise InvalidParameterError(f"count must be a positive integer, got {count!r}")
    pool: list[Problem] = []
    seen: set[str] = set()
    for source, scene in parse_sources(sources):
        problems = _source_problems(source, mbm_dir)
        if scene is not None:
            valid = sorted({p.scene for p in problems})
            if scene not in valid:
                raise UnknownNameError(f"{source} scene", scene, valid)
            problems = [p for p in problems if p.scene == scene]
        for p in problems:
            if p.name not in seen:
                pool.append(p)
                seen.add(p.name)
    if scenes:
        valid = sorted({p.scene for p in pool})
        unknown = [s for s in scenes if s not in valid]
        if unknown:
            raise UnknownNameError("scene", ", ".join(unknown), valid)
        pool = [p for p in pool if p.scene in set(scenes)]
    chosen = [p for p in pool if p.in_split(split)]
    if count is not None:
        per_scene: dict[str, int] = {}
        limited = []
        for p in chosen:
            n = per_scene.get(p.scene, 0)
            if n < count:
                limited.append(p)
                per_scene[p.scene] = n + 1
        chosen = limited
    if not chosen:
        raise InvalidParameterError(
            f"the selection is empty: no problem of {sources!r} in split {split!r}"
            + (f" and scenes {list(scenes)}" if scenes else "")
        )
    return chosen


def problem_seed(problem: Problem, seed_index: int, base_seed: int = 0) -> int:
    """The seed of run ``seed_index`` of ``problem``: a hash of (base seed, problem name, index).

    Independent of which worker runs it, of the order of runs, and of the other
    problems selected; every planner gets the same seed on the same run.
    """
    h = hashlib.sha256(f"{base_seed}|{problem.name}|{seed_index}".encode()).digest()
    return int.from_bytes(h[:4], "little") & 0x7FFFFFFF


__all__ = [
    "EVERY_SPLIT",
    "Problem",
    "SOURCES",
    "SPLITS",
    "default_mbm_dir",
    "maze_cases",
    "maze_random",
    "mbm_problems",
    "mbm_scenes",
    "parse_sources",
    "problem_seed",
    "scene_problems",
    "select_problems",
]
