"""A compact table of a tuning sweep: one row per planner variant, best first.

    python benchmarks/tuning_table.py results/tuning/sweep1 [--reference rrt-connect]

Reads ``runs.jsonl`` of a ``manip-planner bench`` run (on the dev split: the
eval split is for reported results only) and prints, per planner label:
success, median / mean / p95 total time, median final length on the runs that
*every* variant solved (so that lengths compare the same problems), and the
paired median time and length ratios against a reference variant.
"""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict
from pathlib import Path

from manip_planner.bench.records import load_runs, run_time, success
from manip_planner.bench.stats import percentile


def table(records: list[dict], reference: str | None = None) -> str:
    valid = [r for r in records if r.get("problem_valid") is not False]
    planners = list(dict.fromkeys(r["planner"] for r in valid))
    by_run: dict[tuple, dict[str, dict]] = defaultdict(dict)
    for r in valid:
        by_run[(r["problem"], r["seed"])][r["planner"]] = r
    common = [runs for runs in by_run.values() if all(p in runs and success(runs[p]) for p in planners)]
    reference = reference if reference in planners else planners[0]
    rows = []
    for p in planners:
        rs = [r for r in valid if r["planner"] == p]
        times = [run_time(r) for r in rs]
        lengths = [runs[p]["length_final"] for runs in common]
        t_ratio = [run_time(runs[p]) / run_time(runs[reference]) for runs in by_run.values()
                   if p in runs and reference in runs and run_time(runs[reference]) > 0]
        l_ratio = [runs[p]["length_final"] / runs[reference]["length_final"] for runs in common]
        rows.append((
            p,
            sum(success(r) for r in rs) / len(rs),
            statistics.median(times),
            statistics.fmean(times),
            percentile(times, 95),
            statistics.median(lengths) if lengths else float("nan"),
            statistics.median(t_ratio) if t_ratio else float("nan"),
            statistics.median(l_ratio) if l_ratio else float("nan"),
        ))
    rows.sort(key=lambda x: (-round(x[1], 3), x[2]))
    out = [
        f"{len(valid) // max(len(planners), 1)} runs per variant on valid problems; lengths on the {len(common)} "
        f"runs every variant solved; ratios paired against {reference}",
        "",
        "| variant | success | median time (ms) | mean time (ms) | p95 time (ms) | median final length "
        f"| time / {reference} | length / {reference} |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p, s, tm, ta, t95, lm, tr, lr in rows:
        out.append(f"| {p} | {100 * s:.1f}% | {1e3 * tm:.1f} | {1e3 * ta:.1f} | {1e3 * t95:.0f} | {lm:.3f} "
                   f"| {tr:.2f} | {lr:.3f} |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--reference", default=None, help="variant the ratios are taken against (default: the first)")
    args = ap.parse_args()
    print(table(load_runs(args.folder), args.reference))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
