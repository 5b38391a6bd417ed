"""Reproduce the choice of the planner defaults from dev-split runs (never the eval split).

Usage (from the repository's top folder)::

    python benchmarks/tune.py --out results/tuning/defaults [--seeds 2]

One interleaved ``manip-planner bench`` run on the MotionBenchMaker **dev** split (ids 1-10 of each
scene) with the current defaults and one-at-a-time variants of each tuned setting of
apf-rrt-connect (step, K, R, attraction), plus rrt-connect's step and OMPL's range (with our
validator, the fair variant). The rule, per setting: the highest success, where a difference of at
most one run counts as a tie; among ties, the lowest paired median time ratio against the default,
which must beat the default by more than 5% (a smaller difference is within this machine's noise and
keeps the default).
Writes ``choice.md`` beside the run and says, per setting, whether the rule picks the default in force.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

from manip_planner.atomic import write_text
from manip_planner.bench.records import load_runs, run_time, success

#: setting -> (planner kind, the default's label, {value: label})
SWEEPS = {
    "apf step (rad)": ("apf-rrt-connect", "apf-rrt-connect", {0.3: "apf-rrt-connect(step=0.3)", 0.4: None,
                                                          0.5: "apf-rrt-connect(step=0.5)"}),
    "apf K": ("apf-rrt-connect", "apf-rrt-connect", {0.25: "apf-rrt-connect(K=0.25)", 0.5: None,
                                                    1.0: "apf-rrt-connect(K=1.0)"}),
    "apf R (m)": ("apf-rrt-connect", "apf-rrt-connect", {0.03: "apf-rrt-connect(R=0.03)", 0.06: None,
                                                        0.1: "apf-rrt-connect(R=0.1)"}),
    "apf attraction": ("apf-rrt-connect", "apf-rrt-connect",
                       {"sample": None, "sample_and_goal": "apf-rrt-connect(attraction=sample_and_goal)"}),
    "rrt-connect step (rad)": ("rrt-connect", "rrt-connect", {0.3: "rrt-connect(step=0.3)", 0.4: None,
                                                             0.5: "rrt-connect(step=0.5)"}),
    "OMPL range (rad)": ("ompl", "ompl-rrtconnect(range=0.6,validator=ours)",
                         {0.4: "ompl-rrtconnect(range=0.4,validator=ours)", 0.6: None,
                          1.0: "ompl-rrtconnect(range=1.0,validator=ours)"}),
}
#: The defaults in force (robots/panda.toml; OMPL's range as the benchmark runs it). The run of 2026-12-15
#: (results/tuning/defaults/choice-2026-12-15.md, grid centred on the previous K 0.25 and range 0.4)
#: moved K to 0.5 and the range to 0.6; this grid is centred on the new values.
DEFAULTS = {"apf step (rad)": 0.4, "apf K": 0.5, "apf R (m)": 0.06, "apf attraction": "sample",
            "rrt-connect step (rad)": 0.4, "OMPL range (rad)": 0.6}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/tuning/defaults")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--reuse", action="store_true", help="read an existing run in --out instead of running")
    args = ap.parse_args()
    out = Path(args.out)
    labels = []
    for _, default, values in SWEEPS.values():
        for label in [default, *values.values()]:
            if label and label not in labels:
                labels.append(label)
    if not args.reuse:
        cmd = [str(Path(sys.executable).with_name("manip-planner")), "bench", "--problems", "mbm", "--split", "dev",
               "--seeds", str(args.seeds), "--time-limit", "1", "--out", str(out), "--planners", ",".join(labels)]
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, check=True)
    rows = load_runs(out)
    by: dict[str, dict] = {}
    for r in rows:
        if r.get("problem_valid"):
            by.setdefault(r["planner"], {})[(r["problem"], r["seed"])] = r
    lines = [
        "# Defaults from the dev split",
        "",
        f"`python benchmarks/tune.py --out {args.out} --seeds {args.seeds}`",
        "",
        "| setting | value | success | paired time / default | median final length | chosen |",
        "|---|---|---|---|---|---|",
    ]
    for setting, (_, default, values) in SWEEPS.items():
        base = by[default]
        scored = []
        for value, label in values.items():
            runs = by[label or default]
            keys = sorted(set(runs) & set(base))
            ok = sum(success(runs[k]) for k in keys)
            ratio = float(np.median([run_time(runs[k]) / run_time(base[k]) for k in keys]))
            lengths = [runs[k]["length_final"] for k in keys if success(runs[k])]
            scored.append((value, ok, len(keys), ratio, float(np.median(lengths)) if lengths else float("nan")))
        best_ok = max(s[1] for s in scored)
        ties = [s for s in scored if s[1] >= best_ok - 1]
        fastest = min(ties, key=lambda s: s[3])
        default_tied = any(s[0] == DEFAULTS[setting] for s in ties)
        chosen = fastest[0] if (fastest[3] < 0.95 or not default_tied) else DEFAULTS[setting]
        for value, ok, n, ratio, length in scored:
            mark = "**chosen**" if value == chosen else ""
            lines.append(f"| {setting} | {value} | {ok}/{n} | {ratio:.2f} | {length:.3f} | {mark} |")
        verdict = (
            "the default in force" if chosen == DEFAULTS[setting] else f"differs from the default {DEFAULTS[setting]}"
        )
        lines.append(f"| | | | | | {verdict} |")
    write_text(out / "choice.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
