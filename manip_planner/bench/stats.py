"""Benchmark statistics: medians and percentiles, aggregates per scene and planner, ratios, the issue's targets.

Ratios are ratios of medians; "paired" ratios are the median over runs (same problem,
same seed) of the per-run ratio. Everything reads records (:mod:`manip_planner.bench.records`).
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence

from manip_planner.bench.records import (
    ALL,
    BASELINE,
    IMPROVED,
    OMPL_OURS,
    OMPL_RAW,
    OMPL_SIMPLIFIED,
    num,
    planners_in,
    run_time,
    success,
)


def planner_by_spec(names: Sequence[str], wanted: str) -> str | None:
    """The one planner of ``names`` (record labels) whose spec matches ``wanted``: the same label, else the same
    kind and OMPL validator (default ``ompl``) with every setting ``wanted`` gives (``ompl-rrtconnect`` finds
    ``ompl-rrtconnect(range=0.6)``); ``None`` when none or more than one does."""
    if wanted in names:
        return wanted
    from manip_planner.errors import ManipPlannerError
    from manip_planner.planners.spec import parse_planner

    try:
        want = parse_planner(wanted)
    except ManipPlannerError:
        return None
    given = dict(want.settings)
    found = []
    for n in names:
        try:
            spec = parse_planner(n)
        except ManipPlannerError:
            continue
        have = dict(spec.settings)
        if (spec.kind == want.kind and have.get("validator", "ompl") == given.get("validator", "ompl")
                and all(have.get(k) == v for k, v in given.items() if k != "validator")):
            found.append(n)
    return found[0] if len(found) == 1 else None


def median(xs: Iterable[float | None]) -> float | None:
    v = [x for x in (num(x) for x in xs) if x is not None]
    return statistics.median(v) if v else None


def mean(xs: Iterable[float | None]) -> float | None:
    v = [x for x in (num(x) for x in xs) if x is not None]
    return statistics.fmean(v) if v else None


def percentile(xs: Iterable[float | None], q: float) -> float | None:
    """The ``q``-th percentile (0-100), linear interpolation."""
    v = sorted(x for x in (num(x) for x in xs) if x is not None)
    if not v:
        return None
    k = (len(v) - 1) * q / 100.0
    lo, hi = math.floor(k), math.ceil(k)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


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
            if n
            else None,
            "claimed": sum(bool(r.get("solved")) for r in valid) / n if n else None,
            "invalid_paths": sum(
                bool(r.get("solved")) and (r.get("valid_independent") is False or r.get("valid_verify_grid") is False)
                for r in valid
            ),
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
            "clearance_lower_bound_median": median(r.get("clearance_lower_bound_final") for r in ok),
            "playback_touching": sum((r.get("playback_contact_steps") or 0) > 0 for r in ok),
            # runs whose certified path failed solve's fine re-check (a soundness failure; None: not recorded)
            "verification_fallbacks": (
                sum(bool(r.get("verification_fallbacks")) for r in rs)
                if any("verification_fallbacks" in r for r in rs)
                else None
            ),
            "playback_clearance_min": min(
                (r["playback_clearance"] for r in ok if r.get("playback_clearance") is not None), default=None
            ),
            "checks_median": median(r.get("state_checks") for r in valid if r.get("state_checks") is not None),
            "tree_nodes_median": median(r.get("tree_nodes") for r in valid if r.get("tree_nodes") is not None),
            "time_param_median": median(r.get("time_param_s") for r in ok),
            "time_param_p95": percentile((r.get("time_param_s") for r in ok if r.get("time_param_s") is not None), 95),
            "trajectory_check_median": median(r.get("trajectory_check_s") for r in ok),
            "trajectory_s_per_rad_median": median(r.get("trajectory_s_per_rad") for r in ok),
            "trajectory_s_per_rad_max": max(
                (r["trajectory_s_per_rad"] for r in ok if r.get("trajectory_s_per_rad") is not None), default=None
            ),
            "trajectory_unproven": sum(r.get("trajectory_proven") is False for r in ok),
            "trajectory_clearance_bound_min": min(
                (r["trajectory_clearance_bound_m"] for r in ok if r.get("trajectory_proven") is True), default=None
            ),
            "trajectory_clearance_1khz_min": min(
                (r["trajectory_clearance_1khz"] for r in ok if r.get("trajectory_clearance_1khz") is not None),
                default=None,
            ),
        }
    return out


def _post_time(r: dict) -> float | None:
    """Seconds of post-processing (shortening + smoothing, or OMPL's simplifier); ``None`` if none ran."""
    parts = [num(r.get(k)) for k in ("time_shorten_s", "time_smooth_s", "time_simplify_s")]
    ran = [p for p in parts if p is not None]
    return sum(ran) if ran else None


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
    get = _post_time if key == "post" else (lambda r: num(r.get(key)))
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
            get = run_time if key == "time" else (_post_time if key == "post" else (lambda r: num(r.get(key))))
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
    names = planners_in(records)
    planners = set(names)
    ompl_raw, ompl_simplified, ompl_ours = (planner_by_spec(names, p) or p
                                            for p in (OMPL_RAW, OMPL_SIMPLIFIED, OMPL_OURS))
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
    if {improved, ompl_raw} <= planners:
        out.append((f"time {improved} (all stages) / {ompl_raw} (plan only)", t(improved, ompl_raw),
                    _paired(records, improved, ompl_raw, "time", scene)))
    if {improved, ompl_simplified} <= planners:
        out.append((f"time {improved} / {ompl_simplified}", t(improved, ompl_simplified),
                    _paired(records, improved, ompl_simplified, "time", scene)))
        out.append((f"final length {improved} / {ompl_simplified}", c(improved, ompl_simplified, "length_final"),
                    _paired(records, improved, ompl_simplified, "length_final", scene)))
    if {ompl_ours, ompl_simplified} <= planners:
        out.append(
            (
                "post-processing time, ours / OMPL simplifier (same raw paths)",
                c(ompl_ours, ompl_simplified, "post"),
                _paired(records, ompl_ours, ompl_simplified, "post", scene),
            )
        )
        out.append(("final length, ours / OMPL simplifier (same raw paths)",
                    c(ompl_ours, ompl_simplified, "length_final"),
                    _paired(records, ompl_ours, ompl_simplified, "length_final", scene)))
    return out


def targets(records: Sequence[dict], summary: dict, meta: dict | None = None, improved: str = IMPROVED,
            baseline: str = BASELINE, include_run: bool = True) -> list[tuple[str, str, bool | None]]:
    """The issue's targets: ``(target, measured, met)``; ``met`` is ``None`` when the run cannot tell."""
    def s(p, k):
        v = summary.get((ALL, p))
        return None if v is None else v.get(k)

    out: list[tuple[str, str, bool | None]] = []
    names = planners_in(records)
    ompl_raw = planner_by_spec(names, OMPL_RAW) or OMPL_RAW
    ompl_simplified = planner_by_spec(names, OMPL_SIMPLIFIED) or OMPL_SIMPLIFIED
    limit = records[0].get("time_limit_s") if records else None
    sr, sg, sc = s(improved, "success"), s(improved, "success_verify_grid"), s(improved, "claimed")
    out.append((f"{improved} solves >= 99% of valid problems within {limit:g} s" if limit else "success >= 99%",
                "n/a" if sr is None else
                f"{100 * sr:.1f}% with paths valid at the 0.1x check ({pct(sg)} at 0.25x; {pct(sc)} claimed)",
                None if sr is None else sr >= 0.99))
    a, b = s(improved, "time_median"), s(ompl_raw, "time_median")
    out.append((f"median total time of {improved} <= median time of {ompl_raw} (no simplification)",
                "n/a" if a is None or b is None else f"{1e3 * a:.1f} ms vs {1e3 * b:.1f} ms (ratio {a / b:.2f})",
                None if a is None or b is None else a <= b))
    a, b, n = common_medians(records, improved, ompl_simplified, "length_final")
    out.append((f"median final length of {improved} >= 10% shorter than {ompl_simplified}",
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
        out.append(
            (
                "a run of 700 problems x 1 seed x 3 planners takes < 15 min on 2 cores",
                f"this run: {n} problem-seeds x {k} planners on {meta.get('workers')} workers in {wall / 60:.1f} min",
                (wall < 900) if size_ok else None,
            )
        )
    return out


def pct(x) -> str:
    """A fraction as a percentage with one decimal ("-" for none)."""
    return "-" if x is None else f"{100 * x:.1f}%"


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


__all__ = [
    "common_medians",
    "mean",
    "median",
    "pct",
    "percentile",
    "planner_by_spec",
    "ratios",
    "roles_in",
    "summarize",
    "targets",
]
