"""How far TOPP-RA's own output exceeds the limits between its grid points, and how far the
trajectories of :func:`manip_planner.execution.trajectory.time_parameterize` (TOPP-RA, then slowed down
uniformly until the limits hold at ``check_rate``) exceed them between the check instants.

Paths: random walks in the Panda's joint space (3-60 waypoints) and planned shelf paths.
Ratios are ``max |qd| / vmax`` and ``max |qdd| / amax`` (1.0 = at the limit), sampled at 10 kHz.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/toppra_limits.py [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

import manip_planner as mp
from manip_planner.execution.trajectory import TimeParameterization, time_parameterize

DENSE_HZ = 10_000.0


def _toppra_alone(path: np.ndarray, vlim: np.ndarray, alim: np.ndarray, settings: TimeParameterization):
    """TOPP-RA's own trajectory (public API, the same spline and grid as time_parameterize)."""
    keep = np.r_[True, np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9]
    pts = path[keep]
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    spline = ta.SplineInterpolator(s, pts, bc_type="clamped")
    n = int(np.clip(np.ceil(s[-1] / settings.grid_step) + 1, 20, settings.max_gridpoints))
    inst = algo.TOPPRA([constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
                       spline, gridpoints=np.linspace(0, s[-1], n), solver_wrapper="seidel",
                       parametrizer="ParametrizeConstAccel")
    return inst.compute_trajectory(0.0, 0.0)


def main(argv: list[str] | None = None) -> dict[str, object]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=40, help="random-walk paths")
    ap.add_argument("--planned", type=int, default=10, help="planned shelf paths (seeds 0..N-1)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    robot = mp.load_robot("panda")
    vlim, alim = robot.velocity_limits, robot.acceleration_limits
    settings = TimeParameterization()
    rng = np.random.default_rng(0)
    paths = [np.cumsum(rng.normal(0, 0.15, (int(rng.integers(3, 60)), robot.dof)), axis=0) for _ in range(args.random)]
    for seed in range(args.planned):
        r = mp.plan("panda", "shelf", "home", "mid_right", seed=seed, playback=None, time_parameterization=None)
        if r.path is not None:
            paths.append(np.asarray(r.path))
    time_parameterize(paths[0], vlim, alim)  # warm-up
    rows = []
    for p in paths:
        raw = _toppra_alone(p, vlim, alim, settings)
        t = np.arange(0.0, raw.duration, 1.0 / DENSE_HZ)
        raw_v = float(np.max(np.abs(raw(t, 1)) / vlim))
        raw_a = float(np.max(np.abs(raw(t, 2)) / alim))
        c0 = time.thread_time()
        traj = time_parameterize(p, vlim, alim, settings)
        cpu = time.thread_time() - c0
        at_check = traj.sample(settings.check_rate).limit_ratios(vlim, alim)
        dense = traj.sample(DENSE_HZ).limit_ratios(vlim, alim)
        rows.append({"waypoints": len(p), "method": traj.method, "cpu_s": cpu, "toppra_v": raw_v, "toppra_a": raw_a,
                     "check_v": at_check[0], "check_a": at_check[1], "dense_v": dense[0], "dense_a": dense[1],
                     "slowdown": traj.duration / raw.duration})
    cols = ("toppra_v", "toppra_a", "check_v", "check_a", "dense_v", "dense_a", "slowdown")
    out = {"paths": len(rows), "max": {c: max(r[c] for r in rows) for c in cols},
           "median_cpu_ms": 1e3 * float(np.median([r["cpu_s"] for r in rows])), "rows": rows}
    print(f"{len(rows)} paths; largest ratio to the limits (1.0 = at the limit), sampled at {DENSE_HZ:g} Hz:")
    print(f"  TOPP-RA alone:            velocity {out['max']['toppra_v']:.6f}, acceleration {out['max']['toppra_a']:.6f}")
    print(f"  time_parameterize, at the {settings.check_rate:g} Hz check: velocity {out['max']['check_v']:.6f}, "
          f"acceleration {out['max']['check_a']:.6f}")
    print(f"  time_parameterize, dense: velocity {out['max']['dense_v']:.6f}, acceleration {out['max']['dense_a']:.6f}")
    print(f"  largest uniform slow-down {out['max']['slowdown']:.6f}; median CPU per call {out['median_cpu_ms']:.1f} ms")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    main()
