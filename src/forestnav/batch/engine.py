"""The campaign driver, independent of the engine that runs the tasks.

:func:`run_batch` skips the runs already in the store, groups the rest into
chunks (:func:`chunk_size`), hands them to an executor, and commits each
chunk's rows to the store the moment that chunk comes back, in completion
order. A chunk whose task failed as a whole (its worker died too often, its
result could not be sent) is stored as one ``error`` row per run, with the
reason. The workers never touch the store: only this client writes it.

Executors: :class:`SerialExecutor` runs the chunks in this process;
:class:`forestnav.batch.dask_engine.DaskExecutor` on a Dask cluster.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from forestnav.batch.campaign import BatchRun
from forestnav.batch.spec import BuiltMap, MapSpec
from forestnav.batch.store import Store
from forestnav.batch.tasks import ERROR, Chunk, Outcome, error_row, one_line, run_chunk
from forestnav.errors import is_interrupt
from forestnav.maps.grid import GridMap

__all__ = [
    "MAX_CHUNK",
    "BatchCounts",
    "Executor",
    "SerialExecutor",
    "chunk_size",
    "make_chunks",
    "run_batch",
]

#: most runs in one task: bounds the work lost with a worker and the wait for a commit
MAX_CHUNK = 64
#: tasks per worker the chunk rule aims for, when the cap allows (load balance at the end)
TASKS_PER_WORKER = 4


def chunk_size(n_runs: int, workers: int, *, max_chunk: int = MAX_CHUNK) -> int:
    """Runs per task: ``ceil(n_runs / (4 * workers))``, clamped to ``[1, max_chunk]``.

    A Dask task costs a few milliseconds of scheduling and transfer, more than
    a short grid query (7-8 ms against 0.3-3 ms, ``benchmarks/bench_batch.py``),
    so short queries travel in chunks. The chunk is the smallest that makes at
    most four tasks per worker, so that the workers stay busy to the end (a
    worker that finishes early takes another task) while the tasks are few; at
    most ``max_chunk`` runs per task bound what a lost worker takes with it and
    how long a finished run waits for its commit. Large campaigns are capped,
    and then have more tasks per worker.

    Examples
    --------
    >>> chunk_size(2000, 2), chunk_size(100, 2), chunk_size(3, 8)
    (64, 13, 1)
    """
    if n_runs <= 0:
        return 1
    return max(1, min(max_chunk, math.ceil(n_runs / (TASKS_PER_WORKER * max(1, workers)))))


def make_chunks(runs: Sequence[BatchRun], size: int) -> list[Chunk]:
    """Consecutive runs on the same map, at most ``size`` per chunk (spec order kept)."""
    out: list[Chunk] = []
    current: list[BatchRun] = []
    for r in runs:
        if current and (len(current) >= size or r.spec.map != current[0].spec.map):
            out.append(Chunk(current[0].spec.map, tuple(current)))
            current = []
        current.append(r)
    if current:
        out.append(Chunk(current[0].spec.map, tuple(current)))
    return out


class Executor(Protocol):
    """Runs chunks somewhere and yields each with its outcomes as it completes."""

    name: str
    workers: int

    def run(
        self, chunks: Sequence[Chunk], maps: Mapping[MapSpec, GridMap | BuiltMap]
    ) -> Iterator[tuple[Chunk, list[Outcome] | BaseException]]:
        """Yield ``(chunk, outcomes)``, or ``(chunk, exception)`` when its task failed."""
        ...


class SerialExecutor:
    """Every chunk in this process, one after another (no engine needed)."""

    name = "serial"
    workers = 1

    def run(
        self, chunks: Sequence[Chunk], maps: Mapping[MapSpec, GridMap | BuiltMap]
    ) -> Iterator[tuple[Chunk, list[Outcome] | BaseException]]:
        for chunk in chunks:
            try:
                yield chunk, run_chunk(chunk, maps.get(chunk.map))
            except Exception as exc:
                if is_interrupt(exc):  # a Ctrl-C inside compiled code
                    raise KeyboardInterrupt from exc
                yield chunk, exc


@dataclass
class BatchCounts:
    """What a campaign did: runs in it, already stored, run now, failed (status ``error``)."""

    total: int = 0
    skipped: int = 0
    ran: int = 0
    failed: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    chunks: int = 0
    chunk_size: int = 0
    engine: str = ""
    workers: int = 0
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """The ``--json`` object."""
        return {
            "total": self.total,
            "skipped": self.skipped,
            "ran": self.ran,
            "failed": self.failed,
            "statuses": dict(sorted(self.statuses.items())),
            "chunks": self.chunks,
            "chunk_size": self.chunk_size,
            "engine": self.engine,
            "workers": self.workers,
            "seconds": self.seconds,
        }


def run_batch(
    runs: Sequence[BatchRun],
    store: Store,
    executor: Executor,
    *,
    maps: Mapping[MapSpec, GridMap | BuiltMap] | None = None,
    name: str = "campaign",
    spec_text: str = "",
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> BatchCounts:
    """Run every run not yet in ``store`` on ``executor``, committing rows as chunks finish.

    ``chunk`` fixes the runs per task (default :func:`chunk_size`); ``progress``
    is called with the number of runs each finished chunk held.
    """
    t0 = time.perf_counter()
    stored = store.keys()
    todo = [r for r in runs if r.key not in stored]
    counts = BatchCounts(
        total=len(runs),
        skipped=len(runs) - len(todo),
        engine=executor.name,
        workers=executor.workers,
    )
    if todo:
        start = getattr(executor, "start", None)
        if start is not None:  # a cluster's size is known once it is reached
            start()
            counts.workers = executor.workers
        size = chunk or chunk_size(len(todo), executor.workers)
        chunks = make_chunks(todo, size)
        counts.chunks, counts.chunk_size = len(chunks), size
        exp_id = store.begin_experiment(
            name,
            spec=spec_text,
            engine=executor.name,
            workers=executor.workers,
            runs_total=len(runs),
        )
        for ch, outcome in executor.run(chunks, maps or {}):
            if isinstance(outcome, BaseException):
                why = f"task failed: {one_line(outcome)}"
                outcome = [(error_row(r, why), None) for r in ch.runs]
            rows = [{**row, "experiment_id": exp_id} for row, _ in outcome]
            paths = {row["key"]: p for row, p in outcome if p is not None}
            store.add(rows, paths)
            for row in rows:
                counts.ran += 1
                st = str(row.get("status"))
                counts.statuses[st] = counts.statuses.get(st, 0) + 1
                counts.failed += st == ERROR
            if progress is not None:
                progress(len(ch.runs))
    counts.seconds = time.perf_counter() - t0
    return counts
