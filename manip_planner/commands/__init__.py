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

import contextlib
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

from manip_planner.budget import CancelToken
from manip_planner.errors import InvalidParameterError
from manip_planner.result import Status

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INVALID_QUERY = 3
EXIT_CANCELLED = 130


def check_output_file(path: Path | None, flag: str) -> None:
    """Fail before any work if ``path`` (given as ``flag``) cannot be written.

    Raises:
        InvalidParameterError: the folder is missing or not a folder, the path is a folder,
            or creating the file fails (read-only or virtual file systems included).
    """
    if path is None:
        return
    path = Path(path)
    folder = path.parent
    if not folder.is_dir():
        raise InvalidParameterError(f"{flag}: cannot write {path}: folder {folder} does not exist or is not a folder")
    if path.is_dir():
        raise InvalidParameterError(f"{flag}: cannot write {path}: it is a folder")
    existed = path.exists()
    try:
        with path.open("a"):
            pass
    except OSError as exc:
        raise InvalidParameterError(f"{flag}: cannot write {path}: {exc.strerror or exc}") from None
    if not existed:
        path.unlink(missing_ok=True)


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
def cancel_on_sigint() -> Iterator[CancelToken]:
    """A :class:`CancelToken` that Ctrl-C (SIGINT) cancels, for the duration of the block.

    A running query then returns with ``Status.CANCELLED`` instead of dying in
    a KeyboardInterrupt. A second Ctrl-C interrupts as usual.
    """
    token = CancelToken()
    if threading.current_thread() is not threading.main_thread():
        yield token
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):  # noqa: ARG001 - signal handler signature
        if token.cancelled:
            raise KeyboardInterrupt
        token.cancel()

    signal.signal(signal.SIGINT, handler)
    try:
        yield token
    finally:
        signal.signal(signal.SIGINT, previous)
