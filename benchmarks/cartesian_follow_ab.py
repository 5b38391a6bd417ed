"""Cartesian ``follow`` side by side with an earlier commit's, in one process: time per move and whether the
verdicts agree.

    python benchmarks/cartesian_follow_ab.py results/cartesian/moves-eval.json --ref b12cdd2 \
        --out results/round5/cartesian-follow-ab-eval.json

The earlier ``manip_planner/cartesian/follow.py`` is read from git (``git show REF:...``) and loaded as a module
beside today's (it imports the rest of the package from today's tree, so only ``follow`` differs). Each move
is followed by both, alternating which goes first, each timed on this thread's CPU clock and the wall clock;
the report gives the medians, their ratio, and every move whose reason or fraction (beyond 1e-9) differs.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from manip_planner.atomic import write_text
from manip_planner.bench.problems import mbm_world
from manip_planner.cartesian import CartesianPath, follow
from manip_planner.cartesian.plan import frame_pose

ROOT = Path(__file__).resolve().parents[1]


def load_reference(ref: str):
    """``follow`` of ``manip_planner/cartesian/follow.py`` at commit ``ref``, as a module of its own."""
    text = subprocess.run(["git", "show", f"{ref}:manip_planner/cartesian/follow.py"], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout
    folder = Path(tempfile.mkdtemp(prefix="follow-ref-"))
    path = folder / "follow_reference.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("follow_reference", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["follow_reference"] = module
    spec.loader.exec_module(module)
    return module.follow


def _timed(fn, space, q0, path):
    t0, c0 = time.perf_counter(), time.thread_time()
    r = fn(space, q0, path)
    return r, time.perf_counter() - t0, time.thread_time() - c0


def run(moves: list[dict], ref_follow) -> dict:
    worlds: dict[tuple[str, int], object] = {}
    rows = []
    for k, m in enumerate(moves):
        key = (m["mbm_file"], m["problem_id"])
        if key not in worlds:
            worlds.clear()
            worlds[key] = mbm_world(*key)
        space = worlds[key]
        q0 = np.asarray(m["q"])
        p0, R0 = frame_pose(space.robot, q0)
        path = CartesianPath.line(p0, R0, m["translation"])
        if k == 0:  # warm-up of both (numba, first MuJoCo calls), not timed
            follow(space, q0, path)
            ref_follow(space, q0, path)
        order = [("new", follow), ("ref", ref_follow)]
        if k % 2:
            order.reverse()
        got = {name: _timed(fn, space, q0, path) for name, fn in order}
        (rn, wn, cn), (rr, wr, cr) = got["new"], got["ref"]
        rows.append({"id": m["id"], "new": [rn.reason.value, rn.fraction], "ref": [rr.reason.value, rr.fraction],
                     "wall_new": wn, "wall_ref": wr, "cpu_new": cn, "cpu_ref": cr})
        if (k + 1) % 200 == 0:
            print(f"{k + 1}/{len(moves)} moves", file=sys.stderr, flush=True)
    differ = [r for r in rows if r["new"][0] != r["ref"][0] or abs(r["new"][1] - r["ref"][1]) > 1e-9]
    med = {f"median_{c}_{w}_ms": 1e3 * statistics.median(r[f"{c}_{w}"] for r in rows)
           for c in ("cpu", "wall") for w in ("new", "ref")}
    return {
        "moves": len(rows),
        **med,
        "median_cpu_ratio_new_over_ref": statistics.median(r["cpu_new"] / r["cpu_ref"] for r in rows),
        "same_verdict": len(rows) - len(differ),
        "different_reason": sum(r["new"][0] != r["ref"][0] for r in differ),
        "differences": differ,
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("moves", type=Path, help="a moves file of benchmarks/cartesian_moves.py generate")
    ap.add_argument("--ref", required=True, help="the commit to compare with")
    ap.add_argument("--limit", type=int, default=None, help="only the first N moves")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    moves = json.loads(a.moves.read_text())["moves"][: a.limit]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    load = os.getloadavg()
    out = run(moves, load_reference(a.ref))
    out.update(moves_file=str(a.moves), ref=a.ref, commit=head, machine=platform.processor() or platform.machine(),
               cores=os.cpu_count(), load_before=load, load_after=os.getloadavg())
    write_text(a.out, json.dumps(out, indent=1))
    print(f"{out['moves']} moves: CPU median {out['median_cpu_new_ms']:.2f} ms (new) vs {out['median_cpu_ref_ms']:.2f}"
          f" ms ({a.ref}), per-move ratio {out['median_cpu_ratio_new_over_ref']:.3f}; same verdict "
          f"{out['same_verdict']}/{out['moves']} ({out['different_reason']} with another reason)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
