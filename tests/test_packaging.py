"""Package conventions: the ``py.typed`` marker ships inside the package, and the changelog keeps its
"Unreleased" section at the top for the round in progress."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import manip_planner

ROOT = Path(__file__).resolve().parents[1]


def test_the_type_marker_is_in_the_package_the_wheel_ships():
    assert (Path(manip_planner.__file__).parent / "py.typed").is_file()
    wheel = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["hatch"]["build"]["targets"]["wheel"]
    assert wheel["packages"] == ["manip_planner"]  # hatch ships every file of the package folder, py.typed too
    assert not any("py.typed" in str(p) for p in wheel.get("exclude", []))


def test_the_changelog_opens_with_the_unreleased_round_then_every_round_newest_first():
    text = (ROOT / "CHANGELOG.md").read_text()
    headings = re.findall(r"^## (.+)$", text, re.M)
    assert headings[0].startswith("Unreleased")
    numbers = {w: i for i, w in enumerate(["one", "two", "three", "four", "five", "six", "seven", "eight"], 1)}
    rounds = [numbers[h.split()[1]] for h in headings[1:]]  # "Round three (`4006fd0`, ...)"
    assert rounds == list(range(len(rounds), 0, -1)), headings  # every round, newest first
