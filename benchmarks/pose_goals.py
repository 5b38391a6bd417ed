"""Pose goals against joint goals on the MotionBenchMaker Panda problems, side by side in one process.

    nice -n 10 python benchmarks/pose_goals.py --split eval --out results/pose_goals
    python benchmarks/pose_goals.py --split dev --per-scene 10 --out /tmp/pg-dev --stage-solutions 1   # tuning

Every problem of the split whose start and goal are valid (inside the joint limits, collision-free)
is planned three ways, with the same seed (``problem_seed``) and time limit (default 1 s):

``joint``   ``solve(space, start, q_goal)``: the problem as given;
``pose``    ``solve(space, start, PoseGoal(FK(q_goal)))``: the goal re-expressed as the end effector's
            pose (Pinocchio forward kinematics of ``q_goal``; 1 mm, 0.01 rad), reached through the IK
            stage and a goal tree rooted at the IK solutions (more added while planning);
``ompl``    OMPL's RRTConnect given the same IK goal set (the IK stage's solutions, in an OMPL
            ``GoalStates``), followed by our post-processing (``ompl-rrtconnect+ours``); its time
            includes the IK stage.

Joint and pose runs alternate which goes first. Timed stages are ``solve``'s (ik, plan, shortened,
smoothed), without verification (as in the project's benchmark runner) and without time
parameterisation. The final pose error of every solved pose run is measured twice: by Pinocchio (the
planner's own FK) and independently by MuJoCo (the end effector's body in a model compiled from the
same URDF by MuJoCo's importer).

Writes ``runs.jsonl`` (one record per problem and variant) and ``report.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from manip_planner.bench.problems import default_mbm_dir, mbm_problems, problem_seed
from manip_planner.query.budget import Budget
from manip_planner.errors import InvalidStateError
from manip_planner.query.goals import PoseGoal
from manip_planner.rotations import rotation_angle
from manip_planner.query.ik import GoalRegion, IKSettings
from manip_planner.query.solve import solve
from manip_planner.query.result import path_length

VARIANTS = ("joint", "pose", "ompl")


class MujocoFK:
    """The end effector's world pose from MuJoCo (an FK independent of Pinocchio)."""

    def __init__(self, robot) -> None:
        import mujoco

        self._mj = mujoco
        self.model = robot.mj_spec().compile()
        self.data = mujoco.MjData(self.model)
        self.body = self.model.body(robot.ee_frame).id
        self.qadr = [self.model.joint(n).qposadr[0] for n in robot.joint_names]

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[self.qadr] = q
        self._mj.mj_kinematics(self.model, self.data)
        return self.data.xpos[self.body].copy(), self.data.xmat[self.body].reshape(3, 3).copy()


def _stage_times(r) -> dict[str, float]:
    return {k: v for k, v in r.stage_times.items() if k != "verify"}


def run_problem(problem, time_limit: float, settings: IKSettings, fk: dict) -> list[dict]:
    """The three variants on one problem; an empty list when its start or goal is invalid."""
    space = problem.world()
    robot = space.robot
    try:
        start = space.validate_state(problem.start, "start")
        q_goal = space.validate_state(problem.goal, "goal")
    except InvalidStateError:
        return []
    if not (space.is_valid(start) and space.is_valid(q_goal)):
        return []
    if robot.name not in fk:
        fk[robot.name] = MujocoFK(robot)
    p, R = robot.ee_pose(q_goal)
    goal = PoseGoal.from_pose(p, R)
    seed = problem_seed(problem, 0)
    base = {"problem": problem.name, "scene": problem.scene, "id": problem.id, "seed": seed, "time_limit": time_limit}
    records: dict[str, dict] = {}
    order = ("joint", "pose") if seed % 2 == 0 else ("pose", "joint")
    for variant in order:
        target = q_goal if variant == "joint" else goal
        r = solve(space, start, target, "apf-rrt-connect", seed=seed, budget=Budget(time_limit=time_limit),
                  verify=False, ik=settings)
        rec = {**base, "variant": variant, "status": r.status.value, "message": r.message,
               "stage_times": _stage_times(r), "time_total": float(sum(_stage_times(r).values())),
               "length_final": path_length(r.path) if r.solved else None}
        if variant == "pose":
            rep = r.goal_report
            ik = rep.ik
            rec.update(ik_time=ik.stage_time, ik_cpu_time=ik.stage_cpu_time, ik_lazy_time=ik.lazy_time, ik_seeds=ik.seeds,
                       ik_solutions=int(len(ik.solutions)), ik_in_collision=ik.in_collision,
                       goal_roots=rep.candidates, reached=rep.reached)
            if r.solved:
                q_end = r.path[-1]
                p_mj, R_mj = fk[robot.name].pose(q_end)
                rec.update(position_error=rep.position_error, orientation_error=rep.orientation_error,
                           within_tolerance=rep.within_tolerance,
                           position_error_mujoco=float(np.linalg.norm(p_mj - np.asarray(goal.position))),
                           orientation_error_mujoco=rotation_angle(R_mj, goal.rotation),
                           goal_distance_to_given=float(np.linalg.norm(q_end - q_goal)))
        records[variant] = rec
    records["ompl"] = run_ompl_variant(space, start, goal, seed, time_limit, settings, base, fk[robot.name])
    return [records[v] for v in VARIANTS]


def run_ompl_variant(space, start, goal: PoseGoal, seed: int, time_limit: float, settings: IKSettings,
                     base: dict, fk: MujocoFK) -> dict:
    """OMPL RRTConnect (+ our post-processing) given the IK stage's solutions as a GoalStates."""
    from manip_planner.bench.ompl_adapter import OURS, run_ompl

    rng = np.random.default_rng(seed)
    ik_rng = np.random.default_rng(int(rng.integers(2**63)))  # the same derivation as solve(): the same IK set
    region = GoalRegion(space, goal, ik_rng, settings, first_seeds=(start,))
    t0 = time.perf_counter()
    found = region.stage(Budget(time_limit=time_limit).start())
    ik_time = time.perf_counter() - t0
    rec = {**base, "variant": "ompl", "ik_time": ik_time, "ik_cpu_time": found.stage_cpu_time,
           "ik_solutions": int(len(found.solutions))}
    if len(found.solutions) == 0:
        rec.update(status="invalid_goal", message=found.reason(), stage_times={"ik": ik_time}, time_total=ik_time,
                   length_final=None)
        return rec
    (o,) = run_ompl(space, start, found.solutions[0], seed, time_limit - ik_time, (OURS,),
                    goal_states=list(found.solutions))
    times = {"ik": ik_time, **o.stage_times}
    rec.update(status=o.status, message=o.message, stage_times=times, time_total=float(sum(times.values())),
               length_final=path_length(o.path) if o.solved else None)
    if o.solved:
        p, R = region.solver.frame_pose(o.path[-1])
        p_mj, R_mj = fk.pose(o.path[-1])
        rec.update(position_error=goal.errors(p, R)[0], orientation_error=goal.errors(p, R)[1],
                   within_tolerance=goal.satisfied(p, R),
                   position_error_mujoco=float(np.linalg.norm(p_mj - np.asarray(goal.position))),
                   orientation_error_mujoco=rotation_angle(R_mj, goal.rotation))
    return rec


def stratified(problems: list, per_scene: int | None) -> list:
    """The first ``per_scene`` problems of each scene, in id order (all when ``None``)."""
    if per_scene is None:
        return problems
    seen: dict[str, int] = defaultdict(int)
    out = []
    for p in problems:
        if seen[p.scene] < per_scene:
            out.append(p)
            seen[p.scene] += 1
    return out


def _median(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def report(records: list[dict], meta: dict) -> str:
    """The markdown table: per variant success, median total time, median final length, IK stage, errors."""
    by_variant = defaultdict(list)
    for r in records:
        by_variant[r["variant"]].append(r)
    problems = sorted({r["problem"] for r in records})
    solved_all = {p for p in problems if all(
        any(r["problem"] == p and r["variant"] == v and r["status"] == "solved" for r in records) for v in VARIANTS)}
    lines = [
        "# Pose goals against joint goals (MotionBenchMaker Panda)",
        "",
        f"Split `{meta['split']}`, {len(problems)} valid problems"
        + (f" (the first {meta['per_scene']} of each scene)" if meta.get("per_scene") else "")
        + f", {meta['time_limit']} s per query, seeded; one process, `nice -n 10`, {meta['cpu']}"
        + (f", load average {meta['load_average_at_end'][1]:.1f} (5 min) at the end" if meta.get("load_average_at_end") else "")
        + ". Times are wall-clock; the IK stage's CPU time is given too.",
        f"Pose goals: FK of each problem's `q_goal`, tolerance 1 mm and 0.01 rad. IK settings: `{meta['ik']}`.",
        "",
        "| variant | success | median time, all stages (ms) | median final length (rad) | median length, commonly solved (rad) "
        "| median IK stage (ms) | median IK stage CPU (ms) | max position error (m) | max orientation error (rad) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    names = {"joint": "joint goal (apf-rrt-connect)", "pose": "pose goal (apf-rrt-connect, IK goal region)",
             "ompl": "pose goal, OMPL RRTConnect + ours, same IK goal set"}
    for v in VARIANTS:
        rs = by_variant[v]
        ok = [r for r in rs if r["status"] == "solved"]
        succ = 100.0 * len(ok) / len(rs) if rs else float("nan")
        t = _median([1e3 * r["time_total"] for r in ok])
        length = _median([r["length_final"] for r in ok])
        common = _median([r["length_final"] for r in ok if r["problem"] in solved_all])
        ik = _median([1e3 * r["ik_time"] for r in rs if "ik_time" in r]) if v != "joint" else float("nan")
        ik_cpu = _median([1e3 * r["ik_cpu_time"] for r in rs if "ik_cpu_time" in r])
        pe = max((max(r["position_error"], r["position_error_mujoco"]) for r in ok if "position_error" in r), default=None)
        oe = max((max(r["orientation_error"], r["orientation_error_mujoco"]) for r in ok if "orientation_error" in r),
                 default=None)
        fmt = lambda x, f: "-" if x is None or x != x else format(x, f)  # noqa: E731
        lines.append(f"| {names[v]} | {succ:.1f}% ({len(ok)}/{len(rs)}) | {fmt(t, '.1f')} | {fmt(length, '.2f')} | "
                     f"{fmt(common, '.2f')} | {fmt(ik, '.2f')} | {fmt(ik_cpu, '.2f')} | {fmt(pe, '.2e')} | {fmt(oe, '.2e')} |")
    lines += ["", "Failures by status:", ""]
    for v in VARIANTS:
        counts = defaultdict(int)
        for r in by_variant[v]:
            if r["status"] != "solved":
                counts[r["status"]] += 1
        lines.append(f"- {v}: " + (", ".join(f"{k} {n}" for k, n in sorted(counts.items())) or "none"))
    pose_ok = [r for r in by_variant["pose"] if r["status"] == "solved"]
    if pose_ok:
        within = sum(bool(r["within_tolerance"]) for r in pose_ok)
        mj_within = sum(r["position_error_mujoco"] <= 1e-3 and r["orientation_error_mujoco"] <= 0.01 for r in pose_ok)
        lines += [
            "",
            f"Pose runs solved: {len(pose_ok)}; within tolerance by Pinocchio {within}, by MuJoCo's independent FK "
            f"{mj_within}. Median IK solutions in the goal tree {_median([r['goal_roots'] for r in pose_ok]):.0f}; "
            f"the reached solution differs from the problem's `q_goal` by a median "
            f"{_median([r['goal_distance_to_given'] for r in pose_ok]):.2f} rad (joint space).",
        ]
    return "\n".join(lines) + "\n"


def _write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="eval", choices=("dev", "eval", "all"))
    ap.add_argument("--per-scene", type=int, default=None, help="only the first N problems of each scene (stratified)")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--mbm-dir", type=Path, default=None)
    ap.add_argument("--out", type=Path, required=True)
    for f in ("max_iterations", "stage_solutions", "stage_seeds", "lazy_seeds", "max_solutions"):
        ap.add_argument(f"--{f.replace('_', '-')}", type=int, default=None)
    for f in ("damping", "error_damping", "max_step", "dedup_distance", "tolerance_factor"):
        ap.add_argument(f"--{f.replace('_', '-')}", type=float, default=None)
    ap.add_argument("--uniform-seeds", action="store_true", help="IKSettings(seed_from_tree=False)")
    args = ap.parse_args(argv)
    overrides = {k: getattr(args, k) for k in ("max_iterations", "stage_solutions", "stage_seeds", "lazy_seeds",
                                               "max_solutions", "damping", "error_damping", "max_step",
                                               "dedup_distance", "tolerance_factor") if getattr(args, k) is not None}
    if args.uniform_seeds:
        overrides["seed_from_tree"] = False
    settings = IKSettings(**overrides)
    problems = [p for p in mbm_problems(args.mbm_dir or default_mbm_dir()) if p.in_split(args.split)]
    problems = stratified(problems, args.per_scene)
    args.out.mkdir(parents=True, exist_ok=True)
    records: list[dict] = []
    fk: dict = {}
    t0 = time.perf_counter()
    skipped = 0
    for i, p in enumerate(problems, 1):
        recs = run_problem(p, args.time_limit, settings, fk)
        skipped += not recs
        records += recs
        if i % 25 == 0 or i == len(problems):
            print(f"{i}/{len(problems)} problems, {skipped} skipped, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    meta = {"split": args.split, "per_scene": args.per_scene, "time_limit": args.time_limit,
            "ik": {k: getattr(settings, k) for k in settings.__dataclass_fields__}, "skipped_invalid": skipped,
            "problems": len(problems), "wall_s": time.perf_counter() - t0,
            "cpu": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
            "load_average_at_end": list(os.getloadavg())}
    _write(args.out / "runs.jsonl", "".join(json.dumps(r) + "\n" for r in records))
    _write(args.out / "meta.json", json.dumps(meta, indent=2) + "\n")
    text = report(records, meta)
    _write(args.out / "report.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
