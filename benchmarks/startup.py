"""Start-up costs: ``import manip_planner``, the README's first plan on cold caches, the same plan warm.

Usage (from the repository's top folder)::

    python benchmarks/startup.py --out results/startup/NAME [--src DIR ...] [--repeat 1]

For each source tree ``--src`` (default: the one this script is in), in fresh subprocesses:

* ``import manip_planner``: wall time, and the cumulative time ``python -X importtime`` reports;
* cold: ``manip-planner plan --robot panda --scene shelf --start home --goal mid_right --seed 0 --json F`` with
  an empty numba cache (``NUMBA_CACHE_DIR``) and an empty sphere cache (``MANIP_PLANNER_CACHE``), wall time
  its CPU time (user + system, helper processes included) and its stderr (the first-use message);
* warm: the same command again with those caches filled;
* the cold parts: sphere fitting alone and the first ``ArmSpace`` (numba compile) alone, cold caches;
* the compile census: every entry point of ``manip_planner.precompile.ENTRIES`` compiled one after the other in
  one process on a cold cache, its CPU time, the number of numba compilations, and the functions compiled for
  more than one signature (each extra signature is compile time spent twice; literal arguments cause them).

Nothing outside temporary folders is written or deleted except the outputs: ``startup.json`` and
``startup.md`` (atomically). The machine's load average is recorded beside each figure.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from manip_planner.atomic import write_text

ROOT = Path(__file__).resolve().parents[1]
PLAN = ["-m", "manip_planner.cli", "plan", "--robot", "panda", "--scene", "shelf", "--start", "home", "--goal",
        "mid_right", "--seed", "0"]
PARTS = r"""
import time
t0 = time.perf_counter()
from manip_planner.robot.loader import load_robot
from manip_planner.collision.broadphase.spheres import robot_spheres
robot = load_robot("panda")
t1 = time.perf_counter()
robot_spheres(robot)
t2 = time.perf_counter()
from manip_planner.spaces.arm import ArmSpace
ArmSpace(robot, "shelf")
t3 = time.perf_counter()
print(f"imports+robot {t1 - t0:.3f} spheres {t2 - t1:.3f} space {t3 - t2:.3f}")
"""
CENSUS = r"""
import collections, json, time
from numba.core import event
from manip_planner import precompile
sigs = collections.defaultdict(set)
class Census(event.Listener):
    def on_start(self, e):
        sigs[e.data["dispatcher"].py_func.__module__ + "." + e.data["dispatcher"].py_func.__qualname__].add(
            str(e.data["args"]))
    def on_end(self, e):
        pass
event.register("numba:compile", Census())
c0 = time.process_time()
precompile.compile_entries(list(precompile.ENTRIES))
cpu = time.process_time() - c0
print("CENSUS " + json.dumps({"cpu_s": cpu, "functions": len(sigs), "compiles": sum(map(len, sigs.values())),
                              "repeated": {k: len(v) for k, v in sigs.items() if len(v) > 1}}))
"""


def _env(src: Path, numba_dir: str, sphere_dir: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src)
    env["NUMBA_CACHE_DIR"] = numba_dir
    env["MANIP_PLANNER_CACHE"] = sphere_dir
    return env


_CPU = [0.0]


def _run(args: list[str], env: dict[str, str], cwd: Path) -> tuple[float, subprocess.CompletedProcess]:
    """Run a subprocess; its wall time (returned) and its CPU time, helpers included (in ``_CPU[0]``), s."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=1800)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    _CPU[0] = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return time.perf_counter() - t0, res


def _load() -> float:
    return os.getloadavg()[0]


def measure(src: Path, repeat: int) -> dict:
    out: dict = {"src": str(src), "import_s": [], "importtime_s": [], "cold_s": [], "cold_cpu_s": [], "warm_s": [],
                 "warm_cpu_s": [], "parts": [], "census": [], "load": []}
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            nb, sph, work = Path(tmp) / "numba", Path(tmp) / "spheres", Path(tmp) / "work"
            work.mkdir()
            env = _env(src, str(nb), str(sph))
            out["load"].append(_load())
            # import (after a first import, so that .pyc files exist as on an installed copy)
            _run(["-c", "import manip_planner"], env, work)
            t, _ = _run(["-c", "import manip_planner"], env, work)
            out["import_s"].append(t)
            _, res = _run(["-X", "importtime", "-c", "import manip_planner"], env, work)
            last = [ln for ln in res.stderr.splitlines() if ln.rstrip().endswith("| manip_planner")]
            out["importtime_s"].append(int(last[-1].split("|")[1]) / 1e6 if last else None)
            # cold plan, then warm
            t, res = _run([*PLAN, "--json", str(work / "plan.json")], env, work)
            out["cold_s"].append(t)
            out["cold_cpu_s"].append(_CPU[0])
            out["cold_rc"] = res.returncode
            out["cold_stderr"] = res.stderr[-2000:]
            t, res = _run([*PLAN, "--json", str(work / "plan2.json")], env, work)
            out["warm_s"].append(t)
            out["warm_cpu_s"].append(_CPU[0])
            out["warm_stderr"] = res.stderr[-2000:]
        with tempfile.TemporaryDirectory() as tmp:
            env = _env(src, str(Path(tmp) / "numba"), str(Path(tmp) / "spheres"))
            _, res = _run(["-c", PARTS], env, Path(tmp))
            m = re.search(r"imports\+robot (\S+) spheres (\S+) space (\S+)", res.stdout)
            out["parts"].append({"imports_robot_s": float(m.group(1)), "spheres_s": float(m.group(2)),
                                 "space_s": float(m.group(3))} if m else {"error": res.stderr[-500:]})
        with tempfile.TemporaryDirectory() as tmp:
            env = _env(src, str(Path(tmp) / "numba"), str(Path(tmp) / "spheres"))
            _, res = _run(["-c", CENSUS], env, Path(tmp))
            line = [ln for ln in res.stdout.splitlines() if ln.startswith("CENSUS ")]
            out["census"].append(json.loads(line[-1][7:]) if line else {"error": res.stderr[-500:]})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/startup/latest")
    ap.add_argument("--src", action="append", default=None, help="source tree(s) to measure (default: this one)")
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    srcs = [Path(s).resolve() for s in (args.src or [str(ROOT)])]
    rows = [measure(s, args.repeat) for s in srcs]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cmd = "python benchmarks/startup.py --out " + args.out + "".join(f" --src {s}" for s in (args.src or [])) + (
        f" --repeat {args.repeat}" if args.repeat != 1 else "")
    write_text(out / "startup.json", json.dumps({"command": cmd, "rows": rows}, indent=1))

    def med(xs):
        xs = sorted(x for x in xs if x is not None)
        return xs[len(xs) // 2] if xs else float("nan")

    lines = ["# Start-up costs", "", f"`{cmd}`; fresh subprocesses, empty NUMBA_CACHE_DIR and MANIP_PLANNER_CACHE for "
             "the cold runs. Seconds (median of the repeats); load = 1-minute load average at the start.", "",
             "| source | import (wall) | import (-X importtime) | first plan, cold | its CPU (with helpers) "
             "| plan, warm "
             "| its CPU | spheres alone, cold | first ArmSpace (numba) alone, cold "
             "| every kernel, one process, CPU | compilations (functions) | load |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        parts = [p for p in r["parts"] if "spheres_s" in p]
        census = [c for c in r["census"] if "cpu_s" in c]
        lines.append(f"| {r['src']} | {med(r['import_s']):.2f} | {med(r['importtime_s']):.2f} | {med(r['cold_s']):.1f} "
                     f"| {med(r['cold_cpu_s']):.1f} | {med(r['warm_s']):.1f} | {med(r['warm_cpu_s']):.1f} "
                     f"| {med([p['spheres_s'] for p in parts]):.1f} "
                     f"| {med([p['space_s'] for p in parts]):.1f} "
                     f"| {med([c['cpu_s'] for c in census]):.1f} "
                     f"| {med([c['compiles'] for c in census]):.0f} ({med([c['functions'] for c in census]):.0f}) "
                     f"| {med(r['load']):.1f} |")
    for r in rows:
        repeated = {k: v for c in r["census"] for k, v in c.get("repeated", {}).items()}
        lines += ["", f"Functions compiled for more than one signature ({r['src']}): "
                  + (", ".join(f"`{k}` x{v}" for k, v in sorted(repeated.items())) or "none")]
    for r in rows:
        lines += ["", f"Cold run's stderr ({r['src']}, exit {r.get('cold_rc')}):", "", "```",
                  r.get("cold_stderr", "").strip() or "(nothing)", "```"]
    write_text(out / "startup.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
