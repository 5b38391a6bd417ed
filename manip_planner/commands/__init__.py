"""Sub-commands of the ``manip-planner`` command line, one module each.

Each module has ``add_parser(subparsers)`` and ``run(args) -> int``. Exit codes
are shared by every sub-command:

====  ==============================================================
0     success (every query solved, every check passed)
1     a query was not solved (timeout, iteration or check limit, verification failed), or a check failed
2     bad input: unknown name, malformed file, invalid value (a typed error)
3     the query itself is invalid: start or goal in collision
130   cancelled (Ctrl-C)
====  ==============================================================
"""

from __future__ import annotations

from manip_planner.result import Status

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INVALID_QUERY = 3
EXIT_CANCELLED = 130


def exit_code_for(status: Status) -> int:
    """The documented exit code of a query's :class:`Status`."""
    if status is Status.SOLVED:
        return EXIT_OK
    if status in (Status.INVALID_START, Status.INVALID_GOAL):
        return EXIT_INVALID_QUERY
    if status is Status.CANCELLED:
        return EXIT_CANCELLED
    return EXIT_FAILED
