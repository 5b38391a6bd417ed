"""Fuzz run (issue 14): fuzzed arm and maze queries with independent oracles (see ``fuzz_report.py``).

Excluded from the default run (marker ``soak``). The counts and a wall-time bound are parameters:
``FUZZ_ARM=100000 FUZZ_MAZE=100000 FUZZ_MAX_SECONDS=0 pytest -m soak tests/test_fuzz.py -s``
(``FUZZ_MAX_SECONDS=0``: no bound). The test fails when the bound stopped the run before the counts.
"""

from __future__ import annotations

import json
import os

import pytest
from fuzz_report import run_fuzz

#: Largest RSS growth (MB) allowed between the end of the warm-up and the end of the run.
MAX_GROWTH_MB = 100.0


@pytest.mark.soak
def test_fuzz():
    arm = int(os.environ.get("FUZZ_ARM", "100000"))
    maze = int(os.environ.get("FUZZ_MAZE", "100000"))
    bound = float(os.environ.get("FUZZ_MAX_SECONDS", "0")) or None
    s = run_fuzz(arm, maze, seed=int(os.environ.get("FUZZ_SEED", "0")), max_seconds=bound, progress=True)
    print(json.dumps(s, indent=2))
    assert s["crashes"] == 0, s["crash_details"]
    assert s["invalid_final_paths"] == 0, s["invalid_final_details"]
    assert s["invalid_stage_paths"] == 0, s["invalid_stage_details"]
    assert s["budget_overruns_in_cpu_time"] == 0, s["overrun_details"]  # the planner's own overruns
    total = sum(s["queries_run"].values())
    assert s["budget_overruns"] <= 0.005 * total, s["overrun_details"]  # wall time, other processes included
    assert s["rss_growth_after_warmup_mb"] < MAX_GROWTH_MB, s["rss_mb_samples"]
    assert not s["stopped_by_time_limit"], f"only {s['queries_run']} of {s['queries_asked']} queries ran"


def test_the_exact_maze_oracle_agrees_with_dense_sampling():
    """The fuzz run's maze oracle flags every segment that a dense sampling finds blocked, and
    passes every segment whose samples (1e-3 apart) are all free, except within 1e-3 of a tangent."""
    import numpy as np
    import planning_support as ps
    from fuzz_report import maze_exact_bad_segment, random_maze

    rng = np.random.default_rng(7)
    agree = flagged = 0
    for _ in range(20):
        maze = random_maze(rng)
        for _ in range(50):
            a, b = rng.uniform([0, 0], [maze.width, maze.height], size=(2, 2))
            pts = ps.dense_segment_points(a, b, 1e-3)
            dense = bool(ps.maze_blocked(maze, pts).any())
            exact = maze_exact_bad_segment(maze, np.stack([a, b])) is not None
            if dense:
                assert exact, (a, b)
            flagged += exact
            agree += exact == dense
    assert flagged > 100 and agree >= 995, (flagged, agree)


@pytest.mark.soak
def test_fuzz_dense():
    """Arm fuzzing with the dense oracle on every final path (``fuzz_dense.py``): random, held, grasp and MJCF
    cells at 0, 3 and 10 mm padding. ``FUZZ_DENSE_ARM`` (default 10^5) and ``FUZZ_MAX_SECONDS`` as above."""
    from fuzz_dense import run

    arm = int(os.environ.get("FUZZ_DENSE_ARM", "100000"))
    bound = float(os.environ.get("FUZZ_MAX_SECONDS", "0")) or None
    s = run(arm, seed=int(os.environ.get("FUZZ_SEED", "0")), max_seconds=bound, progress=True)
    print(json.dumps(s, indent=2))
    assert s["crashes"] == 0, s["crash_details"]
    assert s["invalid_final_paths"] == 0, s["invalid_details"]
    assert s["verification_fallbacks"] == 0, s["fallback_details"]
    assert s["budget_overruns_in_cpu_time"] == 0, s["overrun_details"]
    assert not s["stopped_by_time_limit"], f"only {s['queries_run']} of {s['queries_asked']} queries ran"
