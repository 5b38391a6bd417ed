"""pytest plugin of manip_planner: regression-suite files (``.toml``) collected as tests, one item per query.

Registered under the ``pytest11`` entry point (``pyproject.toml``), so it is active wherever
manip_planner is installed; without the entry point, ``pytest -p manip_planner_pytest``.
``pytest scenes/suites/panda_shelf.toml`` runs each query of the suite as a test item
(``suite.toml::query_name``), so ``-k``, ``-x``, ``--junitxml``, xdist and IDE runners work.

Which ``.toml`` files are collected: a file that looks like a suite (it has a ``[[queries]]`` table
or a top-level ``queries`` key) and that was **named on the command line** (or in ``testpaths``),
or lies under a folder listed in the ini option ``manip_planner_suites``::

    [tool.pytest.ini_options]
    manip_planner_suites = ["cells"]      # collect every suite file under cells/ when pytest walks it

Any other ``.toml`` (scene and robot files, ``pyproject.toml``, suites in folders pytest merely walks)
is left alone, so a project's own test run does not pick up its suite files unless asked to.

This module imports only pytest and the standard library: manip_planner (about 1 s of imports:
numpy, scipy, numba, MuJoCo) is imported only when a suite file is collected, so the plugin costs
nothing to the pytest runs that have none.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

#: The ini option listing folders (or files) whose suite files are collected.
SUITES_INI = "manip_planner_suites"

_SUITE_MARK = re.compile(rb"^[ \t]*(?:\[\[[ \t]*queries[ \t]*\]\]|queries[ \t]*=)", re.MULTILINE)
_NAMED = pytest.StashKey[frozenset]()


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addini(SUITES_INI, type="paths", default=[],
                  help="folders (or files) whose manip_planner suite files (.toml with [[queries]]) are collected")


def is_suite_file(path: Path) -> bool:
    """Whether ``path`` looks like a suite file: a line ``[[queries]]`` or ``queries = ...``. A file that
    cannot be read counts as one, so that reading it reports why."""
    try:
        return _SUITE_MARK.search(path.read_bytes()) is not None
    except OSError:
        return True


def _named_paths(config: pytest.Config) -> frozenset:
    """The files named on the command line (or in ``testpaths``), resolved."""
    named = config.stash.get(_NAMED, None)
    if named is None:
        base = Path(config.invocation_params.dir)
        named = frozenset((base / arg.split("::", 1)[0]).resolve() for arg in config.args)
        config.stash[_NAMED] = named
    return named


def is_selected(path: Path, config: pytest.Config) -> bool:
    """Whether a ``.toml`` at ``path`` was asked for: named on the command line, or under a configured folder."""
    resolved = path.resolve()
    if resolved in _named_paths(config):
        return True
    for folder in config.getini(SUITES_INI):
        root = Path(folder).resolve()
        if resolved == root or root in resolved.parents:
            return True
    return False


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    if file_path.suffix != ".toml" or not is_selected(file_path, parent.config) or not is_suite_file(file_path):
        return None
    from manip_planner.suite.pytest_items import SuiteFile  # the package is imported only now (see the module)

    return SuiteFile.from_parent(parent, path=file_path)
