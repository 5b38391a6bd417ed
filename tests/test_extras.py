"""The lean core: ``plan`` runs without the extras, and each extra's modules, imported without it, raise
:class:`MissingExtraError` naming the install command. The extras are made absent in a subprocess by an
import hook that refuses them (as if they were not installed: ``find_spec`` and ``import`` both fail)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

from manip_planner.errors import ManipPlannerError, MissingExtraError
from manip_planner.extras import EXTRA_MODULES, install_hint, is_importable, missing_modules, require_extra

ROOT = Path(__file__).resolve().parents[1]

#: Every import name an extra brings (the core must run without all of them at once);
#: not matplotlib: the notebooks extra brings it too.
EXTRA_ONLY = sorted({m for mods in EXTRA_MODULES.values() for m in mods} - {"matplotlib"})

BLOCKER = textwrap.dedent(
    """
    import json, sys
    BLOCKED = set(json.loads(sys.argv[1]))

    class _Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)
            return None

    sys.meta_path.insert(0, _Block())
    """
)


def _run(body: str, tmp_path: Path, blocked: list[str] = EXTRA_ONLY) -> dict:
    """Run ``body`` after the blocker in a fresh interpreter; it prints one JSON object last."""
    script = tmp_path / "script.py"
    script.write_text(BLOCKER + textwrap.dedent(body))
    proc = subprocess.run([sys.executable, str(script), json.dumps(blocked)], capture_output=True, text=True,
                          cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _requirement_names(specs: list[str], extras: dict[str, list[str]]) -> set[str]:
    """The distribution names of ``specs``, self-references (``manip_planner[batch]``) expanded."""
    names: set[str] = set()
    for spec in specs:
        match = re.match(r"([A-Za-z0-9_.-]+)(?:\[([^\]]*)\])?", spec)
        assert match, spec
        name = match.group(1).lower().replace("_", "-")
        if name == "manip-planner":
            for extra in match.group(2).split(","):
                names |= _requirement_names(extras[extra.strip()], extras)
        else:
            names.add(name)
    return names


def test_the_extras_of_pyproject_are_the_ones_the_code_checks_for():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    core = _requirement_names(project["dependencies"], extras)
    for extra, modules in EXTRA_MODULES.items():
        assert set(modules) <= _requirement_names(extras[extra], extras), extra
    assert not core & set(EXTRA_ONLY), "a package of an extra is a core dependency"
    assert {"pyarrow", "tomlkit", "junitparser", "ray", "ompl"} <= set(EXTRA_ONLY)
    # the test extra carries every other extra the tests use
    assert set(EXTRA_ONLY) <= _requirement_names(extras["test"], extras)


def test_require_extra_names_the_missing_module_and_the_command():
    with pytest.raises(MissingExtraError) as info:
        require_extra("batch", "a feature", ("json", "surely_not_a_module_xyz"))
    message = str(info.value)
    assert "surely_not_a_module_xyz" in message and "json" not in message.split("needs", 1)[1].split("(")[0]
    assert install_hint("batch") == "pip install 'manip_planner[batch]'" and install_hint("batch") in message
    assert isinstance(info.value, ManipPlannerError) and isinstance(info.value, ImportError)
    require_extra("batch", "a feature", ("json",))  # present: no error
    assert missing_modules(["json", "surely_not_a_module_xyz"]) == ["surely_not_a_module_xyz"]
    assert is_importable("json") and not is_importable("surely_not_a_module_xyz")
    with pytest.raises(KeyError):
        require_extra("no_such_extra", "a feature")


def test_import_and_plan_need_no_extra(tmp_path):
    out = tmp_path / "plan.json"
    result = _run(
        f"""
        import manip_planner as mp
        names = [n for n in mp.__all__ if getattr(mp, n) is None]  # every public name, the lazy arm API too
        from manip_planner.cli import main
        rc = main(["plan", "--robot", "panda", "--scene", "shelf", "--start", "home", "--goal", "mid_right",
                   "--seed", "0", "--time-limit", "5", "--json", {str(out)!r}])
        loaded = sorted({{m.split(".")[0] for m in sys.modules}} & BLOCKED)
        print(json.dumps({{"rc": rc, "none": names, "loaded": loaded}}))
        """,
        tmp_path,
    )
    assert result == {"rc": 0, "none": [], "loaded": []}
    assert json.loads(out.read_text())["status"] == "solved"


def test_each_extra_imported_without_it_names_its_install_command(tmp_path):
    suite = ROOT / "scenes" / "suites" / "panda_shelf.toml"
    (tmp_path / "q.parquet").write_bytes(b"")  # only its suffix matters: the check comes before the read
    result = _run(
        f"""
        import contextlib, io, importlib
        from manip_planner.errors import MissingExtraError
        from manip_planner.batch.engines import RayUnavailableError
        messages = {{}}
        def attempt(key, call):
            try:
                call()
            except (MissingExtraError, RayUnavailableError) as exc:
                messages[key] = str(exc)
            else:
                messages[key] = "no error"
        for module in ("manip_planner.suite", "manip_planner.suite.junit", "manip_planner.batch.store"):
            attempt(module, lambda: importlib.import_module(module))
        import manip_planner.batch as batch  # the package and its engines import without pyarrow
        attempt("plan_many", lambda: batch.plan_many)
        from manip_planner.batch.queries import read_queries
        attempt("parquet queries", lambda: read_queries({str(tmp_path / "q.parquet")!r}))
        from manip_planner.batch.engines import make_engine
        attempt("ray engine", lambda: make_engine("ray", workers=1))
        from manip_planner.bench.ompl_adapter import require_ompl
        attempt("ompl", require_ompl)
        from manip_planner.bench.roboplan_adapter import roboplan_scene
        attempt("roboplan", lambda: roboplan_scene(None))
        from manip_planner.cli import main
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            rc = main(["check", {str(suite)!r}])
        messages["check"] = f"rc={{rc}} " + err.getvalue()
        print(json.dumps(messages))
        """,
        tmp_path,
    )
    expected = {
        "manip_planner.suite": "suite", "manip_planner.suite.junit": "suite", "manip_planner.batch.store": "batch",
        "plan_many": "batch", "parquet queries": "batch", "ray engine": "batch", "ompl": "bench", "roboplan": "bench",
        "check": "suite",
    }
    assert set(result) == set(expected)
    for key, extra in expected.items():
        assert install_hint(extra) in result[key], (key, result[key])
    assert result["check"].startswith("rc=2 ")
