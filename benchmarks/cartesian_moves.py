"""The Cartesian benchmark: straight 5-20 cm moves of the Panda's hand, orientation held, in MotionBenchMaker scenes.

    python benchmarks/cartesian_moves.py generate --split dev --out results/cartesian/moves-dev.json
    nice -n 10 python benchmarks/cartesian_moves.py run results/cartesian/moves-dev.json --out results/cartesian/dev

``generate`` draws, for every valid problem of the split, ``--per-state`` moves from its start and from its
goal configuration: a direction uniform on the sphere and a length uniform in [5, 20] cm, from a generator
seeded by ``--seed`` and the problem's name (the list depends only on them and the problem files).

``run`` follows each move with :func:`manip_planner.cartesian.follow` (timed alone: IK along the line and
certification of every step, ``time_s``) and judges it independently:

* **feasible** means the *oracle* walks the whole line: IK (the project's LM, ``IKSolver.descend``) every
  ``--oracle-step`` (2 mm) from the last solution, each within 0.1 mm / 0.001 rad, no joint moving more than
  0.05 rad per step, every state collision-free at the padding the move is followed at (MuJoCo), and every
  step free at a 0.002 rad discrete grid; else the oracle's stop (collision, joint_limit, unreachable, jump)
  and its fraction are the expected ones (a stop for want of IK is ``joint_limit`` when IK with the limits
  lifted continues past a limit, ``jump`` when it finds only a far solution, else ``unreachable``: follow's
  definitions, ``StopReason``);
* a move that stops is checked at its stop (``stop_check``): an independent attempt at the next 1 mm of the
  line from our last waypoint, under follow's contract (its IK tolerances, joint step and deviation bounds)
  and its definitions of the reasons, must find the reason we give (IK by the oracle's LM and scipy's least
  squares with and without the limits, the jump and the line by Pinocchio, collision by MuJoCo at the move's
  padding);
* the timed trajectory (``time_move``: the trajectory stage's, or stop-and-go if that leaves the line) is sampled
  at 1 kHz and every sample's hand pose compared with the line by Pinocchio (closed-form distance to the segment,
  angle to the start orientation).

Writes ``runs.jsonl`` (one record per move) and ``report.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pinocchio as pin

from manip_planner.atomic import write_text
from manip_planner.bench.problems import default_mbm_dir, mbm_problems
from manip_planner.cartesian import CartesianPath, CartesianSettings, follow
from manip_planner.cartesian.plan import frame_pose, time_move
from manip_planner.errors import InvalidStateError
from manip_planner.query.goals import PoseGoal
from manip_planner.query.ik import IKSettings, IKSolver


def _rng(seed: int, name: str) -> np.random.Generator:
    h = hashlib.sha256(f"{seed}|{name}".encode()).digest()
    return np.random.default_rng(int.from_bytes(h[:8], "little"))


def generate(split: str, per_state: int, seed: int, mbm_dir: Path | None) -> list[dict]:
    """The moves of ``split``: ``per_state`` from each valid start and goal configuration."""
    out = []
    for p in mbm_problems(mbm_dir):
        if not p.in_split(split):
            continue
        space = p.world()
        rng = _rng(seed, p.name)
        for which, q in (("start", p.start), ("goal", p.goal)):
            try:
                q = space.validate_state(q, which)
            except InvalidStateError:
                continue
            if not space.with_padding(0.0).is_valid(q):
                continue
            for k in range(per_state):
                d = rng.normal(size=3)
                d /= np.linalg.norm(d)
                length = float(rng.uniform(0.05, 0.20))
                out.append(
                    {
                        "id": f"{p.name}/{which}/{k}",
                        "problem": p.name,
                        "scene": p.scene,
                        "problem_id": p.id,
                        "mbm_file": str(Path(mbm_dir or default_mbm_dir()) / f"{p.scene}.json"),
                        "q": [float(x) for x in q],
                        "translation": [float(x) for x in d * length],
                        "length": length,
                    }
                )
    return out


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    u = min(max(float((p - a) @ d) / float(d @ d), 0.0), 1.0)
    return float(np.linalg.norm(p - (a + u * d)))


def _least_squares_ik(robot, p: np.ndarray, R: np.ndarray, q: np.ndarray, bounded: bool = True,
                      position_tolerance: float = 1e-4, orientation_tolerance: float = 1e-3) -> tuple[np.ndarray, bool]:
    """The pose by scipy's least squares from ``q``: within the joint limits (``bounded``: trust-region reflective,
    an IK that moves along a limit instead of stalling at it, as a projected LM step does) or with the limits
    lifted (the same method, unbounded: MINPACK's LM needs at least as many residuals as joints). Converged
    within the tolerances (m, rad)."""
    from scipy.optimize import least_squares

    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(robot.ee_frame)
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)

    def residual(x: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, x)
        M = data.oMf[fid]
        return np.concatenate([M.translation - p, pin.log3(M.rotation @ R.T)])

    if bounded:
        sol = least_squares(residual, np.clip(q, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), method="trf", xtol=1e-14,
                            ftol=1e-14, gtol=1e-14, max_nfev=400)
    else:
        sol = least_squares(residual, q, method="trf", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=400)
    r = residual(sol.x)
    return sol.x, bool(np.linalg.norm(r[:3]) <= position_tolerance and np.linalg.norm(r[3:]) <= orientation_tolerance)


def _outside(robot, q: np.ndarray) -> bool:
    return bool(np.any(q < np.asarray(robot.lower)) or np.any(q > np.asarray(robot.upper)))


def _failed_ik_reason(robot, p: np.ndarray, R: np.ndarray, q: np.ndarray, max_jump: float) -> str:
    """The reason when no IK solution within the limits continues from ``q`` (follow's definitions,
    :class:`~manip_planner.cartesian.StopReason`): ``joint_limit`` when one exists with the limits lifted (within
    ``max_jump`` rad of ``q``, past a limit), ``jump`` when only a far one exists, else ``unreachable``."""
    qu, ok = _least_squares_ik(robot, p, R, q, bounded=False)
    if not ok:
        return "unreachable"
    return "joint_limit" if float(np.max(np.abs(qu - q))) <= max_jump and _outside(robot, qu) else "jump"


def oracle(space, robot, q0: np.ndarray, path: CartesianPath, step: float,
           bounded: bool = True) -> tuple[str, float]:
    """The independent walk along the line (see the module docstring): its stop reason and fraction. Where the
    LM descent does not converge, ``bounded`` tries :func:`_least_squares_ik` from the same seed before stopping;
    a stop for want of IK is labelled by :func:`_failed_ik_reason`."""
    ik = IKSolver(robot, settings=IKSettings(max_iterations=200, stall_iterations=1000))  # no stall exit
    L = path.length
    n = int(np.ceil(L / step))
    q = q0
    for i in range(1, n + 1):
        s = min(L, i * step)
        p, R = path.pose_at(s)
        att = ik.descend(PoseGoal.from_pose(p, R, position_tolerance=1e-3, orientation_tolerance=1e-2), q)
        qn, ok = att.q, att.converged
        if not ok and bounded:
            qb, ok_b = _least_squares_ik(robot, p, R, q)
            if ok_b:
                qn, ok = qb, True
        if not ok:
            return _failed_ik_reason(robot, p, R, q, 0.05), (i - 1) * step / L
        if float(np.max(np.abs(qn - q))) > 0.05:
            return "jump", (i - 1) * step / L
        if not space.is_valid(qn) or not space.is_motion_valid(q, qn, resolution=0.002):
            return "collision", (i - 1) * step / L
        q = qn
    return "completed", 1.0


def stop_check(space, robot, q: np.ndarray, path: CartesianPath, s_stop: float, step: float = 1e-3,
               settings: CartesianSettings | None = None, blocked: np.ndarray | None = None) -> str:
    """What an independent attempt finds on the next ``step`` m of the line from our last waypoint ``q`` (at
    ``s_stop`` m), under follow's own contract (``settings``: IK tolerances, largest joint step, largest
    deviation from the line in position and angle) and follow's definitions of the reasons
    (:class:`~manip_planner.cartesian.StopReason`), each computed here with other implementations: IK within the
    limits by the oracle's LM and scipy's bounded least squares, IK with the limits lifted by scipy's LM, the
    line at 20 interior points by Pinocchio, collision by MuJoCo (state, and motion at a 0.002 rad grid) at the
    move's padding. ``collision``: a continuous solution within the limits exists but its motion is not free;
    ``joint_limit``: a continuous solution exists only past a limit; ``jump``: only a discontinuous one;
    ``unreachable``: none; ``free``: the step could be taken (our stop is not confirmed). Our follow refuses a
    step of its smallest size, 1 mm, before it stops. ``blocked`` (follow's configuration for that pose, if any)
    joins the candidates when Pinocchio finds it within the IK tolerances of the pose: a witness, checked here
    like the others."""
    st = settings or CartesianSettings()
    s1 = min(path.length, s_stop + step)
    p, R = path.pose_at(s1)
    tol = {"position_tolerance": st.ik_position_tolerance, "orientation_tolerance": st.ik_orientation_tolerance}
    ik = IKSolver(robot, settings=IKSettings(max_iterations=200, stall_iterations=1000, tolerance_factor=1.0))
    att = ik.descend(PoseGoal.from_pose(p, R, **tol), q)
    candidates = [att.q] if att.converged else []
    qb, ok = _least_squares_ik(robot, p, R, q, **tol)
    if ok:
        candidates.append(qb)
    qu, ok_u = _least_squares_ik(robot, p, R, q, bounded=False, **tol)
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(robot.ee_frame)
    if blocked is not None:
        pin.framesForwardKinematics(model, data, blocked)
        M = data.oMf[fid]
        if (float(np.linalg.norm(M.translation - p)) <= st.ik_position_tolerance
                and float(np.linalg.norm(pin.log3(M.rotation @ R.T))) <= st.ik_orientation_tolerance):
            if _outside(robot, blocked):
                if not ok_u:
                    qu, ok_u = blocked, True
            else:
                candidates.append(blocked)
    a = path.pose_at(s_stop)[0]

    def continuous(x: np.ndarray) -> bool:
        if float(np.max(np.abs(x - q))) > st.max_joint_step:
            return False
        for t in np.linspace(0.0, 1.0, 22)[1:-1]:
            pin.framesForwardKinematics(model, data, q + t * (x - q))
            M = data.oMf[fid]
            R_ref = path.pose_at(s_stop + t * (s1 - s_stop))[1]
            if (_segment_distance(M.translation, a, p) > st.max_deviation
                    or float(np.linalg.norm(pin.log3(R_ref.T @ M.rotation))) > st.max_angle_deviation):
                return False
        return True

    within = [x for x in [*candidates, *([qu] if ok_u and not _outside(robot, qu) else [])] if continuous(x)]
    if within:
        free = any(space.is_valid(x) and space.is_motion_valid(q, x, resolution=0.002) for x in within)
        return "free" if free else "collision"
    if ok_u and _outside(robot, qu) and continuous(qu):
        return "joint_limit"
    return "jump" if candidates or ok_u else "unreachable"


def run(moves: list[dict], oracle_step: float, sink=None) -> list[dict]:
    """Each move followed, timed and judged (see the module docstring); ``sink(record)`` gets each record as soon
    as it is made (the runs file is written as the run goes, so an interrupted run keeps what it did)."""
    from manip_planner.bench.problems import mbm_world

    records = []
    worlds: dict[tuple[str, int], object] = {}
    for k, m in enumerate(moves):
        key = (m["mbm_file"], m["problem_id"])
        if key not in worlds:
            worlds.clear()  # one problem's world at a time (each has its own scene)
            worlds[key] = mbm_world(*key)
        space = worlds[key]
        robot = space.robot
        q0 = np.asarray(m["q"])
        p0, R0 = frame_pose(robot, q0)
        path = CartesianPath.line(p0, R0, m["translation"])
        if k == 0:
            follow(space, q0, path)  # warm-up (numba, first MuJoCo calls), not timed
        t0, c0 = time.perf_counter(), time.thread_time()
        res = follow(space, q0, path)
        elapsed, cpu = time.perf_counter() - t0, time.thread_time() - c0
        check = space.with_padding(res.padding) if res.padding != space.padding else space
        o_reason, o_frac = oracle(check, robot, q0, path, oracle_step)
        rec = {
            "id": m["id"],
            "scene": m["scene"],
            "length": m["length"],
            "reason": res.reason.value,
            "fraction": res.fraction,
            "time_s": elapsed,
            "cpu_s": cpu,
            "waypoints": len(res.path),
            "padding": res.padding,
            "oracle_reason": o_reason,
            "oracle_fraction": o_frac,
            "stats": res.stats,
        }
        if not res.completed:
            rec["stop_check"] = stop_check(check, robot, res.path[-1], path, float(res.s[-1]), blocked=res.blocked)
        if len(res.path) >= 2:
            t1 = time.perf_counter()
            traj, valid, _, _, message, _ = time_move(space, res)
            rec["trajectory_time_s"] = time.perf_counter() - t1
            a, b = path.positions
            worst_p = worst_o = 0.0
            data = robot.model.createData()
            fid = robot.model.getFrameId(robot.ee_frame)
            for q in traj.sample(1000.0).positions:
                pin.framesForwardKinematics(robot.model, data, q)
                M = data.oMf[fid]
                worst_p = max(worst_p, _segment_distance(M.translation, a, b))
                worst_o = max(worst_o, float(np.linalg.norm(pin.log3(R0.T @ M.rotation))))
            rec.update(
                trajectory_method=traj.method,
                trajectory_valid=valid,
                max_position_error=worst_p,
                max_orientation_error=worst_o,
                trajectory_message=message,
            )
        records.append(rec)
        if sink is not None:
            sink(rec)
        if (k + 1) % 25 == 0:
            print(f"{k + 1}/{len(moves)} moves", file=sys.stderr, flush=True)
    return records


def report(records: list[dict], meta: dict) -> str:
    feas = [r for r in records if r["oracle_reason"] == "completed"]
    infeas = [r for r in records if r["oracle_reason"] != "completed"]
    done = [r for r in feas if r["reason"] == "completed"]
    same_reason = [r for r in infeas if r["reason"] == r["oracle_reason"]]
    close = [r for r in infeas if abs(r["fraction"] - r["oracle_fraction"]) * r["length"] <= 0.005]
    as_far = [r for r in infeas if (r["fraction"] - r["oracle_fraction"]) * r["length"] >= -0.005]
    checked = [r for r in records if "stop_check" in r]
    confirmed = [r for r in checked if r["stop_check"] == r["reason"]]
    stop_kinds = Counter((r["reason"], r["stop_check"]) for r in checked if r["stop_check"] != r["reason"])
    over = [r for r in infeas if r["reason"] == "completed"]
    timed = [r for r in records if "max_position_error" in r]
    times = [r["time_s"] for r in records]
    ms = 1000.0
    lines = [
        "# Cartesian benchmark: straight moves of the Panda's hand, orientation held",
        "",
        f"{len(records)} moves of 5-20 cm from the start and goal configurations of the MotionBenchMaker Panda "
        f"problems, split `{meta['split']}`; generated by `benchmarks/cartesian_moves.py generate` "
        f"(seed {meta['seed']}), run by `benchmarks/cartesian_moves.py run` in one process. "
        f"Machine: {meta['machine']}; load before/after {meta['load_before']} / {meta['load_after']}.",
        "",
        "| measure | value |",
        "|---|---|",
        f"| moves | {len(records)} |",
        f"| feasible (the oracle walks the whole line) | {len(feas)} |",
        f"| feasible moves completed | {len(done)} / {len(feas)} ({100 * len(done) / max(1, len(feas)):.1f}%) |",
        f"| infeasible moves | {len(infeas)} (oracle: {dict(Counter(r['oracle_reason'] for r in infeas))}) |",
        f"| infeasible: same stop reason as the oracle | {len(same_reason)} / {len(infeas)} |",
        f"| infeasible: stop within 5 mm of the oracle's | {len(close)} / {len(infeas)} |",
        f"| infeasible: ours reaches at least the oracle's stop (-5 mm) | {len(as_far)} / {len(infeas)} |",
        f"| infeasible but completed (the oracle stopped) | {len(over)} |",
        f"| stopped moves whose reason an independent check of the next 1 mm from our stop confirms | "
        f"{len(confirmed)} / {len(checked)} (others, ours / the check's: {dict(stop_kinds)}) |"
        if checked
        else "| stop check | not run |",
        f"| median time per move (follow: IK + certification) | {ms * statistics.median(times):.2f} ms |",
        f"| p90 / max time per move | {ms * float(np.percentile(times, 90)):.2f} / {ms * max(times):.2f} ms |",
        f"| median CPU time per move (this thread) | {ms * statistics.median(r['cpu_s'] for r in records):.2f} ms |",
        "| median time per move, feasible / infeasible | "
        f"{ms * statistics.median([r['time_s'] for r in feas] or [0]):.2f}"
        f" / {ms * statistics.median([r['time_s'] for r in infeas] or [0]):.2f} ms |",
        f"| median time of the trajectory stage (timing, collision and 1 kHz pose check) | "
        f"{ms * statistics.median([r['trajectory_time_s'] for r in timed]):.1f} ms |"
        if timed
        else "| trajectory | none |",
        f"| largest pose error of the timed trajectories at 1 kHz | "
        f"{ms * max(r['max_position_error'] for r in timed):.3f} mm, "
        f"{max(r['max_orientation_error'] for r in timed):.4f} rad |"
        if timed
        else "",
        f"| timed trajectories colliding | {sum(1 for r in timed if not r['trajectory_valid'])} / {len(timed)} |",
        "| trajectories that fell back to stop-and-go | "
        f"{sum(1 for r in timed if r.get('trajectory_message'))} |",
        "",
        "Disagreements on infeasible moves (ours / the oracle's reason and fraction):",
        "",
        "| move | ours | oracle |",
        "|---|---|---|",
    ]
    for r in infeas:
        if r["reason"] != r["oracle_reason"] or abs(r["fraction"] - r["oracle_fraction"]) * r["length"] > 0.005:
            lines.append(
                f"| {r['id']} | {r['reason']} {r['fraction']:.3f} | {r['oracle_reason']} {r['oracle_fraction']:.3f} |"
            )
    missed = [r for r in feas if r["reason"] != "completed"]
    if missed:
        lines += ["", "Feasible moves not completed:", "", "| move | ours |", "|---|---|"]
        lines += [f"| {r['id']} | {r['reason']} {r['fraction']:.3f} |" for r in missed]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate")
    g.add_argument("--split", default="dev")
    g.add_argument("--per-state", type=int, default=2)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--mbm-dir", type=Path, default=None)
    g.add_argument("--out", type=Path, required=True)
    r = sub.add_parser("run")
    r.add_argument("moves", type=Path)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--oracle-step", type=float, default=0.002)
    r.add_argument("--report-only", action="store_true", help="the report of --out's runs (or runs.partial) only")
    r.add_argument("--limit", type=int, default=None, help="only the first N moves")
    args = ap.parse_args(argv)
    if args.cmd == "generate":
        moves = generate(args.split, args.per_state, args.seed, args.mbm_dir)
        doc = {"split": args.split, "seed": args.seed, "per_state": args.per_state, "moves": moves}
        write_text(args.out, json.dumps(doc, indent=1) + "\n")
        print(f"wrote {len(moves)} moves to {args.out}")
        return 0
    doc = json.loads(args.moves.read_text())
    moves = doc["moves"][: args.limit] if args.limit else doc["moves"]
    args.out.mkdir(parents=True, exist_ok=True)
    if args.report_only:  # an interrupted run: the report of what it did
        src = args.out / "runs.jsonl" if (args.out / "runs.jsonl").exists() else args.out / "runs.partial.jsonl"
        records = [json.loads(line) for line in src.read_text().splitlines() if line.strip()]
        meta = {
            "split": doc["split"],
            "seed": doc["seed"],
            "machine": f"{os.cpu_count()} cores",
            "load_before": "n/a",
            "load_after": " ".join(f"{x:.2f}" for x in os.getloadavg()),
        }
        text = report(records, meta) + f"\n(report of {len(records)} of the {len(moves)} moves: {src.name})\n"
        write_text(args.out / "report.md", text)
        print(text)
        return 0
    load_before = " ".join(f"{x:.2f}" for x in os.getloadavg())
    partial = args.out / "runs.partial.jsonl"
    with open(partial, "w") as fh:

        def sink(rec: dict) -> None:
            fh.write(json.dumps(rec) + "\n")
            fh.flush()

        records = run(moves, args.oracle_step, sink)
    partial.unlink()
    meta = {
        "split": doc["split"],
        "seed": doc["seed"],
        "machine": f"{platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}",
        "load_before": load_before,
        "load_after": " ".join(f"{x:.2f}" for x in os.getloadavg()),
    }
    write_text(args.out / "runs.jsonl", "".join(json.dumps(r) + "\n" for r in records))
    text = report(records, meta)
    write_text(args.out / "report.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
