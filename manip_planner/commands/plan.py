"""``manip-planner plan``: plan one arm query (a scene query or a MotionBenchMaker problem).

Examples::

    manip-planner plan --robot panda --scene shelf --start home --goal mid_left --seed 0 --json out.json
    manip-planner plan --robot ur5 --scene table --goal "0.5, -1.2, 1.6, -1.9, -1.57, 0"
    manip-planner plan --mbm ../shared/mbm/panda/box.json --problem 3
    manip-planner plan --scene table --goal-pose 0.45,-0.2,0.5,0,1,0,0      # x,y,z (m), qw,qx,qy,qz
    manip-planner plan --scene table --goal-position 0.6,0,0.64 --frame panda_hand_tcp

Prints a short summary and, with ``--json``, writes ``status``, ``path`` (the
final joint-space waypoints, rad), ``timings`` (s per stage), ``trajectory``
and ``playback`` (``max_tracking_error`` in rad, ``contacts``) among others, and
``trajectory_samples``: time, positions, velocities and accelerations per joint at
``--rate`` Hz (default 100) and at the final instant. ``--csv FILE`` writes the same
samples as CSV (:mod:`manip_planner.execution.export`).
Exit codes are those of :mod:`manip_planner.commands`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import sys
import warnings
from pathlib import Path

from manip_planner.atomic import write_text
from manip_planner.commands import (
    EXIT_OK,
    cancel_on_sigint,
    check_outputs,
    check_seed,
    check_time_limit,
    exit_code_for,
    robot_input_files,
    scene_input_file,
)
from manip_planner.errors import InvalidParameterError, as_vec3, as_vec4
from manip_planner.execution.export import DEFAULT_RATE_HZ, check_rate
from manip_planner.execution.trajectory import TIMINGS


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the ``plan`` sub-command."""
    from manip_planner.planners.spec import OURS

    p = sub.add_parser(
        "plan",
        help="plan one arm query (scene or MotionBenchMaker problem), time-parameterise and play it back",
        description=(
            "Plan a collision-free motion for an arm (the Panda, the UR5, the xArm7 or a robot file), shorten and "
            "smooth it, time-parameterise it "
            "within the joint limits and execute it in MuJoCo. START and GOAL are configuration names (the "
            "scene's or the robot's, e.g. 'home') or joint values in rad ('0, -0.78, 0, -2.36, 0, 1.57, 0.78')."
        ),
    )
    p.add_argument("--robot", default=None,
                   help="robot: a name (panda, ur5, xarm7; 'manip-planner robots' lists them) or a robot .toml file "
                        "(default panda; not with --mbm)")
    p.add_argument("--scene", default=None,
                   help="scene: a name (empty, table, shelf ...), a scene .toml file or a MuJoCo MJCF .xml file "
                        "(default empty; not with --mbm)")
    p.add_argument("--start", default=None,
                   help="start configuration: name or joint values, separated by commas or spaces, negative values "
                        "allowed ('--start -1.5,0.2,...' or '--start=-1.5 0.2 ...') (default home; MBM: the problem's)")
    p.add_argument("--goal", default=None,
                   help="goal: a configuration name, a scene's named pose, or joint values like --start "
                        "(or use --goal-pose / --goal-position; one of them is required without --mbm)")
    p.add_argument("--goal-pose", default=None, metavar="X,Y,Z,QW,QX,QY,QZ",
                   help="goal pose of --frame: position (m) and unit quaternion w,x,y,z (world frame), reached by IK")
    p.add_argument("--goal-position", default=None, metavar="X,Y,Z",
                   help="goal position of --frame (m, world frame), any orientation, reached by IK")
    p.add_argument("--frame", default=None, help="frame for --goal-pose/--goal-position/--cartesian (default: the robot's end effector)")
    p.add_argument("--position-tolerance", type=float, default=None, help="pose/position goal tolerance, m (default 0.001)")
    p.add_argument("--orientation-tolerance", type=float, default=None, help="pose goal tolerance, rad (default 0.01)")
    p.add_argument("--mbm", type=Path, help="a MotionBenchMaker problem file (JSON); plans its problem --problem")
    p.add_argument("--problem", type=int, help="problem id within --mbm")
    p.add_argument("--allow-goal-contact", type=float, default=None, metavar="RAD",
                   help="with --mbm: the gripper may touch the grasp target (cage: Cube1) within RAD of the goal")
    p.add_argument("--planner", default="apf-rrt-connect",
                   help=f"planner: {' or '.join(OURS)}, with settings in parentheses as for bench --planners, e.g. "
                        "'apf-rrt-connect(step=0.3,K=0.5)' (default apf-rrt-connect)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--time-limit", type=float, default=1.0, help="seconds for planning and post-processing (default 1)")
    p.add_argument("--padding", type=float, default=None,
                   help="distance (m) the path keeps from obstacles (default: the robot's [planning] padding)")
    p.add_argument("--playback", choices=("pd", "kinematic", "none"), default="pd", help="MuJoCo playback mode (default pd)")
    p.add_argument("--timing", choices=TIMINGS, default="blend",
                   help="blend: corners passed along blends proven to keep the padding (default); "
                        "stop-and-go: the exact polyline, at rest at every waypoint")
    p.add_argument("--json", type=Path, help="write the result as JSON here (with the sampled trajectory, see --rate)")
    p.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ",
                   help=f"sampling rate of the trajectory in --json and --csv, Hz (default {DEFAULT_RATE_HZ:g})")
    p.add_argument("--csv", type=Path, metavar="FILE",
                   help="write the trajectory as CSV here: time_s, then each joint's position, velocity, acceleration")
    p.add_argument("--rrd", type=Path, help="write a rerun recording (scene, robot, trees, paths, executed motion) here")
    p.add_argument("--spawn", action="store_true", help="open the rerun viewer with the recording (no display: writes a file)")
    from manip_planner.commands.cartesian import add_arguments

    add_arguments(p)
    p.set_defaults(run=run)


#: Options whose value is a configuration; see :func:`join_configuration_args`.
CONFIGURATION_OPTIONS = ("--start", "--goal")


def _numeric_token(token: str) -> bool:
    """True for a token made only of numbers separated by commas (``-1.5``, ``-1.5,0.2,``)."""
    parts = [t for t in token.strip("[]()").split(",") if t.strip()]
    if not parts:
        return False
    try:
        for t in parts:
            float(t)
    except ValueError:
        return False
    return True


def join_configuration_args(argv: list[str]) -> list[str]:
    """Rewrite ``--goal -1.5,-0.78 ...``, ``--goal -1.5 -0.78 ...`` and ``--goal=-1.5 -0.78 ...`` (unquoted)
    as one ``--goal=-1.5 -0.78 ...`` argument.

    argparse reads a value that starts with ``-`` (and is not a plain negative number) as an
    option and fails with "expected one argument". After a configuration option, the next token
    is its value unless it is an option of this command, and the numeric tokens that follow
    are joined to it with spaces.
    """
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in CONFIGURATION_OPTIONS and i + 1 < len(argv) and not argv[i + 1].startswith("--"):
            values = [argv[i + 1]]
            i += 2
            if _numeric_token(values[0]):
                while i < len(argv) and _numeric_token(argv[i]):
                    values.append(argv[i])
                    i += 1
            out.append(f"{tok}={' '.join(values)}")
            continue
        option, eq, value = tok.partition("=")
        if eq and option in CONFIGURATION_OPTIONS and _numeric_token(value):  # '--goal=-1.5 -0.78 ...' unquoted
            values = [value]
            i += 1
            while i < len(argv) and _numeric_token(argv[i]):
                values.append(argv[i])
                i += 1
            out.append(f"{option}={' '.join(values)}")
            continue
        out.append(tok)
        i += 1
    return out


def parse_configuration(text: str) -> str | list[float]:
    """A configuration argument: a name, or joint values separated by commas and/or spaces (brackets allowed).

    Raises:
        InvalidParameterError: no value, or an empty field between two commas (``"0,0,,0"``).
    """
    stripped = text.strip().strip("[]()").strip()
    if not stripped:
        raise InvalidParameterError(f"empty configuration {text!r}")
    fields = [f.strip() for f in stripped.split(",")]
    parts = [p for f in fields for p in f.split()]
    try:
        values = [float(s) for s in parts]
    except ValueError:
        return text.strip()
    empty = [i + 1 for i, f in enumerate(fields) if not f]
    if empty:
        raise InvalidParameterError(f"configuration {text!r} has an empty field (value {empty[0]}); "
                                    "give one number per joint")
    if not values:
        raise InvalidParameterError(f"empty configuration {text!r}")
    return values


def parse_numbers(text: str, n: int, option: str) -> list[float]:
    """``n`` finite numbers separated by commas and/or spaces, or :class:`InvalidParameterError` naming ``option``."""
    parts = [t for t in re.split(r"[,\s]+", text.strip().strip("[]()").strip()) if t]
    try:
        values = [float(t) for t in parts]
    except ValueError:
        raise InvalidParameterError(f"{option} must be {n} numbers separated by commas, got {text!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise InvalidParameterError(f"{option} must be {n} finite numbers separated by commas, got {text!r}")
    return values


def goal_from_args(args: argparse.Namespace):
    """The goal of ``plan``'s arguments: a configuration (name or values), a named pose, or a pose/position goal."""
    from manip_planner.query.goals import (
        DEFAULT_ORIENTATION_TOLERANCE,
        DEFAULT_POSITION_TOLERANCE,
        PoseGoal,
        PositionGoal,
    )

    given = [o for o, v in (("--goal", args.goal), ("--goal-pose", args.goal_pose), ("--goal-position", args.goal_position))
             if v is not None]
    if len(given) > 1:
        raise InvalidParameterError(f"give one goal, not {' and '.join(given)}")
    if not given:
        raise InvalidParameterError("--goal is required (a configuration or pose name, or joint values), "
                                    "or --goal-pose / --goal-position")
    task = args.goal_pose is not None or args.goal_position is not None
    if not task:
        for option, v in (("--frame", args.frame), ("--position-tolerance", args.position_tolerance),
                          ("--orientation-tolerance", args.orientation_tolerance)):
            if v is not None:
                raise InvalidParameterError(f"{option} applies to --goal-pose or --goal-position only")
        return parse_configuration(args.goal)
    p_tol = DEFAULT_POSITION_TOLERANCE if args.position_tolerance is None else args.position_tolerance
    if args.goal_pose is not None:
        v = parse_numbers(args.goal_pose, 7, "--goal-pose (x,y,z,qw,qx,qy,qz)")
        o_tol = DEFAULT_ORIENTATION_TOLERANCE if args.orientation_tolerance is None else args.orientation_tolerance
        return PoseGoal(as_vec3(v[:3]), as_vec4(v[3:]), frame=args.frame, position_tolerance=p_tol,
                        orientation_tolerance=o_tol)
    if args.orientation_tolerance is not None:
        raise InvalidParameterError("--orientation-tolerance applies to --goal-pose only")
    return PositionGoal(as_vec3(parse_numbers(args.goal_position, 3, "--goal-position (x,y,z)")), frame=args.frame,
                        position_tolerance=p_tol)


def _summary_lines(plan) -> list[str]:
    res = plan.result
    lines = [f"{res.planner} on {plan.robot.name}/{plan.scene.name}: {plan.status.value}"]
    msg = plan.message or res.message
    if msg:
        lines.append(f"  {msg}")
    if res.path is not None:
        t = plan.timings
        stages = ", ".join(f"{k} {1000 * v:.1f} ms" for k, v in t.items())
        lines.append(f"  path: {len(res.path)} waypoints, {res.length:.3f} rad; {stages}")
        lines.append(f"  checks: {res.counts.state_checks} states, {res.counts.motion_checks} motions; "
                     f"padding {1000 * getattr(plan.space, 'padding', 0.0):g} mm")
    report = res.goal_report
    if report is not None and report.ik is not None:
        ik = report.ik
        err = "" if report.position_error is None else f"; final pose error {report.position_error:.2e} m"
        if report.orientation_error is not None:
            err += f", {report.orientation_error:.2e} rad"
        reached = "" if report.reached is None else f", reached solution {report.reached}"
        lines.append(f"  goal ({report.kind} of {ik.frame}): {len(ik.solutions)} IK solutions tried{reached}{err}")
    if plan.trajectory is not None:
        tr = plan.trajectory
        proof = "" if plan.trajectory_valid is None else (", proven free" if plan.trajectory_valid else ", NOT proven free")
        lines.append(f"  trajectory: {tr.duration:.3f} s ({tr.method}, {tr.corners_blended} of {tr.corners} corners "
                     f"blended{proof})")
    if plan.playback is not None:
        pb = plan.playback
        contacts = "none" if pb.collision_free else f"{pb.obstacle_contacts} steps with obstacle contact"
        lines.append(f"  playback ({pb.mode}): max tracking error {pb.max_tracking_error:.2e} rad, contacts with obstacles: {contacts}")
    return lines


def _json_ready(value):
    """Replace NaN/inf (not JSON) with None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    return value


@contextlib.contextmanager
def cell_warnings():
    """Collect the cell's warnings (:class:`~manip_planner.scene.cell.StaticContactWarning`) raised inside, once each,
    for the command's output (a list of messages, filled on exit)."""
    from manip_planner.scene.cell import StaticContactWarning

    out: list[str] = []
    others: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", StaticContactWarning)
            try:
                yield out
            finally:
                for w in caught:
                    if issubclass(w.category, StaticContactWarning):
                        if str(w.message) not in out:
                            out.append(str(w.message))
                    else:
                        others.append(w)
    finally:
        # Re-emitted only once the recording has ended: inside it, each re-emitted warning would be
        # appended to the very list being read (a loop that never ends and grows without bound).
        for w in others:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def run(args: argparse.Namespace) -> int:
    """Run ``plan``; returns the exit code."""
    from manip_planner.api import build_space, plan, plan_mbm
    from manip_planner.collision.arm_checker import check_padding
    from manip_planner.execution.playback import MAX_TRACKING_ERROR, KinematicPlayback, PDPlayback
    from manip_planner.execution.trajectory import TimeParameterization
    from manip_planner.planners.spec import parse_our_planner
    from manip_planner.query.budget import Budget
    from manip_planner.robot.loader import load_robot
    from manip_planner.scene.scene import allow_goal_contact, load_mbm_problem, load_scene

    check_rate(args.rate, "--rate")
    inputs: dict[str, Path | None] = {"--mbm": args.mbm}
    if args.scene is not None:
        inputs.update(scene_input_file(args.scene))
    if args.mbm is None or args.robot is not None:
        inputs.update(robot_input_files(args.robot or "panda"))  # an output must not replace its URDF, SRDF ...
    check_outputs({"--json": args.json, "--rrd": args.rrd, "--csv": args.csv}, inputs)
    if args.rrd is not None:
        from manip_planner.commands.recording import check_recording_args

        check_recording_args(args.rrd, args.spawn)
    check_time_limit(args.time_limit)
    check_seed(args.seed)
    if args.padding is not None:
        check_padding(args.padding)
    pad = {} if args.padding is None else {"padding": args.padding}
    spec = parse_our_planner(args.planner)
    custom_gains = any(spec.get(k) is not None for k in ("C", "K", "R"))  # the gains not given are the world's
    playbacks: dict[str, PDPlayback | KinematicPlayback | None] = {"pd": PDPlayback(), "kinematic": KinematicPlayback(),
                                                                   "none": None}
    playback = playbacks[args.playback]
    timing = TimeParameterization(timing=args.timing)
    if args.cartesian is not None:
        from manip_planner.commands import cartesian

        with cell_warnings() as seen:
            code = cartesian.run(args, parse_configuration(args.start or "home"), playback, _json_ready)
        for text in seen:
            print(f"warning: {text}")
        return code
    with cell_warnings() as seen, cancel_on_sigint() as token:
        budget = Budget(time_limit=args.time_limit, cancel=token)
        if args.mbm is not None:
            if args.problem is None:
                raise InvalidParameterError("--mbm needs --problem ID")
            if not args.mbm.is_file():
                raise InvalidParameterError(f"--mbm: no file {args.mbm}")
            given = [flag for flag, value in (("--robot", args.robot), ("--scene", args.scene)) if value is not None]
            if given:
                raise InvalidParameterError(f"{' and '.join(given)} cannot be combined with --mbm "
                                            "(the problem file gives the robot and the scene)")
            if args.start is not None or args.goal is not None or args.goal_pose is not None or args.goal_position is not None:
                raise InvalidParameterError("--start/--goal/--goal-pose/--goal-position cannot be combined with --mbm "
                                            "(the problem gives them)")
            space = None
            if custom_gains:
                prob = load_mbm_problem(args.mbm, args.problem)
                if args.allow_goal_contact is not None:
                    prob = allow_goal_contact(prob, args.allow_goal_contact)
                space = build_space(load_robot(prob.robot), prob.scene)
            result = plan_mbm(args.mbm, args.problem, spec.build(space), seed=args.seed, budget=budget,
                              playback=playback, postprocess=spec.pipeline(), space=space,
                              goal_contact=args.allow_goal_contact, time_parameterization=timing, **pad)
        else:
            if args.allow_goal_contact is not None:
                raise InvalidParameterError("--allow-goal-contact needs --mbm (a scene file declares [[allow]] instead)")
            if args.problem is not None:
                raise InvalidParameterError("--problem needs --mbm FILE")
            goal = goal_from_args(args)
            start = parse_configuration(args.start or "home")
            scene = args.scene or "empty"
            robot, space = args.robot or "panda", None
            if custom_gains:
                robot, scene = load_robot(robot), load_scene(scene)
                space = build_space(robot, scene)
            result = plan(robot, scene, start, goal, spec.build(space), seed=args.seed, budget=budget,
                          playback=playback, postprocess=spec.pipeline(), space=space,
                          time_parameterization=timing, **pad)
    for text in seen:
        print(f"warning: {text}")
    for line in _summary_lines(result):
        print(line)
    if result.playback is not None and result.playback.max_tracking_error > MAX_TRACKING_ERROR:
        print(f"warning: the playback tracked the trajectory within {result.playback.max_tracking_error:.3f} rad, "
              f"more than {MAX_TRACKING_ERROR:g} rad (the bound suites check by default): the executed motion "
              "is not the planned one", file=sys.stderr)
    samples = result.trajectory_samples(args.rate) if (args.json or args.csv) else None
    if args.json is not None:
        out = result.summary()
        out["trajectory_samples"] = None if samples is None else samples.to_dict()
        write_text(args.json, json.dumps(_json_ready(out), indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.csv is not None:
        if samples is None:
            print(f"no trajectory (status {result.status.value}): {args.csv} not written")
        else:
            from manip_planner.execution.export import write_csv

            write_csv(samples, args.csv)
            print(f"wrote {args.csv} ({len(samples.times)} samples at {samples.rate_hz:g} Hz)")
    if args.rrd is not None or args.spawn:
        from manip_planner.commands.recording import write_arm_recording

        write_arm_recording(result, args.rrd, spawn=args.spawn)
    code = exit_code_for(result.status)
    if code == EXIT_OK and result.playback is not None and not result.playback.collision_free:
        return 1
    return code
