"""Benchmark reports: ``report.md``, ``plots/*.png``, ``summary.json`` and ``benchmark.db`` of a results folder.

Everything here reads the records of ``runs.jsonl`` (one dict per run) and
nothing else, so a report can be rebuilt from a committed results folder:
``python -m manip_planner.bench.report results/``. The parts: records and their
conventions (:mod:`~manip_planner.bench.records`), statistics
(:mod:`~manip_planner.bench.stats`), markdown (:mod:`~manip_planner.bench.markdown`),
plots (:mod:`~manip_planner.bench.plots`) and the Planner Arena database
(:mod:`~manip_planner.bench.arena`).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from manip_planner.atomic import write_text
from manip_planner.bench.arena import planner_arena
from manip_planner.bench.markdown import markdown
from manip_planner.bench.plots import plots
from manip_planner.bench.records import ALL, load_meta, load_runs, scenes_in
from manip_planner.bench.stats import ratios, roles_in, summarize, targets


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
    ap = argparse.ArgumentParser(prog="python -m manip_planner.bench.report",
                                 description="Rebuild the report of a benchmark results folder.")
    ap.add_argument("folder", type=Path)
    args = ap.parse_args(argv)
    try:
        written = write_report(args.folder)
    except (OSError, ValueError) as exc:  # no runs, an unreadable folder, a malformed record
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2
    for name, p in written.items():
        print(f"{name}: {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["main", "write_report"]
