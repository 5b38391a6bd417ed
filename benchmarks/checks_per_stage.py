"""State checks per query and stage, this code against an earlier commit, on the same MBM eval queries.

Usage (from the repository's top folder)::

    python benchmarks/checks_per_stage.py --out results/checks_per_stage --baseline-src DIR [--per-scene 15]

Runs ``solve`` (apf-rrt-connect, 1 s, verification on, seed = problem id) on the
first ``--per-scene`` eval problems of each MotionBenchMaker scene whose start and
goal are valid, here and (in a subprocess) in the checkout ``DIR``, and reports
per stage the median of: all state checks, the checks that reached MuJoCo
(``exact_checks``; in the earlier code every state check did), and the final
path length. Writes ``checks_per_stage.json`` and ``checks_per_stage.md`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from manip_planner.atomic import write_text

MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"
FAMILIES = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick")

RUN = r'''
import json, sys
import numpy as np
import manip_planner as mp
from manip_planner.scene.scene import load_mbm_problems
from manip_planner.spaces.arm import ArmSpace
mbm, per_scene = sys.argv[1], int(sys.argv[2])
for fam in sys.argv[3].split(","):
    n = 0
    for p in load_mbm_problems(f"{mbm}/{fam}.json"):
        if p.split != "eval" or n >= per_scene:
            continue
        s = ArmSpace(p.robot, p.scene)
        if not (s.is_valid(np.array(p.start)) and s.is_valid(np.array(p.goal))):
            continue
        n += 1
        r = mp.solve(s, p.start, p.goal, "apf-rrt-connect", seed=p.id)
        counts = {k: {"states": c.state_checks, "exact": getattr(c, "exact_checks", c.state_checks),
                      "motions": c.motion_checks} for k, c in r.stage_counts.items()}
        length = float(np.linalg.norm(np.diff(r.path, axis=0), axis=1).sum()) if r.path is not None else None
        print(json.dumps({"problem": f"{fam}/{p.id}", "status": r.status.value, "counts": counts, "length": length}))
'''


def collect(src: str | None, per_scene: int) -> list[dict]:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src
    res = subprocess.run([sys.executable, "-c", RUN, str(MBM), str(per_scene), ",".join(FAMILIES)], env=env,
                         capture_output=True, text=True, check=True, cwd=src or None)
    return [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/checks_per_stage")
    ap.add_argument("--baseline-src", required=True)
    ap.add_argument("--per-scene", type=int, default=15)
    args = ap.parse_args()
    new = collect(None, args.per_scene)
    old = collect(args.baseline_src, args.per_scene)
    stages = ("plan", "shortened", "smoothed", "verify")
    lines = ["# State checks per query and stage (apf-rrt-connect, MBM eval)", "",
             f"`python benchmarks/checks_per_stage.py --out {args.out} --baseline-src DIR --per-scene {args.per_scene}`; "
             f"{len(new)} queries, the same here and in the earlier code. Medians per query.", "",
             "| stage | earlier: MuJoCo checks | now: all state checks | now: checks reaching MuJoCo | now / earlier (MuJoCo) |",
             "|---|---|---|---|---|"]
    for st in stages + ("total",):
        def per(rows, key):
            vals = []
            for r in rows:
                c = r["counts"]
                vals.append(sum(v[key] for v in c.values()) if st == "total" else c.get(st, {}).get(key, 0))
            return float(np.median(vals))
        o, ns, ne = per(old, "exact"), per(new, "states"), per(new, "exact")
        lines.append(f"| {st} | {o:.0f} | {ns:.0f} | {ne:.0f} | {ne / o if o else float('nan'):.2f} |")
    lo = [r["length"] for r in old if r["length"] is not None]
    ln = [r["length"] for r in new if r["length"] is not None]
    lines += ["", f"Solved: earlier {len(lo)}/{len(old)}, now {len(ln)}/{len(new)}; median final length earlier "
              f"{np.median(lo):.2f} rad, now {np.median(ln):.2f} rad."]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (("checks_per_stage.json", json.dumps({"new": new, "old": old}, indent=1)),
                       ("checks_per_stage.md", "\n".join(lines) + "\n")):
        write_text(out / name, text)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
