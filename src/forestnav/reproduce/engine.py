"""The paper's experiments on the batch engine: specs as store runs, CSVs written from the store.

:class:`StoreRunner` takes the place of :func:`~forestnav.batch.spec.run_specs`
in an experiment's :class:`~forestnav.reproduce.common.Context`: it turns each
:class:`~forestnav.batch.spec.RunSpec` into a store run (keyed by the map's
content, the query, the planner, its resolved parameters, the forestnav
version and the experiment's labels and repeats), runs the ones not yet stored
on an executor (in this process, or Dask), commits each row as it comes back,
and then writes the experiment's CSV, in spec order, from the store. An
interrupted reproduction resumes where it stopped; the report and figures are
drawn from those CSVs and the paths kept in the store.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np

from forestnav.batch.campaign import BatchRun, resolved_params, run_key
from forestnav.batch.engine import Executor, run_batch
from forestnav.batch.spec import RunSpec, build_map, map_digest
from forestnav.batch.store import Store
from forestnav.reproduce.common import COLUMNS, write_rows

__all__ = ["StoreRunner", "batch_run", "csv_row"]

_BOOL = {"success", "collision", "smoothing_fallback"}


def batch_run(spec: RunSpec, *, keep_path: bool = False) -> BatchRun:
    """The store run of an experiment's spec (its key covers the labels and repeats too)."""
    built = build_map(spec.map)
    start, goal = spec.query()
    params = dict(spec.params)
    resolved = resolved_params(spec.planner, params)
    extra = {
        "experiment": spec.experiment,
        "labels": [list(x) for x in spec.labels],
        "repeats": spec.repeats,
        "reference": spec.reference,
        "is_reference": spec.is_reference,
    }
    digest = map_digest(built.grid)
    key = run_key(digest, start, goal, spec.planner, resolved, extra)
    label = spec.planner + "".join(f" {k}={v}" for k, v in sorted(params.items()))
    return BatchRun(
        spec,
        key,
        label,
        json.dumps(resolved, sort_keys=True),
        source=spec.experiment,
        keep_path=keep_path,
        extra=(("map_digest", digest),),
    )


def csv_row(row: dict[str, Any]) -> dict[str, Any]:
    """A store row as a row of the experiments' CSV (their ``COLUMNS``)."""
    out: dict[str, Any] = {}
    for col in COLUMNS:
        src = {"nodes": "expanded", "optimal_cost": "optimal"}.get(col, col)
        v = row.get(src)
        out[col] = bool(v) if col in _BOOL and v is not None else v
    return out


class StoreRunner:
    """Run experiment specs on ``executor`` into ``store``; write each CSV from the store."""

    def __init__(
        self,
        store: Store,
        executor: Executor,
        *,
        log: Callable[[str], None] = print,
    ) -> None:
        self.store = store
        self.executor = executor
        self.log = log

    def __call__(
        self,
        specs: Sequence[RunSpec],
        csv_path: str | os.PathLike[str],
        columns: Iterable[str] = COLUMNS,
        *,
        on_result: Callable[[RunSpec, dict[str, Any], Any], None] | None = None,
        progress: Callable[..., None] | None = None,
    ) -> list[dict[str, Any]]:
        """Like :func:`~forestnav.batch.spec.run_specs`, through the store.

        ``on_result`` sees each spec, its row and an object with the stored
        ``path`` and ``stages`` (the runs of an experiment with ``on_result``
        keep their paths in the store).
        """
        runs = [batch_run(s, keep_path=on_result is not None) for s in specs]
        maps = {s.map: build_map(s.map) for s in specs}
        name = specs[0].experiment if specs else "reproduce"
        stored = len(self.store.keys() & {r.key for r in runs})
        if stored:
            self.log(f"{name}: {stored} of {len(runs)} runs already in the store")
            if progress is not None:
                progress(stored)
        counts = run_batch(
            runs,
            self.store,
            self.executor,
            maps=maps,
            name=name,
            progress=None if progress is None else lambda n: progress(n),
        )
        if counts.failed:
            self.log(f"{name}: {counts.failed} runs failed (status error in the store)")
        by_key = {r["key"]: r for r in self.store.rows()}
        rows = [csv_row(by_key[r.key]) for r in runs]
        write_rows(csv_path, rows)
        if on_result is not None:
            paths = self.store.paths(r.key for r in runs)
            for spec, run, row in zip(specs, runs, rows, strict=True):
                p = paths.get(run.key)
                if p is None:
                    continue
                result = SimpleNamespace(
                    path=np.asarray(p["path"], dtype=np.float64).reshape(-1, 2),
                    stages={k: np.asarray(v, dtype=np.float64) for k, v in p["stages"].items()},
                )
                on_result(spec, row, result)
        return rows
