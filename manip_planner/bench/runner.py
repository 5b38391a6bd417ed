"""The benchmark runner: planners x problems x seeds, interleaved, on an engine of :mod:`manip_planner.batch.engines`.

Scheduling
    One (problem, seed) runs every selected planner group
    (:func:`~manip_planner.bench.groups.planner_groups`) in an order that rotates
    from one (problem, seed) to the next, so that whatever the machine does at that
    moment hits all planners alike and none is always first. Each planner group on
    one (problem, seed) is one engine task (:class:`~manip_planner.bench.tasks.BenchTask`);
    the tasks go, in that order, to the ``local`` engine's worker processes or to Ray
    tasks (``engine="ray"``, a local Ray or a cluster at ``address``) as workers
    become free; ``workers=0`` runs them in this process, one after the other
    (no watchdog). The OMPL variants share one OMPL plan per task.

Seeding
    Run ``k`` of a problem gets :func:`~manip_planner.bench.problems.problem_seed`
    (a hash of the base seed, the problem's name and ``k``), the same for every
    planner, whichever worker or engine runs it and in whatever order: a benchmark
    is reproducible run by run.

Budgets and failures
    Each run has ``time_limit`` seconds for planning plus post-processing.
    A run whose stages add up to more (beyond a small tolerance) is an overrun
    and counts as a failure. A planner that raises is recorded as ``crash``.
    A task whose worker dies (a crash in native code) is recorded as ``crash``;
    one still running after ``time_limit x timeout_factor + timeout_grace`` s
    (world building included) has its worker killed and is recorded as
    ``overrun``; the benchmark goes on with the rest.

Output
    See :mod:`manip_planner.bench.output` for the folder and its lock. At the
    start ``meta.json`` is written with ``"state": "running"``; each record is
    appended to ``OUT/runs.jsonl.partial`` as soon as it arrives. At the end (or on
    Ctrl-C) ``runs.jsonl`` is written atomically in problem, seed, planner order,
    the partial file removed, and ``meta.json`` rewritten (``"state": "finished"``
    or ``"interrupted"``). A killed run leaves its own ``meta.json`` and partial
    file, never a previous run's metadata beside new runs.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manip_planner.atomic import check_output_folder, write_text
from manip_planner.batch.engines import ENGINES, make_engine
from manip_planner.bench import ompl_adapter, roboplan_adapter, tasks
from manip_planner.bench.groups import planner_groups
from manip_planner.bench.metrics import INDEPENDENT_RESOLUTION_FACTOR
from manip_planner.bench.output import OutputLock, remove_previous_run
from manip_planner.bench.problems import Problem, problem_seed
from manip_planner.bench.run_meta import git_state, json_default, load_average, machine_info, versions, write_meta
from manip_planner.bench.tasks import BenchTask
from manip_planner.errors import InvalidParameterError, OutputError, UnknownNameError, check_positive
from manip_planner.planners.spec import PlannerSpec, parse_planners
from manip_planner.query.budget import MAX_TIME_LIMIT_S

#: Goal kinds of ``run_benchmark(goals=...)`` / ``manip-planner bench --goals``.
GOAL_KINDS = ("joint", "pose")
#: The default comparison.
DEFAULT_PLANNERS = ("apf-rrt-connect", "rrt-connect", "ompl-rrtconnect", "ompl-rrtconnect-simplified")
#: A task still running after ``time_limit x`` this ``+`` :data:`TIMEOUT_GRACE_S` is killed (``overrun``).
TIMEOUT_FACTOR = 10.0
#: Seconds added to that deadline: building the world (a first numba compile in a new worker takes 30-60 s on
#: a loaded 2-core machine), the metrics, scheduling.
TIMEOUT_GRACE_S = 120.0


@dataclass
class BenchmarkResult:
    """Records (one per run, in problem, seed, planner order) and what was run."""

    records: list[dict]
    meta: dict[str, object]
    out: Path | None = None


def schedule(problems: Sequence[Problem], specs: Sequence[PlannerSpec], seeds: int, base_seed: int,
             time_limit: float, independent_factor: float, time_param: bool, goals: str = "joint") -> list[BenchTask]:
    """The tasks, seed by seed and problem by problem, the planner groups rotating; see the module docstring."""
    groups = planner_groups(specs)
    out: list[BenchTask] = []
    order = 0
    for k in range(int(seeds)):
        for p in problems:
            r = order % len(groups)
            run_seed = problem_seed(p, k, base_seed)
            for group in groups[r:] + groups[:r]:
                out.append(BenchTask(p, group, k, run_seed, order, time_limit, independent_factor, time_param, goals))
            order += 1
    return out


def run_benchmark(
    problems: Sequence[Problem],
    planners: Sequence[PlannerSpec] | str,
    seeds: int = 1,
    time_limit: float = 1.0,
    workers: int | None = 2,
    base_seed: int = 0,
    out: str | Path | None = None,
    progress: bool = True,
    independent_factor: float = INDEPENDENT_RESOLUTION_FACTOR,
    time_param: bool = True,
    command: str | None = None,
    engine: str = "local",
    address: str | None = None,
    timeout_factor: float = TIMEOUT_FACTOR,
    timeout_grace: float = TIMEOUT_GRACE_S,
    goals: str = "joint",
) -> BenchmarkResult:
    """Run every planner on every problem ``seeds`` times; see the module docstring.

    Args:
        problems: from :func:`~manip_planner.bench.problems.select_problems`.
        planners: specs or a ``--planners`` string (:func:`~manip_planner.planners.spec.parse_planners`).
        seeds: runs per problem and planner.
        time_limit: seconds per run (planning plus post-processing).
        workers: worker processes (local) or tasks in flight (ray; ``None``: the cluster's CPUs);
            0 runs everything in this process (no watchdog).
        base_seed: changes every run's seed.
        out: folder for ``runs.jsonl`` and ``meta.json`` (created); ``None`` writes nothing.
        progress: show a progress bar on stderr.
        independent_factor: the independent check's resolution, as a fraction of the space's.
        time_param: run the time-parameterisation stage where the project has one.
        command: the command line, for the report.
        engine: ``"local"`` or ``"ray"``; address: a Ray cluster address (``None``: a local Ray).
        timeout_factor, timeout_grace: a task is killed after ``time_limit x factor + grace`` s.
        goals: ``"joint"`` (the problems' goal configurations) or ``"pose"`` (the end effector's pose at each,
            reached through IK; our planners only).

    Raises (before anything runs):
        InvalidParameterError, UnknownNameError: bad settings or names, no problems.
        OMPLUnavailableError: an OMPL planner was asked for and OMPL is not installed.
        RoboPlanUnavailableError: a RoboPlan planner was asked for and RoboPlan is not installed.
        RayUnavailableError: Ray missing, or the address unreachable.
    """
    specs = parse_planners(planners) if isinstance(planners, str) else list(planners)
    if not specs:
        raise InvalidParameterError("no planner given")
    if not problems:
        raise InvalidParameterError("the selection of problems is empty")
    if isinstance(seeds, bool) or int(seeds) != seeds or seeds < 1:
        raise InvalidParameterError(f"seeds must be a positive integer, got {seeds!r}")
    check_positive("time_limit", time_limit)
    check_positive("independent_factor", independent_factor)
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers or workers < 0):
        raise InvalidParameterError(f"workers must be an integer >= 0, got {workers!r}")
    if engine not in ENGINES:
        raise UnknownNameError("engine", engine, ENGINES)
    if workers == 0 and (engine != "local" or address is not None):
        raise InvalidParameterError("workers=0 runs in this process; it takes neither the ray engine nor an address")
    if any(s.is_ompl for s in specs) and not ompl_adapter.ompl_available():
        raise ompl_adapter.OMPLUnavailableError(
            f"the OMPL planners need OMPL's Python bindings; {ompl_adapter.INSTALL_HINT}")
    if any(s.is_roboplan for s in specs) and not roboplan_adapter.roboplan_available():
        raise roboplan_adapter.RoboPlanUnavailableError(
            f"the RoboPlan planners need RoboPlan's bindings; {roboplan_adapter.INSTALL_HINT}")
    if any(s.is_roboplan for s in specs):
        mazes = [p.name for p in problems if p.source not in ("mbm", "scenes")]
        if mazes:
            raise InvalidParameterError(f"the RoboPlan planners need arm problems; {mazes[0]} is not one")
    names = [p.name for p in problems]
    if len(set(names)) != len(names):
        raise InvalidParameterError("problem names must be unique")
    if isinstance(base_seed, bool) or not isinstance(base_seed, (int, np.integer)) or not 0 <= base_seed < 2**63:
        raise InvalidParameterError(f"base_seed must be an integer in [0, 2**63), got {base_seed!r}")
    if time_limit > MAX_TIME_LIMIT_S:
        raise InvalidParameterError(f"time_limit must be at most {MAX_TIME_LIMIT_S:g} s, got {time_limit!r}")
    if goals not in GOAL_KINDS:
        raise UnknownNameError("goal kind", goals, GOAL_KINDS)
    if goals == "pose":
        others = [s.label for s in specs if s.is_reference]
        if others:
            raise InvalidParameterError(f"pose goals are for our planners (IK goal trees); not for {', '.join(others)}")
        arms = [p.name for p in problems if p.source not in ("mbm", "scenes")]
        if arms:
            raise InvalidParameterError(f"pose goals need arm problems; {arms[0]} is not one")
    task_list = schedule(problems, specs, int(seeds), base_seed, float(time_limit), float(independent_factor),
                         time_param, goals)
    eng = None
    if workers != 0:  # every engine setting checked, a Ray address reached, before the output is touched
        eng = make_engine(engine, workers=None if workers is None else min(int(workers), len(task_list)),
                          address=address, timeout_factor=timeout_factor, timeout_grace=timeout_grace,
                          execute=tasks.run_task)
    out_dir = Path(out) if out is not None else None
    lock = None
    try:
        if out_dir is not None:
            try:
                out_dir.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise OutputError(f"--out: cannot create {out_dir.parent}: {exc.strerror or exc}") from None
            check_output_folder(out_dir, "--out")
            lock = OutputLock(out_dir)
        meta: dict[str, object] = {
            "command": command,
            "planners": [s.label for s in specs],
            "problems": len(problems),
            "scenes": sorted({p.scene for p in problems}),
            "splits": sorted({p.split for p in problems}),
            "seeds": int(seeds),
            "base_seed": base_seed,
            "time_limit_s": time_limit,
            "engine": "in-process" if eng is None else eng.name,
            "workers": 0 if eng is None else eng.workers,
            "independent_factor": independent_factor,
            "goals": goals,
        }
        return _run(task_list, specs, problems, meta, out_dir, eng, progress)
    finally:
        if eng is not None:
            eng.close()
        if lock is not None:
            lock.release()


def _run(task_list: list[BenchTask], specs: list[PlannerSpec], problems: Sequence[Problem], meta: dict,
         out_dir: Path | None, eng, progress: bool) -> BenchmarkResult:
    """Run the tasks of :func:`run_benchmark` (its checks done, its output folder locked)."""
    started = time.time()
    meta.update({
        "machine": machine_info(),
        "versions": versions(),
        "git": git_state(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(started)),
        "load_average_start": load_average(),
        "state": "running",
        "pid": os.getpid(),
    })
    if out_dir is not None:
        remove_previous_run(out_dir)
        write_meta(out_dir, meta)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=sum(len(t.group) for t in task_list), unit="run", file=sys.stderr, mininterval=0.5,
                   dynamic_ncols=True)
    records: list[dict] = []
    sink = (out_dir / "runs.jsonl.partial").open("w") if out_dir is not None else None

    def emit(task_records: list[dict]) -> None:
        for rec in task_records:
            records.append(rec)
            if sink is not None:
                sink.write(json.dumps(rec, default=json_default) + "\n")
                sink.flush()
            if bar is not None:
                bar.update(1)
                if rec.get("status") in ("crash", "overrun"):
                    bar.write(f"{rec['planner']} on {rec['problem']} seed {rec['seed']}: {rec['status']}: "
                              f"{rec.get('message', '')}")

    interrupted = False
    try:
        if eng is None:
            for t in task_list:
                emit(tasks.run_task(t))
        else:
            eng.run(task_list, emit)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if sink is not None:
            sink.close()
    meta["wall_time_s"] = round(time.time() - started, 3)
    meta["load_average_end"] = load_average()
    meta["runs"] = len(records)
    meta["interrupted"] = interrupted
    meta["state"] = "interrupted" if interrupted else "finished"
    key = {p.name: i for i, p in enumerate(problems)}
    plan_order = {s.label: i for i, s in enumerate(specs)}
    records.sort(key=lambda r: (r["seed"], key[r["problem"]], plan_order.get(r["planner"], 99)))
    if out_dir is not None:
        write_text(out_dir / "runs.jsonl", "".join(json.dumps(rec, default=json_default) + "\n" for rec in records))
        (out_dir / "runs.jsonl.partial").unlink(missing_ok=True)
        write_meta(out_dir, meta)
    if interrupted:
        raise KeyboardInterrupt
    return BenchmarkResult(records, meta, out_dir)


__all__ = ["BenchmarkResult", "DEFAULT_PLANNERS", "TIMEOUT_FACTOR", "TIMEOUT_GRACE_S", "run_benchmark", "schedule"]
