"""The documented subset of the eval moves of ``benchmarks/cartesian_moves.py``.

Keeps only the moves from the problems that ``manip-planner bench --problems mbm --split eval --count N``
selects (the first N eval problems of each scene; N = 30 gives the problems of
results/round4/trajectory-bench-eval). The moves themselves are unchanged: each depends only on the seed and
its problem's name. Usage (from the repository's top folder)::

    python benchmarks/cartesian_subset.py results/cartesian/moves-eval.json 30 results/cartesian/moves-eval-30.json

The output is written atomically (a temporary file, then ``os.replace``).
"""

from __future__ import annotations

import json
import sys

from manip_planner.atomic import write_text
from manip_planner.bench.problems import select_problems


def main(argv: list[str]) -> None:
    """``argv``: the moves file, the count per scene, the output file."""
    src, count, dst = argv[0], int(argv[1]), argv[2]
    with open(src, encoding="utf-8") as f:
        doc = json.load(f)
    names = {p.name for p in select_problems("mbm", doc["split"], count=count)}
    doc["moves"] = [m for m in doc["moves"] if m["problem"] in names]
    doc["subset"] = f"moves of the first {count} {doc['split']} problems per scene (select_problems count={count})"
    write_text(dst, json.dumps(doc, indent=1) + "\n")
    print(f"{len(doc['moves'])} moves from {len(names)} problems -> {dst}")


if __name__ == "__main__":
    main(sys.argv[1:])
