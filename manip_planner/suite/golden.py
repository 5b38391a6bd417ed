"""Recording golden path lengths into a suite file (``manip-planner check --update-golden``).

The file is edited as a tomlkit document, which keeps every comment, blank line, key order,
spacing and line ending: only the value of ``golden_length`` changes (its comment stays), and a
query without one gets a ``golden_length`` key after its table's last key (plus a
``golden_tolerance`` when neither the query nor ``[defaults]`` has one). The result is parsed again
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


def rewrite_golden(text: str, lengths: Mapping[int, float], *, path: str | Path = "<suite>",
                   default_tolerance: float = DEFAULT_GOLDEN_TOLERANCE) -> tuple[str, list[GoldenChange]]:
    """Set ``golden_length`` of the queries ``lengths`` names (by index) in a suite's text (see the module).

    Raises:
        SuiteFileError: the text cannot be edited safely (e.g. the queries written as inline tables).
    """
    data = tomllib.loads(text)
    doc = tomlkit.parse(text)
    queries = doc.get("queries")
    where = FieldLines(text)
    if not isinstance(queries, AoT):
        raise SuiteFileError(path, "queries", "cannot add golden values: write the query as a [[queries]] table "
                             "(not an inline table)", where.line_of("queries"))
    has_default_tol = "golden_tolerance" in (data.get("defaults") or {})
    line_end = _line_end(text)
    expected = copy.deepcopy(data)
    changes: list[GoldenChange] = []
    for i, value in sorted(lengths.items()):
        if not 0 <= i < len(queries) or not isinstance(queries[i], Table):
            raise SuiteFileError(path, f"queries[{i}]", "no such query table")
        table = queries[i]
        name = str(data["queries"][i].get("name", f"queries[{i}]"))
        new_text = f"{value:.{GOLDEN_DECIMALS}f}"
        new = float(new_text)
        old = data["queries"][i].get("golden_length")
        added_tol = False
        if old is not None:
            table["golden_length"] = _number(new_text, line_end)  # tomlkit keeps the key's spacing and comment
        else:
            table.add("golden_length", _number(new_text, line_end))
            if "golden_tolerance" not in table and not has_default_tol:
                tol_text = f"{default_tolerance:g}"
                table.add("golden_tolerance", _number(tol_text, line_end))
                expected["queries"][i]["golden_tolerance"] = tomllib.loads(f"x = {tol_text}")["x"]
                added_tol = True
        expected["queries"][i]["golden_length"] = new
        changes.append(GoldenChange(name, None if old is None else float(old), new, added_tol))
    out = doc.as_string()
    try:
        reparsed = tomllib.loads(out)
    except tomllib.TOMLDecodeError as exc:  # pragma: no cover - a tomlkit bug
        raise SuiteFileError(path, "(golden update)", f"the edited text would not parse ({exc}); file left unchanged") from None
    if reparsed != expected:  # pragma: no cover - a tomlkit bug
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
