"""The package's import graph, built from its source, has no cycles.

Every ``import`` and ``from ... import`` of a ``manip_planner`` module counts,
at module level and inside functions alike; importing a package (the top-level one
included) counts as an edge to its ``__init__``. The graph is read with :mod:`ast`, so a cycle that
only a rarely run function closes is still found.
"""

from __future__ import annotations

import ast
from pathlib import Path

import manip_planner

PACKAGE_DIR = Path(manip_planner.__file__).parent
PACKAGE = "manip_planner"


def module_name(path: Path) -> str:
    """Dotted module name of a source file under the package."""
    rel = path.relative_to(PACKAGE_DIR.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (anywhere in its source)."""
    files = {module_name(p): p for p in PACKAGE_DIR.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in files}
    for mod, path in files.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".")
                    base = base if is_pkg else base[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    src = ".".join(base + ([node.module] if node.module else []))
                else:
                    src = node.module or ""
                targets = [src] + [f"{src}.{a.name}" for a in node.names]
            for t in targets:
                if t != PACKAGE and not t.startswith(PACKAGE + "."):
                    continue
                # the longest prefix that is a module of ours
                parts = t.split(".")
                while parts and ".".join(parts) not in files:
                    parts.pop()
                name = ".".join(parts)
                if name and name != mod:
                    graph[mod].add(name)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules (first == last), or None."""
    colour: dict[str, int] = {m: 0 for m in graph}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        colour[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if colour[n] == 1:
                return stack[stack.index(n):] + [n]
            if colour[n] == 0:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        colour[m] = 2
        return None

    for m in sorted(graph):
        if colour[m] == 0:
            found = visit(m)
            if found:
                return found
    return None


def test_graph_is_read_from_every_module():
    graph = import_graph()
    assert "manip_planner.query.solve" in graph
    # a known edge, so the scanner cannot pass by seeing nothing
    assert "manip_planner.query.result" in graph["manip_planner.query.solve"]


def test_cycle_finder_finds_a_planted_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_package_import_graph_is_acyclic():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)
