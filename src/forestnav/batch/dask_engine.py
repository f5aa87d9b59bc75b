"""Run campaign chunks on Dask distributed: a LocalCluster, or an existing scheduler.

Imported only by the batch paths (``forestnav batch``, ``reproduce --workers``,
tiled ingest); needs the optional extra ``pip install 'forestnav[dask]'``.

Each map the client has loaded is sent once, as a task of its own whose
argument is the map (so the scheduler can recompute it when the worker holding
it dies); the chunk tasks depend on it, and workers need no access to the
client's files. Results come back with :func:`distributed.as_completed`; the
caller commits each chunk as it arrives. A worker that dies takes its running
tasks with it and the scheduler reruns them elsewhere; a task whose workers
died ``distributed.scheduler.allowed-failures`` times (default 3) fails with
``KilledWorker`` and is stored as an error instead of being retried forever.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from types import TracebackType
from typing import Any, TypeVar

from forestnav.batch.spec import BuiltMap, MapSpec
from forestnav.batch.tasks import Chunk, Outcome, run_chunk
from forestnav.errors import ForestnavError
from forestnav.maps.grid import GridMap

__all__ = ["DaskExecutor", "EngineError", "default_workers", "quiet_logs", "require_dask"]

T = TypeVar("T")


class EngineError(ForestnavError):
    """Dask is missing, or the cluster cannot be reached or started."""


def require_dask() -> None:
    """Raise a one-line :class:`EngineError` when ``dask.distributed`` is not installed."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise EngineError(
            "this needs Dask distributed: pip install 'forestnav[dask]' (or --workers 0 to "
            "run in this process)"
        ) from None


def quiet_logs() -> None:
    """Only errors from Dask's loggers (for the command line, whose output is its report)."""
    import logging

    for name in ("distributed", "dask"):
        logging.getLogger(name).setLevel(logging.ERROR)


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


#: Dask's nannies start workers with ``MALLOC_TRIM_THRESHOLD_=65536``, which also turns
#: off glibc's adaptive mmap threshold: every search's multi-megabyte arrays on a large
#: map are then mapped and faulted in afresh, and A* on a 512x512 map runs 4-6x slower.
#: The local cluster unsets it; see the README for workers started by ``dask worker``.
_TRIM = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"


def _identity(value: T) -> T:
    return value


class DaskExecutor:
    """A Dask client for the duration of a ``with`` block.

    ``scheduler``: the address of a running scheduler (``tcp://host:port``),
    whose workers import forestnav. Without it, a LocalCluster of ``workers``
    processes with one thread each, on 127.0.0.1, without a dashboard. The
    cluster is started (or the scheduler reached) when the first chunks are run,
    and closed when the ``with`` block ends.
    """

    def __init__(
        self,
        workers: int | None = None,
        *,
        scheduler: str | None = None,
        timeout_s: float | None = None,
    ) -> None:
        require_dask()
        self.scheduler = scheduler
        self.name = "dask" if scheduler else "dask-local"
        self.workers = int(workers or default_workers()) if not scheduler else 0
        self.timeout_s = timeout_s
        self._cluster: Any = None
        self.client: Any = None

    def __enter__(self) -> DaskExecutor:
        return self

    def start(self) -> None:
        """Connect to the scheduler, or start the local cluster (once; :meth:`run` calls it)."""
        if self.client is not None:
            return
        import dask
        from distributed import Client, LocalCluster

        try:
            if self.scheduler:
                # default: Dask's distributed.comm.timeouts.connect (30 s)
                wait = {} if self.timeout_s is None else {"timeout": self.timeout_s}
                self.client = Client(self.scheduler, **wait)
                n = len(self.client.scheduler_info(n_workers=-1).get("workers", {}))
                self.workers = max(1, n)
            else:
                with dask.config.set({_TRIM: None}):
                    self._cluster = LocalCluster(
                        n_workers=self.workers,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None,
                        # the scheduler's HTTP endpoint: loopback, any free port
                        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                    )
                self.client = Client(self._cluster)
        except OSError as exc:  # includes TimeoutError
            self.close()
            where = self.scheduler or "a local cluster"
            raise EngineError(f"cannot reach {where}: {' '.join(str(exc).split())}") from None

    def submit(self, func: Callable[..., Any], *args: Any, key: str) -> Any:
        """Submit one task with a unique key (never deduplicated against earlier ones)."""
        return self.client.submit(func, *args, key=f"{key}-{uuid.uuid4().hex[:8]}", pure=False)

    def map_ordered(self, func: Callable[[Any], T], items: Sequence[Any], *, key: str) -> list[T]:
        """``[func(x) for x in items]`` as one task per item; the first failure is raised."""
        self.start()
        futures = [self.submit(func, x, key=f"{key}-{i}") for i, x in enumerate(items)]
        try:
            return list(self.client.gather(futures))
        finally:
            for f in futures:
                f.release()

    def run(
        self, chunks: Sequence[Chunk], maps: Mapping[MapSpec, GridMap | BuiltMap]
    ) -> Iterator[tuple[Chunk, list[Outcome] | BaseException]]:
        from distributed import as_completed

        if not chunks:
            return
        self.start()
        map_futures = {
            spec: self.submit(_identity, grid, key=f"forestnav-map-{spec.digest or 'x'}")
            for spec, grid in maps.items()
            if any(c.map == spec for c in chunks)
        }
        futures = {
            self.submit(
                run_chunk, chunk, map_futures.get(chunk.map), key=f"forestnav-chunk-{chunk.key}"
            ): chunk
            for chunk in chunks
        }
        try:
            for fut, result in as_completed(futures, with_results=True, raise_errors=False):
                chunk = futures.pop(fut)
                if fut.status == "error":
                    yield chunk, result[1] if isinstance(result, tuple) else fut.exception()
                elif fut.status == "cancelled":
                    yield chunk, RuntimeError("the task was cancelled")
                else:
                    yield chunk, result
                fut.release()
        finally:
            for fut in futures:
                fut.cancel()
            for fut in map_futures.values():
                fut.release()

    def close(self) -> None:
        """Close the client and the local cluster (if this executor started one)."""
        if self.client is not None:
            self.client.close()
            self.client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __exit__(
        self,
        typ: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
