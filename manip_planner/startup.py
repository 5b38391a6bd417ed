"""The first-use notice: one line, then progress, when building a space's kernels and spheres takes long.

A robot's first space on a machine fits its covering spheres and compiles the numba kernels (both are
cached on disk, so this happens once). :func:`first_use` wraps that work; if it is still running after
:data:`NOTICE_AFTER_S` seconds, the logger ``manip_planner.startup`` gets :data:`NOTICE` at INFO level and
then one line per finished step. The library only logs (silence or redirect it with :mod:`logging`); the
command line prints these records to stderr (:func:`install_cli_handler`).
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

#: The logger of the notice.
logger = logging.getLogger("manip_planner.startup")
#: The notice's first line.
NOTICE = "first use: compiling kernels and fitting spheres (once)"
#: Seconds of work after which the notice appears.
NOTICE_AFTER_S = 2.0

_depth = threading.local()


class Progress:
    """Steps of one first-use block: :meth:`step` logs a finished step once the notice is out."""

    def __init__(self, what: str) -> None:
        self.what = what
        self.t0 = time.perf_counter()
        self.announced = False
        self._lock = threading.Lock()

    def announce(self) -> None:
        """Log the notice (once)."""
        with self._lock:
            if not self.announced:
                self.announced = True
                logger.info("%s: %s ...", self.what, NOTICE)

    def step(self, label: str) -> None:
        """Log ``label`` with the elapsed seconds, if the notice is out (or is due now)."""
        elapsed = time.perf_counter() - self.t0
        if not self.announced and elapsed > NOTICE_AFTER_S:
            self.announce()
        if self.announced:
            logger.info("  %s (%.1f s)", label, elapsed)


class _Silent(Progress):
    def step(self, label: str) -> None:  # an inner block: the outer one reports
        pass


@contextmanager
def first_use(what: str) -> Iterator[Progress]:
    """Time a block that may compile kernels or fit spheres (see the module docstring); nested blocks are
    silent. ``what`` names it in the notice (e.g. ``"panda/shelf"``)."""
    if getattr(_depth, "n", 0) > 0:
        yield _Silent(what)
        return
    progress = Progress(what)
    timer = threading.Timer(NOTICE_AFTER_S, progress.announce)
    timer.daemon = True
    _depth.n = 1
    timer.start()
    try:
        yield progress
    finally:
        timer.cancel()
        _depth.n = 0
        if progress.announced:
            logger.info("  ready (%.1f s)", time.perf_counter() - progress.t0)


class _StderrHandler(logging.Handler):
    """Writes records to the current ``sys.stderr`` (looked up per record)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:  # a closed stream must not break planning
            self.handleError(record)


def install_cli_handler() -> None:
    """Print the notice to stderr (the command line's choice; idempotent)."""
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        logger.addHandler(_StderrHandler())
    logger.setLevel(logging.INFO)


__all__ = ["NOTICE", "NOTICE_AFTER_S", "Progress", "first_use", "install_cli_handler", "logger"]
