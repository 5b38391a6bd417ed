"""Finding and safely reading the project's data files (robot and scene descriptions).

Files are TOML, read with :mod:`tomllib` (no code execution, no pickle). Sizes
are capped, and a name never resolves to a path outside its folder.
"""

from __future__ import annotations

import errno
import json
import math
import os
import stat
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import TypeGuard

from manip_planner.errors import MissingFileError, SceneFileError, UnknownNameError

#: Largest description file read, in bytes.
MAX_FILE_BYTES = 4 * 1024 * 1024

_PACKAGE = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """The folder of ``kind`` (``"scenes"`` or ``"robots"``): inside the installed
    package (wheel) or at the top of the source tree (editable install)."""
    for candidate in (_PACKAGE / "_data" / kind, _PACKAGE.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"no {kind}/ folder found next to the manip_planner package")


def available(kind: str, suffix: str = ".toml") -> list[str]:
    """Names of the files of ``kind`` (without suffix)."""
    return sorted(p.stem for p in data_dir(kind).glob(f"*{suffix}"))


def input_file_problem(path: str | Path) -> tuple[str, bool] | None:
    """Why ``path`` is not a readable regular file, or ``None`` when it is one.

    Returns ``(problem, missing)``: the problem in words ("does not exist", "is a symlink loop",
    "is a folder" ...) and whether the file is simply not there (as opposed to being something
    that is not a file).
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except ValueError:  # a NUL byte
        return "is not a valid path", True
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "is a symlink loop", False
        if exc.errno == errno.ENOENT:
            return ("is a symlink to a missing file" if os.path.islink(p) else "does not exist"), True
        if exc.errno == errno.ENAMETOOLONG:
            return "has a name too long for the file system", True
        if exc.errno == errno.ENOTDIR:
            return "does not exist (a part of its path is a file, not a folder)", True
        return f"cannot be opened ({exc.strerror or exc})", False
    if stat.S_ISDIR(st.st_mode):
        return "is a folder, not a file", False
    if not stat.S_ISREG(st.st_mode):
        return "is not a regular file (a device, FIFO or socket)", False
    return None


def check_input_file(path: str | Path) -> Path:
    """``path`` if it is a regular file, else :class:`SceneFileError` saying exactly what it is."""
    found = input_file_problem(path)
    if found is not None:
        raise SceneFileError(path, "(file)", found[0])
    return Path(path)


def resolve(kind: str, name_or_path: str | Path, suffix: str = ".toml") -> Path:
    """A file of ``kind`` by bare name (``"maze_2d"``) or by an explicit path to an existing file.

    A bare name must be one of :func:`available`; ``..`` and separators are not
    names, so a name cannot escape the folder.

    Raises:
        UnknownNameError: not a known name; :class:`MissingFileError` (a subclass) for a path
            ending in ``suffix`` that does not exist, saying so.
        SceneFileError: a path ending in ``suffix`` that is a folder, a symlink loop or a device.
    """
    text = str(name_or_path)
    candidate = Path(text)
    if text.endswith(suffix) and text.strip() == text and len(text) > len(suffix):
        found = input_file_problem(candidate)
        if found is None:
            return candidate
        problem, missing = found
        if missing:
            raise MissingFileError(kind.rstrip("s"), text, problem, available(kind, suffix))
        raise SceneFileError(text, "(file)", problem)
    if "/" in text or "\\" in text or text.startswith(".") or text not in available(kind, suffix):
        raise UnknownNameError(kind.rstrip("s"), text, available(kind, suffix))
    return data_dir(kind) / f"{text}{suffix}"


def _unique_keys(pairs: list[tuple[str, object]]) -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r} in one object")
        out[key] = value
    return out


def loads_json(text: str) -> object:
    """``json.loads`` that refuses an object with a key given twice (the standard module keeps the last one).

    Raises:
        ValueError: bad JSON (``json.JSONDecodeError``), or a duplicate key (the message names it).
        RecursionError: nesting too deep.
    """
    return json.loads(text, object_pairs_hook=_unique_keys)


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file, with the size cap; errors name the file.

    At most ``MAX_FILE_BYTES + 1`` bytes are read whatever the file system says
    its size is, and nesting too deep for the parser is a :class:`SceneFileError`.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise SceneFileError(path, "(file)", f"cannot be read: {exc.strerror}") from None
    if size > MAX_FILE_BYTES:
        raise SceneFileError(path, "(file)", f"is {size} bytes; the limit is {MAX_FILE_BYTES}")
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise SceneFileError(path, "(file)", f"cannot be read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:  # grew since stat, or a special file that reports no size
        raise SceneFileError(path, "(file)", f"is more than {MAX_FILE_BYTES} bytes; the limit is {MAX_FILE_BYTES}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneFileError(path, "(file)", f"is not UTF-8 text (bad byte at offset {exc.start})") from None
    if text.startswith("\ufeff"):
        raise SceneFileError(path, "(file)",
                             "begins with a UTF-8 byte-order mark (BOM); save it as UTF-8 without a BOM")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneFileError(path, "(syntax)", str(exc)) from None
    except RecursionError:
        raise SceneFileError(path, "(syntax)", "arrays or tables are nested too deeply") from None
    except ValueError as exc:  # e.g. an integer literal too long for int()
        raise SceneFileError(path, "(syntax)", str(exc)) from None


class Fields:
    """Typed access to one table of a parsed file; every error names the file and the field."""

    def __init__(self, table: object, path: str | Path, prefix: str = "") -> None:
        if not isinstance(table, dict):
            raise SceneFileError(path, prefix or "(top)", f"must be a table, got {type(table).__name__}")
        self.table, self.path, self.prefix = table, path, prefix

    def field_name(self, key: str) -> str:
        """The dotted name of ``key`` in the file (``prefix.key``), for messages."""
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, problem: str) -> SceneFileError:
        return SceneFileError(self.path, self.field_name(key), problem)

    def only(self, *allowed: str) -> Fields:
        """Raise :class:`SceneFileError` for a key not in ``allowed`` (a misspelt key is an error, not ignored)."""
        for key in self.table:
            if key not in allowed:
                raise self.error(str(key), f"is not a known key here; valid keys: {', '.join(allowed)}")
        return self

    def has(self, key: str) -> bool:
        return key in self.table

    def get(self, key: str, default: object = ...) -> object:
        if key not in self.table:
            if default is ...:
                raise self.error(key, "is missing")
            return default
        return self.table[key]

    def number(self, key: str, default: object = ..., *, positive: bool = False) -> float:
        value = self.get(key, default)
        if not _is_finite_number(value):
            raise self.error(key, f"must be a finite number, got {_short(value)}")
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value!r}")
        return float(value)

    def text(self, key: str, default: object = ...) -> str:
        value = self.get(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {_short(value)}")
        return value

    def vector(self, key: str, length: int | None = None, default: object = ...) -> list[float]:
        value = self.get(key, default)
        return check_vector(value, self.path, self.field_name(key), length)

    def tables(self, key: str, max_items: int = 10_000) -> list[Fields]:
        value = self.get(key, [])
        if not isinstance(value, list):
            raise self.error(key, "must be an array of tables")
        if len(value) > max_items:
            raise self.error(key, f"has {len(value)} entries; the limit is {max_items}")
        return [Fields(v, self.path, f"{self.field_name(key)}[{i}]") for i, v in enumerate(value)]

    def sub(self, key: str) -> Fields:
        return Fields(self.get(key, {}), self.path, self.field_name(key))


def _is_finite_number(value: object) -> TypeGuard[int | float]:
    """True for an int or float (not a bool) that is finite as a float (huge TOML integers are not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _short(value: object, limit: int = 80) -> str:
    """``repr(value)``, cut to ``limit`` characters for messages."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"  # str() of huge ints is capped
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_vector(value: object, path: str | Path, field: str, length: int | None = None) -> list[float]:
    """``value`` as a list of finite floats (of ``length`` if given), else :class:`SceneFileError`."""
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise SceneFileError(path, field, f"must be a list of numbers, got {_short(value)}")
    out = []
    for v in value:
        if not _is_finite_number(v):
            raise SceneFileError(path, field, f"must hold finite numbers, got {_short(v)}")
        out.append(float(v))
    if length is not None and len(out) != length:
        raise SceneFileError(path, field, f"must have {length} numbers, got {len(out)}")
    return out
