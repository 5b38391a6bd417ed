"""Benchmark plots (matplotlib, Agg): time and final-length box plots per scene, success against the budget."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from manip_planner.atomic import atomic_path
from manip_planner.bench.records import planners_in, run_time, scenes_in, success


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
        for ax, scene in zip(axes.flat, scenes, strict=False):  # the grid may have spare axes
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
            for patch, c in zip(bp["boxes"], colors * 4, strict=False):  # colours to spare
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
    grid = np.geomspace(lo, limit, 200)
    for p, c in zip(planners, colors * 4, strict=False):  # colours to spare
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


__all__ = ["plots"]
