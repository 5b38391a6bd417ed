"""mkdocs hooks of the documentation site (``mkdocs.yml``): pages generated at build time, so they cannot drift.

* ``api/*.md``: the API reference, one page per package of ``manip_planner`` (its modules in file order),
  rendered from the docstrings by mkdocstrings; found by walking the package, so a new module appears
  without editing anything. Appended to the nav as "API reference".
* ``cli.md``: every sub-command's ``--help``, from the argparse parsers of :mod:`manip_planner.cli`.
* ``<!-- header-comment: PATH -->`` in a page: replaced by the leading ``#`` comment block of the file
  ``PATH`` (relative to the repository), e.g. the robot-description format documented in
  ``robots/panda.toml``.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files
from mkdocs.structure.pages import Page

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "manip_planner"

#: The order of the packages in the API reference: the data flow of the README's Architecture section.
#: Packages not listed come after these, alphabetically.
ORDER = ("", "robot", "scene", "collision", "collision.broadphase", "spaces", "planners", "postprocess", "query",
         "execution", "commands", "batch", "batch.engines", "suite", "bench", "testing", "viz")

_HEADER = re.compile(r"<!-- header-comment: ([^ ]+) -->")


def packages() -> dict[str, list[str]]:
    """Each package of manip_planner (dotted, relative; ``""`` is the top level) -> its modules' dotted names."""
    found: dict[str, list[str]] = {}
    for init in sorted(PACKAGE.rglob("__init__.py")):
        if "__pycache__" in init.parts:
            continue
        folder = init.parent
        rel = ".".join(folder.relative_to(PACKAGE).parts)
        dotted = "manip_planner" + (f".{rel}" if rel else "")
        found[rel] = [f"{dotted}.{p.stem}" for p in sorted(folder.glob("*.py")) if p.name != "__init__.py"]
    rank = {name: i for i, name in enumerate(ORDER)}
    return dict(sorted(found.items(), key=lambda kv: (rank.get(kv[0], len(ORDER)), kv[0])))


def _page_name(rel: str) -> str:
    return f"api/{rel or 'manip_planner'}.md"


def api_page(rel: str, modules: list[str]) -> str:
    """The markdown of one package's page: the package's docstring, then each module."""
    dotted = "manip_planner" + (f".{rel}" if rel else "")
    lines = [f"# {dotted}", "", f"::: {dotted}", "    options:", "      show_root_heading: false",
             "      members: false", ""]
    for module in modules:
        lines += [f"::: {module}", ""]
    return "\n".join(lines)


def cli_page() -> str:
    """Every sub-command's ``--help`` text, at 100 columns."""
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal width; fixed, so the page is reproducible
    from manip_planner.cli import build_parser

    parser = build_parser()
    parser.prog = "manip-planner"
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = ["# Command line", "",
           "`manip-planner COMMAND ...`; this page is every command's `--help`, generated from the parsers. "
           "Exit codes: 0 success, 1 a query was not solved or a check failed (or a file could not be written "
           "after the work was done), 2 bad input (unknown name, malformed file, invalid value, an output path "
           "that cannot be written, a missing extra), 3 start or goal in collision, 130 cancelled (Ctrl-C).", "",
           "```text", parser.format_help().rstrip(), "```", ""]
    for name, command in sub.choices.items():
        out += [f"## {name}", "", "```text", command.format_help().rstrip(), "```", ""]
    return "\n".join(out)


def header_comment(path: Path) -> str:
    """The leading ``#`` comment block of ``path``, without the ``# `` marks."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line[2:] if line.startswith("# ") else line[1:])
    return "\n".join(lines)


def on_config(config: MkDocsConfig) -> MkDocsConfig:
    config.nav.append({"API reference": [{("manip_planner" + (f".{rel}" if rel else "")): _page_name(rel)}
                                         for rel in packages()]})
    return config


def on_files(files: Files, config: MkDocsConfig) -> Files:
    for rel, modules in packages().items():
        files.append(File.generated(config, _page_name(rel), content=api_page(rel, modules)))
    files.append(File.generated(config, "cli.md", content=cli_page()))
    return files


def on_page_markdown(markdown: str, page: Page, config: MkDocsConfig, files: Files) -> str:
    def include(match: re.Match[str]) -> str:
        path = ROOT / match.group(1)
        if not path.is_file():
            raise FileNotFoundError(f"{page.file.src_uri}: header-comment of a missing file {match.group(1)}")
        return f"```text\n{header_comment(path)}\n```"

    return _HEADER.sub(include, markdown)
