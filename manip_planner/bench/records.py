"""Benchmark records: the planner names reports know, loading ``runs.jsonl``, and what a record says.

A record is one run (one dict of ``runs.jsonl``, :func:`manip_planner.bench.metrics.evaluate`).
Conventions (stated again in every report):

* Only runs on *valid* problems (start and goal both free) count; the others are listed apart.
* **success** = the planner says solved, within the budget, *and* the final path
  passes the independent finer check. **claimed** counts the planner's own word.
* Times are over all runs (a failure counts with the time it took, at most the budget);
  lengths, smoothness and clearance are over successful runs.
"""

from __future__ import annotations

import gzip
import json
import math
from collections.abc import Sequence
from pathlib import Path

IMPROVED, BASELINE = "apf-rrt-connect", "rrt-connect"
OMPL_RAW, OMPL_SIMPLIFIED, OMPL_OURS = "ompl-rrtconnect", "ompl-rrtconnect-simplified", "ompl-rrtconnect+ours"
ALL = "all scenes"

def load_runs(path: str | Path) -> list[dict]:
    """Records of ``runs.jsonl`` or ``runs.jsonl.gz`` (gzipped, as large committed runs are kept), or of a
    folder holding one, else the ``runs.jsonl.partial`` of a killed run, whose last line may be cut short and
    is then skipped."""
    p = Path(path)
    if p.is_dir():
        p = next((p / name for name in ("runs.jsonl", "runs.jsonl.gz", "runs.jsonl.partial") if (p / name).is_file()),
                 p / "runs.jsonl")
    with (gzip.open(p, "rt") if p.suffix == ".gz" else p.open()) as fh:
        lines = [line for line in fh if line.strip()]
    out = []
    for i, line in enumerate(lines):
        try:
            out.append(json.loads(line))
        except ValueError:
            if i == len(lines) - 1 and p.name.endswith(".partial"):
                break  # the line the killed run was writing
            raise ValueError(f"{p}: line {i + 1} is not a JSON record") from None
    return out


def load_meta(folder: str | Path) -> dict:
    p = Path(folder) / "meta.json"
    return json.loads(p.read_text()) if p.is_file() else {}


def num(x) -> float | None:
    """``x`` as a float; ``None`` for a missing value or NaN."""
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def success(r: dict) -> bool:
    """Solved within budget and valid at every grid the benchmark checks (0.1 x and 0.25 x the resolution):
    a collision found at either grid is a failure."""
    return bool(r.get("solved")) and r.get("valid_independent") is True and r.get("valid_verify_grid") is not False


def run_time(r: dict) -> float:
    """The run's total time; a run that recorded none (crash, kill) counts as its whole budget."""
    t = num(r.get("time_total_s"))
    return float(r.get("time_limit_s") or 0.0) if t is None else t


def planners_in(records: Sequence[dict]) -> list[str]:
    seen: dict[str, None] = {}
    for r in records:
        seen.setdefault(r["planner"], None)
    return list(seen)


def scenes_in(records: Sequence[dict]) -> list[str]:
    seen: dict[str, None] = {}
    for r in records:
        seen.setdefault(r["scene"], None)
    return list(seen)


__all__ = ["ALL", "BASELINE", "IMPROVED", "OMPL_OURS", "OMPL_RAW", "OMPL_SIMPLIFIED", "load_meta", "load_runs", "num",
           "planners_in", "run_time", "scenes_in", "success"]
