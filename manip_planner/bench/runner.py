"""The benchmark runner: planners x problems x seeds, interleaved, over worker processes.

Scheduling
    One *task* is one (problem, seed). A task runs every selected planner on
    that problem back to back, in an order that rotates from task to task, so
    that whatever the machine does at that moment hits all planners alike and
    none is always first. Tasks go, seed by seed, to ``workers`` processes as
    they become free. The OMPL variants share one OMPL plan per task (see
    :mod:`manip_planner.bench.ompl_adapter`).

Seeding
    Run ``k`` of a problem gets :func:`~manip_planner.bench.problems.problem_seed`
    (a hash of the base seed, the problem's name and ``k``), the same for every
    planner, whichever worker runs it and in whatever order: a benchmark is
    reproducible run by run.

Budgets and failures
    Each run has ``time_limit`` seconds for planning plus post-processing.
    A run whose stages add up to more (beyond a small tolerance) is an overrun
    and counts as a failure. A planner that raises is recorded as ``crash``.
    A worker that dies (a crash in native code) or does not answer within the
    hard timeout is killed and replaced; the run it was on is recorded as
    ``crash`` or ``overrun``, and the benchmark goes on with the rest.

Output
    One run owns its output folder: it holds ``OUT/.bench.lock`` (an OS file lock,
    released even if the process is killed) and a second run on the same folder is
    refused. At the start the previous run's outputs are removed and ``meta.json``
    is written with ``"state": "running"``; each record is appended to
    ``OUT/runs.jsonl.partial`` as soon as it arrives. At the end (or on Ctrl-C)
    ``runs.jsonl`` is written atomically in problem, seed, planner order, the
    partial file removed, and ``meta.json`` rewritten (``"state": "finished"`` or
    ``"interrupted"``). A killed run leaves its own ``meta.json`` and partial file,
    never a previous run's metadata beside new runs.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import os
import platform
import re
import subprocess
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from manip_planner.bench import ompl_adapter
from manip_planner.bench.metrics import INDEPENDENT_RESOLUTION_FACTOR, evaluate
from manip_planner.bench.ompl_adapter import Outcome
from manip_planner.bench.problems import Problem, problem_seed
from manip_planner.atomic import check_output_folder, write_text
from manip_planner.budget import MAX_TIME_LIMIT_S, Budget
from manip_planner.errors import InvalidParameterError, OutputError, UnknownNameError, check_positive
from manip_planner.postprocess import Pipeline
from manip_planner.space import APFParams, PlanningSpace

#: Our planners (run through :func:`manip_planner.solve`).
OURS = ("apf-rrt-connect", "rrt-connect")
#: Every planner name the benchmark knows.
PLANNERS = OURS + ompl_adapter.VARIANTS
#: The default comparison.
DEFAULT_PLANNERS = ("apf-rrt-connect", "rrt-connect", "ompl-rrtconnect", "ompl-rrtconnect-simplified")

#: Settings each planner kind accepts in ``name(key=value,...)``.
SETTINGS: dict[str, dict[str, type]] = {
    "apf-rrt-connect": {"step": float, "C": float, "K": float, "R": float, "attraction": str, "goal_weight": float},
    "rrt-connect": {"step": float},
    **{v: {"range": float, "validator": str} for v in ompl_adapter.VARIANTS},
}
#: Values of an OMPL variant's ``validator`` setting: OMPL's own discrete motion validator, or our
#: planners' motion-validator object (the same instance, wrapped as an ``ompl.base.MotionValidator``).
OMPL_VALIDATORS = ("ompl", "ours")

#: Seconds a worker may take to build a world before it is replaced.
WORLD_BUILD_TIMEOUT_S = 300.0
#: Seconds a new worker process may take to start (import) and take its first task.
WORKER_START_TIMEOUT_S = 180.0


@dataclass(frozen=True)
class PlannerSpec:
    """One planner of a benchmark: a kind (one of :data:`PLANNERS`), its settings, and its label.

    ``label`` is what records and reports call it: the kind alone, or
    ``kind(key=value,...)`` when settings are given.
    """

    kind: str
    settings: tuple[tuple[str, object], ...] = ()
    label: str = ""

    def __post_init__(self) -> None:
        if not self.label:
            text = self.kind
            if self.settings:
                text += "(" + ",".join(f"{k}={v}" for k, v in self.settings) + ")"
            object.__setattr__(self, "label", text)

    @property
    def is_ompl(self) -> bool:
        return self.kind in ompl_adapter.VARIANTS

    def get(self, key: str, default: object = None) -> object:
        return dict(self.settings).get(key, default)


def _split_top(text: str) -> list[str]:
    """Split on commas outside parentheses."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return [p.strip() for p in parts if p.strip()]


def parse_planners(text: str | Sequence[str]) -> list[PlannerSpec]:
    """``"apf-rrt-connect(step=0.5,K=40),rrt-connect"`` -> planner specs.

    Raises:
        UnknownNameError: an unknown planner or setting (the message lists the valid ones).
        InvalidParameterError: a malformed setting, a repeated planner, or none at all.
    """
    items = _split_top(text) if isinstance(text, str) else [t.strip() for t in text]
    specs: list[PlannerSpec] = []
    for item in items:
        m = re.fullmatch(r"([A-Za-z0-9_+\-]+)\s*(?:\((.*)\))?", item)
        if not m:
            raise InvalidParameterError(f"malformed planner {item!r}; write name or name(key=value,...)")
        kind, args = m.group(1), m.group(2)
        if kind not in PLANNERS:
            raise UnknownNameError("planner", kind, PLANNERS)
        settings = []
        for arg in _split_top(args or ""):
            key, eq, value = arg.partition("=")
            key, value = key.strip(), value.strip()
            if not eq or not key:
                raise InvalidParameterError(f"planner {kind}: setting {arg!r} must be key=value")
            if key not in SETTINGS[kind]:
                raise UnknownNameError(f"{kind} setting", key, SETTINGS[kind])
            if SETTINGS[kind][key] is float:
                try:
                    number = float(value)
                except ValueError:
                    raise InvalidParameterError(f"planner {kind}: {key} must be a number, got {value!r}") from None
                v: object = check_positive(f"planner {kind}: {key}", number, allow_zero=(key == "K"))
            elif key == "validator":
                if value not in OMPL_VALIDATORS:
                    raise UnknownNameError("OMPL motion validator", value, OMPL_VALIDATORS)
                v = value
            else:
                from manip_planner.planners import Attraction

                valid = [a.value for a in Attraction]
                if value not in valid:
                    raise UnknownNameError("attraction mode", value, valid)
                v = value
            settings.append((key, v))
        spec = PlannerSpec(kind, tuple(settings))
        if spec.label in {s.label for s in specs}:
            raise InvalidParameterError(f"planner {spec.label} is listed twice")
        specs.append(spec)
    if not specs:
        raise InvalidParameterError(f"no planner given; valid planners: {', '.join(PLANNERS)}")
    return specs


def planner_groups(specs: Sequence[PlannerSpec]) -> list[tuple[PlannerSpec, ...]]:
    """Planners that run together: each of ours alone, OMPL variants with the same settings as one plan."""
    groups: list[list[PlannerSpec]] = []
    ompl_index: dict[tuple, int] = {}
    for s in specs:
        if s.is_ompl:
            if s.settings in ompl_index:
                groups[ompl_index[s.settings]].append(s)
                continue
            ompl_index[s.settings] = len(groups)
        groups.append([s])
    return [tuple(g) for g in groups]


# ----------------------------------------------------------------------------- one run
def _our_planner(spec: PlannerSpec, problem: Problem, space: PlanningSpace):
    from manip_planner.planners import APFSteering, Attraction, RRTConnect, StraightSteering

    step = spec.get("step")
    if spec.kind == "rrt-connect":
        return RRTConnect(StraightSteering(step), name=spec.label)
    base = problem.apf if problem.apf is not None else space.default_apf_params()
    params = APFParams(
        attraction_gain=float(spec.get("C", base.attraction_gain)),
        repulsion_gain=float(spec.get("K", base.repulsion_gain)),
        influence_radius=float(spec.get("R", base.influence_radius)),
    )
    attraction = Attraction(spec.get("attraction", Attraction.SAMPLE.value))
    kwargs = {"goal_weight": float(spec.get("goal_weight"))} if spec.get("goal_weight") is not None else {}
    return RRTConnect(APFSteering(step_size=step, params=params, attraction=attraction, **kwargs), name=spec.label)


def run_ours(spec: PlannerSpec, problem: Problem, space: PlanningSpace, start, goal, seed: int,
             time_limit: float) -> Outcome:
    """One query of our planner, end to end: plan, shorten, smooth and verify (``solve``'s own verification)."""
    from manip_planner.query import solve

    planner = _our_planner(spec, problem, space)
    r = solve(space, start, goal, planner, Pipeline(), seed=seed, budget=Budget(time_limit=time_limit), verify=True)
    steer = planner.steering
    settings: dict[str, object] = {
        "step": float(steer.step_size if steer.step_size is not None else space.default_step_size),
        "resolution": float(space.resolution),
    }
    if getattr(steer, "params", None) is not None:
        settings.update(C=steer.params.attraction_gain, K=steer.params.repulsion_gain,
                        R=steer.params.influence_radius, attraction=steer.attraction.value,
                        goal_weight=steer.goal_weight)
        arm_apf = getattr(space, "apf", None)
        if arm_apf is not None and hasattr(arm_apf, "task_weight"):
            settings.update(task_weight=arm_apf.task_weight, orientation_scale=arm_apf.orientation_scale)
    times = dict(r.stage_times)  # the verification is part of the query, and of its time
    return Outcome(
        planner=spec.label,
        status=r.status.value,
        message=r.message,
        paths=dict(r.paths),
        path=r.path if r.solved else None,
        stage_times=times,
        stage_counts=dict(r.stage_counts),
        tree_sizes=r.tree_sizes,
        iterations=r.iterations,
        extra={"settings": settings},
    )


def run_group(group: Sequence[PlannerSpec], problem: Problem, space: PlanningSpace, start, goal, seed: int,
              time_limit: float) -> list[Outcome]:
    """The outcomes of one planner group on one run."""
    if group[0].is_ompl:
        ours = group[0].get("validator", "ompl") == "ours"
        outs = ompl_adapter.run_ompl(space, start, goal, seed, time_limit, tuple(s.kind for s in group),
                                     planner_range=group[0].get("range"),
                                     motion_validator=space.motion_validator if ours else None)
        by_kind = {o.planner: o for o in outs}
        result = []
        for s in group:
            o = by_kind[s.kind]
            o.planner = s.label
            result.append(o)
        return result
    return [run_ours(group[0], problem, space, start, goal, seed, time_limit)]


def _time_parameterizer(space: PlanningSpace) -> Callable | None:
    """The time-parameterisation stage for ``space``'s final paths: TOPP-RA within the robot's
    velocity and acceleration limits (:func:`manip_planner.trajectory.time_parameterize`); ``None``
    for spaces without such limits (the maze)."""
    robot = getattr(space, "robot", None)
    if robot is None or getattr(robot, "velocity_limits", None) is None:
        return None
    try:
        from manip_planner.trajectory import time_parameterize
    except ImportError:
        return None

    def duration(sp: PlanningSpace, path: np.ndarray) -> float:
        return time_parameterize(path, robot.velocity_limits, robot.acceleration_limits).duration

    return duration


@dataclass
class _Context:
    """What a worker needs besides the task: the problems and the run settings."""

    problems: list[Problem]
    time_limit: float
    independent_factor: float
    time_param: bool


class _Executor:
    """Runs tasks in the current process (a worker, or the parent with ``workers=0``)."""

    def __init__(self, ctx: _Context) -> None:
        self.ctx = ctx
        self._worlds: dict[str, PlanningSpace] = {}
        self._valid: dict[str, bool] = {}

    def world(self, problem: Problem) -> PlanningSpace:
        space = self._worlds.get(problem.world_key)
        if space is None:
            if len(self._worlds) >= 2:
                self._worlds.pop(next(iter(self._worlds)))
            space = self._worlds[problem.world_key] = problem.world()
        return space

    def run_task(self, task: dict, send: Callable[[tuple], None]) -> None:
        problem = self.ctx.problems[task["problem"]]
        groups: list[tuple[PlannerSpec, ...]] = task["groups"]
        identity = {
            "problem": problem.name, "scene": problem.scene, "source": problem.source, "split": problem.split,
            "problem_id": problem.id, "robot": problem.robot, "seed": task["seed"], "run_seed": task["run_seed"],
            "order": task["order"], "worker": os.getpid(),
        }
        from manip_planner.errors import InvalidStateError

        try:
            space = self.world(problem)
            bad = None
            try:
                start = space.validate_state(problem.start, "start")
            except InvalidStateError as exc:
                bad = ("invalid_start", str(exc))
            if bad is None:
                try:
                    goal = space.validate_state(problem.goal, "goal")
                except InvalidStateError as exc:
                    bad = ("invalid_goal", str(exc))
        except Exception as exc:  # a broken problem fails its runs; the benchmark goes on
            bad = ("crash", f"cannot build the problem: {type(exc).__name__}: {exc}")
        if bad is not None:  # no run possible: an endpoint outside the bounds, or no world
            status, msg = bad
            for gi, group in enumerate(groups):
                send(("start", task["id"], gi, time.time()))
                for s in group:
                    rec = failure_record(identity, s, status, msg, self.ctx.time_limit)
                    if status != "crash":
                        rec["problem_valid"] = False
                    send(("record", task["id"], rec))
            return
        if problem.name not in self._valid:
            free = space.with_padding(0.0) if hasattr(space, "with_padding") else space  # a start within the padding departs
            self._valid[problem.name] = bool(free.is_valid(start) and free.is_valid(goal))
        valid = self._valid[problem.name]
        tp = _time_parameterizer(space) if self.ctx.time_param else None
        for gi, group in enumerate(groups):
            send(("start", task["id"], gi, time.time()))
            try:
                outcomes = run_group(group, problem, space, start, goal, task["run_seed"], self.ctx.time_limit)
            except ompl_adapter.OMPLUnavailableError:
                raise
            except Exception as exc:
                tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
                outcomes = [Outcome(s.label, "crash", message=tb) for s in group]
            for s, o in zip(group, outcomes):
                ident = {**identity, "planner": s.label, "planner_kind": s.kind, "started_at": time.time()}
                try:
                    rec = evaluate(o, space, start, goal, self.ctx.time_limit, ident, valid, tp,
                                   self.ctx.independent_factor)
                except Exception as exc:
                    rec = failure_record(ident, s, "crash", f"metrics failed: {type(exc).__name__}: {exc}",
                                         self.ctx.time_limit)
                send(("record", task["id"], rec))


def failure_record(identity: dict, spec: PlannerSpec, status: str, message: str, time_limit: float) -> dict:
    """A record for a run that produced nothing (crash, overrun, broken problem): every metric empty."""
    from manip_planner.bench.metrics import REQUIRED_KEYS

    rec = {k: None for k in REQUIRED_KEYS}
    rec.update(identity)
    rec.update(planner=spec.label, planner_kind=spec.kind, solved=False, status=status, message=message,
               time_limit_s=time_limit, time_total_s=None, state_checks=None, valid_independent=None)
    return rec


def _worker_main(conn, ctx: _Context) -> None:
    """A worker process: receive tasks, stream back ``start`` / ``record`` / ``done`` messages."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and ends the workers
    ex = _Executor(ctx)
    try:
        while True:
            task = conn.recv()
            if task is None:
                return
            conn.send(("begin", task["id"]))  # the parent's clocks start now, not at dispatch
            try:
                ex.run_task(task, conn.send)
            except ompl_adapter.OMPLUnavailableError as exc:
                conn.send(("fatal", task["id"], str(exc)))
                return
            conn.send(("done", task["id"]))
    except (EOFError, BrokenPipeError):
        return


# ----------------------------------------------------------------------------- the parent
@dataclass
class BenchmarkResult:
    """Records (one per run, in problem, seed, planner order) and what was run."""

    records: list[dict]
    meta: dict[str, object]
    out: Path | None = None


@dataclass
class _Worker:
    proc: mp.Process
    conn: object
    task: dict | None = None
    group: int | None = None
    since: float = 0.0
    begun: bool = False
    received: set = field(default_factory=set)


def machine_info() -> dict[str, object]:
    """The machine, for reports: CPU model, cores, Python, platform."""
    model = platform.processor() or ""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=5).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }


def _versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in ("manip_planner", "numpy", "scipy", "ompl", "mujoco", "pin"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _git() -> dict[str, object]:
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5)
        return {"commit": rev.stdout.strip() or None, "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def run_benchmark(
    problems: Sequence[Problem],
    planners: Sequence[PlannerSpec] | str,
    seeds: int = 1,
    time_limit: float = 1.0,
    workers: int = 2,
    base_seed: int = 0,
    out: str | Path | None = None,
    progress: bool = True,
    independent_factor: float = INDEPENDENT_RESOLUTION_FACTOR,
    hard_timeout: float | None = None,
    time_param: bool = True,
    command: str | None = None,
    world_timeout: float = WORLD_BUILD_TIMEOUT_S,
) -> BenchmarkResult:
    """Run every planner on every problem ``seeds`` times; see the module docstring.

    Args:
        problems: from :func:`~manip_planner.bench.problems.select_problems`.
        planners: specs or a ``--planners`` string.
        seeds: runs per problem and planner.
        time_limit: seconds per run (planning plus post-processing).
        workers: worker processes; 0 runs everything in this process (no watchdog).
        base_seed: changes every run's seed.
        out: folder for ``runs.jsonl`` and ``meta.json`` (created); ``None`` writes nothing.
        progress: show a progress bar on stderr.
        independent_factor: the independent check's resolution, as a fraction of the space's.
        hard_timeout: seconds after which a worker on one planner group is killed
            (default ``10 x time_limit + 30``).
        time_param: run the time-parameterisation stage where the project has one.
        world_timeout: seconds a worker may spend building one problem's world.
        command: the command line, for the report.

    Raises (before anything runs):
        InvalidParameterError, UnknownNameError: bad settings or names, no problems.
        OMPLUnavailableError: an OMPL planner was asked for and OMPL is not installed.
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
    if isinstance(workers, bool) or int(workers) != workers or workers < 0:
        raise InvalidParameterError(f"workers must be an integer >= 0, got {workers!r}")
    if any(s.is_ompl for s in specs) and not ompl_adapter.ompl_available():
        raise ompl_adapter.OMPLUnavailableError(f"the OMPL planners need OMPL's Python bindings; {ompl_adapter.INSTALL_HINT}")
    names = [p.name for p in problems]
    if len(set(names)) != len(names):
        raise InvalidParameterError("problem names must be unique")
    hard_timeout = 10.0 * time_limit + 30.0 if hard_timeout is None else check_positive("hard_timeout", hard_timeout)

    groups = planner_groups(specs)
    tasks = []
    for k in range(int(seeds)):
        for pi, p in enumerate(problems):
            order = len(tasks)
            r = order % len(groups)
            tasks.append({
                "id": order, "order": order, "problem": pi, "seed": k,
                "run_seed": problem_seed(p, k, base_seed),
                "groups": groups[r:] + groups[:r],
            })
    if isinstance(base_seed, bool) or not isinstance(base_seed, (int, np.integer)) or not 0 <= base_seed < 2**63:
        raise InvalidParameterError(f"base_seed must be an integer in [0, 2**63), got {base_seed!r}")
    if time_limit > MAX_TIME_LIMIT_S:
        raise InvalidParameterError(f"time_limit must be at most {MAX_TIME_LIMIT_S:g} s, got {time_limit!r}")
    ctx = _Context(list(problems), float(time_limit), float(independent_factor), time_param)
    out_dir = Path(out) if out is not None else None
    lock = None
    if out_dir is not None:
        try:
            out_dir.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"--out: cannot create {out_dir.parent}: {exc.strerror or exc}") from None
        check_output_folder(out_dir, "--out")
        lock = OutputLock(out_dir)
    try:
        return _run(tasks, specs, problems, ctx, out_dir, workers, seeds, base_seed, time_limit,
                    independent_factor, command, progress, hard_timeout, world_timeout)
    finally:
        if lock is not None:
            lock.release()


#: Files of a previous run that a new run in the same folder removes before it starts.
RUN_FILES = ("runs.jsonl", "runs.jsonl.partial", "meta.json", "report.md", "summary.json", "benchmark.db",
             "plots/time_boxplot.png", "plots/length_boxplot.png", "plots/success_vs_budget.png")


class OutputLock:
    """An exclusive lock on a benchmark output folder (``.bench.lock``, :func:`fcntl.flock`).

    The OS releases it when the process ends, even if it is killed, so a stale lock file never blocks.

    Raises:
        OutputError: another process holds the lock (its pid is in the message).
    """

    NAME = ".bench.lock"

    def __init__(self, folder: Path) -> None:
        import fcntl

        self.path = folder / self.NAME
        try:
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(f"--out: cannot create the lock file {self.path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            other = os.pread(self._fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            raise OutputError(f"--out: another bench run (pid {other}) is writing to {folder}; wait for it to "
                              "finish or give another --out folder") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        import fcntl

        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def _write_meta(out_dir: Path, meta: dict) -> None:
    write_text(out_dir / "meta.json", json.dumps(meta, indent=2, default=_json_default) + "\n")


def _run(tasks: list[dict], specs: list[PlannerSpec], problems: Sequence[Problem], ctx: _Context, out_dir: Path | None,
         workers: int, seeds: int, base_seed: int, time_limit: float, independent_factor: float, command: str | None,
         progress: bool, hard_timeout: float, world_timeout: float) -> BenchmarkResult:
    """Run the tasks of :func:`run_benchmark` (its checks done, its output folder locked)."""
    started = time.time()
    meta: dict[str, object] = {
        "command": command,
        "planners": [s.label for s in specs],
        "problems": len(problems),
        "scenes": sorted({p.scene for p in problems}),
        "splits": sorted({p.split for p in problems}),
        "seeds": int(seeds),
        "base_seed": base_seed,
        "time_limit_s": time_limit,
        "workers": workers,
        "independent_factor": independent_factor,
        "machine": machine_info(),
        "versions": _versions(),
        "git": _git(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(started)),
        "load_average_start": _load(),
        "state": "running",
        "pid": os.getpid(),
    }
    if out_dir is not None:
        for name in RUN_FILES:
            (out_dir / name).unlink(missing_ok=True)
        _write_meta(out_dir, meta)
    n_runs = len(tasks) * len(specs)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_runs, unit="run", file=sys.stderr, mininterval=0.5, dynamic_ncols=True)
    records: list[dict] = []
    sink = (out_dir / "runs.jsonl.partial").open("w") if out_dir is not None else None

    def emit(rec: dict) -> None:
        records.append(rec)
        if sink is not None:
            sink.write(json.dumps(rec, default=_json_default) + "\n")
            sink.flush()
        if bar is not None:
            bar.update(1)
            if rec.get("status") in ("crash", "overrun"):
                bar.write(f"{rec['planner']} on {rec['problem']} seed {rec['seed']}: {rec['status']}: {rec.get('message', '')}")

    interrupted = False
    try:
        if workers == 0:
            ex = _Executor(ctx)
            for t in tasks:
                ex.run_task(t, lambda msg: emit(msg[2]) if msg[0] == "record" else None)
        else:
            _run_pool(tasks, ctx, min(int(workers), len(tasks)), hard_timeout, check_positive("world_timeout", world_timeout), emit)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if sink is not None:
            sink.close()
    meta["wall_time_s"] = round(time.time() - started, 3)
    meta["load_average_end"] = _load()
    meta["runs"] = len(records)
    meta["interrupted"] = interrupted
    meta["state"] = "interrupted" if interrupted else "finished"
    key = {p.name: i for i, p in enumerate(problems)}
    plan_order = {s.label: i for i, s in enumerate(specs)}
    records.sort(key=lambda r: (r["seed"], key[r["problem"]], plan_order.get(r["planner"], 99)))
    if out_dir is not None:
        write_text(out_dir / "runs.jsonl", "".join(json.dumps(rec, default=_json_default) + "\n" for rec in records))
        (out_dir / "runs.jsonl.partial").unlink(missing_ok=True)
        _write_meta(out_dir, meta)
    if interrupted:
        raise KeyboardInterrupt
    return BenchmarkResult(records, meta, out_dir)


def _load() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (other processes on the machine slow every planner alike)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    return str(o)


def _run_pool(tasks: list[dict], ctx: _Context, n: int, hard_timeout: float, world_timeout: float,
              emit: Callable[[dict], None]) -> None:
    """Dispatch ``tasks`` over ``n`` spawned workers, with a watchdog; see the module docstring."""
    from multiprocessing.connection import wait

    mpctx = mp.get_context("spawn")
    pending = deque(tasks)
    by_id = {t["id"]: t for t in tasks}
    workers: list[_Worker] = []

    def spawn() -> _Worker:
        parent, child = mpctx.Pipe()
        proc = mpctx.Process(target=_worker_main, args=(child, ctx), daemon=True)
        proc.start()
        child.close()
        return _Worker(proc, parent)

    def give(w: _Worker) -> None:
        if pending:
            t = pending.popleft()
            w.task, w.group, w.since, w.begun, w.received = t, None, time.monotonic(), False, set()
            w.conn.send(t)
        else:
            w.task = None

    def fail_current(w: _Worker, status: str, message: str) -> None:
        """Record the current group's missing runs as failures and requeue the task's other groups."""
        t = w.task
        if t is None:
            return
        problem = ctx.problems[t["problem"]]
        identity = {
            "problem": problem.name, "scene": problem.scene, "source": problem.source, "split": problem.split,
            "problem_id": problem.id, "robot": problem.robot, "seed": t["seed"], "run_seed": t["run_seed"],
            "order": t["order"], "worker": w.proc.pid,
        }
        gi = 0 if w.group is None else w.group
        for s in t["groups"][gi]:
            if s.label not in w.received:
                emit(failure_record(identity, s, status, message, ctx.time_limit))
        rest = t["groups"][gi + 1:]
        if rest:
            nt = dict(t, groups=rest, id=max(by_id) + 1)
            by_id[nt["id"]] = nt
            pending.appendleft(nt)
        w.task = None

    def replace(w: _Worker) -> _Worker:
        try:
            w.proc.kill()
        except (OSError, AttributeError):
            pass
        w.proc.join(timeout=5)
        try:
            w.conn.close()
        except OSError:
            pass
        nw = spawn()
        workers[workers.index(w)] = nw
        return nw

    try:
        for _ in range(n):
            workers.append(spawn())
        for w in workers:
            give(w)
        while any(w.task is not None for w in workers):
            busy = [w for w in workers if w.task is not None]
            ready = wait([w.conn for w in busy], timeout=0.5)
            for w in busy:
                if w.conn not in ready:
                    continue
                try:
                    while w.conn.poll():
                        msg = w.conn.recv()
                        kind = msg[0]
                        if kind == "begin":
                            w.begun, w.since = True, time.monotonic()
                        elif kind == "start":
                            w.group, w.since = msg[2], time.monotonic()
                        elif kind == "record":
                            w.received.add(msg[2]["planner"])
                            emit(msg[2])
                        elif kind == "done":
                            give(w)
                            break
                        elif kind == "fatal":
                            raise ompl_adapter.OMPLUnavailableError(msg[2])
                except (EOFError, ConnectionResetError, BrokenPipeError):
                    code = w.proc.exitcode
                    fail_current(w, "crash", f"the worker process died (exit code {code})")
                    give(replace(w))
            now = time.monotonic()
            for w in list(workers):
                if w.task is None:
                    continue
                if not w.begun:
                    limit, what = WORKER_START_TIMEOUT_S, "starting"
                elif w.group is None:
                    limit, what = world_timeout, "building the world"
                else:
                    limit, what = hard_timeout, "one planner group"
                if now - w.since > limit:
                    fail_current(w, "overrun", f"killed after {now - w.since:.0f} s on {what} (hard timeout {limit:g} s)")
                    give(replace(w))
                elif not w.proc.is_alive() and not w.conn.poll():
                    fail_current(w, "crash", f"the worker process died (exit code {w.proc.exitcode})")
                    give(replace(w))
    finally:
        for w in workers:
            try:
                w.conn.send(None)
            except (OSError, BrokenPipeError):
                pass
        deadline = time.monotonic() + 5
        for w in workers:
            w.proc.join(timeout=max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join(timeout=5)


__all__ = [
    "BenchmarkResult",
    "OutputLock",
    "DEFAULT_PLANNERS",
    "PLANNERS",
    "PlannerSpec",
    "machine_info",
    "parse_planners",
    "planner_groups",
    "run_benchmark",
    "run_group",
]
