"""Recording golden path lengths into a suite file (``manip-planner check --update-golden``).

The file is edited as a tomlkit document, which keeps every comment, blank line, key order,
spacing and line ending: only the value of ``golden_length`` changes (its comment stays), and a
query without one gets a ``golden_length`` line right after its ``goal`` (plus a
``golden_tolerance`` when neither the query nor ``[defaults]`` has one), placed by the line that
:class:`~manip_planner.suite.field_lines.FieldLines` finds for the goal. The result is parsed again
and compared with the original data, so an edit that would change anything else is refused.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import tomlkit
from tomlkit.items import AoT, Item, Table

from manip_planner.atomic import write_text
from manip_planner.suite.field_lines import FieldLines
from manip_planner.suite.run import SuiteReport
from manip_planner.suite.schema import DEFAULT_GOLDEN_TOLERANCE, GOLDEN_DECIMALS, Suite, SuiteFileError


@dataclass(frozen=True)
class GoldenChange:
    """One golden value written by :func:`record_golden`: the query, the old value (``None``: added), the new
    one (rad), and whether a ``golden_tolerance`` key was added with it."""

    query: str
    old: float | None
    new: float
    added_tolerance: bool = False


def _number(text: str, line_end: str) -> Item:
    """A TOML number written exactly as ``text``, its line ended by ``line_end``."""
    item = tomlkit.value(text)
    item.trivia.trail = line_end
    return item


def _line_end(text: str) -> str:
    return "\r\n" if "\r\n" in text else "\n"


def _goal_end(queries: AoT, i: int, where: FieldLines) -> int | None:
    """The last line (1-based) of query ``i``'s ``goal = ...`` key, or ``None`` when it is not a plain key."""
    line = where.lines.get(f"queries[{i}].goal")
    goal = queries[i].get("goal") if line is not None else None
    if goal is None or isinstance(goal, (Table, AoT)):
        return None
    return line + goal.as_string().count("\n")


def rewrite_golden(text: str, lengths: Mapping[int, float], *, path: str | Path = "<suite>",
                   default_tolerance: float = DEFAULT_GOLDEN_TOLERANCE) -> tuple[str, list[GoldenChange]]:
    """Set ``golden_length`` of the queries ``lengths`` names (by index) in a suite's text (see the module).

    A new ``golden_length`` line goes right after the query's ``goal`` (same indentation and line
    ending; where the goal is a sub-table, tomlkit adds the key to the query's table).

    Raises:
        SuiteFileError: the text cannot be edited safely (e.g. the queries written as inline tables).
    """
    data = tomllib.loads(text)
    where = FieldLines(text)
    queries = data.get("queries")
    tables = tomlkit.parse(text).get("queries")
    if not isinstance(tables, AoT) or not isinstance(queries, list):
        raise SuiteFileError(path, "queries", "cannot add golden values: write the query as a [[queries]] table "
                             "(not an inline table)", where.line_of("queries"))
    has_default_tol = "golden_tolerance" in (data.get("defaults") or {})
    expected = copy.deepcopy(data)
    changes: list[GoldenChange] = []
    edited: dict[int, str] = {}  # query -> the new text of its golden_length
    added: dict[int, list[tuple[str, str]]] = {}  # query -> the keys to add to it, with their text
    for i, value in sorted(lengths.items()):
        if not 0 <= i < len(queries) or not isinstance(queries[i], dict):
            raise SuiteFileError(path, f"queries[{i}]", "no such query table")
        q = queries[i]
        new_text = f"{value:.{GOLDEN_DECIMALS}f}"
        old, new = q.get("golden_length"), float(new_text)
        added_tol = old is None and "golden_tolerance" not in q and not has_default_tol
        if old is None:
            added[i] = [("golden_length", new_text)]
        else:
            edited[i] = new_text
        if added_tol:
            tol_text = f"{default_tolerance:g}"
            added[i].append(("golden_tolerance", tol_text))
            expected["queries"][i]["golden_tolerance"] = tomllib.loads(f"x = {tol_text}")["x"]
        expected["queries"][i]["golden_length"] = new
        changes.append(GoldenChange(str(q.get("name", f"queries[{i}]")), None if old is None else float(old), new,
                                    added_tol))
    # new keys after their query's goal line, bottom up so that the lines above keep their numbers
    lines = text.split("\n")
    for i in sorted(added, reverse=True):
        end = _goal_end(tables, i, where)
        if end is None:
            continue
        anchor = lines[where.lines[f"queries[{i}].goal"] - 1]
        indent, cr = anchor[: len(anchor) - len(anchor.lstrip(" \t"))], "\r" if lines[end - 1].endswith("\r") else ""
        lines[end:end] = [f"{indent}{key} = {value}{cr}" for key, value in added.pop(i)]
    doc = tomlkit.parse("\n".join(lines))
    line_end = _line_end(text)
    for i, new_text in edited.items():
        doc["queries"][i]["golden_length"] = _number(new_text, line_end)  # tomlkit keeps the spacing and comment
    for i, keys in added.items():  # a goal that is not a plain key (a sub-table): tomlkit places the keys
        for key, key_text in keys:
            doc["queries"][i].add(key, _number(key_text, line_end))
    out = doc.as_string()
    try:
        reparsed = tomllib.loads(out)
    except tomllib.TOMLDecodeError as exc:  # pragma: no cover - an editing bug
        raise SuiteFileError(path, "(golden update)", f"the edited text would not parse ({exc}); file left unchanged") from None
    if reparsed != expected:  # pragma: no cover - an editing bug
        raise SuiteFileError(path, "(golden update)", "the edit would change more than the golden values; file left unchanged")
    return out, changes


def record_golden(suite: Suite, report: SuiteReport, *,
                  default_tolerance: float = DEFAULT_GOLDEN_TOLERANCE) -> list[GoldenChange]:
    """Write the path lengths of the queries of ``report`` that passed (ignoring their old golden value)
    into ``suite``'s file as their new ``golden_length``; see :func:`rewrite_golden`.

    Queries that failed keep their old value. The file is replaced atomically (temporary file in the
    same folder, then renamed; its permissions kept); when no value changes it is not touched.

    Raises:
        SuiteFileError: the file changed since it was read, or cannot be edited safely.
    """
    current = suite.path.read_bytes().decode("utf-8")
    if current != suite.text:
        raise SuiteFileError(suite.path, "(file)", "changed since the suite was read; run again")
    lengths = {o.query.index: float(o.length) for o in report.outcomes if o.passed and o.length is not None}
    if not lengths:
        return []
    text, changes = rewrite_golden(current, lengths, path=suite.path, default_tolerance=default_tolerance)
    changes = [c for c in changes if c.old is None or c.old != c.new or c.added_tolerance]
    if text != current:
        write_text(suite.path, text, newline="")
    return changes


__all__ = ["GoldenChange", "record_golden", "rewrite_golden"]
