"""README's Architecture section names every module of the package, one per row, and only modules that exist
(package ``__init__`` files count when they define something of their own)."""

from __future__ import annotations

import re
from pathlib import Path

import manip_planner

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(manip_planner.__file__).parent


def _defines_something(path: Path) -> bool:
    """A package ``__init__`` with functions or classes of its own (the others only re-export)."""
    return bool(re.search(r"^(def|class) ", path.read_text(), re.M))


def _architecture_rows() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Architecture"):]
    section = section[: section.index("\n## ", 1)]
    return [line for line in section.splitlines() if line.startswith("| `")]


def test_every_module_has_its_row_and_every_row_is_a_module():
    rows = _architecture_rows()
    named = [re.match(r"\| `([A-Za-z0-9_/]+\.py)` \|", row) for row in rows]
    assert all(named), [r for r, m in zip(rows, named, strict=True) if not m]  # one module per row, first cell
    named = [m.group(1) for m in named]
    assert len(named) == len(set(named))
    modules = {str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
               if "__pycache__" not in p.parts and (p.name != "__init__.py" or _defines_something(p))}
    assert set(named) - modules == set(), "rows for modules that do not exist"
    assert modules - set(named) == set(), "modules without a row"
