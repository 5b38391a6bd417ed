"""The reproduction of Zhu et al.'s 2D study: four cases, both planners, N runs each.

Each run is a full query (plan, Dijkstra shortening, B-spline smoothing,
verification) with its own seed; the baseline and the improved planner run
interleaved on the same seeds so that machine noise hits both alike.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from manip_planner.errors import check_positive
from manip_planner.planners import APFSteering, Attraction, RRTConnect, StraightSteering
from manip_planner.query.budget import Budget, CancelToken
from manip_planner.query.result import PlanResult, Status
from manip_planner.query.solve import solve
from manip_planner.spaces.base import APFParams
from manip_planner.spaces.maze2d import Maze2D, load_maze


@dataclass(frozen=True)
class MazeCase:
    """One case of the study: endpoints (map units) and the APF gains (C, K, R)."""

    number: int
    start: tuple[float, float]
    goal: tuple[float, float]
    apf: APFParams


#: The four cases of the original report.
CASES: tuple[MazeCase, ...] = (
    MazeCase(1, (2.0, 2.0), (48.0, 24.0), APFParams(150.0, 80.0, 20.0)),
    MazeCase(2, (2.0, 2.0), (48.0, 24.0), APFParams(300.0, 50.0, 10.0)),
    MazeCase(3, (24.0, 5.0), (4.0, 24.0), APFParams(150.0, 80.0, 20.0)),
    MazeCase(4, (24.0, 5.0), (4.0, 24.0), APFParams(300.0, 50.0, 10.0)),
)

#: The report's own figures (Python): case -> (RRT-Connect time s, length, improved time s, length).
REPORTED: dict[int, tuple[float, float, float, float]] = {
    1: (4.80, 63.3, 0.540, 69.5),
    2: (5.23, 77.2, 0.531, 69.7),
    3: (4.03, 39.8, 0.448, 41.5),
    4: (3.15, 59.4, 0.448, 40.4),
}

BASELINE, IMPROVED = "rrt-connect", "apf-rrt-connect"


def planners_for(case: MazeCase, attraction: Attraction = Attraction.SAMPLE,
                 straight_connect: bool = False) -> dict[str, RRTConnect]:
    """The baseline and the improved planner with the case's gains (CONNECT APF-steered, or straight)."""
    connect = StraightSteering() if straight_connect else None
    return {
        BASELINE: RRTConnect(StraightSteering()),
        IMPROVED: RRTConnect(APFSteering(params=case.apf, attraction=attraction), connect_steering=connect),
    }


@dataclass
class CaseStats:
    """Aggregates of one case and planner over its runs (times in s, lengths in map units)."""

    case: int
    planner: str
    runs: int
    success_rate: float
    mean_time_s: float
    median_time_s: float
    mean_length: float
    median_length: float
    results: list[PlanResult] = field(default_factory=list, repr=False)

    def as_json(self) -> dict[str, object]:
        return {
            "case": self.case,
            "planner": self.planner,
            "runs": self.runs,
            "success_rate": self.success_rate,
            "mean_time_s": self.mean_time_s,
            "median_time_s": self.median_time_s,
            "mean_length": self.mean_length,
            "median_length": self.median_length,
        }


def _stats(case: int, planner: str, results: list[PlanResult]) -> CaseStats:
    times = [r.total_time for r in results]
    lengths = [r.length for r in results if r.solved]
    nan = float("nan")
    return CaseStats(
        case=case,
        planner=planner,
        runs=len(results),
        success_rate=sum(r.solved for r in results) / len(results),
        mean_time_s=statistics.fmean(times),
        median_time_s=statistics.median(times),
        mean_length=statistics.fmean(lengths) if lengths else nan,
        median_length=statistics.median(lengths) if lengths else nan,
        results=results,
    )


def run_study(
    runs: int = 50,
    cases: Sequence[int] = (1, 2, 3, 4),
    time_limit: float = 1.0,
    seed: int = 0,
    maze: Maze2D | None = None,
    attraction: Attraction = Attraction.SAMPLE,
    straight_connect: bool = False,
    progress: Callable[[int, int], None] | None = None,
    cancel: CancelToken | None = None,
) -> list[CaseStats]:
    """Run the study; run ``i`` of every case and planner uses seed ``seed + i``.

    Returns one :class:`CaseStats` per case and planner, in case order, baseline first.
    A cancelled ``cancel`` token ends the study early; the runs done so far are returned. The
    query that was running when the token was cancelled is dropped (it is not a failure), so
    every counted run ran to its end.
    """
    check_positive("runs", runs)
    check_positive("time_limit", time_limit)
    maze = load_maze() if maze is None else maze
    chosen = [c for c in CASES if c.number in set(cases)]
    if len(chosen) != len(set(cases)):
        from manip_planner.errors import UnknownNameError

        raise UnknownNameError("case", sorted(set(cases) - {c.number for c in CASES}), [str(c.number) for c in CASES])
    budget = Budget(time_limit=time_limit, cancel=cancel)
    out: list[CaseStats] = []
    total, done = len(chosen) * runs * 2, 0
    for case in chosen:
        planners = planners_for(case, attraction, straight_connect)
        results: dict[str, list[PlanResult]] = {name: [] for name in planners}
        for i in range(runs):
            if cancel is not None and cancel.cancelled:
                break
            for name, planner in planners.items():
                result = solve(maze, case.start, case.goal, planner, seed=seed + i, budget=budget)
                if result.status is Status.CANCELLED:
                    break  # not a failure: the study stops here
                results[name].append(result)
                done += 1
                if progress is not None:
                    progress(done, total)
        out.extend(_stats(case.number, name, rs) for name, rs in results.items() if rs)
        if cancel is not None and cancel.cancelled:
            break
    return out


def partial_note(stats: Sequence[CaseStats], planned: int) -> str:
    """The line that marks a cancelled study's table: how many of the ``planned`` queries ran."""
    done = sum(s.runs for s in stats)
    return (f"**Partial results: the study was cancelled after {done} of {planned} queries.** Only completed "
            "queries are counted; the query that was cancelled is not counted as a failure.")


def format_table(stats: Sequence[CaseStats], planned: int | None = None) -> str:
    """A markdown table in the shape of the report's Tables I and II, plus success, medians and ratios.

    With ``planned`` (the number of queries the study was to run) the table is marked partial
    when fewer ran (see :func:`partial_note`).
    """
    done = sum(s.runs for s in stats)
    head = [partial_note(stats, planned), ""] if planned is not None and done < planned else []
    rows = head + [
        "| case | planner | runs | success | mean time (ms) | median time (ms) | mean length | median length "
        "| time ratio improved/baseline | report: mean time (s) | report: length |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    by_case: dict[int, dict[str, CaseStats]] = {}
    for s in stats:
        by_case.setdefault(s.case, {})[s.planner] = s
    for case, entries in by_case.items():
        rep = REPORTED.get(case)
        for name, s in entries.items():
            ratio = ""
            if name == IMPROVED and BASELINE in entries:
                ratio = f"{s.mean_time_s / entries[BASELINE].mean_time_s:.2f} (mean), " \
                        f"{s.median_time_s / entries[BASELINE].median_time_s:.2f} (median)"
            ref_t: str | float = ""
            ref_l: str | float = ""
            if rep is not None:
                ref_t, ref_l = (rep[0], rep[1]) if name == BASELINE else (rep[2], rep[3])
            rows.append(
                f"| {case} | {name} | {s.runs} | {100 * s.success_rate:.0f}% | {1e3 * s.mean_time_s:.2f} "
                f"| {1e3 * s.median_time_s:.2f} | {s.mean_length:.1f} | {s.median_length:.1f} | {ratio} "
                f"| {ref_t} | {ref_l} |"
            )
    return "\n".join(rows)


def study_json(stats: Sequence[CaseStats], planned: int | None = None) -> dict[str, object]:
    """The ``--json`` document: ``{"cases": [...]}``, one entry per case and planner.

    With ``planned`` it also holds ``partial`` (fewer queries ran than planned, the study was
    cancelled), ``queries_planned`` and ``queries_done``.
    """
    doc: dict[str, object] = {}
    if planned is not None:
        done = sum(s.runs for s in stats)
        doc.update(partial=done < planned, queries_planned=planned, queries_done=done)
    doc["cases"] = [s.as_json() for s in stats]
    return doc


__all__ = ["BASELINE", "CASES", "CaseStats", "IMPROVED", "MazeCase", "REPORTED", "format_table", "partial_note",
           "planners_for", "run_study", "study_json"]
