"""Run metadata of a benchmark: the machine, library versions, the git commit, load averages, JSON encoding."""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import numpy as np

from manip_planner.atomic import write_text


def machine_info() -> dict[str, object]:
    """The machine, for reports: CPU model, cores, Python, platform."""
    model = platform.processor() or ""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=5).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }


def versions() -> dict[str, str | None]:
    """Installed versions of manip_planner and the libraries that shape its timings."""
    out: dict[str, str | None] = {}
    for name in ("manip_planner", "numpy", "scipy", "ompl", "mujoco", "pin"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_state() -> dict[str, object]:
    """The commit of the checkout this code runs from, and whether tracked files differ from it."""
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5)
        return {"commit": rev.stdout.strip() or None, "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (other processes on the machine slow every planner alike)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def json_default(o):
    """``json.dumps`` ``default`` for records: numpy scalars and arrays, dataclasses, else ``str``."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        return dataclasses.asdict(o)
    return str(o)


def write_meta(out_dir: Path, meta: dict) -> None:
    """Write ``out_dir/meta.json`` (atomically)."""
    write_text(out_dir / "meta.json", json.dumps(meta, indent=2, default=json_default) + "\n")


__all__ = ["git_state", "json_default", "load_average", "machine_info", "versions", "write_meta"]
