"""The optional dependency groups (*extras*) and the one check that a feature's extra is installed.

The core install (``pip install manip_planner``) carries what ``plan`` needs: NumPy, SciPy, MuJoCo,
Pinocchio, example-robot-data, numba, rerun and tqdm. The rest comes with an extra:

==========  ===============================  =====================================================
extra       packages                         what needs them
==========  ===============================  =====================================================
``batch``   pyarrow, ray                     :mod:`manip_planner.batch` (Parquet; Ray engine)
``suite``   tomlkit, junitparser             :mod:`manip_planner.suite` (``manip-planner check``)
``bench``   ompl, matplotlib, toppra, batch  :mod:`manip_planner.bench` (OMPL planners, plots)
``test``    pytest ... ``[batch,suite]``     the test suite
``docs``    mkdocs, mkdocstrings             the documentation site (``.ci/docs``)
==========  ===============================  =====================================================

A package of an extra calls :func:`require_extra` before importing anything, so importing it
without the extra raises :class:`~manip_planner.errors.MissingExtraError` naming the install
command, instead of a bare ``ModuleNotFoundError`` from deep inside. (pyarrow is also installed
by rerun-sdk, a core dependency; the ``batch`` extra names it because batch imports it directly.)
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable

from manip_planner.errors import MissingExtraError

#: The modules each extra must make importable, by import name (each is also its PyPI name).
EXTRA_MODULES: dict[str, tuple[str, ...]] = {
    "batch": ("pyarrow", "ray"),
    "suite": ("tomlkit", "junitparser"),
    "bench": ("ompl", "roboplan", "matplotlib", "toppra"),
}


def install_hint(extra: str) -> str:
    """The command that installs ``extra``: ``pip install 'manip_planner[extra]'``."""
    return f"pip install 'manip_planner[{extra}]'"


def is_importable(module: str) -> bool:
    """Whether ``import module`` would find it (nothing is imported; a blocked import counts as absent)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a finder refused it, or sys.modules holds None for it
        return False


def missing_modules(modules: Iterable[str]) -> list[str]:
    """The names in ``modules`` that are not importable, in order."""
    return [m for m in modules if not is_importable(m)]


def require_extra(extra: str, feature: str, modules: Iterable[str] | None = None) -> None:
    """Raise :class:`MissingExtraError` unless ``modules`` (default: all of ``extra``'s) are importable.

    Args:
        extra: the extra's name, a key of :data:`EXTRA_MODULES`.
        feature: what needs it, for the message (``"manip_planner.batch"``, ``"the ray engine"``).
        modules: the import names to check, when the feature needs only some of the extra.

    Raises:
        KeyError: ``extra`` is not a known extra (a programming error, not a user's).
        MissingExtraError: one of the modules is missing; the message names them and the install command.
    """
    needed = EXTRA_MODULES[extra] if modules is None else tuple(modules)
    missing = missing_modules(needed)
    if missing:
        raise MissingExtraError(
            f"{feature} needs {', '.join(missing)} (the {extra!r} extra), which is not installed: "
            f"{install_hint(extra)}"
        )


__all__ = ["EXTRA_MODULES", "install_hint", "is_importable", "missing_modules", "require_extra"]
