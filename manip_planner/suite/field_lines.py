"""Where each key and table of a TOML text is: the line numbers that error messages name.

:mod:`tomllib` gives no positions, and tomlkit (which keeps the text byte for byte) gives none
either, so the index is taken from tomlkit's own rendering: every plain value of the parsed document
is replaced by a unique marker, the document is rendered again, and each marker's line, corrected
for the line breaks inside the values it replaced, is the line of its key. A table's header line
is read off the first marker in its body (a table without plain keys gets a marker key for this).
Keys inside inline tables are not indexed (a field in one resolves to the inline table's key), nor
are the headers of a table written in several places (``[a]``, ``[b]``, ``[a.c]``); a text tomlkit
cannot read has no lines at all (the parse that reports the error has its own line).

Fields are named the way :class:`manip_planner.data.Fields` names them: ``"robot"``,
``"planner.name"``, ``"queries[2].goal"``.
"""

from __future__ import annotations

import re
from collections.abc import MutableMapping

import tomlkit
from tomlkit.items import AoT, InlineTable, Table


class FieldLines:
    """The 1-based line of each key and table header of a TOML text.

    Attributes:
        lines: ``{field: line}``; a table header's line under the table's field (``"queries[1]"``).
    """

    def __init__(self, text: str) -> None:
        try:
            self.lines: dict[str, int] = _index(text)
        except Exception:  # noqa: BLE001 - positions only improve messages; a text tomlkit cannot index has none
            self.lines = {}

    def line_of(self, field: str) -> int | None:
        """1-based line of ``field``, else of its nearest enclosing key or table that is in the text, else ``None``."""
        name = field
        while name:
            line = self.lines.get(name)
            if line is not None:
                return line
            cut = max(name.rfind("."), name.rfind("["))
            name = name[:cut] if cut > 0 else ""
        return None


def _index(text: str) -> dict[str, int]:
    doc = tomlkit.parse(text)  # marked in place
    token = "mpfield"
    while token in text:
        token += "_"
    newlines: dict[int, int] = {}  # marker number -> line breaks in the value it replaced
    names: dict[int, str | None] = {}  # marker number -> its field (None: a key added to an empty table)
    tables: list[tuple[str, Table]] = []

    def walk(mark: MutableMapping, prefix: str) -> None:
        plain = False
        for key in list(mark.keys()):
            value = mark[key]
            name = f"{prefix}.{key}" if prefix else str(key)
            if isinstance(value, AoT):
                for i, table in enumerate(value):
                    tables.append((f"{name}[{i}]", table))
                    walk(table, f"{name}[{i}]")
            elif isinstance(value, MutableMapping) and not isinstance(value, InlineTable):
                if isinstance(value, Table) and not value.is_super_table():
                    tables.append((name, value))
                walk(value, name)
            else:
                number = len(names)
                rendered = value.as_string() if hasattr(value, "as_string") else ""
                newlines[number], names[number] = rendered.count("\n"), name
                mark[key] = f"{token}{number}{token}"
                plain = True
        if not plain and isinstance(mark, Table) and not mark.is_super_table():
            # a table without plain keys: a key added only to find its header (the lines it adds are taken off)
            before = mark.as_string().count("\n")
            number = len(names)
            mark.add(f"{token}key{number}", f"{token}{number}{token}")
            newlines[number], names[number] = before - mark.as_string().count("\n"), None

    walk(doc, "")
    rendered = doc.as_string()
    pattern = re.compile(rf"{token}(\d+){token}")
    lines: dict[str, int] = {}
    at: dict[int, int] = {}  # marker number -> its line in the text
    shift, line, pos = 0, 1, 0  # line breaks removed so far; the rendered line at ``pos``
    for m in pattern.finditer(rendered):
        number = int(m.group(1))
        line += rendered.count("\n", pos, m.start())
        pos = m.start()
        at[number] = line + shift
        field = names[number]
        if field is not None:
            lines[field] = line + shift
        shift += newlines[number]
    for name, table in tables:
        body = table.as_string()
        first = pattern.search(body)
        if first is None:
            continue
        # the header is the line just above the body; the body's lines before its first marker are unchanged
        lines[name] = at[int(first.group(1))] - body.count("\n", 0, first.start()) - 1
    return lines


__all__ = ["FieldLines"]
