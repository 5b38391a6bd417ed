"""Cross-check of the compiled GJK distances against MuJoCo's ``mj_geomDistance`` and coal on random pairs.

Usage (from the repository's top folder)::

    python benchmarks/gjk_crosscheck.py --pairs 1000000 --out results/gjk

Pairs of spheres, capsules, boxes, cylinders, ellipsoids and random convex meshes (``tests/gjk_support.py``),
a third overlapping and a fifth moved to touch within 1e-7..1e-3 m. Reports, in metres, how far the compiled
lower bound rises above each oracle (a positive value is either the oracle's error or ours), how far it lies
below them, and how often the verdicts (overlap or not) disagree. Writes ``gjk_crosscheck.json`` and
``gjk_crosscheck.md`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from gjk_support import KINDS, sample  # noqa: E402

from manip_planner.atomic import write_text  # noqa: E402


def summarise(r: dict[str, np.ndarray]) -> dict[str, object]:
    lo, up = r["lower"], r["upper"]
    mj, co = np.maximum(r["mj"], 0.0), np.maximum(r["coal"], 0.0)  # the distance is 0 when shapes overlap
    sep = (co > 1e-9) & (mj > 1e-9)
    pen = (r["coal"] < -1e-9) & (r["mj"] < -1e-9)
    touch = np.abs(r["coal"]) <= 1e-3
    out: dict[str, object] = {
        "pairs": int(len(lo)),
        "separated": int(sep.sum()),
        "overlapping": int(pen.sum()),
        "within_1mm_of_touching": int(touch.sum()),
        "max_lower_above_coal_m": float(np.max(lo - co)),
        "max_lower_above_mujoco_m": float(np.max(lo - mj)),
        "max_lower_above_min_oracle_m": float(np.max(lo - np.minimum(co, mj))),
        "max_coal_above_lower_separated_m": float(np.max((co - lo)[sep])),
        "max_mujoco_above_lower_separated_m": float(np.max((mj - lo)[sep])),
        "max_abs_lower_minus_coal_separated_m": float(np.max(np.abs(lo - co)[sep])),
        "max_abs_upper_minus_coal_separated_m": float(np.max(np.abs(up - co)[sep])),
        "max_upper_minus_lower_separated_m": float(np.max((up - lo)[sep])),
        "overlapping_with_positive_lower": int(np.sum(lo[pen] > 0.0)),
        "separated_beyond_1um_with_lower_at_most_0": int(np.sum((co > 1e-6) & (mj > 1e-6) & (lo <= 0.0))),
    }
    worst = int(np.argmax(lo - np.minimum(co, mj)))
    out["worst_pair"] = {"kinds": [KINDS[r["ka"][worst]], KINDS[r["kb"][worst]]], "lower": float(lo[worst]),
                         "upper": float(up[worst]), "mujoco": float(r["mj"][worst]), "coal": float(r["coal"][worst])}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=1_000_000)
    ap.add_argument("--chunk", type=int, default=50_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/gjk")
    args = ap.parse_args()
    t0 = time.perf_counter()
    parts = []
    for k in range(0, args.pairs, args.chunk):
        parts.append(sample(min(args.chunk, args.pairs - k), seed=args.seed + 1000 * (k // args.chunk)))
        print(f"{k + len(parts[-1]['lower'])} pairs, {time.perf_counter() - t0:.0f} s", flush=True)
    r = {key: np.concatenate([p[key] for p in parts]) for key in ("lower", "upper", "mj", "coal", "ka", "kb")}
    s = summarise(r)
    s["seconds"] = time.perf_counter() - t0
    s["command"] = f"python benchmarks/gjk_crosscheck.py --pairs {args.pairs} --seed {args.seed} --out {args.out}"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "gjk_crosscheck.json", json.dumps(s, indent=2) + "\n")
    lines = ["# Compiled GJK against mj_geomDistance and coal", "", f"`{s['command']}`", "", "| measure | value |",
             "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in s.items() if k not in ("command",)]
    write_text(out / "gjk_crosscheck.md", "\n".join(lines) + "\n")
    print(json.dumps(s, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
