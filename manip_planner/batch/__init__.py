"""Batch planning: many queries, on local processes or a Ray cluster, into a resumable Parquet dataset.

=====================  ==================================================================
module                 what
=====================  ==================================================================
``queries``            the query schema; reading and checking JSONL / Parquet query files
``generate``           random valid start/goal pairs in a scene; MotionBenchMaker problems
``seeds``              per-query seeds (sha256 of the batch seed and the id)
``execute``            the worker side: one query -> one row, worlds cached per process
``engines``            ``local`` (concurrent.futures processes + watchdog) and ``ray``
``store``              Parquet parts, the manifest, resume, :func:`load_results`
``run``                :func:`plan_many`
=====================  ==================================================================

The package's names load on first use (PEP 562), so that the engines (which the benchmark runner
uses) import without the ``batch`` extra; the modules that need pyarrow (``store``, and ``queries``
for Parquet query files) raise :class:`~manip_planner.errors.MissingExtraError` naming
``pip install 'manip_planner[batch]'`` when it is missing, and the ray engine does the same for Ray.
"""

import importlib

_LAZY = {
    "manip_planner.batch.engines": ("ENGINES", "EngineError", "RayUnavailableError"),
    "manip_planner.batch.generate": ("mbm_queries", "random_queries"),
    "manip_planner.batch.queries": ("DuplicateQueryIdError", "Query", "QueryFileError", "check_queries", "read_queries",
                                    "write_queries"),
    "manip_planner.batch.run": ("BatchSummary", "plan_many"),
    "manip_planner.batch.seeds": ("query_seed",),
    "manip_planner.batch.store": ("SCHEMA", "TIMING_COLUMNS", "DatasetMismatchError", "load_results"),
}

__all__ = sorted(name for names in _LAZY.values() for name in names)


def __getattr__(name: str) -> object:
    """Import a public name's module on first use (PEP 562)."""
    for module, names in _LAZY.items():
        if name in names:
            value = getattr(importlib.import_module(module), name)
            globals()[name] = value
            return value
    raise AttributeError(f"module 'manip_planner.batch' has no attribute {name!r}")
