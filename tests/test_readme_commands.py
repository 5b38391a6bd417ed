"""The README's two commands for a fresh machine are the ones CI runs: its test command is a line of .ci/run."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _fresh_machine_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("**On a fresh machine**"):]
    return re.findall(r"```bash\n(.*?)\n```", section, re.S)[:2]


def test_the_readme_test_command_is_the_one_ci_runs():
    install, tests = _fresh_machine_blocks()
    assert "pip install" in install and "manip-planner plan" in install
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests.strip() in [line.strip() for line in ci], f"{tests!r} is not a line of .ci/run"
    assert tests.strip().startswith(".venv/bin/pytest")
