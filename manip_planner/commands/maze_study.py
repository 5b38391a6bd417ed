"""``manip-planner maze-study``: the 2D reproduction study of Zhu et al."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from manip_planner.atomic import write_text
from manip_planner.commands import (
    EXIT_CANCELLED,
    EXIT_OK,
    MAX_RUNS,
    cancel_on_sigint,
    check_count,
    check_outputs,
    check_seed,
    check_time_limit,
)
from manip_planner.planners import Attraction


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "maze-study",
        help="run the 2D maze study (4 cases x 2 planners)",
        description="Run the four cases of the original 2D study with plain and APF-guided RRT-Connect.",
    )
    p.add_argument("--runs", type=int, default=50, help="runs per case and planner (default 50)")
    p.add_argument("--cases", default="1,2,3,4", help="comma-separated case numbers (default 1,2,3,4)")
    p.add_argument("--time-limit", type=float, default=1.0, help="budget per query in s (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of run 0; run i uses seed+i (default 0)")
    p.add_argument(
        "--attraction",
        choices=[a.value for a in Attraction],
        default=Attraction.SAMPLE.value,
        help="APF attraction mode (default: sample)",
    )
    p.add_argument("--straight-connect", action="store_true",
                   help="the improved planner's CONNECT steps go straight (default: APF-steered like EXTEND)")
    p.add_argument("--json", type=Path, help="write the aggregated results as JSON here")
    p.add_argument("--rrd", type=Path, help="write a rerun recording of one run per case here")
    p.add_argument("--spawn", action="store_true", help="open the rerun viewer with the recording")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from manip_planner.bench.maze_study import format_table, run_study, study_json
    from manip_planner.errors import InvalidParameterError

    try:
        cases = [int(c) for c in args.cases.split(",") if c.strip()]
    except ValueError:
        raise InvalidParameterError(f"--cases must be comma-separated integers, got {args.cases!r}") from None
    if not cases:
        raise InvalidParameterError(f"--cases names no case, got {args.cases!r}; valid cases: 1, 2, 3, 4")
    check_time_limit(args.time_limit)
    check_count("--runs", args.runs, MAX_RUNS)
    check_seed(args.seed)
    check_outputs({"--json": args.json, "--rrd": args.rrd})
    if args.rrd is not None or args.spawn:
        from manip_planner.commands.recording import check_recording_args

        check_recording_args(args.rrd, args.spawn)

    from tqdm import tqdm

    bars: list[tqdm] = []  # made at the first finished query, after run_study has checked the cases

    def progress(done: int, total: int) -> None:
        if not bars:
            bars.append(tqdm(total=total, unit="query", file=sys.stderr, mininterval=0.5, dynamic_ncols=True,
                             desc="maze-study", disable=args.no_progress))
        bars[0].update(done - bars[0].n)

    with cancel_on_sigint() as token:
        try:
            stats = run_study(
                runs=args.runs,
                cases=cases,
                time_limit=args.time_limit,
                seed=args.seed,
                attraction=Attraction(args.attraction),
                straight_connect=args.straight_connect,
                progress=progress,
                cancel=token,
            )
        finally:
            for bar in bars:
                bar.close()
    planned = len(set(cases)) * args.runs * 2
    if token.cancelled:
        print(f"maze-study: cancelled; {sum(s.runs for s in stats)} of {planned} queries ran", file=sys.stderr)
    print(format_table(stats, planned))
    if args.json is not None:
        write_text(args.json, json.dumps(study_json(stats, planned), indent=2) + "\n")
        print(f"wrote {args.json}")
    if not stats:
        return EXIT_CANCELLED if token.cancelled else EXIT_OK
    if args.rrd is not None or args.spawn:
        from manip_planner.commands.recording import write_maze_recording

        write_maze_recording(stats, args.rrd, spawn=args.spawn)
    return EXIT_CANCELLED if token.cancelled else EXIT_OK
