"""The markdown benchmark report: the per-scene tables, the at-a-glance table, ratio tables, the whole report.

The columns of the per-scene tables are :data:`COLUMNS` (a header and a cell function of a
:func:`~manip_planner.bench.stats.summarize` entry); a new column is one more entry.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from manip_planner.bench.records import ALL, BASELINE, IMPROVED, planners_in, scenes_in
from manip_planner.bench.stats import median, pct, ratios, roles_in, summarize, targets


def _ms(x) -> str:
    return "-" if x is None else f"{1e3 * x:.1f}"


def _mm(x) -> str:
    return "-" if x is None else f"{1000 * x:.2f}"


def _f(x, d: int = 2) -> str:
    return "-" if x is None else f"{x:.{d}f}"



def _int(x) -> str:
    return "-" if x is None else f"{x:.0f}"


#: Columns of a per-scene table after the planner: (header, cell of a summary entry).
COLUMNS: list[tuple[str, Callable[[dict], str]]] = [
    ("runs", lambda s: f"{s['runs_valid']}"),
    ("success", lambda s: pct(s["success"])),
    ("success @0.25x", lambda s: pct(s.get("success_verify_grid"))),
    ("claimed", lambda s: pct(s["claimed"])),
    ("invalid paths", lambda s: f"{s['invalid_paths']}"),
    ("verification fallbacks", lambda s: _int(s.get("verification_fallbacks"))),
    ("median time (ms)", lambda s: _ms(s["time_median"])),
    ("mean time (ms)", lambda s: _ms(s["time_mean"])),
    ("p95 time (ms)", lambda s: _ms(s["time_p95"])),
    ("median plan (ms)", lambda s: _ms(s["time_plan_median"])),
    ("median post (ms)", lambda s: _ms(s["time_post_median"])),
    ("median raw length", lambda s: _f(s["length_raw_median"])),
    ("median final length", lambda s: _f(s["length_final_median"])),
    ("median EE length", lambda s: _f(s["ee_length_final_median"])),
    ("median turning (rad)", lambda s: _f(s["smoothness_final_median"])),
    ("median clearance", lambda s: _f(s["clearance_median"], 3)),
    ("median checks", lambda s: _int(s["checks_median"])),
    ("median tree nodes", lambda s: _int(s["tree_nodes_median"])),
    ("median sampled clearance (mm, upper bound)", lambda s: _mm(s.get("clearance_exact_median"))),
    ("median clearance lower bound (mm)", lambda s: _mm(s.get("clearance_lower_bound_median"))),
    ("playbacks touching", lambda s: str(s.get("playback_touching", "-"))),
    ("min playback clearance (mm)", lambda s: _mm(s.get("playback_clearance_min"))),
    ("median timing (ms)", lambda s: _ms(s.get("time_param_median"))),
    ("p95 timing (ms)", lambda s: _ms(s.get("time_param_p95"))),
    ("median trajectory proof (ms)", lambda s: _ms(s.get("trajectory_check_median"))),
    ("median s/rad", lambda s: _f(s.get("trajectory_s_per_rad_median"), 3)),
    ("max s/rad", lambda s: _f(s.get("trajectory_s_per_rad_max"), 3)),
    ("unproven trajectories", lambda s: str(s.get("trajectory_unproven", "-"))),
    ("trajectory clearance bound (mm)", lambda s: _mm(s.get("trajectory_clearance_bound_min"))),
    ("min trajectory clearance at 1 kHz (mm)", lambda s: _mm(s.get("trajectory_clearance_1khz_min"))),
]


def table_header() -> str:
    """The header and rule lines of a per-scene table."""
    return ("| planner | " + " | ".join(h for h, _ in COLUMNS) + " |\n"
            + "|---|" + "---|" * len(COLUMNS))


def scene_table(summary: dict, scene: str, planners: Sequence[str]) -> str:
    rows = [table_header()]
    for p in planners:
        s = summary.get((scene, p))
        if s is None:
            continue
        rows.append(f"| {p} | " + " | ".join(cell(s) for _, cell in COLUMNS) + " |")
    return "\n".join(rows)


def glance_table(summary: dict, scenes: Sequence[str], planners: Sequence[str]) -> str:
    """One row per scene: success and median time of every planner."""
    head = "| scene | " + " | ".join(planners) + " |"
    rows = [head, "|---|" + "---|" * len(planners)]
    for scene in list(scenes) + [ALL]:
        cells = []
        for p in planners:
            s = summary.get((scene, p))
            cells.append("-" if s is None or not s["runs_valid"]
                         else f"{pct(s['success'])}, {_ms(s['time_median'])} ms")
        rows.append(f"| {scene} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def ratio_table(rows: Sequence[tuple[str, float | None, float | None]]) -> str:
    if not rows:
        return ""
    out = ["| comparison | ratio of medians | paired median ratio |", "|---|---|---|"]
    out += [f"| {what} | {_f(a)} | {_f(b)} |" for what, a, b in rows]
    return "\n".join(out)


def markdown(records: Sequence[dict], meta: dict | None = None, plots: Sequence[str] = (),
             title: str = "Benchmark report", roles: Sequence[tuple[str, str]] | None = None) -> str:
    """The full report: conventions, targets, the overall table and ratios, then one table per scene.

    ``roles``: the (improved, baseline) pairs whose targets and ratios are shown (see :func:`roles_in`).
    """
    roles = roles_in(records, roles) or [(IMPROVED, BASELINE)]
    meta = meta or {}
    summary = summarize(records)
    planners = planners_in(records)
    scenes = scenes_in(records)
    lines = [f"# {title}", ""]
    if meta:
        m = meta.get("machine", {})
        lines += [
            f"- command: `{meta.get('command') or '(API call)'}`",
            f"- planners: {', '.join(meta.get('planners', planners))}; {meta.get('problems')} problems x "
            f"{meta.get('seeds')} seeds; budget {meta.get('time_limit_s')} s per run; {meta.get('workers')} workers"
            + (f" ({meta['engine']} engine)" if meta.get("engine") else ""),
            f"- machine: {m.get('cpu')}, {m.get('cores')} cores, Python {m.get('python')}, {m.get('platform')}",
            "- versions: " + ", ".join(f"{k} {v}" for k, v in (meta.get("versions") or {}).items() if v),
            f"- git: {(meta.get('git') or {}).get('commit')}"
            f"{' (dirty)' if (meta.get('git') or {}).get('dirty') else ''}; "
            f"started {meta.get('started')}; wall time {meta.get('wall_time_s')} s; load average (1, 5, 15 min) "
            f"{meta.get('load_average_start')} at the start, {meta.get('load_average_end')} at the end",
            "",
        ]
    invalid = sorted({r["problem"] for r in records if r.get("problem_valid") is False})
    lines += [
        "Success = solved within the budget and the final path passes the independent check at "
        f"{_indep(records)} x the planners' resolution; success @0.25x = the same with the check at 0.25 x "
        "(the project's own verification grid); claimed = the planner's own word; invalid paths = claimed "
        "but failing the finer check. Times are over all runs on "
        "valid problems (failures count with their time); lengths (joint space, space units), end-effector (EE) "
        "length, turning angle and clearance are medians over successful runs. post = shortening + smoothing, "
        "or OMPL's simplifier. Ratios < 1 favour the first planner.",
        "",
        f"Invalid problems (start or goal in collision or outside the joint limits; excluded): {len(invalid)}"
        + (f" ({', '.join(invalid[:12])}{' ...' if len(invalid) > 12 else ''})" if invalid else ""),
        "",
        "## Targets",
        "",
        "| target | measured | met |",
        "|---|---|---|",
    ]
    for i, (improved, baseline) in enumerate(roles):
        for what, measured, met in targets(records, summary, meta, improved, baseline, include_run=(i == 0)):
            lines.append(f"| {what} | {measured} | {'n/a' if met is None else ('yes' if met else '**no**')} |")
    lines += ["", f"## Overall ({len(scenes)} scenes)", "", scene_table(summary, ALL, planners), ""]
    for improved, baseline in roles:
        rt = ratio_table(ratios(records, summary, ALL, improved, baseline))
        if rt:
            lines += [rt, ""]
    lines += ["## Per scene at a glance (success, median time)", "", glance_table(summary, scenes, planners), ""]
    for p in plots:
        lines += [f"![{Path(p).stem}]({p})", ""]
    for scene in scenes:
        lines += [f"## {scene}", "", scene_table(summary, scene, planners), ""]
        for improved, baseline in roles:
            rt = ratio_table(ratios(records, summary, scene, improved, baseline))
            if rt:
                lines += [rt, ""]
    return "\n".join(lines)


def _indep(records: Sequence[dict]) -> str:
    f = median(r["independent_resolution"] / r["resolution"] for r in records
               if r.get("independent_resolution") and r.get("resolution"))
    return "a finer resolution" if f is None else f"{f:g}"


__all__ = ["COLUMNS", "glance_table", "markdown", "ratio_table", "scene_table", "table_header"]
