"""``manip-planner plan --cartesian MOVE``: a Cartesian move of the end effector (or ``--frame``) from ``--start``.

Examples::

    manip-planner plan --scene table --cartesian dz=-0.1                  # 10 cm straight down, orientation held
    manip-planner plan --scene table --cartesian "dx=0.05,rz=0.3"         # along x while turning about z (slerp)
    manip-planner plan --scene shelf --start low_left --cartesian dz=0.08 --cartesian-axes tool

``MOVE`` is ``key=value`` pairs: ``dx dy dz`` (m) and ``rx ry rz`` (rad, a rotation vector), along the world
axes (default) or the frame's own (``--cartesian-axes tool``). The summary gives the reason it stopped
(completed, collision, joint_limit, unreachable, jump) and the fraction achieved; exit code 0 only when the
whole move was followed (1 otherwise, 2 bad input, 3 a start in collision).
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

from manip_planner.atomic import write_text
from manip_planner.commands import EXIT_FAILED, EXIT_INVALID_QUERY, EXIT_OK
from manip_planner.errors import InvalidParameterError

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.execution.playback import KinematicPlayback, PDPlayback

#: ``plan`` options a Cartesian move does not take.
_NOT_WITH_CARTESIAN = (
    "goal",
    "goal_pose",
    "goal_position",
    "mbm",
    "problem",
    "allow_goal_contact",
    "position_tolerance",
    "orientation_tolerance",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The Cartesian options of ``plan``."""
    p.add_argument(
        "--cartesian",
        default=None,
        metavar="MOVE",
        help="a Cartesian move from --start instead of a goal: 'dz=-0.1', 'dx=0.05,rz=0.3' (dx dy dz m, "
        "rx ry rz rad); the orientation is held unless it rotates (then slerped)",
    )
    p.add_argument(
        "--cartesian-axes",
        choices=("world", "tool"),
        default="world",
        help="axes of --cartesian: the world's (default) or the moving frame's own",
    )


def summary_lines(move) -> list[str]:
    """The printed summary of a :class:`~manip_planner.cartesian.plan.CartesianPlan`."""
    m = move.move
    lines = [
        f"cartesian move of {m.frame} on {move.robot.name}/{move.scene.name}: {m.reason.value}, "
        f"{100 * m.fraction:.1f}% of {m.cartesian.length:.3f} m"
    ]
    if m.message:
        lines.append(f"  {m.message}")
    stages = ", ".join(f"{k} {1000 * v:.1f} ms" for k, v in move.timings.items())
    lines.append(f"  path: {len(m.path)} waypoints; {stages}; padding {1000 * m.padding:g} mm")
    if move.trajectory is not None:
        lines.append(
            f"  trajectory: {move.trajectory.duration:.3f} s ({move.trajectory.method}), pose error along "
            f"the line {1000 * move.max_position_error:.3f} mm / {move.max_orientation_error:.4f} rad, "
            f"collision-free {move.trajectory_valid}"
        )
    if move.message:
        lines.append(f"  {move.message}")
    if move.playback is not None:
        pb = move.playback
        contacts = "none" if pb.collision_free else f"{pb.obstacle_contacts} steps with obstacle contact"
        lines.append(
            f"  playback ({pb.mode}): max tracking error {pb.max_tracking_error:.2e} rad, contacts with "
            f"obstacles: {contacts}"
        )
    return lines


def run(args: argparse.Namespace, start: object, playback: PDPlayback | KinematicPlayback | None, json_ready) -> int:
    """Run ``plan --cartesian`` from ``start`` (parsed by ``plan``); returns the exit code. ``json_ready`` cleans
    NaN for JSON."""
    from manip_planner.cartesian.plan import plan_cartesian

    given = [f"--{k.replace('_', '-')}" for k in _NOT_WITH_CARTESIAN if getattr(args, k, None) is not None]
    if given:
        raise InvalidParameterError(f"--cartesian cannot be combined with {', '.join(given)}")
    if args.csv is not None:
        raise InvalidParameterError("--csv is not written for --cartesian (use --json)")
    pad = {} if args.padding is None else {"padding": args.padding}
    move = plan_cartesian(
        args.robot or "panda",
        args.scene or "empty",
        start,
        args.cartesian,
        frame=args.frame,
        in_frame=args.cartesian_axes == "tool",
        playback=playback,
        **pad,
    )
    for line in summary_lines(move):
        print(line)
    if args.json is not None:
        write_text(args.json, json.dumps(json_ready(move.summary()), indent=2) + "\n")
        print(f"wrote {args.json}")
    if (args.rrd is not None or args.spawn) and move.result.solved:
        from manip_planner.commands.recording import write_arm_recording

        write_arm_recording(move, args.rrd, spawn=args.spawn)
    if move.move.stats.get("start_invalid"):
        return EXIT_INVALID_QUERY
    if not move.completed or (move.playback is not None and not move.playback.collision_free):
        return EXIT_FAILED
    return EXIT_OK


__all__ = ["add_arguments", "run", "summary_lines"]
