"""Timing the same proven blended paths three ways, side by side in one process: this project's exact timing
(:func:`manip_planner.execution.trajectory.time_parameterize`), toppra through its public API (the same
geometry as an ``AbstractGeometricPath`` with vectorised evaluation, a grid sized to the path, ``seidel``
solver), and roboplan-toppra (C++ TOPP-RA, its ``LinearBlend`` mode on the raw waypoints) when installed.

For each MBM Panda problem of the split: apf-rrt-connect's final path (``solve``, 1 s, the problem's seed),
its blends chosen and proven (:func:`manip_planner.execution.blend_certify.certify_path`), then each timing:
wall time per call, duration (s/rad), and the largest velocity and acceleration ratio to the limits at
10 kHz (toppra meets the limits at its grid points only).

    python benchmarks/trajectory_libraries.py --split dev --out results/trajectory/libraries-dev.json
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
import time
from pathlib import Path

import numpy as np
import toppra.algorithm as algo
import toppra.constraint as constraint
from solved_queries import solved_queries  # this folder is on sys.path
from toppra.interpolator import AbstractGeometricPath

from manip_planner.atomic import write_text
from manip_planner.execution.blend_certify import certify_path
from manip_planner.execution.trajectory import clean_path, time_parameterize
from manip_planner.query.budget import Budget


class BlendedPath(AbstractGeometricPath):
    """The executed geometry (straight parts and quadratic Bezier blends) as a toppra path, in a parameter whose
    speed is at most 1 rad per unit (arc length on straight parts, ``2 l t`` on blends); vectorised."""

    def __init__(self, pts: np.ndarray, blends: np.ndarray) -> None:
        d = np.diff(pts, axis=0)
        L = np.linalg.norm(d, axis=1)
        u = d / L[:, None]
        pieces = []  # (start parameter, length, P, W1, W2) with q = P + t W1 + t^2 W2, t = (s - s0) / length
        s0 = 0.0
        for k in range(len(L)):
            D = L[k] - blends[k] - blends[k + 1]
            if D > 1e-12:
                pieces.append((s0, D, pts[k] + blends[k] * u[k], D * u[k], 0 * u[k]))
                s0 += D
            if k + 1 < len(L) and blends[k + 1] > 0:
                lb = blends[k + 1]
                pieces.append((s0, 2 * lb, pts[k + 1] - lb * u[k], 2 * lb * u[k], lb * (u[k + 1] - u[k])))
                s0 += 2 * lb
        self.s0 = np.array([p[0] for p in pieces])
        self.len = np.array([p[1] for p in pieces])
        self.P, self.W1, self.W2 = (np.array([p[i] for p in pieces]) for i in (2, 3, 4))
        self.total = s0

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        s = np.atleast_1d(np.asarray(path_positions, dtype=float))
        i = np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, len(self.s0) - 1)
        h = self.len[i][:, None]
        t = np.clip((s - self.s0[i]), 0.0, self.len[i])[:, None] / h
        if order == 0:
            out = self.P[i] + t * self.W1[i] + t * t * self.W2[i]
        elif order == 1:
            out = (self.W1[i] + 2 * t * self.W2[i]) / h
        else:
            out = 2 * self.W2[i] / (h * h)
        return out if np.ndim(path_positions) else out[0]

    @property
    def dof(self) -> int:
        return int(self.P.shape[1])

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self.total])

    @property
    def waypoints(self):
        return None


def toppra_timing(path: BlendedPath, vlim: np.ndarray, alim: np.ndarray, step: float = 0.01) -> dict[str, float]:
    """toppra on ``path`` (grid: the piece boundaries and ``step`` rad between them): duration and the largest
    velocity and acceleration ratios at 10 kHz of its constant-acceleration parameterisation."""
    grid = np.unique(np.concatenate([np.linspace(0, path.total, max(int(np.ceil(path.total / step)) + 1, 20)),
                                     path.s0, [path.total]]))
    t0 = time.perf_counter()
    inst = algo.TOPPRA([constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
                       path, gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
    sd = inst.compute_parameterization(0.0, 0.0)[1]
    wall = time.perf_counter() - t0
    if sd is None:
        return {"wall_s": wall, "duration_s": float("nan"), "v_ratio": float("nan"), "a_ratio": float("nan")}
    ds = np.diff(grid)
    dt = 2 * ds / np.maximum(sd[1:] + sd[:-1], 1e-12)
    duration = float(dt.sum())
    # constant path acceleration between grid points: sd^2 is linear in s there
    x = sd * sd
    s = np.linspace(0.0, path.total, 20_000)
    k = np.clip(np.searchsorted(grid, s, side="right") - 1, 0, len(ds) - 1)
    w = (s - grid[k]) / ds[k]
    xs = (1 - w) * x[k] + w * x[k + 1]
    sdd = (x[k + 1] - x[k]) / (2 * ds[k])
    qd = path(s, 1) * np.sqrt(np.maximum(xs, 0))[:, None]
    qdd = path(s, 1) * sdd[:, None] + path(s, 2) * xs[:, None]
    return {"wall_s": wall, "duration_s": duration, "v_ratio": float(np.max(np.abs(qd) / vlim)),
            "a_ratio": float(np.max(np.abs(qdd) / alim))}


def roboplan_timer(robot):
    """roboplan-toppra's ``LinearBlend`` timing of raw waypoints, or ``None`` when it is not installed."""
    try:
        from roboplan import core
        from roboplan import toppra as rt
    except ImportError:
        return None
    scene = core.Scene(robot.name, core.loadUrdfSceneDescriptionFromXml(robot.urdf_xml))
    names = scene.getJointNames()
    text = "joint_limits:\n" + "".join(
        f"  {n}:\n    has_velocity_limits: true\n    max_velocity: [{v}]\n    has_acceleration_limits: true\n"
        f"    max_acceleration: [{a}]\n"
        for n, v, a in zip(names, robot.velocity_limits, robot.acceleration_limits, strict=True))
    with tempfile.NamedTemporaryFile("w", suffix=".yaml") as fh:
        fh.write(text)
        fh.flush()
        scene.importJointLimitsFromConfig(core.loadJointLimitsConfig(fh.name))
    param = rt.PathParameterizerTOPPRA(scene)

    def run(path: np.ndarray) -> dict[str, float]:
        jp = core.JointPath()
        jp.joint_names = names
        jp.positions = [np.ascontiguousarray(q) for q in path]
        opt = rt.TOPPRAOptions(dt=0.001, mode=rt.SplineFittingMode.LinearBlend, max_blend_deviation=0.05)
        t0 = time.perf_counter()
        try:
            traj = param.generate(jp, opt)
        except RuntimeError:
            return {"wall_s": time.perf_counter() - t0, "duration_s": float("nan")}
        return {"wall_s": time.perf_counter() - t0, "duration_s": float(traj.times[-1])}

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="dev", choices=("dev", "eval"))
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    logging.getLogger("toppra").setLevel(logging.ERROR)
    rows = []
    robo = None
    for prob, space, res in solved_queries(args.split, Budget(time_limit=1.0)):
        robot = space.robot
        if robo is None:
            robo = roboplan_timer(robot) or (lambda p: None)
        vlim, alim = robot.velocity_limits, robot.acceleration_limits
        proof = certify_path(space, res.path)
        pts = clean_path(res.path)
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        t0 = time.perf_counter()
        ours = time_parameterize(res.path, vlim, alim, blends=proof.blends)
        ours_wall = time.perf_counter() - t0
        dense = ours.sample(10_000).limit_ratios(vlim, alim)
        tp = toppra_timing(BlendedPath(pts, proof.blends), vlim, alim)
        rp = robo(res.path)
        row = {"problem": prob.name, "length_rad": length,
               "ours": {"wall_s": ours_wall, "duration_s": ours.duration, "v_ratio": dense[0], "a_ratio": dense[1]},
               "toppra": tp, "roboplan": rp}
        rows.append(row)
        print(f"{prob.name}: ours {1e3 * ours_wall:.2f} ms {ours.duration / length:.3f} s/rad; toppra "
              f"{1e3 * tp['wall_s']:.1f} ms {tp['duration_s'] / length:.3f} s/rad (a x{tp['a_ratio']:.3f})"
              + ("" if rp is None else f"; roboplan {1e3 * rp['wall_s']:.1f} ms {rp['duration_s'] / length:.3f} s/rad"),
              flush=True)

    def summary(key: str) -> dict[str, float] | None:
        rs = [r for r in rows if r[key] is not None and np.isfinite(r[key]["duration_s"])]
        if not rs:
            return None
        out = {"timed": len(rs), "failed": sum(r[key] is not None for r in rows) - len(rs),
               "wall_ms_median": 1e3 * float(np.median([r[key]["wall_s"] for r in rs])),
               "wall_ms_p95": 1e3 * float(np.percentile([r[key]["wall_s"] for r in rs], 95)),
               "s_per_rad_median": float(np.median([r[key]["duration_s"] / r["length_rad"] for r in rs])),
               "s_per_rad_max": float(np.max([r[key]["duration_s"] / r["length_rad"] for r in rs]))}
        if "a_ratio" in rs[0][key]:
            out["v_ratio_max"] = float(max(r[key]["v_ratio"] for r in rs))
            out["a_ratio_max"] = float(max(r[key]["a_ratio"] for r in rs))
        return out

    result = {"split": args.split, "ours": summary("ours"), "toppra": summary("toppra"),
              "roboplan_linear_blend": summary("roboplan"), "runs": rows}
    write_text(args.out, json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=1))


if __name__ == "__main__":
    main()
