"""The Planner Arena (plannerarena.org) SQLite database of a benchmark: one experiment per scene."""

from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from pathlib import Path

from manip_planner.atomic import atomic_path
from manip_planner.bench.records import planners_in, run_time, scenes_in

#: Run properties written to the Planner Arena database: column, type, record key.
ARENA_COLUMNS = (
    ("time", "REAL", "time_total_s"),
    ("solved", "BOOLEAN", "solved"),
    ("correct_solution", "BOOLEAN", "valid_independent"),
    ("solution_length", "REAL", "length_final"),
    ("raw_solution_length", "REAL", "length_raw"),
    ("ee_solution_length", "REAL", "ee_length_final"),
    ("solution_smoothness", "REAL", "smoothness_final"),
    ("solution_clearance", "REAL", "clearance_min_final"),
    ("plan_time", "REAL", "time_plan_s"),
    ("shorten_time", "REAL", "time_shorten_s"),
    ("smooth_time", "REAL", "time_smooth_s"),
    ("simplification_time", "REAL", "time_simplify_s"),
    ("time_parameterisation_time", "REAL", "time_param_s"),
    ("state_checks", "INTEGER", "state_checks"),
    ("motion_checks", "INTEGER", "motion_checks"),
    ("graph_states", "INTEGER", "tree_nodes"),
    ("iterations", "INTEGER", "iterations"),
    ("seed", "INTEGER", "run_seed"),
    ("problem", "VARCHAR(128)", "problem"),
)
STATUS_ENUM = ("solved", "timeout", "invalid_start", "invalid_goal", "iteration_limit", "check_limit", "cancelled",
               "verification_failed", "overrun", "crash")


def planner_arena(records: Sequence[dict], path: str | Path, meta: dict | None = None) -> Path:
    """Write a Planner Arena (plannerarena.org) SQLite database: one experiment per scene."""
    meta = meta or {}
    path = Path(path)
    with atomic_path(path, suffix=".db") as tmp:
        _write_arena(records, tmp, meta)
    return path


def _write_arena(records: Sequence[dict], path: Path, meta: dict) -> None:
    path.unlink()  # sqlite3 creates the file itself
    con = sqlite3.connect(path)
    c = con.cursor()
    cols = ", ".join(f"{name} {kind}" for name, kind, _ in ARENA_COLUMNS)
    c.executescript(f"""
        CREATE TABLE experiments (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512), totaltime REAL,
            timelimit REAL, memorylimit REAL, runcount INTEGER, version VARCHAR(128), hostname VARCHAR(1024),
            cpuinfo TEXT, date DATETIME, seed VARCHAR(24), setup TEXT);
        CREATE TABLE plannerConfigs (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL, settings TEXT);
        CREATE TABLE enums (name VARCHAR(512), value INTEGER, description TEXT, PRIMARY KEY (name, value));
        CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
            status ENUM, {cols},
            FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
            FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
        CREATE TABLE progress (runid INTEGER, time REAL, PRIMARY KEY (runid, time),
            FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
    """)
    for i, s in enumerate(STATUS_ENUM):
        c.execute("INSERT INTO enums VALUES (?, ?, ?)", ("status", i, s))
    planner_ids = {}
    for p in planners_in(records):
        c.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)", (p, ""))
        planner_ids[p] = c.lastrowid
    machine = meta.get("machine", {})
    version = f"manip_planner {(meta.get('versions') or {}).get('manip_planner') or ''}".strip()
    for scene in scenes_in(records):
        rs = [r for r in records if r["scene"] == scene]
        c.execute(
            "INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, version, hostname, cpuinfo,"
            " date, seed, setup) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (scene, sum(run_time(r) for r in rs), rs[0].get("time_limit_s"), 0.0,
             max(1, len({(r['problem'], r['seed']) for r in rs})), version, machine.get("platform", ""),
             machine.get("cpu", ""), meta.get("started", ""), str(meta.get("base_seed", 0)),
             meta.get("command") or ""),
        )
        eid = c.lastrowid
        names = ", ".join(name for name, _, _ in ARENA_COLUMNS)
        marks = ", ".join("?" for _ in ARENA_COLUMNS)
        for r in rs:
            status = r.get("status")
            code = STATUS_ENUM.index(status) if status in STATUS_ENUM else None
            values = []
            for _, kind, key in ARENA_COLUMNS:
                v = r.get(key)
                if kind == "BOOLEAN" and v is not None:
                    v = int(bool(v))
                values.append(v)
            c.execute(f"INSERT INTO runs (experimentid, plannerid, status, {names}) VALUES (?, ?, ?, {marks})",
                      (eid, planner_ids[r["planner"]], code, *values))
    con.commit()
    con.close()


__all__ = ["ARENA_COLUMNS", "STATUS_ENUM", "planner_arena"]
