"""A griffe extension for the API reference (``mkdocs.yml``): the docstrings' reStructuredText roles and
literal-block markers read as Markdown.

The docstrings are Google style with Sphinx roles (``:class:`~manip_planner.query.result.PlanResult```) and
``::`` before literal blocks. Markdown would show the roles verbatim; this turns each role into inline code
(``~`` keeps the last dotted name, as Sphinx does) and a paragraph's closing ``::`` into ``:`` (the indented
block after it is a code block in Markdown too). The source files are not changed.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|data|exc|obj|const|term|ref):`(~?)([^`]+)`")
_LITERAL = re.compile(r"(\S)::[ \t]*$", re.M)


def _code(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


def markdown(text: str) -> str:
    """``text`` with Sphinx roles as inline code and ``::`` at a line's end as ``:``."""
    text = _ROLE.sub(_code, text)
    return _LITERAL.sub(r"\1:", text)


class SphinxRolesAsCode(griffe.Extension):
    """Rewrites every loaded object's docstring with :func:`markdown`."""

    def on_object(self, *, obj: griffe.Object, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
