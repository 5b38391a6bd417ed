"""Where the executed trajectory's duration goes, and what the blend settings change (issue 21's s/rad target).

On the dev split (apf-rrt-connect, its defaults, at most 20,000 iterations and no time limit, seed per
problem), every solved query's final path (smoothed) and its shortened path (the stage before smoothing) are
timed with certified blends under several blend settings, and uncertified (each corner's blend as long as the
segments allow, which may touch an obstacle: a bound on what blending could give). ``lower bound`` is a time
no timing can beat: every segment at its own velocity-limited speed, plus half a start-up and half a braking
at the ends. Durations are per rad of the final path, so that the two polylines are compared on the same
length.

    python benchmarks/blend_tuning.py --out results/trajectory/blend-tuning-dev.json

Tune on ``dev`` only.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from solved_queries import solved_queries  # this folder is on sys.path

from manip_planner.atomic import write_text
from manip_planner.collision.certify import PROVEN
from manip_planner.execution.blend_certify import certify_blend
from manip_planner.execution.trajectory import TimeParameterization, clean_path, max_blends, time_parameterize
from manip_planner.query.budget import Budget

#: Planning is iteration-capped, not timed, so that the paths do not depend on the machine's load.
MAX_ITERATIONS = 20000
# name -> (max_blend rad, lengths tried as fractions of the longest; None: uncertified)
VARIANTS: dict[str, tuple[float, tuple[float, ...] | None]] = {
    "default (0.25 rad, thirds x3)": (0.25, (1.0, 1 / 3, 1 / 9)),
    "0.6 rad, thirds x3": (0.6, (1.0, 1 / 3, 1 / 9)),
    "1.0 rad, halves x6": (1.0, (1.0, 0.5, 0.25, 0.125, 1 / 16, 1 / 32)),
    "uncertified, 0.25 rad": (0.25, None),
    "uncertified, half segments": (1e9, None),
}


def _blends(space, path: np.ndarray, max_blend: float, fractions: tuple[float, ...] | None) -> np.ndarray:
    pts = clean_path(path)
    longest = max_blends(pts, max_blend)
    if fractions is None:
        return longest
    u = np.diff(pts, axis=0)
    u /= np.linalg.norm(u, axis=1)[:, None]
    out = np.zeros(len(pts))
    for i in range(1, len(pts) - 1):
        for f in fractions if longest[i] > 0 else ():
            if certify_blend(space.checker, pts[i], u[i - 1], u[i], float(longest[i]) * f)[0] == PROVEN:
                out[i] = longest[i] * f
                break
    return out


def _lower_bound(path: np.ndarray, vlim: np.ndarray, alim: np.ndarray) -> float:
    """Seconds: every segment at its own speed limit, plus half a start-up and half a braking."""
    d = np.diff(clean_path(path), axis=0)
    lengths = np.linalg.norm(d, axis=1)
    u = np.abs(d / lengths[:, None])
    v = np.min(vlim / np.maximum(u, 1e-12), axis=1)
    a = np.min(alim / np.maximum(u, 1e-12), axis=1)
    return float((lengths / v).sum() + 0.5 * v[0] / a[0] + 0.5 * v[-1] / a[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    settings = TimeParameterization()
    per: dict[str, list[float]] = {}
    cpu: dict[str, float] = {}
    solved = 0
    for _prob, space, r in solved_queries("dev", Budget(time_limit=None, max_iterations=MAX_ITERATIONS)):
        solved += 1
        final_len = float(np.linalg.norm(np.diff(r.path, axis=0), axis=1).sum())
        vlim, alim = space.robot.velocity_limits, space.robot.acceleration_limits
        for which, path in (("final", np.asarray(r.path)), ("shortened", np.asarray(r.paths["shortened"]))):
            per.setdefault(f"{which}: lower bound", []).append(_lower_bound(path, vlim, alim) / final_len)
            for name, (max_blend, fractions) in VARIANTS.items():
                key = f"{which}: {name}"
                c0 = time.process_time()
                blends = _blends(space, path, max_blend, fractions)
                cpu[key] = cpu.get(key, 0.0) + time.process_time() - c0
                traj = time_parameterize(path, vlim, alim, settings, blends)
                per.setdefault(key, []).append(traj.duration / final_len)
    table = {k: {"median_s_per_final_rad": float(np.median(v)), "mean": float(np.mean(v)), "max": float(np.max(v)),
                 "blend_proof_ms_per_path": 1e3 * cpu[k] / solved if k in cpu else None} for k, v in per.items()}
    write_text(args.out, json.dumps({"split": "dev", "solved": solved, "variants": table}, indent=1) + "\n")
    for k, v in table.items():
        print(f"{k:48s} {v['median_s_per_final_rad']:.4f} s/rad (max {v['max']:.3f})")


if __name__ == "__main__":
    main()
