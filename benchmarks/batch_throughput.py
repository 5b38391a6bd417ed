"""Throughput of the batch engines side by side, and the memory of the local workers over a long batch.

    nice -n 10 python benchmarks/batch_throughput.py throughput --count 2000 --time-limit 0.5 --out /tmp/bt
    nice -n 10 python benchmarks/batch_throughput.py memory --count 10000 --time-limit 0.5 --out /tmp/bm

``throughput`` plans the same MotionBenchMaker-style queries (the problems of
``--mbm-dir``, split ``--split``, cycled to ``--count`` queries) with each
engine configuration in turn, each into a fresh folder, and prints queries/s
and the ratio to the local engine with 2 workers. ``memory`` runs one local
batch and samples the resident memory (RSS) of each worker process every
``--every`` seconds, printing (queries done, RSS per worker).
"""

from __future__ import annotations

import argparse
import json
import shutil
import threading
import time
from pathlib import Path

from manip_planner.batch import load_results, mbm_queries, plan_many
from manip_planner.bench.problems import default_mbm_dir


def _queries(args):
    files = sorted(Path(args.mbm_dir or default_mbm_dir()).glob("*.json"))
    return mbm_queries(files, count=args.count, split=args.split, time_limit=args.time_limit)


def throughput(args) -> dict:
    qs = _queries(args)
    configs = [c.split(":") for c in args.configs.split(",")]
    results = {}
    for engine, workers in configs:
        out = Path(args.out) / f"{engine}-{workers}"
        shutil.rmtree(out, ignore_errors=True)
        s = plan_many(qs, out=out, engine=engine, workers=int(workers), progress=False)
        solved = sum(load_results(out, ["solved"]).column("solved").to_pylist())
        results[f"{engine}:{workers}"] = {"queries": s.ran, "wall_s": round(s.wall_s, 1), "rate": round(s.rate, 2),
                                          "solved": solved, "failed": s.failed}
        print(f"{engine:5s} {workers} workers: {s.ran} queries in {s.wall_s:7.1f} s = {s.rate:6.2f} queries/s "
              f"({solved} solved, {s.failed} failed)", flush=True)
    ref = results.get("local:2")
    if ref:
        for k, v in results.items():
            v["ratio_to_local_2"] = round(v["rate"] / ref["rate"], 3)
    return results


def _children_rss() -> dict[int, int]:
    """RSS (kB) of this process's direct children (the local workers), from /proc."""
    import os

    me, out = os.getpid(), {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            status = (d / "status").read_text()
        except OSError:
            continue
        fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
        if int(fields.get("PPid", "0").strip()) == me and "VmRSS" in fields:
            cmd = (d / "cmdline").read_bytes()
            if b"multiprocessing" in cmd and b"resource_tracker" not in cmd:
                out[int(d.name)] = int(fields["VmRSS"].split()[0])
    return out


def memory(args) -> dict:
    qs = _queries(args)
    out = Path(args.out) / "memory"
    shutil.rmtree(out, ignore_errors=True)
    samples: list[dict] = []
    stop = threading.Event()
    t0 = time.monotonic()

    def sample() -> None:
        while not stop.wait(args.every):
            done = 0
            for p in out.glob("part-*.parquet"):
                done += 1
            samples.append({"t_s": round(time.monotonic() - t0, 1), "parts": done, "rss_kB": _children_rss()})
            print(json.dumps(samples[-1]), flush=True)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    s = plan_many(qs, out=out, engine="local", workers=2, progress=False, rows_per_part=args.part_rows)
    stop.set()
    th.join()
    return {"queries": s.ran, "wall_s": round(s.wall_s, 1), "rows_per_part": args.part_rows, "samples": samples}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=("throughput", "memory"))
    p.add_argument("--count", type=int, default=2000)
    p.add_argument("--time-limit", type=float, default=0.5)
    p.add_argument("--split", default="all")
    p.add_argument("--mbm-dir")
    p.add_argument("--configs", default="local:2,ray:2,local:1")
    p.add_argument("--every", type=float, default=20.0)
    p.add_argument("--part-rows", type=int, default=500)
    p.add_argument("--out", default="/tmp/batch_bench")
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    res = throughput(args) if args.what == "throughput" else memory(args)
    res["args"] = vars(args)
    text = json.dumps(res, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")


if __name__ == "__main__":
    main()
