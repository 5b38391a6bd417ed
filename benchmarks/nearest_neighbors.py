"""Nearest-neighbour search in a growing tree: brute-force scan against the k-d tree with a
brute-force tail (``manip_planner.planners.nearest``), side by side in one process.

For each band of tree sizes [N, 2N) the nodes grow one at a time, as in RRT-Connect, with one
query after each addition; the k-d tree's rebuild at N is inside the timed band. Times are CPU
time of this thread (``time.thread_time``) per query, the median over ``--repeats`` runs, the two
methods alternating which runs first.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/nearest_neighbors.py [--dof 7] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from manip_planner.planners.nearest import BruteForceNeighbors, KDTreeNeighbors


def _band(method, nodes: np.ndarray, queries: np.ndarray, lo: int, hi: int) -> float:
    """CPU seconds per query while the tree grows from ``lo`` to ``hi`` nodes."""
    method.nearest(nodes[: lo - 1], queries[0])  # untimed: leaves the k-d tree built over lo / 2 rows
    t0 = time.thread_time()
    for n in range(lo, hi):
        method.nearest(nodes[:n], queries[n - lo])
    return (time.thread_time() - t0) / (hi - lo)


def main(argv: list[str] | None = None) -> dict[str, object]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, nargs="+", default=[7, 2])
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512, 1024, 2048, 4096, 8192, 16384])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tail-fractions", type=float, nargs="+", default=[1.0, 0.25, 0.125, 0.0625],
                    help="k-d tree variants: rebuild when the tail reaches this fraction of the indexed rows")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    rows = []
    for dof in args.dof:
        for n in args.sizes:
            nodes = rng.uniform(-np.pi, np.pi, (2 * n, dof))
            queries = rng.uniform(-np.pi, np.pi, (n, dof))
            names = ["brute", *(f"kd{f:g}" for f in args.tail_fractions)]
            times: dict[str, list[float]] = {name: [] for name in names}
            for r in range(args.repeats):
                methods = [
                    BruteForceNeighbors(),
                    *(KDTreeNeighbors(min_size=1, tail_fraction=f) for f in args.tail_fractions),
                ]
                order = list(zip(names, methods, strict=True))
                for name, m in order[r % len(order):] + order[: r % len(order)]:
                    times[name].append(_band(m, nodes, queries, n, 2 * n))
            med = {name: float(np.median(v)) for name, v in times.items()}
            row = {"dof": dof, "size": n, **{f"{k}_us": 1e6 * v for k, v in med.items()},
                   **{f"brute_over_{k}": med["brute"] / v for k, v in med.items() if k != "brute"}}
            rows.append(row)
            print(f"dof {dof}  nodes {n:>6}-{2 * n - 1:<6}  brute {1e6 * med['brute']:7.1f} µs  "
                  + "  ".join(f"{k} {1e6 * v:7.1f} µs ({med['brute'] / v:4.2f}x)"
                              for k, v in med.items() if k != "brute"),
                  flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": rows, "repeats": args.repeats}, fh, indent=1)
    return {"rows": rows}


if __name__ == "__main__":
    main()
