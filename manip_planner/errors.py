"""Typed errors. Every error derives from :class:`ManipPlannerError`.

Messages say what was wrong and what is allowed, so that a user can fix the
call without reading the source.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Sequence

import numpy as np


class ManipPlannerError(Exception):
    """Base class of every error raised by manip_planner."""


class InvalidStateError(ManipPlannerError, ValueError):
    """A configuration is malformed: wrong dimension, NaN/inf, or out of bounds."""


class StateDimensionError(InvalidStateError):
    """A configuration has the wrong number of coordinates."""


class NonFiniteStateError(InvalidStateError):
    """A configuration holds NaN or infinity."""


class OutOfBoundsError(InvalidStateError):
    """A configuration lies outside the space's bounds (joint limits, map size)."""


class HeldObjectCollisionError(InvalidStateError):
    """An attached (held) object is in collision with a link it is not allowed to touch."""


class ConstraintViolationError(InvalidStateError):
    """A start or goal breaks a path constraint (the message names the constraint and by how much)."""


class InvalidParameterError(ManipPlannerError, ValueError):
    """A setting is out of its allowed range (for example a non-positive step size)."""


class UnknownNameError(ManipPlannerError, KeyError):
    """A name (robot, scene, planner, configuration ...) is not known.

    The message lists the valid names.
    """

    def __init__(self, kind: str, name: object, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        shown = repr(name)
        if len(shown) > 200:  # a hostile name must not flood the terminal
            shown = f"{shown[:200]}... ({len(str(name))} characters)"
        super().__init__(f"unknown {kind} {shown}; valid {kind} names: {', '.join(self.valid) or '(none)'}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class MissingFileError(UnknownNameError):
    """A path given where a name or a file is expected does not lead to a file (missing, a dangling
    symlink, a name too long for the OS). The message says which, and lists the valid names."""

    def __init__(self, kind: str, path: object, problem: str, valid: Iterable[str]) -> None:
        self.kind, self.name, self.valid, self.problem = kind, path, sorted(valid), problem
        Exception.__init__(self, f"{kind} file {str(path)[:300]!r} {problem}; valid {kind} names: "
                                 f"{', '.join(self.valid) or '(none)'}")


class SceneFileError(ManipPlannerError, ValueError):
    """A scene, robot or suite file is malformed. The message names the file and the field."""

    def __init__(self, path: object, field: str, problem: str) -> None:
        self.path = str(path)
        self.field = field
        self.problem = problem
        super().__init__(f"{self.path}: field {field!r}: {problem}")


class PlanningFailedError(ManipPlannerError, RuntimeError):
    """Raised by :meth:`PlanResult.raise_for_status` when a query was not solved."""


def finite_vector(name: str, value: object, n: int) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats, or :class:`InvalidParameterError` naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{name} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise InvalidParameterError(f"{name} must be {n} numbers, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(f"{name} must be finite, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def as_vec3(values: Sequence[float]) -> tuple[float, float, float]:
    """Three values already checked to be three (by :func:`finite_vector` or a file reader) as a fixed tuple."""
    x, y, z = values
    return float(x), float(y), float(z)


def as_vec4(values: Sequence[float]) -> tuple[float, float, float, float]:
    """Four values already checked to be four (a quaternion ``w, x, y, z``) as a fixed tuple."""
    w, x, y, z = values
    return float(w), float(x), float(y), float(z)


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Return ``value`` as float, or raise :class:`InvalidParameterError` if it is not > 0 (or >= 0)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{name} must be a number, got {value!r}") from None
    ok = v >= 0 if allow_zero else v > 0
    if not (ok and v == v and v != float("inf")):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidParameterError(f"{name} must be finite and {bound}, got {value!r}")
    return v


class RecordingError(ManipPlannerError, OSError):
    """A rerun recording cannot be written: a missing output folder, an unwritable path, no viewer to reach."""


class OutputError(ManipPlannerError, OSError):
    """An output file cannot be written: a missing or read-only folder, a path that is a folder or a
    device, two outputs on the same path, or an error (a full disk ...) while writing it."""


def check_real_coordinates(value: object, what: str) -> None:
    """Raise :class:`InvalidStateError` if ``value`` (a state) holds strings, bytes, complex numbers,
    booleans or other non-real entries; NumPy would otherwise turn ``"1"`` into 1.0 and drop the
    imaginary part of ``1+2j`` silently. Shape, NaN and bounds are checked by the space."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fiu" or value.ndim != 1:
            return
        if value.dtype.kind != "O":
            raise InvalidStateError(f"{what} must hold real numbers, got an array of dtype {value.dtype}")
        items = value.tolist()
    elif isinstance(value, (list, tuple)):
        items = list(value)
    else:
        return  # a string, a scalar ...: the space reports the wrong shape
    for x in items:
        if isinstance(x, (list, tuple, np.ndarray)):
            return  # nested: the space reports the wrong shape
    for x in items:
        if isinstance(x, (bool, np.bool_)) or not isinstance(x, (numbers.Real, np.floating, np.integer)):
            raise InvalidStateError(f"{what} must hold real numbers, got {x!r} ({type(x).__name__})")


class MissingExtraError(ManipPlannerError, ImportError):
    """A feature needs an optional dependency group (an *extra*) that is not installed.

    The message names the feature, the missing packages and the command that installs them,
    e.g. ``pip install 'manip_planner[batch]'`` (:mod:`manip_planner.extras`)."""
