"""The worker side of a batch: one query -> one result row, with the worlds cached per process.

:func:`execute_job` is what every engine runs. It never raises for a query's
own fault: a query that raises gives a row with status ``error`` and the
exception in ``message``. Rows are plain dicts of the columns of
:data:`manip_planner.batch.store.SCHEMA`.

World reuse
    A process keeps the last :data:`WORLD_CACHE_SIZE` worlds
    (:class:`~manip_planner.spaces.arm.ArmSpace`, one per robot and scene) and
    reuses one for every query of the same robot and scene. Planning results do
    not depend on reuse; ``time_world_s`` says what building the world cost
    (0 when reused).
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
import traceback
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from manip_planner.api import plan
from manip_planner.batch.queries import Query
from manip_planner.errors import InvalidStateError
from manip_planner.planners.spec import parse_planner
from manip_planner.query.result import path_length
from manip_planner.scene.scene import Scene, load_scene
from manip_planner.spaces.arm import ArmSpace

#: Worlds a worker process keeps.
WORLD_CACHE_SIZE = 4
#: Jobs between two returns of freed heap memory to the system (see :func:`execute_job`).
TRIM_EVERY = 100
#: Stage names of :func:`manip_planner.plan` that get a ``time_<stage>_s`` column.
STAGES = ("plan", "shortened", "smoothed", "verify", "time_parameterize", "trajectory_check")
#: Path stages that get a ``length_<stage>`` column (plus ``final``).
PATH_STAGES = ("raw", "shortened", "smoothed")
#: Status of a query that raised, of one whose worker died, and of one killed past its deadline.
STATUS_ERROR, STATUS_WORKER_DIED, STATUS_HUNG = "error", "worker_died", "hung"


@dataclass(frozen=True)
class Job:
    """One query with everything a worker needs to run it.

    Attributes:
        query: the query.
        seed: its seed (:func:`manip_planner.batch.seeds.query_seed`).
        code_version: written into the row.
        trajectory: also store the time-parameterised trajectory (times and positions).
    """

    query: Query
    seed: int
    code_version: str
    trajectory: bool = False

    @property
    def budget_s(self) -> float:
        """The query's budget, s (an engine task: it is hung after ``budget_s x factor + grace``)."""
        return self.query.time_limit

    def failure(self, status: str, message: str) -> dict[str, object]:
        """The row of this query when it gave no result (:func:`failure_row`)."""
        return failure_row(self, status, message)


class WorldCache:
    """The last few worlds of this process, by robot and scene (least recently used dropped first)."""

    def __init__(self, size: int = WORLD_CACHE_SIZE) -> None:
        self.size = size
        self._worlds: OrderedDict[str, object] = OrderedDict()
        self.built = 0

    def get(self, query: Query):
        """The world of ``query`` and the seconds spent building it (0.0 when reused)."""
        key = query.world_key
        space = self._worlds.get(key)
        if space is not None:
            self._worlds.move_to_end(key)
            return space, 0.0
        t0 = time.perf_counter()
        space = build_world(query)
        self._worlds[key] = space
        self.built += 1
        while len(self._worlds) > self.size:
            self._worlds.popitem(last=False)
        return space, time.perf_counter() - t0


def build_world(query: Query):
    """A new :class:`~manip_planner.spaces.arm.ArmSpace` of the query's robot and scene."""
    spec = query.scene
    if "obstacles" in spec:
        scene = Scene.from_primitives(spec["obstacles"], name=str(spec.get("name", "inline")),  # type: ignore[arg-type]
                                      configurations=spec.get("configurations") or {})  # type: ignore[arg-type]
    else:
        scene = load_scene(str(spec.get("file", spec.get("name"))))
    return ArmSpace(query.robot, scene)


_CACHE = WorldCache()


def base_row(job: Job) -> dict[str, object]:
    """The columns every row has, whatever happened."""
    q = job.query
    return {
        "id": q.id, "robot": q.robot, "scene": q.scene_label, "world": q.world_key,
        "start": list(q.start) if not isinstance(q.start, str) else None,
        "goal": list(q.goal) if not isinstance(q.goal, str) else None,
        "start_name": q.start if isinstance(q.start, str) else None,
        "goal_name": q.goal if isinstance(q.goal, str) else None,
        "planner": q.planner, "budget_s": q.time_limit, "seed": job.seed, "code_version": job.code_version,
        "solved": False, "verified": False, "message": "",
    }


def failure_row(job: Job, status: str, message: str) -> dict[str, object]:
    """The row of a query that gave no result (it raised, its worker died, or it hung)."""
    return {**base_row(job), "status": status, "message": message}


def _settings(planner, space) -> dict[str, object]:
    steer = planner.steering
    out: dict[str, object] = {
        "name": planner.name,
        "steering": type(steer).__name__,
        "step": float(steer.step_size if steer.step_size is not None else space.default_step_size),
        "resolution": float(space.resolution),
    }
    params = getattr(steer, "params", None)
    if params is not None:
        out.update(C=params.attraction_gain, K=params.repulsion_gain, R=params.influence_radius,
                   attraction=steer.attraction.value, goal_weight=steer.goal_weight)
    return out


def _path(a: np.ndarray | None) -> list[list[float]] | None:
    return None if a is None else np.asarray(a, dtype=float).tolist()


def run_job(job: Job, cache: WorldCache | None = None) -> dict[str, object]:
    """Plan one query (in the current process) and return its row; raises what the query raises."""
    cache = _CACHE if cache is None else cache
    q = job.query
    row = base_row(job)
    space, t_world = cache.get(q)
    row["time_world_s"] = t_world
    spec = parse_planner(q.planner)  # the query's planner configuration (manip_planner.planners.spec)
    planner = spec.build(space)
    row["planner_settings"] = json.dumps(_settings(planner, space), sort_keys=True)
    try:
        start = space.configuration(q.start, "start")
    except InvalidStateError as exc:
        return {**row, "status": "invalid_start", "message": str(exc)}
    try:
        goal = space.configuration(q.goal, "goal")
    except InvalidStateError as exc:
        return {**row, "status": "invalid_goal", "message": str(exc), "start": start.tolist()}
    row["start"], row["goal"] = start.tolist(), goal.tolist()
    t0 = time.perf_counter()
    out = plan(space.robot, space.scene, start, goal, planner, seed=job.seed, time_limit=q.time_limit,
               postprocess=spec.pipeline(), space=space, playback=None, padding=q.padding)
    row["padding_m"] = float(out.space.padding)
    row["time_total_s"] = time.perf_counter() - t0
    r = out.result
    row.update(status=out.status.value, solved=bool(out.solved), verified=bool(r.verified),
               message=out.message or r.message, iterations=int(r.iterations))
    for stage in STAGES:
        if stage in out.timings:
            row[f"time_{stage}_s"] = float(out.timings[stage])
    for stage in PATH_STAGES:
        if stage in r.paths:
            row[f"length_{stage}"] = path_length(r.paths[stage])
    sizes = r.tree_sizes
    if len(sizes) == 2:
        row["tree_start"], row["tree_goal"] = int(sizes[0]), int(sizes[1])
    counts = r.counts
    row.update(state_checks=int(counts.state_checks), motion_checks=int(counts.motion_checks),
               nearest_queries=int(counts.nearest_queries))
    if r.path is not None:
        row.update(length_final=path_length(r.path), waypoints=int(len(r.path)), path=_path(r.path))
    traj = out.trajectory
    if traj is not None:
        row.update(trajectory_method=traj.method, trajectory_duration_s=traj.duration,
                   trajectory_collision_free=out.trajectory_valid)
        if job.trajectory:
            row.update(trajectory_times=np.asarray(traj.times, float).tolist(), trajectory_positions=_path(traj.positions))
    return row


def _malloc_trim():
    """glibc's ``malloc_trim`` (``None`` elsewhere)."""
    try:
        import ctypes

        return ctypes.CDLL("libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return None


_TRIM = _malloc_trim()
_jobs_run = 0


def execute_job(job: Job) -> dict[str, object]:
    """Run one query and return its row; a query that raises gives a row with status ``error``.

    Every :data:`TRIM_EVERY` jobs the process hands freed heap memory back to the system (glibc
    ``malloc_trim``): planning frees all it allocates, but without this the worker's resident
    memory creeps up as the allocator keeps freed pages of worlds and trees of different sizes.
    """
    global _jobs_run
    try:
        return run_job(job)
    except Exception as exc:  # the batch goes on; the reason is in the row
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return failure_row(job, STATUS_ERROR, tb)
    finally:
        _jobs_run += 1
        if _TRIM is not None and _jobs_run % TRIM_EVERY == 0:
            _TRIM(0)


def worker_pid() -> int:
    """This process's pid (engines call it once per worker, which also imports everything)."""
    import manip_planner.api  # noqa: F401  (the heavy imports, before the first timed query)
    import manip_planner.spaces.arm  # noqa: F401

    return os.getpid()


def worker_init(parent_pid: int, interval: float = 1.0) -> None:
    """Set up a local worker process: Ctrl-C is the driver's business (the driver stops the workers, so an
    interrupted query is not recorded as a failure), and the process ends (``os._exit``) soon after
    ``parent_pid`` is gone, so that a killed driver leaves no orphaned workers behind."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(interval)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


__all__ = [
    "Job",
    "STATUS_ERROR",
    "STATUS_HUNG",
    "STATUS_WORKER_DIED",
    "WorldCache",
    "build_world",
    "execute_job",
    "worker_init",
    "failure_row",
    "run_job",
    "worker_pid",
]
