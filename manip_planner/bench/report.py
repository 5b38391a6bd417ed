"""Benchmark reports: markdown tables, matplotlib plots, and a Planner Arena database.

Everything here reads the records of ``runs.jsonl`` (one dict per run) and
nothing else, so a report can be rebuilt from a committed results folder:
``python -m manip_planner.bench.report results/``.

Conventions (stated again in every report):

* Only runs on *valid* problems (start and goal both free) count; the others are listed apart.
* **success** = the planner says solved, within the budget, *and* the final path
  passes the independent finer check. **claimed** counts the planner's own word.
* Times are over all runs (a failure counts with the time it took, at most the budget);
  lengths, smoothness and clearance are over successful runs.
* Ratios are ratios of medians; "paired" ratios are the median over runs
  (same problem, same seed) of the per-run ratio.
"""

from __future__ import annotations

import json
import math
import sqlite3
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path

from manip_planner.atomic import atomic_path, write_text

IMPROVED, BASELINE = "apf-rrt-connect", "rrt-connect"
OMPL_RAW, OMPL_SIMPLIFIED, OMPL_OURS = "ompl-rrtconnect", "ompl-rrtconnect-simplified", "ompl-rrtconnect+ours"
ALL = "all scenes"


# ----------------------------------------------------------------------------- loading
def load_runs(path: str | Path) -> list[dict]:
    """Records of ``runs.jsonl`` (or of a folder holding one, else the ``runs.jsonl.partial`` of a
    killed run, whose last line may be cut short and is then skipped)."""
    p = Path(path)
    if p.is_dir():
        p = p / "runs.jsonl" if (p / "runs.jsonl").is_file() or not (p / "runs.jsonl.partial").is_file() \
            else p / "runs.jsonl.partial"
    with p.open() as fh:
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


# ----------------------------------------------------------------------------- statistics
def _num(x) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def median(xs: Iterable[float | None]) -> float | None:
    v = [x for x in (_num(x) for x in xs) if x is not None]
    return statistics.median(v) if v else None


def mean(xs: Iterable[float | None]) -> float | None:
    v = [x for x in (_num(x) for x in xs) if x is not None]
    return statistics.fmean(v) if v else None


def percentile(xs: Iterable[float | None], q: float) -> float | None:
    """The ``q``-th percentile (0-100), linear interpolation."""
    v = sorted(x for x in (_num(x) for x in xs) if x is not None)
    if not v:
        return None
    k = (len(v) - 1) * q / 100.0
    lo, hi = math.floor(k), math.ceil(k)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def success(r: dict) -> bool:
    """Solved within budget and valid at every grid the benchmark checks (0.1 x and 0.25 x the resolution):
    a collision found at either grid is a failure."""
    return bool(r.get("solved")) and r.get("valid_independent") is True and r.get("valid_verify_grid") is not False


def run_time(r: dict) -> float:
    """The run's total time; a run that recorded none (crash, kill) counts as its whole budget."""
    t = _num(r.get("time_total_s"))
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


def summarize(records: Sequence[dict]) -> dict[tuple[str, str], dict[str, object]]:
    """Aggregates per (scene, planner), plus (:data:`ALL`, planner) over every scene."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in records:
        groups[(r["scene"], r["planner"])].append(r)
        groups[(ALL, r["planner"])].append(r)
    out = {}
    for key, rs in groups.items():
        valid = [r for r in rs if r.get("problem_valid") is not False]  # unknown (a crash) counts as a failure
        ok = [r for r in valid if success(r)]
        n = len(valid)
        out[key] = {
            "runs": len(rs),
            "runs_valid": n,
            "runs_invalid_problem": len(rs) - n,
            "success": len(ok) / n if n else None,
            "success_verify_grid": sum(bool(r.get("solved")) and r.get("valid_verify_grid") is True for r in valid) / n
            if n else None,
            "claimed": sum(bool(r.get("solved")) for r in valid) / n if n else None,
            "invalid_paths": sum(bool(r.get("solved")) and (r.get("valid_independent") is False
                                                            or r.get("valid_verify_grid") is False) for r in valid),
            "crashes": sum(r.get("status") == "crash" for r in valid),
            "overruns": sum(r.get("status") == "overrun" for r in valid),
            "time_median": median(run_time(r) for r in valid),
            "time_mean": mean(run_time(r) for r in valid),
            "time_p95": percentile((run_time(r) for r in valid), 95),
            "time_plan_median": median(r.get("time_plan_s") for r in ok),
            "time_post_median": median(_post_time(r) for r in ok),
            "length_raw_median": median(r.get("length_raw") for r in ok),
            "length_final_median": median(r.get("length_final") for r in ok),
            "ee_length_final_median": median(r.get("ee_length_final") for r in ok),
            "smoothness_final_median": median(r.get("smoothness_final") for r in ok),
            "clearance_median": median(r.get("clearance_min_final") for r in ok),
            "clearance_exact_median": median(r.get("clearance_exact_final") for r in ok),
            "playback_touching": sum((r.get("playback_contact_steps") or 0) > 0 for r in ok),
            "playback_clearance_min": min((r["playback_clearance"] for r in ok if r.get("playback_clearance") is not None),
                                          default=None),
            "checks_median": median(r.get("state_checks") for r in valid if r.get("state_checks") is not None),
            "tree_nodes_median": median(r.get("tree_nodes") for r in valid if r.get("tree_nodes") is not None),
            "time_param_median": median(r.get("time_param_s") for r in ok),
        }
    return out


def _post_time(r: dict) -> float | None:
    """Seconds of post-processing (shortening + smoothing, or OMPL's simplifier); ``None`` if none ran."""
    parts = [_num(r.get(k)) for k in ("time_shorten_s", "time_smooth_s", "time_simplify_s")]
    parts = [p for p in parts if p is not None]
    return sum(parts) if parts else None


def _pairs(records: Sequence[dict], a: str, b: str, scene: str = ALL) -> list[tuple[dict, dict]]:
    """Runs of ``a`` and ``b`` on the same (problem, seed) that both succeeded."""
    by: dict[tuple, dict[str, dict]] = defaultdict(dict)
    for r in records:
        if scene == ALL or r["scene"] == scene:
            by[(r["problem"], r["seed"])][r["planner"]] = r
    return [(v[a], v[b]) for v in by.values() if a in v and b in v and success(v[a]) and success(v[b])]


def common_medians(records: Sequence[dict], a: str, b: str, key: str, scene: str = ALL):
    """Medians of ``key`` for ``a`` and ``b`` over the runs both succeeded on (so the two medians
    describe the same problems), and the number of such runs."""
    pairs = _pairs(records, a, b, scene)
    get = _post_time if key == "post" else (lambda r: _num(r.get(key)))
    return median(get(x) for x, _ in pairs), median(get(y) for _, y in pairs), len(pairs)


def _paired(records: Sequence[dict], a: str, b: str, key: str, scene: str = ALL) -> float | None:
    """Median over (problem, seed) of ``a[key] / b[key]``, on runs both planners solved validly."""
    by: dict[tuple, dict[str, dict]] = defaultdict(dict)
    for r in records:
        if scene != ALL and r["scene"] != scene:
            continue
        by[(r["problem"], r["seed"])][r["planner"]] = r
    ratios = []
    for runs in by.values():
        if a in runs and b in runs and success(runs[a]) and success(runs[b]):
            get = run_time if key == "time" else (_post_time if key == "post" else (lambda r: _num(r.get(key))))
            x, y = get(runs[a]), get(runs[b])
            if x is not None and y:
                ratios.append(x / y)
    return statistics.median(ratios) if ratios else None


def ratios(records: Sequence[dict], summary: dict, scene: str = ALL, improved: str = IMPROVED,
           baseline: str = BASELINE) -> list[tuple[str, float | None, float | None]]:
    """``(what, ratio of medians, paired median ratio)`` for the comparisons the issue asks for.

    Time medians are over all runs on valid problems (as in the tables); length and
    post-processing medians over the runs both planners succeeded on.
    """
    planners = set(planners_in(records))
    out = []

    def t(p: str, q: str):
        x, y = (summary.get((scene, p)) or {}).get("time_median"), (summary.get((scene, q)) or {}).get("time_median")
        return None if x is None or not y else x / y

    def c(p: str, q: str, key: str):
        x, y, _ = common_medians(records, p, q, key, scene)
        return None if x is None or not y else x / y

    if {improved, baseline} <= planners:
        out.append((f"time {improved} / {baseline}", t(improved, baseline),
                    _paired(records, improved, baseline, "time", scene)))
        out.append((f"final length {improved} / {baseline}", c(improved, baseline, "length_final"),
                    _paired(records, improved, baseline, "length_final", scene)))
    if {improved, OMPL_RAW} <= planners:
        out.append((f"time {improved} (all stages) / {OMPL_RAW} (plan only)", t(improved, OMPL_RAW),
                    _paired(records, improved, OMPL_RAW, "time", scene)))
    if {improved, OMPL_SIMPLIFIED} <= planners:
        out.append((f"time {improved} / {OMPL_SIMPLIFIED}", t(improved, OMPL_SIMPLIFIED),
                    _paired(records, improved, OMPL_SIMPLIFIED, "time", scene)))
        out.append((f"final length {improved} / {OMPL_SIMPLIFIED}", c(improved, OMPL_SIMPLIFIED, "length_final"),
                    _paired(records, improved, OMPL_SIMPLIFIED, "length_final", scene)))
    if {OMPL_OURS, OMPL_SIMPLIFIED} <= planners:
        out.append(("post-processing time, ours / OMPL simplifier (same raw paths)", c(OMPL_OURS, OMPL_SIMPLIFIED, "post"),
                    _paired(records, OMPL_OURS, OMPL_SIMPLIFIED, "post", scene)))
        out.append(("final length, ours / OMPL simplifier (same raw paths)",
                    c(OMPL_OURS, OMPL_SIMPLIFIED, "length_final"),
                    _paired(records, OMPL_OURS, OMPL_SIMPLIFIED, "length_final", scene)))
    return out


def targets(records: Sequence[dict], summary: dict, meta: dict | None = None, improved: str = IMPROVED,
            baseline: str = BASELINE, include_run: bool = True) -> list[tuple[str, str, bool | None]]:
    """The issue's targets: ``(target, measured, met)``; ``met`` is ``None`` when the run cannot tell."""
    def s(p, k):
        v = summary.get((ALL, p))
        return None if v is None else v.get(k)

    out: list[tuple[str, str, bool | None]] = []
    limit = records[0].get("time_limit_s") if records else None
    sr, sg, sc = s(improved, "success"), s(improved, "success_verify_grid"), s(improved, "claimed")
    out.append((f"{improved} solves >= 99% of valid problems within {limit:g} s" if limit else "success >= 99%",
                "n/a" if sr is None else
                f"{100 * sr:.1f}% with paths valid at the 0.1x check ({_pct(sg)} at 0.25x; {_pct(sc)} claimed)",
                None if sr is None else sr >= 0.99))
    a, b = s(improved, "time_median"), s(OMPL_RAW, "time_median")
    out.append((f"median total time of {improved} <= median time of {OMPL_RAW} (no simplification)",
                "n/a" if a is None or b is None else f"{1e3 * a:.1f} ms vs {1e3 * b:.1f} ms (ratio {a / b:.2f})",
                None if a is None or b is None else a <= b))
    a, b, n = common_medians(records, improved, OMPL_SIMPLIFIED, "length_final")
    out.append((f"median final length of {improved} >= 10% shorter than {OMPL_SIMPLIFIED}",
                "n/a" if a is None or b is None else
                f"{a:.3f} vs {b:.3f} on the {n} runs both solved validly ({100 * (1 - a / b):+.1f}% shorter)",
                None if a is None or b is None else a <= 0.9 * b))
    ta, tb = s(improved, "time_median"), s(baseline, "time_median")
    la, lb, _ = common_medians(records, improved, baseline, "length_final")
    if None in (ta, tb, la, lb):
        out.append((f"{improved} beats {baseline} on median time or final length", "n/a", None))
    else:
        out.append((f"{improved} beats {baseline} on median time or final length",
                    f"time {1e3 * ta:.1f} vs {1e3 * tb:.1f} ms; length {la:.3f} vs {lb:.3f}", ta < tb or la < lb))
    if include_run and meta and meta.get("wall_time_s") is not None:
        n = meta.get("problems", 0) * meta.get("seeds", 1)
        k = len(meta.get("planners", []))
        wall = float(meta["wall_time_s"])
        size_ok = n >= 700 and k >= 3
        out.append((f"a run of 700 problems x 1 seed x 3 planners takes < 15 min on 2 cores",
                    f"this run: {n} problem-seeds x {k} planners on {meta.get('workers')} workers in {wall / 60:.1f} min",
                    (wall < 900) if size_ok else None))
    return out


# ----------------------------------------------------------------------------- markdown
def _ms(x) -> str:
    return "-" if x is None else f"{1e3 * x:.1f}"


def _f(x, d: int = 2) -> str:
    return "-" if x is None else f"{x:.{d}f}"


def _mm(x) -> str:
    return "-" if x is None else f"{1000 * x:.2f}"


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def _int(x) -> str:
    return "-" if x is None else f"{x:.0f}"


TABLE_HEADER = (
    "| planner | runs | success | success @0.25x | claimed | invalid paths | median time (ms) | mean time (ms) | p95 time (ms) "
    "| median plan (ms) | median post (ms) | median raw length | median final length | median EE length "
    "| median turning (rad) | median clearance | median checks | median tree nodes "
    "| median exact clearance (mm) | playbacks touching | min playback clearance (mm) |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def scene_table(summary: dict, scene: str, planners: Sequence[str]) -> str:
    rows = [TABLE_HEADER]
    for p in planners:
        s = summary.get((scene, p))
        if s is None:
            continue
        rows.append(
            f"| {p} | {s['runs_valid']} | {_pct(s['success'])} | {_pct(s.get('success_verify_grid'))} "
            f"| {_pct(s['claimed'])} | {s['invalid_paths']} "
            f"| {_ms(s['time_median'])} | {_ms(s['time_mean'])} | {_ms(s['time_p95'])} "
            f"| {_ms(s['time_plan_median'])} | {_ms(s['time_post_median'])} "
            f"| {_f(s['length_raw_median'])} | {_f(s['length_final_median'])} | {_f(s['ee_length_final_median'])} "
            f"| {_f(s['smoothness_final_median'])} | {_f(s['clearance_median'], 3)} | {_int(s['checks_median'])} "
            f"| {_int(s['tree_nodes_median'])} "
            f"| {_mm(s.get('clearance_exact_median'))} | {s.get('playback_touching', '-')} "
            f"| {_mm(s.get('playback_clearance_min'))} |"
        )
    return "\n".join(rows)


def glance_table(summary: dict, scenes: Sequence[str], planners: Sequence[str]) -> str:
    """One row per scene: success and median time of every planner."""
    head = "| scene | " + " | ".join(planners) + " |"
    rows = [head, "|---|" + "---|" * len(planners)]
    for scene in list(scenes) + [ALL]:
        cells = []
        for p in planners:
            s = summary.get((scene, p))
            cells.append("-" if s is None or not s["runs_valid"] else f"{_pct(s['success'])}, {_ms(s['time_median'])} ms")
        rows.append(f"| {scene} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def ratio_table(rows: Sequence[tuple[str, float | None, float | None]]) -> str:
    if not rows:
        return ""
    out = ["| comparison | ratio of medians | paired median ratio |", "|---|---|---|"]
    out += [f"| {what} | {_f(a)} | {_f(b)} |" for what, a, b in rows]
    return "\n".join(out)


def roles_in(records: Sequence[dict], roles: Sequence[tuple[str, str]] | None = None) -> list[tuple[str, str]]:
    """(improved, baseline) pairs to report: the given ones, else the defaults plus every tuned
    ``apf-rrt-connect(...)`` variant against the matching ``rrt-connect(...)`` variant (or the default)."""
    names = planners_in(records)
    if roles:
        return [r for r in roles if r[0] in names]
    out = [(IMPROVED, BASELINE)] if IMPROVED in names else []
    for n in names:
        if n.startswith(IMPROVED + "("):
            twin = BASELINE + n[len(IMPROVED):]
            step = [x for x in names if x.startswith(BASELINE + "(")]
            out.append((n, twin if twin in names else (step[0] if len(step) == 1 else BASELINE)))
    return out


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
            f"{meta.get('seeds')} seeds; budget {meta.get('time_limit_s')} s per run; {meta.get('workers')} workers",
            f"- machine: {m.get('cpu')}, {m.get('cores')} cores, Python {m.get('python')}, {m.get('platform')}",
            f"- versions: " + ", ".join(f"{k} {v}" for k, v in (meta.get("versions") or {}).items() if v),
            f"- git: {(meta.get('git') or {}).get('commit')}{' (dirty)' if (meta.get('git') or {}).get('dirty') else ''}; "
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


# ----------------------------------------------------------------------------- plots
def plots(records: Sequence[dict], folder: str | Path) -> list[Path]:
    """Box plots of time and final length per scene and planner, and success against the time budget."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    planners = planners_in(records)
    scenes = scenes_in(records)
    valid = [r for r in records if r.get("problem_valid") is not False]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    written = []
    for metric, label, fname, log in (
        ("time", "total time per run (s)", "time_boxplot.png", True),
        ("length_final", "final path length (joint space)", "length_boxplot.png", False),
    ):
        ncol = min(4, max(1, len(scenes)))
        nrow = math.ceil(len(scenes) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol + 1, 3.0 * nrow + 0.6), squeeze=False)
        for ax, scene in zip(axes.flat, scenes):
            data = []
            for p in planners:
                rs = [r for r in valid if r["scene"] == scene and r["planner"] == p]
                if metric == "time":
                    data.append([run_time(r) for r in rs] or [float("nan")])
                else:
                    data.append([r["length_final"] for r in rs if success(r) and r.get("length_final") is not None]
                                or [float("nan")])
            ax.set_title(scene, fontsize=9)
            if all(all(math.isnan(x) for x in d) for d in data):
                ax.text(0.5, 0.5, "no valid runs", ha="center", va="center", transform=ax.transAxes, fontsize=8)
                ax.set_xticks([])
                continue
            if log:
                data = [[max(x, 1e-6) for x in d] for d in data]
            bp = ax.boxplot(data, patch_artist=True, showfliers=True, flierprops={"markersize": 2})
            for patch, c in zip(bp["boxes"], colors * 4):
                patch.set_facecolor(c)
                patch.set_alpha(0.6)
            ax.set_title(scene, fontsize=9)
            ax.set_xticks(range(1, len(planners) + 1), [str(i + 1) for i in range(len(planners))], fontsize=8)
            if log:
                ax.set_yscale("log")
            ax.tick_params(axis="y", labelsize=7)
        for ax in list(axes.flat)[len(scenes):]:
            ax.axis("off")
        handles = [plt.Rectangle((0, 0), 1, 1, color=c, alpha=0.6) for c in (colors * 4)[: len(planners)]]
        fig.legend(handles, [f"{i + 1}: {p}" for i, p in enumerate(planners)], loc="lower center",
                   ncol=min(3, len(planners)), fontsize=8, frameon=False)
        fig.suptitle(label, fontsize=10)
        fig.tight_layout(rect=(0, 0.06 + 0.03 * math.ceil(len(planners) / 3), 1, 0.96))
        path = folder / fname
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    limit = max((float(r.get("time_limit_s") or 0) for r in records), default=1.0) or 1.0
    lo = max(1e-4, min((run_time(r) for r in valid if success(r)), default=limit / 100) / 2)
    import numpy as np

    grid = np.geomspace(lo, limit, 200)
    for p, c in zip(planners, colors * 4):
        rs = [r for r in valid if r["planner"] == p]
        if not rs:
            continue
        t = np.sort([run_time(r) for r in rs if success(r)])
        frac = np.searchsorted(t, grid, side="right") / len(rs)
        ax.plot(grid, 100 * frac, label=p, color=c)
    ax.set_xscale("log")
    ax.set_xlabel("time budget (s)")
    ax.set_ylabel("valid problems solved (%)")
    ax.set_title("success against time budget (all scenes)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = folder / "success_vs_budget.png"
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    written.append(path)
    return written


# ----------------------------------------------------------------------------- Planner Arena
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


# ----------------------------------------------------------------------------- all together
def write_report(folder: str | Path, records: Sequence[dict] | None = None, meta: dict | None = None,
                 title: str = "Benchmark report") -> dict[str, Path]:
    """Write ``report.md``, ``plots/*.png``, ``summary.json`` and ``benchmark.db`` into ``folder``."""
    folder = Path(folder)
    records = load_runs(folder) if records is None else list(records)
    meta = load_meta(folder) if meta is None else meta
    if not records:
        raise ValueError(f"no runs to report in {folder}")
    written = {}
    pngs = plots(records, folder / "plots")
    roles = roles_in(records)
    md = markdown(records, meta, [str(p.relative_to(folder)) for p in pngs], title, roles)
    write_text(folder / "report.md", md + "\n")
    written["report"] = folder / "report.md"
    summary = summarize(records)
    doc = {
        "summary": [{"scene": k[0], "planner": k[1], **v} for k, v in summary.items()],
        "ratios": {scene: [{"comparison": w, "ratio_of_medians": a, "paired_median_ratio": b}
                           for imp, base in roles for w, a, b in ratios(records, summary, scene, imp, base)]
                   for scene in [ALL] + scenes_in(records)},
        "targets": [{"target": t, "measured": m, "met": ok}
                    for i, (imp, base) in enumerate(roles)
                    for t, m, ok in targets(records, summary, meta, imp, base, include_run=(i == 0))],
    }
    write_text(folder / "summary.json", json.dumps(doc, indent=1) + "\n")
    written["summary"] = folder / "summary.json"
    written["database"] = planner_arena(records, folder / "benchmark.db", meta)
    for p in pngs:
        written[p.stem] = p
    return written


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m manip_planner.bench.report",
                                 description="Rebuild the report of a benchmark results folder.")
    ap.add_argument("folder", type=Path)
    args = ap.parse_args(argv)
    try:
        written = write_report(args.folder)
    except (OSError, ValueError) as exc:  # no runs, an unreadable folder, a malformed record
        print(f"{ap.prog}: error: {exc}", file=__import__("sys").stderr)
        return 2
    for name, p in written.items():
        print(f"{name}: {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = [
    "load_runs",
    "markdown",
    "planner_arena",
    "plots",
    "ratios",
    "summarize",
    "targets",
    "write_report",
]
