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

Ray is optional (``pip install 'manip_planner[batch]'``); it is imported only by the ray engine.
"""

from manip_planner.batch.engines import ENGINES, EngineError, RayUnavailableError
from manip_planner.batch.generate import mbm_queries, random_queries
from manip_planner.batch.queries import DuplicateQueryIdError, Query, QueryFileError, check_queries, read_queries, write_queries
from manip_planner.batch.run import BatchSummary, plan_many
from manip_planner.batch.seeds import query_seed
from manip_planner.batch.store import SCHEMA, TIMING_COLUMNS, DatasetMismatchError, load_results

__all__ = [
    "BatchSummary",
    "DatasetMismatchError",
    "DuplicateQueryIdError",
    "ENGINES",
    "EngineError",
    "Query",
    "QueryFileError",
    "RayUnavailableError",
    "SCHEMA",
    "TIMING_COLUMNS",
    "check_queries",
    "load_results",
    "mbm_queries",
    "plan_many",
    "query_seed",
    "random_queries",
    "read_queries",
    "write_queries",
]
