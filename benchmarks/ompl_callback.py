"""What crossing OMPL's callbacks costs: the state-validity callback and the motion-validator wrapper.

Usage: ``python benchmarks/ompl_callback.py [--out results/ompl_callback.md]``

On an MBM eval scene, the same states (and motions) are checked directly by our objects and through
the adapter's Python callbacks called the way OMPL calls them (an OMPL state in, the conversion to an
array, our check), in CPU time, best of 5 interleaved rounds. The difference is the crossing's cost.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from manip_planner.atomic import write_text
from manip_planner.bench.ompl_adapter import ompl_motion_validator, require_ompl
from manip_planner.scene.scene import load_mbm_problem
from manip_planner.spaces.arm import ArmSpace
from state_checks import best_time as best  # the same timing rule (this folder is on sys.path)

MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/ompl_callback.md")
    args = ap.parse_args()
    ob, og, ou = require_ompl()
    p = load_mbm_problem(MBM / "bookshelf_small.json", 12)
    space = ArmSpace(p.robot, p.scene)
    rng = np.random.default_rng(0)
    qs = space.sample_many(rng, 2000)
    sp = ob.RealVectorStateSpace(space.dof)
    bounds = ob.RealVectorBounds(space.dof)
    for i in range(space.dof):
        bounds.setLow(i, float(space.lower[i]))
        bounds.setHigh(i, float(space.upper[i]))
    sp.setBounds(bounds)
    si = ob.SpaceInformation(sp)
    states = []
    for q in qs:
        s = sp.allocState()
        for i in range(space.dof):
            s[i] = float(q[i])
        states.append(s)
    idx = range(space.dof)
    is_valid = space.is_valid

    def callback(state) -> bool:  # the adapter's validity callback, as run_ompl defines it
        return bool(is_valid(np.array([state[i] for i in idx])))

    wrapped = ompl_motion_validator(ob, si, space, space.motion_validator)
    pairs = [(states[k], states[k + 1], qs[k], qs[k + 1]) for k in range(0, 400, 2)]
    direct = lambda: [is_valid(q) for q in qs]
    through = lambda: [callback(s) for s in states]
    m_direct = lambda: [space.motion_validator.is_valid(a, b) for _, _, a, b in pairs]
    m_through = lambda: [wrapped.checkMotion(s1, s2) for s1, s2, _, _ in pairs]
    t = {k: best(f) for k, f in (("direct", direct), ("through", through), ("m_direct", m_direct), ("m_through", m_through))}
    n, m = len(qs), len(pairs)
    lines = ["# Crossing OMPL's callbacks (Panda, MBM bookshelf_small 12)", "",
             f"`python benchmarks/ompl_callback.py --out {args.out}`; CPU time, best of 5 rounds.", "",
             "| check | direct | through the OMPL callback | overhead per call |", "|---|---|---|---|",
             f"| state validity ({n} random states) | {t['direct'] / n * 1e6:.2f} µs | {t['through'] / n * 1e6:.2f} µs | "
             f"{(t['through'] - t['direct']) / n * 1e6:.2f} µs |",
             f"| motion ({m} random motions, our certified validator) | {t['m_direct'] / m * 1e6:.1f} µs | "
             f"{t['m_through'] / m * 1e6:.1f} µs | {(t['m_through'] - t['m_direct']) / m * 1e6:.1f} µs |"]
    write_text(args.out, "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
