"""The ``manip-planner`` command line. Each sub-command lives in :mod:`manip_planner.commands`."""

from __future__ import annotations

import argparse
import importlib
import sys

from manip_planner.commands import EXIT_BAD_INPUT, EXIT_CANCELLED, EXIT_FAILED
from manip_planner.commands.plan import join_configuration_args
from manip_planner.errors import ManipPlannerError
from manip_planner.startup import install_cli_handler

#: Sub-command modules under manip_planner.commands, in the order ``--help`` lists them.
COMMANDS = ("plan", "task", "maze_study", "bench", "check", "batch", "robots")


def package_version() -> str:
    """The installed distribution's version (package metadata, :mod:`importlib.metadata`)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("manip_planner")
    except PackageNotFoundError:  # running from a source tree that was never installed
        from manip_planner import __version__

        return f"{__version__} (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="manip-planner",
        description="Collision-free motion planning for robot arms (APF-guided RRT-Connect).",
    )
    parser.add_argument("--version", action="version", version=f"manip-planner {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"manip_planner.commands.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (see :mod:`manip_planner.commands`)."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "plan":
        argv = join_configuration_args(argv)  # '--goal -1.5,...' is a value, not an option
    args = parser.parse_args(argv)
    install_cli_handler()  # the first-use notice (compiling kernels, fitting spheres) on stderr
    try:
        return int(args.run(args))
    except ManipPlannerError as exc:
        print(f"manip-planner {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # a write that failed after the checks (a full disk ...)
        print(f"manip-planner {args.command}: error: {exc.strerror or exc}"
              + (f": {exc.filename}" if getattr(exc, "filename", None) else ""), file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"manip-planner {args.command}: cancelled", file=sys.stderr)
        return EXIT_CANCELLED


if __name__ == "__main__":
    sys.exit(main())
