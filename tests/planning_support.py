"""Shared helpers of the planner test suite: worlds, queries, planners, and INDEPENDENT path checks.

The independent checks deliberately do not use the space's own motion check:

* maze: every segment is sampled every ``MAZE_SPACING`` map units and each
  sample is tested against the maze's circles and rectangles with a point test
  written here;
* arm: every segment is sampled at ``ARM_REFINE`` x the space's resolution
  (finer than the planner's check and than ``solve``'s verification) and each
  sample is tested with a *separate* MuJoCo collision checker built with zero
  margin (no broad phase, no certification, no caches), plus the joint limits;
  any contact at all fails (``ARM_DEPTH_TOL`` is zero).

This module is also a small command-line tool, used by the cross-process
determinism test: ``python planning_support.py hashes '<json list of jobs>'``
prints the SHA-256 of each stage's path for each job.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manip_planner import (
    APFSteering,
    Attraction,
    Budget,
    Circle,
    Maze2D,
    Rectangle,
    RRTConnect,
    load_maze,
    make_planner,
    solve,
)

#: Spacing (map units) of the independent dense check of maze segments.
MAZE_SPACING = 0.01
#: The independent arm check samples segments at this fraction of the space's resolution.
ARM_REFINE = 1.0 / 8.0
#: Penetration (m) the independent arm check forgives: none. Planned motions are certified against the
#: same zero-margin geometry, so any contact MuJoCo reports is a fault.
ARM_DEPTH_TOL = 0.0
#: Folder of the shared data (MotionBenchMaker problems).
SHARED = Path(__file__).resolve().parents[2] / "shared"
#: Fixed MBM dev problems used for the arm (family, id): both endpoints valid, straight line blocked.
ARM_PROBLEMS = (("box", 1), ("bookshelf_small", 1))


def arm_available() -> bool:
    """True when the arm world module exists (it is being written concurrently)."""
    try:
        return importlib.util.find_spec("manip_planner.spaces.arm") is not None
    except (ImportError, ValueError):
        return False


# --------------------------------------------------------------------------- planners
#: Every planner configuration the contract covers: id -> factory.
PLANNERS = {
    "rrt-connect": lambda: make_planner("rrt-connect"),
    "apf-rrt-connect": lambda: make_planner("apf-rrt-connect"),
    "apf-rrt-connect/sample-and-goal": lambda: make_planner(
        "apf-rrt-connect", attraction=Attraction.SAMPLE_AND_GOAL
    ),
}


def planner(pid: str) -> RRTConnect:
    return PLANNERS[pid]()


def path_hash(path: np.ndarray | None) -> str:
    """SHA-256 of a path's float64 bytes (and shape); ``"none"`` for no path."""
    if path is None:
        return "none"
    a = np.ascontiguousarray(np.asarray(path, dtype=np.float64))
    h = hashlib.sha256(repr(a.shape).encode())
    h.update(a.tobytes())
    return h.hexdigest()


def polyline_length(path: np.ndarray) -> float:
    path = np.asarray(path, dtype=float)
    return float(sum(math.dist(a, b) for a, b in zip(path[:-1], path[1:])))


# --------------------------------------------------------------------------- maze: independent check
def maze_blocked(maze: Maze2D, pts: np.ndarray) -> np.ndarray:
    """Boolean ``(M,)``: which points are off the map or inside (or on the boundary of) an obstacle.

    Written from the maze's obstacle lists, independent of the maze's own checks.
    """
    pts = np.asarray(pts, dtype=float).reshape(-1, 2)
    x, y = pts[:, 0], pts[:, 1]
    bad = (x < 0.0) | (x > maze.width) | (y < 0.0) | (y > maze.height) | ~np.isfinite(x) | ~np.isfinite(y)
    for c in maze.circles:
        bad |= (x - c.x) ** 2 + (y - c.y) ** 2 <= c.radius**2
    for r in maze.rectangles:
        bad |= (x >= r.x_min) & (x <= r.x_max) & (y >= r.y_min) & (y <= r.y_max)
    return bad


def dense_segment_points(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    """``a``, ``b`` and states in between at most ``spacing`` apart (endpoints included)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = max(1, int(math.ceil(float(np.linalg.norm(b - a)) / spacing)))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    # the true segment lies in the box spanned by its ends: clip away 1-ulp overshoots of the interpolation
    pts = np.clip(a + t * (b - a), np.minimum(a, b), np.maximum(a, b))
    pts[0], pts[-1] = a, b
    return pts


def maze_first_bad_segment(maze: Maze2D, path: np.ndarray, spacing: float = MAZE_SPACING) -> int | None:
    """Index of the first segment with a sample in collision (-1: malformed path), or ``None``."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) == 0 or not np.all(np.isfinite(path)):
        return -1
    if len(path) == 1:
        return -1 if maze_blocked(maze, path).any() else None
    pieces, owner = [], []
    for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
        p = dense_segment_points(a, b, spacing)
        pieces.append(p)
        owner.append(np.full(len(p), i))
    bad = maze_blocked(maze, np.concatenate(pieces))
    if bad.any():
        return int(np.concatenate(owner)[np.argmax(bad)])
    return None


def random_free_points(maze: Maze2D, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniformly drawn points that the independent test says are free."""
    out = []
    while len(out) < n:
        q = rng.uniform([0.0, 0.0], [maze.width, maze.height])
        if not maze_blocked(maze, q)[0]:
            out.append(q)
    return np.array(out)


def enclosed_goal_maze() -> tuple[Maze2D, np.ndarray, np.ndarray]:
    """A maze whose goal is enclosed by a closed box of walls: no path exists."""
    walls = [
        Rectangle(36.0, 11.0, 44.0, 12.0),  # bottom
        Rectangle(36.0, 18.0, 44.0, 19.0),  # top
        Rectangle(36.0, 11.0, 37.0, 19.0),  # left
        Rectangle(43.0, 11.0, 44.0, 19.0),  # right
    ]
    maze = Maze2D(50.0, 30.0, circles=[Circle(20.0, 15.0, 3.0)], rectangles=walls)
    return maze, np.array([5.0, 5.0]), np.array([40.0, 15.0])


# --------------------------------------------------------------------------- arm: independent check
class ArmIndependentCheck:
    """Dense, margin-free re-check of arm paths with a separate MuJoCo model."""

    def __init__(self, space) -> None:
        from manip_planner.collision.mujoco import CollisionChecker

        self.space = space
        self.checker = CollisionChecker(space.robot, space.scene)
        self.lower = np.asarray(space.robot.lower, dtype=float)
        self.upper = np.asarray(space.robot.upper, dtype=float)
        self.spacing = space.resolution * ARM_REFINE

    def state_ok(self, q: np.ndarray) -> bool:
        import mujoco

        q = np.asarray(q, dtype=float)
        if not np.all(np.isfinite(q)) or np.any(q < self.lower - 1e-9) or np.any(q > self.upper + 1e-9):
            return False
        c = self.checker
        # static pairs (a static link against an obstacle) are no constraint; MuJoCo never collides them
        c.data.qpos[:] = q
        mujoco.mj_kinematics(c.model, c.data)
        mujoco.mj_collision(c.model, c.data)
        return c.data.ncon == 0 or float(c.data.contact.dist.min()) >= -ARM_DEPTH_TOL

    def first_bad_segment(self, path: np.ndarray) -> int | None:
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != self.space.dof or len(path) == 0:
            return -1
        if not self.state_ok(path[0]):
            return -1
        for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
            for q in dense_segment_points(a, b, self.spacing)[1:]:
                if not self.state_ok(q):
                    return i
        return None


def slab_arm_space(space, joint: int = 0, lo: float = -0.25, hi: float = 0.25):
    """A copy of ``space`` in which every state with ``lo <= q[joint] <= hi`` is invalid.

    The slab spans every other coordinate, so it cuts the joint space in two:
    a query from ``q[joint] < lo`` to ``q[joint] > hi`` is impossible, while every
    check still costs what an arm check costs.
    """
    from manip_planner.spaces.arm import ArmSpace

    class SlabChecker:
        """The arm's checker, plus the slab (states in it are invalid; discrete motion checks only)."""

        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        @property
        def state_checks(self):
            return self.inner.state_checks

        def _in_slab(self, qs):
            qs = np.atleast_2d(qs)
            return (qs[:, joint] >= lo) & (qs[:, joint] <= hi)

        def is_valid(self, q):
            if self._in_slab(q)[0]:
                self.inner.state_checks += 1
                return False
            return self.inner.is_valid(q)

        def all_valid(self, qs):
            qs = np.asarray(qs, dtype=float)
            if len(qs) and self._in_slab(qs).any():
                self.inner.state_checks += 1
                return False
            return self.inner.all_valid(qs)

        def are_valid(self, qs):
            return self.inner.are_valid(qs) & ~self._in_slab(qs)

    inner = ArmSpace(space.robot, space.scene).checker
    return ArmSpace(space.robot, space.scene, certified=False, checker=SlabChecker(inner))


# --------------------------------------------------------------------------- worlds and cases
@functools.lru_cache(maxsize=None)
def build_world(recipe: tuple) -> object:
    """The planning space named by ``recipe`` (cached per process)."""
    kind = recipe[0]
    if kind == "maze":
        return load_maze(recipe[1])
    if kind == "mbm":
        from manip_planner.scene.scene import load_mbm_problem
        from manip_planner.spaces.arm import ArmSpace

        _, family, pid = recipe
        p = load_mbm_problem(SHARED / "mbm" / "panda" / f"{family}.json", pid)
        return ArmSpace(p.robot, p.scene)
    raise ValueError(recipe)


@functools.lru_cache(maxsize=None)
def mbm_endpoints(family: str, pid: int) -> tuple[np.ndarray, np.ndarray]:
    from manip_planner.scene.scene import load_mbm_problem

    p = load_mbm_problem(SHARED / "mbm" / "panda" / f"{family}.json", pid)
    return np.array(p.start, dtype=float), np.array(p.goal, dtype=float)


@functools.lru_cache(maxsize=None)
def independent_checker(recipe: tuple):
    """``path -> first bad segment index or None`` for the world of ``recipe``."""
    space = build_world(recipe)
    if recipe[0] == "maze":
        return functools.partial(maze_first_bad_segment, space)
    return ArmIndependentCheck(space).first_bad_segment


@dataclass(frozen=True)
class Case:
    """One query in one world."""

    id: str
    kind: str  # "maze" or "arm"
    recipe: tuple
    start: tuple[float, ...]
    goal: tuple[float, ...]
    nontrivial: bool  # the straight segment is blocked (so seeds matter)

    @property
    def space(self):
        return build_world(self.recipe)

    def check(self, path) -> int | None:
        return independent_checker(self.recipe)(path)


MAZE_RECIPE = ("maze", "maze_2d")
#: Number of random free maze queries in the contract, and their seed.
MAZE_RANDOM_QUERIES = 3
MAZE_RANDOM_SEED = 1234


def maze_cases() -> list[Case]:
    maze = build_world(MAZE_RECIPE)
    cases = []
    confs = maze.configurations
    for n in (1, 3):
        cases.append(
            Case(f"maze/case{n}", "maze", MAZE_RECIPE, tuple(confs[f"case{n}_start"]), tuple(confs[f"case{n}_goal"]), True)
        )
    rng = np.random.default_rng(MAZE_RANDOM_SEED)
    for i in range(MAZE_RANDOM_QUERIES):
        s, g = random_free_points(maze, rng, 2)
        cases.append(Case(f"maze/random{i}", "maze", MAZE_RECIPE, tuple(s), tuple(g), False))
    return cases


def arm_case_params() -> list[tuple[str, str, int]]:
    return [(f"arm/{family}-{pid}", family, pid) for family, pid in ARM_PROBLEMS]


def arm_case(family: str, pid: int) -> Case:
    s, g = mbm_endpoints(family, pid)
    return Case(f"arm/{family}-{pid}", "arm", ("mbm", family, pid), tuple(s), tuple(g), True)


#: Generous budget for queries that must be solved (solvable in well under 1 s).
SOLVE_BUDGET = Budget(time_limit=30.0, max_iterations=200_000)


def run(case: Case, pid: str, seed: int, budget: Budget = SOLVE_BUDGET):
    return solve(case.space, case.start, case.goal, planner(pid), seed=seed, budget=budget)


# --------------------------------------------------------------------------- subprocess entry
def _case_from_json(spec: dict) -> Case:
    if spec["kind"] == "maze":
        return next(c for c in maze_cases() if c.id == spec["id"])
    return arm_case(spec["family"], spec["pid"])


def stage_hashes(result) -> dict[str, str]:
    out = {k: path_hash(v) for k, v in result.paths.items()}
    out["final"] = path_hash(result.path)
    out["status"] = result.status.value
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] != "hashes":
        print("usage: planning_support.py hashes '<json jobs>'", file=sys.stderr)
        return 2
    jobs = json.loads(argv[1])
    out = []
    for job in jobs:
        case = _case_from_json(job["case"])
        out.append(stage_hashes(run(case, job["planner"], job["seed"])))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
