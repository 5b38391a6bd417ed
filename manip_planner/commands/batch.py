"""``manip-planner batch``: many queries, on local processes or Ray, into a resumable Parquet dataset."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from manip_planner.commands import EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    from manip_planner.batch.engines import ENGINES, MAX_WORKERS, TIMEOUT_FACTOR, TIMEOUT_GRACE_S
    from manip_planner.batch.generate import MAX_GENERATED
    from manip_planner.batch.queries import DEFAULT_PLANNER, DEFAULT_TIME_LIMIT

    p = sub.add_parser(
        "batch",
        help="plan many queries (a JSONL/Parquet file, or generated) into Parquet parts; resumable; local or Ray",
        description=(
            "Plan every query of QUERIES (JSONL: one JSON object a line; or Parquet) and write one row per query "
            "to OUT/part-*.parquet. Running again on the same --out resumes: queries already there are skipped. "
            "Every query is checked before any planning."
        ),
        epilog=(
            "A query: {\"id\": ..., \"robot\": \"panda\", \"scene\": \"shelf\" | \"file.toml\" | {\"obstacles\": [...]}, "
            "\"start\": \"home\" | [rad ...], \"goal\": ..., \"planner\": \"apf-rrt-connect(step=0.5)\", \"time_limit\": 1.0}. "
            "--generate random --scene S --count N samples free start/goal pairs; --generate mbm uses "
            "the MotionBenchMaker files of --mbm-dir. Ray: --engine ray starts a local Ray, --address HOST:PORT joins a cluster."
        ),
    )
    p.add_argument("queries", nargs="?", type=Path, help="query file (.jsonl or .parquet); omit with --generate")
    p.add_argument("--out", type=Path, required=True, help="results folder (created; resumed if it exists)")
    p.add_argument("--engine", default="local", help=f"{' or '.join(ENGINES)} (default local)")
    p.add_argument("--address", help="Ray cluster address HOST:PORT (ray engine; default: start a local Ray)")
    p.add_argument("--workers", type=int,
                   help=f"worker processes (local, default 2) or tasks in flight (ray, default: its CPUs); "
                        f"at most {MAX_WORKERS}, and a warning above this machine's CPU count")
    p.add_argument("--seed", type=int, default=0, help="batch seed; each query's seed is a hash of it and the id (default 0)")
    p.add_argument("--generate", choices=("random", "mbm"), help="generate the queries instead of reading a file")
    p.add_argument("--robot", default="panda", help="robot of generated random queries (default panda)")
    p.add_argument("--scene", help="scene of generated random queries")
    p.add_argument("--count", type=int,
                   help=f"number of generated queries, at most {MAX_GENERATED:,} (mbm: default one per problem)")
    p.add_argument("--generator-seed", type=int, default=0, help="seed of the random query generator (default 0)")
    p.add_argument("--mbm-dir", type=Path, help="folder of MotionBenchMaker JSON files (default ../shared/mbm/panda)")
    p.add_argument("--split", default="all", help="MBM split of generated queries: dev, eval, all (default all)")
    p.add_argument("--planner", default=DEFAULT_PLANNER, help=f"planner of queries that name none (default {DEFAULT_PLANNER})")
    p.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT,
                   help=f"budget in s of queries that give none (default {DEFAULT_TIME_LIMIT:g})")
    p.add_argument("--trajectory", action="store_true", help="also store each trajectory's samples")
    p.add_argument("--timeout-factor", type=float, default=TIMEOUT_FACTOR,
                   help=f"kill a query after time_limit x this + --timeout-grace s (default {TIMEOUT_FACTOR:g})")
    p.add_argument("--timeout-grace", type=float, default=TIMEOUT_GRACE_S, help=f"s (default {TIMEOUT_GRACE_S:g})")
    p.add_argument("--part-rows", type=int, default=1000, help="rows per Parquet part (default 1000)")
    p.add_argument("--no-progress", "--quiet", dest="no_progress", action="store_true",
                   help="no progress bars (they are also off when stderr is not a terminal); the summary line stays")
    p.set_defaults(run=run)


def _queries(args: argparse.Namespace):
    from manip_planner.batch import generate
    from manip_planner.errors import InvalidParameterError

    if args.generate is None:
        if args.queries is None:
            raise InvalidParameterError("give a query file, or --generate random|mbm")
        return args.queries, None
    if args.queries is not None:
        raise InvalidParameterError("give a query file or --generate, not both")
    if args.generate == "random":
        if not args.scene or args.count is None:
            raise InvalidParameterError("--generate random needs --scene and --count")
        qs = generate.random_queries(args.scene, args.count, robot=args.robot, seed=args.generator_seed,
                                     planner=args.planner, time_limit=args.time_limit,
                                     progress=False if args.no_progress else None)
        return qs, f"random scene={args.scene} robot={args.robot} count={args.count} seed={args.generator_seed}"
    from manip_planner.bench.problems import default_mbm_dir

    folder = args.mbm_dir or default_mbm_dir()
    files = sorted(Path(folder).glob("*.json"))
    if not files:
        raise InvalidParameterError(f"no MotionBenchMaker files (*.json) in {folder}; pass --mbm-dir")
    qs = generate.mbm_queries(files, count=args.count, split=args.split, planner=args.planner, time_limit=args.time_limit)
    return qs, f"mbm dir={folder} split={args.split} count={args.count}"


def run(args: argparse.Namespace) -> int:
    from manip_planner.atomic import check_output_folder
    from manip_planner.batch.run import plan_many
    from manip_planner.batch.engines import MAX_WORKERS, WorkersWarning, check_engine
    from manip_planner.batch.generate import MAX_GENERATED
    from manip_planner.commands import check_count, check_time_limit

    if args.workers is not None:
        check_count("--workers", args.workers, MAX_WORKERS)
    if args.count is not None:
        check_count("--count", args.count, MAX_GENERATED)
    check_count("--part-rows", args.part_rows, 10_000_000)
    check_time_limit(args.time_limit)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", WorkersWarning)
        check_engine(args.engine, workers=args.workers, address=args.address, timeout_factor=args.timeout_factor,
                     timeout_grace=args.timeout_grace)
    for w in caught:
        print(f"manip-planner batch: warning: {w.message}", file=sys.stderr)
    check_output_folder(args.out, "--out", create=False)
    queries, source = _queries(args)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WorkersWarning)  # said once above
        summary = plan_many(
            queries, out=args.out, engine=args.engine, address=args.address, workers=args.workers, seed=args.seed,
            trajectory=args.trajectory, timeout_factor=args.timeout_factor, timeout_grace=args.timeout_grace,
            rows_per_part=args.part_rows, progress=False if args.no_progress else None, source=source,
        )
    print(
        f"batch: {summary.total} queries, {summary.skipped} already in {summary.out}, {summary.ran} planned "
        f"({summary.solved} solved, {summary.failed} failed) in {summary.wall_s:.1f} s "
        f"({summary.rate:.1f} queries/s, {summary.engine} engine, {summary.workers} workers)"
    )
    return EXIT_OK
