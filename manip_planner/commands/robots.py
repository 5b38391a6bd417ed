"""``manip-planner robots``: the robot descriptions available (name, joints, model source, end effector)."""

from __future__ import annotations

import argparse

from manip_planner.commands import EXIT_BAD_INPUT, EXIT_OK
from manip_planner.errors import ManipPlannerError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robots", help="list the robots available (robots/*.toml)",
                       description="List the robot descriptions in robots/: name, degrees of freedom, "
                                   "where the model comes from (example-robot-data or a file) and the end effector.")
    p.set_defaults(run=run)


def rows() -> list[dict[str, object]]:
    """One row per description: ``name``, ``dof``, ``source``, ``end_effector`` (or ``error`` if it does not load)."""
    from manip_planner.robot.loader import available_robots, load_robot

    out: list[dict[str, object]] = []
    for name in available_robots():
        try:
            robot = load_robot(name)
        except ManipPlannerError as exc:
            out.append({"name": name, "error": str(exc)})
            continue
        kind = "mjcf" if robot.description.mjcf_path is not None else "urdf"
        out.append({"name": name, "dof": robot.dof, "source": f"{robot.description.model_source} ({kind})",
                    "end_effector": robot.ee_frame})
    return out


def run(args: argparse.Namespace) -> int:  # noqa: ARG001 - no options
    table = rows()
    header = ("name", "dof", "source", "end_effector")
    cells = [[str(r.get(k, "")) for k in header] if "error" not in r else [str(r["name"]), "-", f"error: {r['error']}", ""]
             for r in table]
    widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip())
    for c in cells:
        print("  ".join(v.ljust(w) for v, w in zip(c, widths)).rstrip())
    return EXIT_BAD_INPUT if any("error" in r for r in table) else EXIT_OK
