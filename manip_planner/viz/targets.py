"""Where a rerun recording goes: an ``.rrd`` file, a spawned viewer, a running viewer, or a file and a viewer.

:func:`open_recording` gives a :class:`rerun.RecordingStream` connected to a :class:`RecordingTarget`;
the file is written under a temporary name and moved into place when the stream is closed, so an
error never leaves a half-written recording. :func:`headless_fallback` turns a spawn target into a
file target on a machine without a display.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import sys
import time
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import rerun as rr
import rerun.blueprint as rrb

from manip_planner.atomic import atomic_path, check_output_path
from manip_planner.errors import InvalidParameterError, OutputError, RecordingError

#: Default gRPC URL of a running viewer (rerun's own default).
DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
_URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


class ViewerUnavailableError(RecordingError):
    """No rerun viewer could be reached or started (nothing listens at the URL, or the spawned viewer died)."""


@dataclass(frozen=True)
class RecordingTarget:
    """Where a recording goes. At least one of ``path``, ``spawn`` and ``url`` must be set.

    Attributes:
        path: write an ``.rrd`` file here (its folder must exist).
        spawn: start a rerun viewer and stream to it (needs a display; see :func:`headless_fallback`).
        url: stream to a viewer that is already running, e.g. ``rerun+http://127.0.0.1:9876/proxy``.
        port: port of a spawned viewer.
        application_id: the recording's application id (the viewer groups recordings by it).
    """

    path: Path | None = None
    spawn: bool = False
    url: str | None = None
    port: int = 9876
    application_id: str = "manip_planner"

    def __post_init__(self) -> None:
        if self.path is not None:
            object.__setattr__(self, "path", Path(self.path))
        if self.path is None and not self.spawn and self.url is None:
            raise InvalidParameterError("a RecordingTarget needs a path, spawn=True or a viewer url")
        if self.spawn and self.url is not None:
            raise InvalidParameterError("give either spawn=True or a url of a running viewer, not both")
        if self.url is not None and not self.url.startswith(_URL_SCHEMES):
            raise InvalidParameterError(
                f"viewer url must start with one of {', '.join(_URL_SCHEMES)} (e.g. {DEFAULT_VIEWER_URL}), "
                f"got {self.url!r}"
            )

    @classmethod
    def file(cls, path: str | os.PathLike[str], **kw: Any) -> RecordingTarget:
        """Save to an ``.rrd`` file."""
        return cls(path=Path(path), **kw)

    @classmethod
    def viewer(cls, *, path: str | os.PathLike[str] | None = None, **kw: Any) -> RecordingTarget:
        """Spawn a viewer (and also save to ``path`` if given)."""
        return cls(path=None if path is None else Path(path), spawn=True, **kw)

    @classmethod
    def connect(cls, url: str = DEFAULT_VIEWER_URL, **kw: Any) -> RecordingTarget:
        """Stream to a viewer that is already running at ``url``."""
        return cls(url=url, **kw)

    def check(self) -> None:
        """Raise :class:`RecordingError` now if the file cannot be written (before any work is done).

        Checks that the folder exists and is a writable folder, that the path is not a
        folder, that an existing file may be overwritten, and that the name ends in ``.rrd``.
        """
        if self.path is None:
            return
        p = self.path
        if p.suffix != ".rrd":
            raise RecordingError(f"recording path {p} must end in .rrd (rerun's file format)")
        folder = p.parent if str(p.parent) else Path(".")
        if not folder.exists():
            raise RecordingError(f"cannot write recording {p}: folder {folder} does not exist")
        if not folder.is_dir():
            raise RecordingError(f"cannot write recording {p}: {folder} is not a folder")
        if p.is_dir():
            raise RecordingError(f"cannot write recording {p}: it is a folder")
        if p.exists() and not os.access(p, os.W_OK):
            raise RecordingError(f"cannot write recording {p}: the file is not writable")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise RecordingError(f"cannot write recording {p}: folder {folder} is not writable")
        try:
            check_output_path(p, "recording")  # a real write test (read-only file systems, root), not a device
        except OutputError as exc:
            raise RecordingError(str(exc).removeprefix("recording: ")) from None


@dataclass(frozen=True)
class RecordingInfo:
    """What a ``record_*`` call wrote.

    Attributes:
        path: the ``.rrd`` file written, or ``None`` when only streamed to a viewer.
        entities: the entity paths logged (without the leading ``/``).
        seconds: wall time of logging and writing, s.
        viewer: the viewer URL streamed to, if any.
    """

    path: Path | None
    entities: tuple[str, ...]
    seconds: float
    viewer: str | None = None

    @property
    def size_bytes(self) -> int:
        """Size of the written file in bytes (0 without a file)."""
        return self.path.stat().st_size if self.path is not None and self.path.exists() else 0


def display_available() -> bool:
    """True when a viewer window can open: always on macOS and Windows, on Linux with X11 or Wayland."""
    if sys.platform.startswith(("darwin", "win")):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("WAYLAND_SOCKET"))


def headless_fallback(
    target: RecordingTarget, default_path: str | os.PathLike[str]
) -> tuple[RecordingTarget, str | None]:
    """Turn a spawn target into a file target when no display is available.

    Returns the target to use and a message for the user (``None`` when nothing changed).
    The file is ``target.path`` if set, else ``default_path``.
    """
    if not target.spawn or display_available():
        return target, None
    path = target.path if target.path is not None else Path(default_path)
    msg = (
        f"no display (DISPLAY/WAYLAND_DISPLAY unset): cannot spawn the rerun viewer; "
        f"writing {path} instead (open it with `rerun {path}`)"
    )
    return replace(target, spawn=False, path=Path(path)), msg


def _viewer_executable() -> str | None:
    """The ``rerun`` viewer next to this interpreter (a venv that is not activated), else on PATH."""
    exe = "rerun.exe" if sys.platform.startswith("win") else "rerun"
    local = Path(sys.executable).parent / exe
    if local.is_file():
        return str(local)
    return shutil.which("rerun")


def _probe_viewer(url: str, timeout_s: float = 1.0) -> None:
    """Raise :class:`RecordingError` unless something listens at the host and port of ``url``."""
    parts = urlsplit(url.replace("rerun+", "", 1).replace("rerun://", "http://", 1))
    host = parts.hostname or "127.0.0.1"
    port = parts.port or (443 if parts.scheme == "https" else 9876)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ViewerUnavailableError(
            f"no rerun viewer reachable at {url} ({exc}); start one with `rerun` or use a file or spawn target"
        ) from None


@contextmanager
def open_recording(
    target: RecordingTarget,
    blueprint: rrb.Blueprint | None = None,
    *,
    name: str | None = None,
) -> Iterator[rr.RecordingStream]:
    """A fresh :class:`rerun.RecordingStream` connected to ``target``; flushed and closed on exit.

    The file is complete (footer written) when the ``with`` block ends; it is written under a
    temporary name and replaces ``target.path`` only then, so an exception inside the block
    leaves an existing recording as it was.

    Raises:
        RecordingError: the file cannot be written, or the viewer cannot be spawned.
    """
    target.check()
    with contextlib.ExitStack() as stack:
        # the file is written under a temporary name in the same folder and moved over the target
        # only once complete, so an error or a full disk never leaves a truncated recording
        tmp = None if target.path is None else stack.enter_context(atomic_path(target.path, suffix=".rrd"))
        with _open_stream(target, blueprint, name, tmp) as rec:
            yield rec


@contextmanager
def _open_stream(target: RecordingTarget, blueprint: rrb.Blueprint | None, name: str | None,
                 file_path: Path | None) -> Iterator[rr.RecordingStream]:
    rec = rr.RecordingStream(target.application_id, recording_id=uuid.uuid4(), send_properties=True)
    sinks: list[Any] = []
    if file_path is not None:
        sinks.append(rr.FileSink(str(file_path)))
    url = target.url
    if target.spawn:
        exe = _viewer_executable()
        if exe is None:
            raise RecordingError("cannot spawn the rerun viewer: no `rerun` executable found next to Python or on PATH")
        try:
            rr.spawn(port=target.port, connect=False, executable_path=exe, recording=rec)
        except Exception as exc:  # rerun raises RuntimeError with its own explanation
            raise ViewerUnavailableError(f"cannot spawn the rerun viewer: {exc}") from None
        url = f"rerun+http://127.0.0.1:{target.port}/proxy"
        try:
            _probe_viewer(url)  # rerun's spawn waits for the port; nothing there means the viewer died
        except ViewerUnavailableError:
            raise ViewerUnavailableError(
                f"the spawned rerun viewer did not start (no graphics, or DISPLAY set but unusable?); "
                f"nothing listens at {url}"
            ) from None
    if url is not None:
        if not target.spawn:
            _probe_viewer(url)
        sinks.append(rr.GrpcSink(url))
    try:
        rec.set_sinks(*sinks, default_blueprint=blueprint)
    except Exception as exc:  # rerun raises RuntimeError (e.g. "Failed to create file: ...")
        where = f"write recording {target.path}" if target.path is not None else f"stream to the viewer at {url}"
        raise RecordingError(f"cannot {where}: {exc}") from None
    if name:
        rec.send_recording_name(name)
    try:
        yield rec
    finally:
        try:
            rec.flush(timeout_sec=30.0)
        except Exception as exc:  # rerun raises RuntimeError when a sink cannot deliver
            raise RecordingError(f"cannot deliver the recording to {url or target.path}: {exc}") from None
        finally:
            rec.disconnect()


def recording_info(target: RecordingTarget, entities: Sequence[str], t0: float) -> RecordingInfo:
    """What a ``record_*`` call wrote to ``target``: its entities and the time since ``t0``
    (``time.perf_counter()``)."""
    url = target.url
    if target.spawn:
        url = f"rerun+http://127.0.0.1:{target.port}/proxy"
    return RecordingInfo(target.path, tuple(entities), time.perf_counter() - t0, url)


__all__ = [
    "DEFAULT_VIEWER_URL",
    "RecordingInfo",
    "RecordingTarget",
    "ViewerUnavailableError",
    "display_available",
    "headless_fallback",
    "open_recording",
    "recording_info",
]
