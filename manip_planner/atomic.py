"""Atomic output files: every file the tool writes goes through this module.

A file is written to a temporary file in the same folder and then moved over the
target with :func:`os.replace`, so a reader (or a later run) sees either the old
file or the complete new one, never a partial one: a full disk, an exception or a
Ctrl-C while writing leaves the old file as it was and no temporary file behind.

:func:`check_output_path` and :func:`check_distinct_outputs` let a command refuse
an output path before it does any work.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import stat
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO

from manip_planner.errors import ManipPlannerError, OutputError


def _describe(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def check_output_path(path: str | os.PathLike[str], what: str = "output") -> Path:
    """Fail now if ``path`` cannot be written atomically; returns it as a :class:`Path`.

    The folder must exist, be a folder and accept a new file (checked by creating and
    removing a temporary file there, which also catches read-only and virtual file
    systems); the path must not be a folder, and an existing path must be a regular file
    (a device such as ``/dev/full`` or a FIFO cannot be replaced).

    Raises:
        OutputError: with ``what`` (e.g. ``"--json"``) and the reason.
    """
    p = Path(path)
    if not str(p) or str(p) in (".", "..") or p.name in ("", ".", ".."):
        raise OutputError(f"{what}: {str(p)!r} is not a file name")
    folder = p.parent
    try:
        if not folder.exists():
            raise OutputError(f"{what}: cannot write {p}: folder {folder} does not exist")
        if not folder.is_dir():
            raise OutputError(f"{what}: cannot write {p}: {folder} is not a folder")
        if p.is_dir():
            raise OutputError(f"{what}: cannot write {p}: it is a folder")
        if p.exists() or p.is_symlink():
            mode = os.stat(p).st_mode
            if not stat.S_ISREG(mode):
                raise OutputError(f"{what}: cannot write {p}: it exists and is not a regular file")
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"{what}: cannot write {p}: {_describe(exc)}") from None
    try:
        real = resolve_output(p)
    except OutputError as exc:
        raise OutputError(f"{what}: {exc}") from None
    folder = real.parent  # a symlink is written through: its target's folder must accept the new file
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name[:100]}.", suffix=".check", dir=folder)
    except OSError as exc:
        raise OutputError(f"{what}: cannot write {p}: folder {folder} is not writable ({_describe(exc)})") from None
    os.close(fd)
    os.unlink(tmp)
    return p


def check_output_folder(path: str | os.PathLike[str], what: str = "output folder", *, create: bool = True) -> Path:
    """Fail now if ``path`` cannot be used as an output folder.

    A missing folder is created (``create``), or else its parent must accept a new folder.

    Raises:
        OutputError: the path is a file, its parent is missing, or the folder does not accept files.
    """
    p = Path(path)
    try:
        if p.exists() and not p.is_dir():
            raise OutputError(f"{what}: {p} exists and is not a folder")
        if not p.exists():
            if not p.parent.is_dir():
                raise OutputError(f"{what}: cannot create {p}: folder {p.parent} does not exist")
            if not create:
                try:
                    tmp = tempfile.mkdtemp(prefix=f".{p.name[:100]}.", dir=p.parent)
                except OSError as exc:
                    raise OutputError(f"{what}: cannot create {p}: folder {p.parent} is not writable "
                                      f"({_describe(exc)})") from None
                os.rmdir(tmp)
                return p
            p.mkdir()
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"{what}: cannot create {p}: {_describe(exc)}") from None
    try:
        fd, tmp = tempfile.mkstemp(prefix=".write-check.", dir=p)
    except OSError as exc:
        raise OutputError(f"{what}: folder {p} is not writable ({_describe(exc)})") from None
    os.close(fd)
    os.unlink(tmp)
    return p


def check_distinct_outputs(outputs: Mapping[str, str | os.PathLike[str] | None]) -> None:
    """Refuse two outputs on the same file (``--json X --rrd X``); ``None`` entries are skipped.

    Raises:
        OutputError: naming both flags and the path.
    """
    seen: dict[str, str] = {}
    for flag, path in outputs.items():
        if path is None:
            continue
        try:
            key = str(Path(path).resolve())
        except (OSError, RuntimeError, ValueError):
            key = os.path.abspath(os.fspath(path))
        if key in seen:
            raise OutputError(f"{seen[key]} and {flag} name the same file {path}; give each output its own path")
        seen[key] = flag


def resolve_output(path: str | os.PathLike[str]) -> Path:
    """The file an atomic write of ``path`` replaces: a symlink is followed to its target (written through,
    the link stays a link), and that target must be a regular file or not exist yet.

    Raises:
        OutputError: a symlink loop, or an existing target that is not a regular file (a device such as
            ``/dev/full``, a FIFO, a socket, a folder): replacing it would destroy it.
    """
    target = Path(path)
    if target.is_symlink():
        try:
            target = Path(os.path.realpath(target, strict=False))
        except OSError as exc:  # a symlink loop (Python >= 3.13 raises here; 3.11 returns the loop)
            raise OutputError(f"cannot write {path}: {_describe(exc)}") from None
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        if target.is_symlink():  # realpath() gave up inside a loop
            raise OutputError(f"cannot write {path}: it is a symlink loop") from None
        return target
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {_describe(exc)}") from None
    if not stat.S_ISREG(mode):
        kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file")
        raise OutputError(f"cannot write {path}: it exists and is {kind}; give a regular file's path")
    return target


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """A temporary path in ``path``'s folder for a writer that takes a file name (SQLite, matplotlib, rerun).

    When the block ends normally the temporary file replaces ``path`` (a symlink's target: the link
    stays); on any exception (a full disk, Ctrl-C) it is removed and ``path`` is left as it was.
    ``suffix`` is the temporary file's ending (some writers pick the format from it). A new file gets
    mode ``0o666`` less the umask, an existing one keeps its mode.

    Raises:
        OutputError: ``path`` is a device, FIFO or folder (see :func:`resolve_output`), or the temporary
            file cannot be created or moved into place.
    """
    target = resolve_output(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name[:100]}.", suffix=f".tmp{suffix}", dir=target.parent)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {_describe(exc)}") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        _keep_mode(target, tmp_path)
        os.replace(tmp_path, target)
    except OSError as exc:
        _remove(tmp_path)
        if isinstance(exc, ManipPlannerError):  # a typed error of the writer (RecordingError ...) stays as it is
            raise
        raise OutputError(f"cannot write {path}: {_describe(exc)}") from None
    except BaseException:
        _remove(tmp_path)
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", *, encoding: str | None = "utf-8",
                newline: str | None = None) -> Iterator[IO]:
    """Open a temporary file for writing; it replaces ``path`` (flushed and fsynced) when the block ends.

    ``mode`` is ``"w"`` or ``"wb"``. On an exception ``path`` keeps its old content.

    Raises:
        OutputError: writing fails (for example ``ENOSPC``, a full disk).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp:
        opened: IO = open(tmp, "wb") if mode == "wb" else open(tmp, "w", encoding=encoding, newline=newline)
        with opened as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())


def write_text(path: str | os.PathLike[str], text: str, *, newline: str | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_open(path, "w", newline=newline) as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


class FolderLock:
    """An exclusive lock on an output folder (the file ``folder/name``, :func:`fcntl.flock`), so that two runs
    never write into one folder at once.

    The OS releases the lock when the process ends, even if it is killed, so a stale lock file never blocks.

    Raises:
        OutputError: another process holds the lock (its pid is in the message), or the lock file cannot be made.
    """

    def __init__(self, folder: str | os.PathLike[str], name: str, what: str = "--out", run: str = "run") -> None:
        self.path = Path(folder) / name
        self._fd: int | None = None
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise OutputError(f"{what}: cannot create the lock file {self.path}: {_describe(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            other = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise OutputError(f"{what}: another {run} (pid {other}) is writing to {folder}; wait for it to "
                              f"finish or give another {what} folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd

    def release(self) -> None:
        """Release the lock (the lock file stays; it is empty of meaning once unlocked)."""
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _keep_mode(target: Path, tmp: Path) -> None:
    """Give the new file the old file's permissions, or the usual ones (umask applied) for a new file."""
    try:
        mode = target.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    os.chmod(tmp, mode)


def _remove(p: Path) -> None:
    with contextlib.suppress(OSError):
        p.unlink()


__all__ = [
    "FolderLock",
    "atomic_open",
    "atomic_path",
    "check_distinct_outputs",
    "check_output_folder",
    "check_output_path",
    "resolve_output",
    "write_bytes",
    "write_text",
]
