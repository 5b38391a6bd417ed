"""Sub-commands of the ``manip-planner`` command line, one module each.

Each module has ``add_parser(subparsers)`` and ``run(args) -> int``. ``run`` imports the library
itself (not the module's top), so that building the parser, ``--help`` and bad arguments do not
pay for MuJoCo, Pinocchio and numba. Exit codes
are shared by every sub-command:

====  ==============================================================
0     success (every query solved, every check passed)
1     a query was not solved (timeout, iteration or check limit, verification failed), or a check failed
2     bad input: unknown name, malformed file, invalid value (a typed error)
3     the query itself is invalid: start or goal in collision or outside the joint limits, or a pose
      goal out of reach (no IK solution)
130   cancelled (Ctrl-C)
====  ==============================================================
"""

from __future__ import annotations

import _thread
import contextlib
import math
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

from manip_planner.atomic import check_distinct_outputs, check_output_path
from manip_planner.query.budget import MAX_TIME_LIMIT_S, CancelToken
from manip_planner.errors import InvalidParameterError
from manip_planner.query.result import Status

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INVALID_QUERY = 3
EXIT_CANCELLED = 130


def check_output_file(path: Path | None, flag: str) -> None:
    """Fail before any work if ``path`` (given as ``flag``) cannot be written atomically.

    Raises:
        OutputError: the folder is missing, not a folder or read-only, the path is a folder or
            not a regular file (see :func:`manip_planner.atomic.check_output_path`).
    """
    if path is None:
        return
    check_output_path(path, flag)


def check_outputs(outputs: dict[str, Path | None], inputs: dict[str, Path | None] | None = None) -> None:
    """Check every output file and refuse two of them, or an output and an input, on the same path.

    Raises:
        OutputError: naming the flag and the reason.
    """
    check_distinct_outputs({**{k: v for k, v in (inputs or {}).items() if v is not None}, **outputs})
    for flag, path in outputs.items():
        check_output_file(path, flag)


def robot_input_files(robot: object, label: str = "--robot") -> dict[str, Path | None]:
    """The files a robot is read from (its description, URDF, SRDF or MJCF), keyed for messages, so that
    :func:`check_outputs` can refuse an output on one of them. ``robot`` is a name, a path or a
    :class:`~manip_planner.robot.description.RobotDescription`.

    Raises:
        UnknownNameError, SceneFileError: an unknown robot or a malformed description.
    """
    from manip_planner.robot.description import RobotDescription, load_description

    desc = robot if isinstance(robot, RobotDescription) else load_description(str(robot))
    return {f"{label} file": Path(desc.source) if desc.source else None, f"{label}'s URDF": desc.urdf_path,
            f"{label}'s SRDF": desc.srdf_path, f"{label}'s MJCF": desc.mjcf_path}


def scene_input_file(source: str | None, label: str = "--scene") -> dict[str, Path | None]:
    """The file a scene was read from (``Scene.source``, or a path given by the user), when it is one."""
    if not source or source == "python":
        return {}
    path = Path(source.split("#", 1)[0])
    return {f"{label} file": path} if path.suffix in (".toml", ".xml", ".json") and path.is_file() else {}


#: Most runs (``--runs``, ``--seeds``) one command accepts.
MAX_RUNS = 1_000_000


def check_time_limit(value: float, flag: str = "--time-limit") -> float:
    """``value`` if it is a finite number in (0, MAX_TIME_LIMIT_S], else :class:`InvalidParameterError`."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 < value <= MAX_TIME_LIMIT_S):
        raise InvalidParameterError(f"{flag} must be a number of seconds in (0, {MAX_TIME_LIMIT_S:g}], got {value!r}")
    return float(value)


def check_count(flag: str, value: int, most: int, least: int = 1) -> int:
    """``value`` if it is an integer in [least, most], else :class:`InvalidParameterError`."""
    if isinstance(value, bool) or not isinstance(value, int) or not least <= value <= most:
        raise InvalidParameterError(f"{flag} must be an integer in [{least}, {most}], got {value!r}")
    return value


def check_seed(value: int, flag: str = "--seed") -> int:
    """``value`` if it is an integer in [0, 2**63), else :class:`InvalidParameterError`."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**63:
        raise InvalidParameterError(f"{flag} must be an integer in [0, 2**63), got {value!r}")
    return value


def exit_code_for(status: Status) -> int:
    """The documented exit code of a query's :class:`Status`."""
    if status is Status.SOLVED:
        return EXIT_OK
    if status in (Status.INVALID_START, Status.INVALID_GOAL):
        return EXIT_INVALID_QUERY
    if status is Status.CANCELLED:
        return EXIT_CANCELLED
    return EXIT_FAILED


@contextlib.contextmanager
def cancel_on_sigint(hard_stop_after: float | None = None) -> Iterator[CancelToken]:
    """A :class:`CancelToken` that Ctrl-C (SIGINT) cancels, for the duration of the block.

    A running query then returns with ``Status.CANCELLED`` instead of dying in
    a KeyboardInterrupt. A second Ctrl-C interrupts as usual. With ``hard_stop_after``
    (s), a block still running that long after the first Ctrl-C (a stage that cannot look
    at the token: building a MuJoCo model, a first import) gets a KeyboardInterrupt then.
    """
    token = CancelToken()
    if threading.current_thread() is not threading.main_thread():
        yield token
        return
    previous = signal.getsignal(signal.SIGINT)
    timers: list[threading.Timer] = []

    def handler(signum, frame):  # noqa: ARG001 - signal handler signature
        if token.cancelled:
            raise KeyboardInterrupt
        token.cancel()
        if hard_stop_after is not None:
            timer = threading.Timer(hard_stop_after, _thread.interrupt_main)
            timer.daemon = True
            timers.append(timer)
            timer.start()

    signal.signal(signal.SIGINT, handler)
    try:
        yield token
    finally:
        for timer in timers:
            timer.cancel()
        signal.signal(signal.SIGINT, previous)
