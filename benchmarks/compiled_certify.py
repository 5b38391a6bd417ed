"""Certified motion checks and solve() on the MotionBenchMaker Panda dev split: this tree against a baseline.

Usage (from the repository's top folder)::

    python benchmarks/compiled_certify.py --baseline-src /path/to/baseline/checkout --out results/compiled_certify

Both sides run the same worker (this file, ``--worker``) in a subprocess with their own source on
``PYTHONPATH``; the sides alternate by scene group (before, after; then after, before) so load hits both
alike. Per dev problem (1-10 of each family), at the 3 mm padding:

* ``certify``: wall time of ``ArmValidityChecker.certify`` on 40 motions (a valid random state to a state
  0.3 rad away in a random direction) and on start -> goal; outcome; whether it needed exact distances
  (``exact_checks`` on this tree; calls of ``exact_reach`` counted on the baseline);
* ``batched``: ``are_valid`` on 64 uniform states per call, CPU time per state (best of 3);
* ``solve``: ``solve(space, start, goal, seed=0)`` with a 1 s budget, wall time and status.

Writes ``compiled_certify.json`` and ``compiled_certify.md`` (atomically): medians, shares and ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

FAMILIES = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick")
MBM = Path.cwd().resolve().parent / "shared" / "mbm" / "panda"  # run from the repository's top folder
PADDING = 0.003


def worker(families: list[str], problems: int = 10) -> dict:
    """Measure this process's source tree on the dev problems of ``families``."""
    from manip_planner.collision import certify as certify_module
    from manip_planner.errors import ManipPlannerError
    from manip_planner.query.budget import Budget
    from manip_planner.query.solve import solve
    from manip_planner.scene.scene import load_mbm_problem
    from manip_planner.spaces.arm import ArmSpace

    calls = {"exact": 0}
    if hasattr(certify_module, "exact_reach"):  # the baseline: count the Python exact reaches
        original = certify_module.exact_reach

        def counted(*a, **k):
            calls["exact"] += 1
            return original(*a, **k)

        certify_module.exact_reach = counted
    out = {"certify_us": [], "certify_exact": [], "certify_outcome": [], "batched_us": [], "solve_ms": [],
           "solve_status": [], "problems": []}
    for fam in families:
        for pid in range(1, problems + 1):
            p = load_mbm_problem(MBM / f"{fam}.json", pid)
            space = ArmSpace(p.robot, p.scene, padding=PADDING)
            ch = space.checker
            rng = np.random.default_rng(pid)
            motions = []
            while len(motions) < 40:
                a = rng.uniform(space.lower, space.upper)
                if not ch.is_valid(a):
                    continue
                u = rng.normal(size=space.dof)
                b = np.clip(a + 0.3 * u / np.linalg.norm(u), space.lower, space.upper)
                motions.append((a, b))
            motions.append((np.array(p.start, dtype=float), np.array(p.goal, dtype=float)))
            for a, b in motions:
                prof = ch.speed_profile(b - a)
                e0 = getattr(ch, "exact_checks", None)
                c0 = calls["exact"]
                t = time.perf_counter()
                outcome = ch.certify(a, b, prof, 1e-7, 4096)
                out["certify_us"].append((time.perf_counter() - t) * 1e6)
                used = (ch.exact_checks - e0) if e0 is not None else (calls["exact"] - c0)
                out["certify_exact"].append(int(used))
                out["certify_outcome"].append(int(outcome))
            Q = rng.uniform(space.lower, space.upper, (640, space.dof))
            best = float("inf")
            for _ in range(3):
                t = time.thread_time()
                for i in range(0, len(Q), 64):
                    ch.are_valid(Q[i : i + 64])
                best = min(best, time.thread_time() - t)
            out["batched_us"].append(best / len(Q) * 1e6)
            t = time.perf_counter()
            try:
                status = str(solve(space, p.start, p.goal, seed=0, budget=Budget(time_limit=1.0)).status.value)
            except ManipPlannerError as e:  # a problem refused before planning (out of bounds)
                status = type(e).__name__
            out["solve_ms"].append((time.perf_counter() - t) * 1e3)
            out["solve_status"].append(status)
            out["problems"].append(f"{fam}#{pid}")
    return out


def run_side(src: str, families: list[str], problems: int) -> dict:
    env = {**os.environ, "PYTHONPATH": src}
    cmd = [sys.executable, __file__, "--worker", ",".join(families), "--problems", str(problems)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def merge(parts: list[dict]) -> dict:
    return {k: sum((p[k] for p in parts), []) for k in parts[0]}


def summary(r: dict) -> dict:
    cu = np.array(r["certify_us"])
    ex = np.array(r["certify_exact"])
    solved = np.array([s == "solved" for s in r["solve_status"]])
    return {
        "motions": len(cu),
        "certify_median_us": float(np.median(cu)),
        "certify_mean_us": float(np.mean(cu)),
        "certify_median_us_needing_exact": float(np.median(cu[ex > 0])) if np.any(ex > 0) else None,
        "share_of_motions_needing_exact": float(np.mean(ex > 0)),
        "exact_states_per_motion": float(np.mean(ex)),
        "proven_share": float(np.mean(np.array(r["certify_outcome"]) == 0)),
        "batched_state_us_median": float(np.median(r["batched_us"])),
        "solve_median_ms": float(np.median(r["solve_ms"])),
        "solve_p95_ms": float(np.percentile(r["solve_ms"], 95)),
        "solved": int(solved.sum()),
        "queries": len(solved),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--baseline-src", default=None)
    ap.add_argument("--after-src", default=None, help="the tree measured as 'after' (default: this file's)")
    ap.add_argument("--out", default="results/compiled_certify")
    ap.add_argument("--problems", type=int, default=10, help="dev problems per family (1..N)")
    args = ap.parse_args()
    if args.worker is not None:
        print(json.dumps(worker(args.worker.split(","), args.problems)))
        return 0
    from manip_planner.atomic import write_text

    here = args.after_src or str(Path(__file__).resolve().parents[1])
    base = args.baseline_src
    groups = [list(FAMILIES[:4]), list(FAMILIES[4:])]
    sides: dict[str, list[dict]] = {"before": [], "after": []}
    for k, fams in enumerate(groups):
        order = [("before", base), ("after", here)] if k % 2 == 0 else [("after", here), ("before", base)]
        for name, src in order:
            t = time.perf_counter()
            sides[name].append(run_side(src, fams, args.problems))
            print(f"{name} {fams}: {time.perf_counter() - t:.0f} s", flush=True)
    res = {name: summary(merge(parts)) for name, parts in sides.items()}
    raw = {name: merge(parts) for name, parts in sides.items()}
    b, a = res["before"], res["after"]
    ratios = {k: (a[k] / b[k] if isinstance(a[k], float) and b[k] else None)
              for k in ("certify_median_us", "certify_mean_us", "batched_state_us_median", "solve_median_ms",
                        "solve_p95_ms")}
    doc = {"command": f"python benchmarks/compiled_certify.py --baseline-src {base} --after-src {here} "
                      f"--problems {args.problems} --out {args.out}",
           "padding_m": PADDING, "before": b, "after": a, "after_over_before": ratios, "raw": raw}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "compiled_certify.json", json.dumps(doc, indent=1) + "\n")
    lines = ["# Compiled certification: before / after (MBM Panda dev, 3 mm padding)", "", f"`{doc['command']}`", "",
             "| measure | before | after | after / before |", "|---|---|---|---|"]
    for k in b:
        r = ratios.get(k)
        lines.append(f"| {k} | {b[k]} | {a[k]} | {'' if r is None else f'{r:.3f}'} |")
    write_text(out / "compiled_certify.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
