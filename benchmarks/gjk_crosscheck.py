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


def recheck(r: dict[str, np.ndarray], i: int) -> dict[str, object]:
    """Pair ``i`` in full, with coal re-run at a 1e-14 tolerance and with its Nesterov-accelerated GJK."""
    import coal
    from gjk_support import coal_shape_from

    sa = coal_shape_from(r, i, "a")
    sb = coal_shape_from(r, i, "b")
    again = {}
    variants = (("coal_tight", coal.GJKVariant.DefaultGJK), ("coal_nesterov", coal.GJKVariant.NesterovAcceleration))
    for name, variant in variants:
        req = coal.DistanceRequest()
        req.gjk_tolerance = 1e-14
        req.gjk_max_iterations = 100000
        req.gjk_variant = variant
        res = coal.DistanceResult()
        ta, tb = coal.Transform3s(r["Ra"][i], r["pa"][i]), coal.Transform3s(r["Rb"][i], r["pb"][i])
        coal.distance(sa, ta, sb, tb, req, res)
        again[name] = float(res.min_distance)
    return {"kinds": [KINDS[r["ka"][i]], KINDS[r["kb"][i]]], "lower": float(r["lower"][i]),
            "upper": float(r["upper"][i]), "mujoco": float(r["mj"][i]), "coal": float(r["coal"][i]), **again,
            "size_a": r["sa"][i].tolist(), "size_b": r["sb"][i].tolist(), "pos_a": r["pa"][i].tolist(),
            "pos_b": r["pb"][i].tolist(), "R_a": r["Ra"][i].tolist(), "R_b": r["Rb"][i].tolist()}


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
        "max_lower_above_max_oracle_m": float(np.max(lo - np.maximum(co, mj))),
        "max_coal_above_lower_separated_m": float(np.max((co - lo)[sep])),
        "max_mujoco_above_lower_separated_m": float(np.max((mj - lo)[sep])),
        "max_abs_lower_minus_coal_separated_m": float(np.max(np.abs(lo - co)[sep])),
        "max_abs_upper_minus_coal_separated_m": float(np.max(np.abs(up - co)[sep])),
        "max_upper_minus_lower_separated_m": float(np.max((up - lo)[sep])),
        "overlapping_with_positive_lower": int(np.sum(lo[pen] > 0.0)),
        "separated_beyond_1um_with_lower_at_most_0": int(np.sum((co > 1e-6) & (mj > 1e-6) & (lo <= 0.0))),
    }
    above = lo - np.minimum(co, mj)
    out["worst_pairs_above_an_oracle"] = [recheck(r, int(i)) for i in np.argsort(-above)[:8]]
    out["worst_pairs_above_coal"] = [recheck(r, int(i)) for i in np.argsort(-(lo - co))[:8]]
    loose = np.flatnonzero((co > 1e-6) & (mj > 1e-6) & (lo <= 0.0))
    out["separated_pairs_with_lower_at_most_0"] = [recheck(r, int(i)) for i in loose[:8]]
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
    keys = ("lower", "upper", "mj", "coal", "ka", "kb", "ta", "tb", "Ra", "Rb", "pa", "pb", "sa", "sb", "va0", "van",
            "vb0", "vbn")
    r = {key: np.concatenate([p[key] for p in parts]) for key in keys}
    r["mesh_verts"] = parts[0]["mesh_verts"]
    s = summarise(r)
    s["seconds"] = time.perf_counter() - t0
    s["command"] = f"python benchmarks/gjk_crosscheck.py --pairs {args.pairs} --seed {args.seed} --out {args.out}"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "gjk_crosscheck.json", json.dumps(s, indent=2) + "\n")
    lines = ["# Compiled GJK against mj_geomDistance and coal", "", f"`{s['command']}`", "", "| measure | value |",
             "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in s.items() if not isinstance(v, list) and k != "command"]
    lines += ["", "Pairs where the lower bound rises highest above coal, with coal re-run at a 1e-14 tolerance:", "",
              "| kinds | lower | upper | coal | coal 1e-14 | coal Nesterov | MuJoCo |", "|---|---|---|---|---|---|---|"]
    for w in s["worst_pairs_above_coal"] + s["separated_pairs_with_lower_at_most_0"]:
        lines.append(f"| {' / '.join(w['kinds'])} | {w['lower']:.12g} | {w['upper']:.12g} | {w['coal']:.12g} | "
                     f"{w['coal_tight']:.12g} | {w['coal_nesterov']:.12g} | {w['mujoco']:.12g} |")
    write_text(out / "gjk_crosscheck.md", "\n".join(lines) + "\n")
    print(json.dumps(s, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
