"""Ratios between two planners of one benchmark run, both ways the selection can go.

Usage: ``python benchmarks/compare_runs.py RUNS PLANNER_A PLANNER_B`` (RUNS: a results folder, its
``runs.jsonl`` or its gzipped ``runs.jsonl.gz``)

Time: ratio of medians over all runs on valid problems (failures count with their time) and the paired
median ratio. Length: over the runs *both* solved validly, and over *all* runs each solved (invalid
paths included), so that selection effects are visible.
"""

from __future__ import annotations

import sys

import numpy as np

from manip_planner.bench.records import load_runs, run_time, success


def main(path: str, a: str, b: str) -> int:
    rows = load_runs(path)
    by = {}
    for r in rows:
        if r.get("problem_valid"):
            by.setdefault(r["planner"], {})[(r["problem"], r["seed"])] = r
    ra, rb = by[a], by[b]
    keys = sorted(set(ra) & set(rb))
    ta = np.array([run_time(ra[k]) for k in keys])
    tb = np.array([run_time(rb[k]) for k in keys])
    print(f"{a} vs {b}: {len(keys)} runs")
    print(f"  time: ratio of medians {np.median(ta) / np.median(tb):.2f}, paired median ratio {np.median(ta / tb):.2f}")
    both = [k for k in keys if success(ra[k]) and success(rb[k])]
    la = np.array([ra[k]["length_final"] for k in both])
    lb = np.array([rb[k]["length_final"] for k in both])
    print(f"  length, both solved validly ({len(both)} runs): ratio of medians {np.median(la) / np.median(lb):.3f}, "
          f"paired {np.median(la / lb):.3f}")
    sa = [ra[k]["length_final"] for k in keys if ra[k].get("solved") and ra[k].get("length_final") is not None]
    sb = [rb[k]["length_final"] for k in keys if rb[k].get("solved") and rb[k].get("length_final") is not None]
    print(f"  length, every solved run incl. invalid paths ({len(sa)} / {len(sb)} runs): ratio of medians "
          f"{np.median(sa) / np.median(sb):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(*sys.argv[1:4]))
