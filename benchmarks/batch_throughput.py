"""Throughput of the batch engines side by side, and the memory of the local workers over a long batch.

    nice -n 10 python benchmarks/batch_throughput.py throughput --count 2000 --time-limit 0.5 --out /tmp/bt
    nice -n 10 python benchmarks/batch_throughput.py memory --count 10000 --time-limit 0.5 --out /tmp/bm

``throughput`` plans the same MotionBenchMaker-style queries (the problems of
``--mbm-dir``, split ``--split``, cycled to ``--count`` queries) with each
engine configuration in turn, each into a fresh folder, and prints queries/s
and the ratio to the local engine with 2 workers. ``memory`` runs one local
batch and samples the resident memory (RSS) of each worker process every
``--every`` seconds, printing (queries done, RSS per worker); ``--engine ray`` samples the Ray workers.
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
    """Each configuration on the same queries, in ``--rounds`` interleaved rounds (the configurations'
    order rotates from round to round), so that the machine's load hits every configuration alike.
    A local Ray is started once, before the first round, and its start-up time is reported apart."""
    qs = _queries(args)
    configs = [tuple(c.split(":")) for c in args.configs.split(",")]
    ray_start_s = None
    if any(e == "ray" for e, _ in configs):
        import ray

        t = time.monotonic()
        ray.init(num_cpus=max(int(w) for e, w in configs if e == "ray"), include_dashboard=False, log_to_driver=False)
        ray_start_s = round(time.monotonic() - t, 2)
    totals = {f"{e}:{w}": {"queries": 0, "wall_s": 0.0, "solved": 0, "failed": 0} for e, w in configs}
    n = len(qs)
    for r in range(args.rounds):
        chunk = qs[r * n // args.rounds:(r + 1) * n // args.rounds]
        for engine, workers in configs[r % len(configs):] + configs[:r % len(configs)]:
            out = Path(args.out) / f"{engine}-{workers}" / f"round-{r}"
            shutil.rmtree(out, ignore_errors=True)
            s = plan_many(chunk, out=out, engine=engine, workers=int(workers), progress=False)
            solved = sum(load_results(out, ["solved"]).column("solved").to_pylist())
            t = totals[f"{engine}:{workers}"]
            t["queries"] += s.ran
            t["wall_s"] += s.wall_s
            t["solved"] += solved
            t["failed"] += s.failed
            print(f"round {r}: {engine:5s} {workers} workers: {s.ran} queries in {s.wall_s:6.1f} s = "
                  f"{s.rate:6.2f} queries/s ({solved} solved, {s.failed} failed)", flush=True)
    for t in totals.values():
        t["rate"] = round(t["queries"] / t["wall_s"], 2)
        t["wall_s"] = round(t["wall_s"], 1)
    ref = totals.get("local:2")
    if ref:
        for t in totals.values():
            t["ratio_to_local_2"] = round(t["rate"] / ref["rate"], 3)
    for k, t in totals.items():
        print(f"{k}: {t}", flush=True)
    return {"configs": totals, "ray_start_s": ray_start_s}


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


def _ray_workers_rss() -> dict[int, int]:
    """RSS (kB) of the Ray worker processes (``ray::IDLE`` / ``ray::execute_job``), from /proc."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
            status = (d / "status").read_text()
        except OSError:
            continue
        if cmd.startswith(b"ray::") and not cmd.startswith((b"ray::Dashboard", b"ray::RuntimeEnv")):
            fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
            if "VmRSS" in fields:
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
            parts = len(list(out.glob("part-*.parquet")))
            samples.append({"t_s": round(time.monotonic() - t0, 1), "queries_written": parts * args.part_rows,
                            "rss_kB": _ray_workers_rss() if args.engine == "ray" else _children_rss()})
            print(json.dumps(samples[-1]), flush=True)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    s = plan_many(qs, out=out, engine=args.engine, workers=2, progress=False, rows_per_part=args.part_rows)
    stop.set()
    th.join()
    return {
        "engine": args.engine,
        "queries": s.ran,
        "wall_s": round(s.wall_s, 1),
        "rows_per_part": args.part_rows,
        "samples": samples,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=("throughput", "memory"))
    p.add_argument("--count", type=int, default=2000)
    p.add_argument("--time-limit", type=float, default=0.5)
    p.add_argument("--split", default="all")
    p.add_argument("--mbm-dir")
    p.add_argument("--configs", default="local:2,ray:2,local:1")
    p.add_argument("--engine", default="local", help="engine of the memory run")
    p.add_argument("--rounds", type=int, default=4, help="interleaved rounds (throughput)")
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
