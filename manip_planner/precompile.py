"""Compile an arm space's numba kernels in parallel on a first use (numba's on-disk cache keeps them).

A cold first use compiles every kernel one after the other in the planning process (tens of seconds).
:func:`start` compiles the kernels whose cache is missing in helper subprocesses instead, while the calling
process fits the robot's spheres and compiles its own share; each process writes numba's cache
(``cache=True``), and the kernels' first calls then load it. Nothing changes what the kernels compute:
a helper that fails or is late only means the caller compiles that kernel itself, as it would anyway.

:data:`ENTRIES` lists the compiled entry points an :class:`~manip_planner.spaces.arm.ArmSpace` calls, with
the argument types they are called with (tests/test_startup.py checks that the list is complete).
``MANIP_PLANNER_COMPILE_JOBS`` sets the number of helper processes (``0``: none; default: CPUs - 1, at most 4).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

_A1, _A2, _A3 = "float64[::1]", "float64[:, ::1]", "float64[:, :, ::1]"
_I1, _I2 = "int64[::1]", "int64[:, ::1]"
_BP = "manip_planner.collision.broadphase.packed"
_EX = "manip_planner.collision.broadphase.exact"
_CK = "manip_planner.collision.broadphase.certify_kernel"
#: the packs of :mod:`manip_planner.collision.broadphase.layout`, as numba named-tuple types
_CHAIN = f"NamedTuple(({_I1}, {_I1}, {_I1}, {_A3}, {_A2}, {_A2}, {_A2}, {_A1}), Chain)"
_SPHERES = f"NamedTuple(({_I1}, {_A2}, {_A1}), Spheres)"
_LINKS = f"NamedTuple(({_I1}, {_I1}, {_I1}, {_A2}, {_A1}, {_I1}), Links)"
_OBSTACLES = f"NamedTuple(({_I1}, {_A3}, {_A2}, {_A2}, {_I2}), Obstacles)"
_F = "float64"

#: ``(module, function, argument types, estimated compile seconds of CPU)`` of each compiled entry point;
#: the types are numba type expressions (``float64[::1]``: a C-contiguous 1-D array).
ENTRIES: tuple[tuple[str, str, str, float], ...] = (
    (_BP, "pack", f"({_CHAIN}, {_SPHERES}, {_LINKS}, {_I2}, {_OBSTACLES}, {_I1})", 3.0),
    (_BP, "p_state_clearance", f"({_A1}, {_I1}, {_A1}, {_A1}, float64)", 4.0),
    (_BP, "p_batch_clearance", f"({_A2}, {_I1}, {_A1}, {_A1}, float64, {_A1}, {_A1})", 4.0),
    (_BP, "p_geom_pair_bounds", f"({_A1}, {_I1}, {_A1}, {_A1}, {_A2}, {_A2})", 3.0),
    (_BP, "p_state_reach", f"({_A1}, {_A1}, {_I1}, {_A1}, {_A1}, float64, float64)", 4.0),
    (_BP, "near_pairs", f"({_A1}, {_A1}, {_I1}, {_A1}, {_A1}, float64, {_I1}, {_A2})", 5.0),
    (_EX, "kernel_frames", f"({_A1}, {_I1}, {_A1}, {_A1})", 3.0),
    (_EX, "exact_tables", f"({_A1}, {_I1}, {_A1}, {_A1}, {_I1}, {_A1}, int64, {_F}, {_F}, {_F}, {_F}, {_A2}, {_A2})",
     6.0),
    (_EX, "exact_reach", f"({_A1}, {_A1}, {_I1}, {_A1}, {_A1}, {_I1}, {_A1}, {_I1}, {_F}, {_F}, {_F}, {_A2})", 6.0),
    (_EX, "state_verdicts", f"({_A2}, {_I1}, {_I1}, {_A1}, {_A1}, {_I1}, {_A1}, {_F}, {_F}, {_I1})", 6.0),
    (_CK, "certify_motion", f"({_A1}, {_A1}, {_A1}, {_I1}, {_A1}, {_A1}, {_I1}, {_A1}, {_I1}, {_F}, {_F}, {_F}, {_F}, "
                            f"{_F}, int64, int64, {_A2}, {_A2})", 8.0),
    ("manip_planner.spaces.arm_field_kernel", "field_eval",
     f"(int64, {_A1}, {_A1}, {_A1}, {_A1}, {_I1}, {_A1}, int8[:, ::1], {_A1})", 8.0),
    ("manip_planner.planners.arm_loop_kernel", "run_chunk",
     f"({_A2}, {_I1}, {_I1}, {_A2}, {_I1}, {_I1}, {_I1}, {_I1}, {_A1}, {_A2}, {_A2}, int64, {_A1}, {_I1}, {_A1}, "
     f"int8[:, ::1], {_A2}, {_I1}, {_A1}, {_A1}, {_I1}, {_A1}, {_I1}, {_A2}, {_A2}, {_I1})", 20.0),
)


def _signature(types: str) -> tuple:
    import numba

    from manip_planner.collision.broadphase import layout

    names = {**vars(numba.types), "Chain": layout.Chain, "Spheres": layout.Spheres, "Links": layout.Links,
             "Obstacles": layout.Obstacles}
    return tuple(eval(types, {"__builtins__": {}}, names))  # the constant strings above


def _dispatcher(module: str, name: str):
    import importlib

    return getattr(importlib.import_module(module), name)


def is_cached(module: str, name: str, types: str) -> bool:
    """Whether numba's on-disk cache holds this entry point for these argument types (best effort)."""
    try:
        disp = _dispatcher(module, name)
        sig = _signature(types)
        index = disp._cache._cache_file._load_index()  # numba's cache index: {(signature, ...): file}
        return any(key[0] == sig for key in index)
    except Exception:  # an unreadable or foreign index: treat as missing
        return False


def compile_entries(entries: list[tuple[str, str, str, float]]) -> None:
    """Compile ``entries`` in this process (numba writes its cache)."""
    for module, name, types, _ in entries:
        try:
            _dispatcher(module, name).compile(_signature(types))
        except Exception:  # the first real call compiles it, with the real error if there is one
            pass


def _jobs() -> int:
    env = os.environ.get("MANIP_PLANNER_COMPILE_JOBS")
    if env is not None:
        try:
            return max(0, min(int(env), 16))
        except ValueError:
            return 0
    return max(0, min((os.cpu_count() or 1) - 1, 4))


@dataclass
class Precompile:
    """Helper processes compiling kernels, and this process's share (see :func:`start`)."""

    procs: list[subprocess.Popen] = field(default_factory=list)
    mine: list[tuple[str, str, str, float]] = field(default_factory=list)

    def finish(self, timeout: float = 300.0) -> None:
        """Compile this process's share, then wait for the helpers (at most ``timeout`` s; late ones are left
        to finish alone, and their kernels compile here on first call)."""
        compile_entries(self.mine)
        deadline = time.monotonic() + timeout
        for p in self.procs:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


_started = False


def start(head_start: float = 0.0) -> Precompile:
    """Start compiling the uncached entries of :data:`ENTRIES` in helper processes; ``head_start`` (s of CPU)
    is work this process does before :meth:`Precompile.finish` (fitting spheres), so it takes a smaller share.
    Returns at once; with everything cached (or no helpers allowed), or after a first call in this process,
    the result does nothing more than compile what is missing here."""
    global _started
    if _started:
        return Precompile()
    _started = True
    cold = [e for e in ENTRIES if not is_cached(*e[:3])]
    jobs = min(_jobs(), len(cold))
    if not cold or jobs == 0:
        return Precompile(mine=cold)
    # greedy: longest first, onto the least loaded of this process (after its head start) and the helpers
    loads = [head_start] + [0.0] * jobs
    shares: list[list[int]] = [[] for _ in loads]
    for e in sorted(cold, key=lambda e: -e[3]):
        k = loads.index(min(loads))
        shares[k].append(ENTRIES.index(e))
        loads[k] += e[3]
    root = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])]),
           "MANIP_PLANNER_COMPILE_JOBS": "0"}
    procs = []
    for share in shares[1:]:
        if share:
            code = "import sys; from manip_planner.precompile import _main; _main(sys.argv[1:])"
            procs.append(subprocess.Popen([sys.executable, "-c", code, *map(str, share)], env=env,
                                          stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
    return Precompile(procs, [ENTRIES[i] for i in shares[0]])


def _main(indices: list[str]) -> None:
    """A helper process: compile the entries at ``indices``."""
    compile_entries([ENTRIES[int(i)] for i in indices])


__all__ = ["ENTRIES", "Precompile", "compile_entries", "is_cached", "start"]
