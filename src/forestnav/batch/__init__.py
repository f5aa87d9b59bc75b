"""Campaigns: many plans as tasks on a distributed engine, results in a resumable store.

* :mod:`~forestnav.batch.campaign`: a YAML spec expanded into runs, each with
  its store key (:func:`run_key`);
* :mod:`~forestnav.batch.store`: the SQLite store (one row per run, WAL);
* :mod:`~forestnav.batch.tasks`: what a worker runs (a chunk of runs on one map);
* :mod:`~forestnav.batch.engine`: the driver (skip, chunk, commit per finished
  chunk) and the in-process executor;
* :mod:`~forestnav.batch.dask_engine`: the Dask executor (optional extra
  ``forestnav[dask]``, imported only when used);
* :mod:`~forestnav.batch.summary`: the per-map, per-planner table, CSV and figures;
* :mod:`~forestnav.batch.report`: the same as one HTML page that reads offline.
"""

from forestnav.batch.campaign import (
    BatchRun,
    Campaign,
    load_campaign,
    parse_campaign,
    random_pairs,
    resolved_params,
    run_key,
)
from forestnav.batch.engine import BatchCounts, SerialExecutor, chunk_size, make_chunks, run_batch
from forestnav.batch.store import RUN_COLUMNS, Store
from forestnav.batch.summary import format_summary, plot_store, summarize, write_summary_csv

__all__ = [
    "RUN_COLUMNS",
    "BatchCounts",
    "BatchRun",
    "Campaign",
    "SerialExecutor",
    "Store",
    "chunk_size",
    "format_summary",
    "load_campaign",
    "make_chunks",
    "parse_campaign",
    "plot_store",
    "random_pairs",
    "resolved_params",
    "run_batch",
    "run_key",
    "summarize",
    "write_summary_csv",
]
