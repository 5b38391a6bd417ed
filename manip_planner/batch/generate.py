"""Query generators: random valid start/goal pairs in a scene, and MotionBenchMaker problems.

Both return checked :class:`~manip_planner.batch.queries.Query` lists; they
depend only on their arguments (the random one draws from an explicit seed).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from manip_planner.batch.queries import DEFAULT_PLANNER, DEFAULT_TIME_LIMIT, Query, check_queries
from manip_planner.errors import InvalidParameterError
from manip_planner.scene.scene import load_mbm_problems
from manip_planner.spaces.arm import ArmSpace

#: Draws per wanted pair before :func:`random_queries` gives up.
MAX_DRAWS_PER_PAIR = 1000
#: Most queries one call generates.
MAX_GENERATED = 1_000_000


def _count(count: object) -> int:
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_GENERATED:
        raise InvalidParameterError(f"count must be an integer from 1 to {MAX_GENERATED:,}, got {count!r}")
    return count


def random_queries(
    scene: str,
    count: int,
    *,
    robot: str = "panda",
    seed: int = 0,
    planner: str = DEFAULT_PLANNER,
    time_limit: float = DEFAULT_TIME_LIMIT,
    min_distance: float = 0.0,
    progress: bool | None = None,
) -> list[Query]:
    """``count`` queries between collision-free configurations drawn uniformly in the joint limits.

    Args:
        scene: a scene name or ``.toml`` path.
        seed: the generator's seed (the pairs depend on it, the scene and the robot only).
        min_distance: smallest joint-space distance between start and goal, rad.
        progress: show a progress bar on stderr (default: when stderr is a terminal).

    Ids are ``"{scene}-{i}"``, ``i`` from 1. Joint values are rounded to 1e-6 rad
    (they stay collision-free: each rounded state is checked).

    Raises:
        InvalidParameterError: a bad count, or no free pair found in ``MAX_DRAWS_PER_PAIR * count`` draws.
        UnknownNameError, SceneFileError: unknown robot or scene, a malformed scene file.
    """
    count = _count(count)
    space = ArmSpace(robot, scene)
    rng = np.random.default_rng(seed)
    raws: list[dict[str, object]] = []
    draws = 0
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=count, unit="query", file=sys.stderr, disable=not show, mininterval=0.5, dynamic_ncols=True,
               desc=f"generating queries in {Path(scene).stem}")
    while len(raws) < count:
        if draws >= MAX_DRAWS_PER_PAIR * count:
            bar.close()
            raise InvalidParameterError(f"found only {len(raws)} free start/goal pairs in {draws} draws in {scene!r}")
        draws += 1
        a = np.round(space.sample(rng), 6)
        b = np.round(space.sample(rng), 6)
        a, b = np.clip(a, space.lower, space.upper), np.clip(b, space.lower, space.upper)
        if float(np.linalg.norm(a - b)) < min_distance or not (space.is_valid(a) and space.is_valid(b)):
            continue
        raws.append({"id": f"{Path(scene).stem}-{len(raws) + 1}", "robot": robot, "scene": scene,
                     "start": a.tolist(), "goal": b.tolist(), "planner": planner, "time_limit": time_limit})
        bar.update(1)
    bar.close()
    return check_queries(raws, source=f"<random {scene} seed {seed}>")


def mbm_queries(
    files: Sequence[str | Path],
    *,
    count: int | None = None,
    split: str = "all",
    planner: str = DEFAULT_PLANNER,
    time_limit: float = DEFAULT_TIME_LIMIT,
) -> list[Query]:
    """The problems of MotionBenchMaker JSON files as queries with inline scenes.

    Args:
        files: MBM problem files (``box.json`` ...).
        count: the number of queries; the problems are cycled (round ``k`` > 0 adds ``#k``
            to the ids) until there are ``count``; default one query per problem.
        split: ``"dev"``, ``"eval"`` or ``"all"``.

    Ids are ``"{family}/{problem id}"`` (``box/11``, ``box/11#1`` ...).

    Raises:
        InvalidParameterError: no file, a bad count or split, an empty selection.
        SceneFileError: a malformed problem file.
    """
    if not files:
        raise InvalidParameterError("no MotionBenchMaker file given")
    if split not in ("dev", "eval", "all"):
        raise InvalidParameterError(f"split must be dev, eval or all, got {split!r}")
    base: list[dict[str, object]] = []
    for f in files:
        for p in load_mbm_problems(f):
            if split != "all" and p.split != split:
                continue
            base.append({
                "id": f"{p.family}/{p.id}", "robot": p.robot,
                "scene": {"name": p.scene.name, "obstacles": [o.to_dict() for o in p.scene.obstacles]},
                "start": list(p.start), "goal": list(p.goal), "planner": planner, "time_limit": time_limit,
            })
    if not base:
        raise InvalidParameterError(f"no MotionBenchMaker problem in split {split!r} of {[str(f) for f in files]}")
    n = len(base) if count is None else _count(count)
    raws = []
    for i in range(n):
        raw = dict(base[i % len(base)])
        k = i // len(base)
        if k:
            raw["id"] = f"{raw['id']}#{k}"
        raws.append(raw)
    return check_queries(raws, source="<mbm>")


__all__ = ["MAX_GENERATED", "mbm_queries", "random_queries"]
