"""Soak test (issue 6 item 7): 2,000 consecutive queries in one process on mixed worlds.

Excluded from the default run (``-m 'not soak'`` in pyproject); run with
``pytest -m soak tests/test_soak.py -s``. The same run as a script with a JSON
report: ``python tests/soak_report.py --queries 2000 --json soak.json``.
"""

from __future__ import annotations

import json

import pytest
from soak_report import run_soak

#: Largest RSS growth (MB) allowed between the end of the warm-up and the end of the run.
MAX_GROWTH_MB = 100.0


@pytest.mark.soak
def test_soak_2000_queries():
    s = run_soak(2000, seed=0, arm=True, progress=True)
    print(json.dumps(s, indent=2))
    assert s["accounted"] == s["queries"], "some outcomes were not accounted for"
    assert s["crashes"] == 0, s["crash_details"]
    assert s["invalid_final_paths"] == 0, s["invalid_final_details"]
    assert s["invalid_stage_paths"] == 0, s["invalid_stage_details"]
    assert s["rss_growth_after_warmup_mb"] < MAX_GROWTH_MB, s["rss_mb"]
    assert s["budget_overruns"] <= 0.005 * s["queries"], s["overrun_details"]
