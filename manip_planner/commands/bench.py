"""``manip-planner bench``: planners x problems x seeds, side by side, with tables and plots."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from manip_planner.atomic import check_output_folder
from manip_planner.commands import EXIT_CANCELLED, EXIT_OK, MAX_RUNS, check_count, check_seed, check_time_limit


def add_parser(sub: argparse._SubParsersAction) -> None:
    from manip_planner.batch.engines import ENGINES
    from manip_planner.bench.output import RUNS_FOLDER
    from manip_planner.bench.problems import SOURCES, SPLITS
    from manip_planner.bench.runner import DEFAULT_PLANNERS
    from manip_planner.planners.spec import PLANNERS

    p = sub.add_parser(
        "bench",
        help="benchmark planners against each other (and OMPL) on MBM, scene and maze problems",
        description=(
            "Run planners x problems x seeds, interleaved, over local worker processes or Ray, and write "
            "OUT/runs.jsonl (one JSON object per run), OUT/report.md (tables per scene and overall), "
            "OUT/plots/*.png, OUT/summary.json and OUT/benchmark.db (Planner Arena). "
            "Every setting is checked before anything runs."
        ),
        epilog=(
            "planners: " + ", ".join(PLANNERS) + ". Settings in parentheses make variants, e.g. "
            "'apf-rrt-connect(step=0.5,C=1,K=0.3,R=0.05,attraction=sample_and_goal)', 'rrt-connect(step=0.5)', "
            "'ompl-rrtconnect(range=1.0)'. Problem sources: " + ", ".join(SOURCES) +
            "; narrow one to a scene with source/scene (mbm/box). The OMPL planners need the bench extra."
        ),
    )
    p.add_argument("--problems", default="mbm", help="comma-separated problem sources (default mbm)")
    p.add_argument("--split", default="eval", help=f"problem split: {', '.join(SPLITS)} (default eval)")
    p.add_argument("--scenes", help="comma-separated scene names to keep (default: every scene of the sources)")
    p.add_argument("--count", type=int, help="at most this many problems per scene (default: all)")
    p.add_argument("--planners", default=",".join(DEFAULT_PLANNERS),
                   help=f"comma-separated planners (default {','.join(DEFAULT_PLANNERS)})")
    p.add_argument("--goals", choices=("joint", "pose"), default="joint",
                   help="joint: the problems' goal configurations (default); pose: the end effector's pose at each, "
                        "reached through IK (1 mm, 0.01 rad; our planners only)")
    p.add_argument("--seeds", type=int, default=1, help="runs per problem and planner (default 1)")
    p.add_argument("--time-limit", type=float, default=1.0, help="budget per run in s, all stages (default 1)")
    p.add_argument("--engine", choices=ENGINES, default="local",
                   help="local worker processes, or Ray actors (a local Ray, or the cluster at --address)")
    p.add_argument("--address", help="a Ray cluster address, HOST:PORT (ray engine; default: start a local Ray)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (local, default 2; 0 = in this process) or tasks in flight "
                        "(ray, default the cluster's CPUs)")
    p.add_argument("--seed", type=int, default=0, help="base seed of every run's seed (default 0)")
    p.add_argument("--out", type=Path, default=None,
                   help=f"output folder (default: a fresh {RUNS_FOLDER}/<UTC time>-<settings hash>/ folder)")
    p.add_argument("--mbm-dir", type=Path, help="folder of the MBM Panda JSON files (default ../shared/mbm/panda)")
    p.add_argument("--independent-factor", type=float, default=None,
                   help="resolution of the independent path check as a fraction of the planners' (default 0.1)")
    p.add_argument("--title", default="Benchmark report", help="title of report.md")
    p.add_argument("--no-report", action="store_true", help="write runs.jsonl and meta.json only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from manip_planner.bench.metrics import INDEPENDENT_RESOLUTION_FACTOR
    from manip_planner.bench.output import default_run_folder
    from manip_planner.bench.problems import select_problems
    from manip_planner.bench.report import write_report
    from manip_planner.bench.runner import run_benchmark
    from manip_planner.bench.stats import roles_in, summarize, targets
    from manip_planner.errors import InvalidParameterError
    from manip_planner.planners.spec import parse_planners

    check_seed(args.seed)
    check_time_limit(args.time_limit)
    check_count("--seeds", args.seeds, MAX_RUNS)
    if args.workers is not None:
        check_count("--workers", args.workers, 64, least=0)
    if args.address is not None and args.engine != "ray":
        raise InvalidParameterError("--address is for --engine ray")
    workers = (2 if args.engine == "local" else None) if args.workers is None else args.workers
    if args.out is not None:
        check_output_folder(args.out, "--out", create=False)
    planners = parse_planners(args.planners)
    scenes = [s.strip() for s in args.scenes.split(",") if s.strip()] if args.scenes else None
    problems = select_problems(args.problems, args.split, scenes, args.count, args.mbm_dir)
    factor = INDEPENDENT_RESOLUTION_FACTOR if args.independent_factor is None else args.independent_factor
    if args.out is None:
        args.out = default_run_folder({"planners": [s.label for s in planners], "problems": [p.name for p in problems],
                                       "seeds": args.seeds, "seed": args.seed, "time_limit": args.time_limit,
                                       "independent_factor": factor})
    command = "manip-planner " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    where = "in this process" if workers == 0 else f"{args.engine} engine, {workers or 'all Ray'} workers"
    print(
        f"bench: {len(problems)} problems x {args.seeds} seeds x {len(planners)} planners "
        f"({', '.join(s.label for s in planners)}), {args.time_limit:g} s per run, {where}; writing to {args.out}",
        file=sys.stderr,
    )
    try:
        result = run_benchmark(
            problems, planners, seeds=args.seeds, time_limit=args.time_limit, workers=workers,
            base_seed=args.seed, out=args.out, progress=not args.no_progress, independent_factor=factor,
            command=command, engine=args.engine, address=args.address, goals=args.goals,
        )
    except KeyboardInterrupt:
        runs = args.out / "runs.jsonl"
        kept = sum(1 for line in runs.open() if line.strip()) if runs.is_file() else 0
        if kept:
            print(f"bench: cancelled; {kept} finished runs kept in {runs} (meta.json says interrupted). Build the "
                  f"report from them with: python -m manip_planner.bench.report {shlex.quote(str(args.out))}",
                  file=sys.stderr)
        else:
            print("bench: cancelled before any run finished; nothing to report", file=sys.stderr)
        return EXIT_CANCELLED
    print(f"wrote {args.out / 'runs.jsonl'} ({len(result.records)} runs, {result.meta['wall_time_s']:.1f} s)")
    if not args.no_report:
        written = write_report(args.out, result.records, result.meta, args.title)
        for name in ("report", "summary", "database"):
            print(f"wrote {written[name]}")
        print(
            f"wrote {len([k for k in written if k not in ('report', 'summary', 'database')])} plots in "
            f"{args.out / 'plots'}"
        )
        summary = summarize(result.records)
        for i, (improved, baseline) in enumerate(roles_in(result.records)):
            for what, measured, met in targets(result.records, summary, result.meta, improved, baseline, i == 0):
                mark = "n/a" if met is None else ("met" if met else "NOT met")
                print(f"  [{mark}] {what}: {measured}")
    return EXIT_OK
