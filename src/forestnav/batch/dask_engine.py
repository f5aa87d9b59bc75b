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

An address given with ``scheduler`` is asked who it is before a client is made
(:func:`identify`: Dask's own connect, handshake and ``identity`` call, all
within the connect timeout), because Dask's client waits without a bound for
a peer that accepts the connection and never answers, and reads a garbage
answer's first bytes as a frame length (then it tries to allocate exabytes).
Anything but a Dask scheduler there is a one-line :class:`EngineError`.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import os
import signal
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack, contextmanager
from multiprocessing import resource_tracker
from types import TracebackType
from typing import Any, TypeVar

from forestnav.batch.spec import BuiltMap, MapSpec
from forestnav.batch.tasks import Chunk, Outcome, run_chunk
from forestnav.errors import ForestnavError
from forestnav.maps.grid import GridMap

__all__ = [
    "DaskExecutor",
    "EngineError",
    "connect_timeout",
    "default_workers",
    "identify",
    "quiet_logs",
    "require_dask",
]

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
    """Only errors from Dask's loggers (for the command line, whose output is its report).

    In this process, and in the worker processes of a local cluster started
    afterwards (through their environment: their logging is set up when they
    import Dask), whose warnings about the tasks an interrupted campaign
    cancels would otherwise reach the terminal.
    """
    # Dask: an optional extra, imported with the engine
    import dask

    for name in ("distributed", "dask"):
        logging.getLogger(name).setLevel(logging.ERROR)
    # the workers' own errors: a task's error reaches the client through its future (and
    # the store's row); what a worker logs while an interrupted cluster closes under it is
    # noise on the terminal
    dask.config.set({_QUIET_WORKERS: "critical"})


@contextmanager
def _silenced(*names: str) -> Iterator[None]:
    """The loggers ``names`` mute for the block (their levels restored afterwards)."""
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def connect_timeout(timeout_s: float | None = None) -> float:
    """``timeout_s``, or Dask's ``distributed.comm.timeouts.connect`` (30 s unless configured)."""
    if timeout_s is not None:
        return float(timeout_s)
    # Dask: an optional extra, imported with the engine
    import dask
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), "s"))


async def _ask_identity(address: str, timeout_s: float) -> Any:
    # Dask: an optional extra, imported with the engine
    from distributed.comm import connect
    from distributed.security import Security

    comm = await connect(address, timeout=timeout_s, **Security().get_connection_args("client"))
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def identify(address: str, timeout_s: float | None = None) -> dict[str, Any]:
    """What answers at ``address``: its Dask ``identity`` (``type``, ``n_workers``, ...).

    The connection is given ``timeout_s`` (default :func:`connect_timeout`),
    the handshake and the reply a little more (``max(1, 0.2 * timeout_s)``
    seconds), in a thread of their own
    with its own event loop (so this also works where a loop is running).
    Raises a one-line :class:`EngineError` for a peer that is unreachable,
    silent, speaks another protocol or is not a scheduler.
    """
    t = connect_timeout(timeout_s)
    # Dask's connect gives up on a refused or unreachable address after t itself (it
    # retries until then); what outlasts it by this much was connected and is silent
    bound = t + max(1.0, 0.2 * t)

    async def bounded() -> Any:
        return await asyncio.wait_for(_ask_identity(address, t), bound)

    with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="forestnav-probe") as pool:
        try:
            reply = pool.submit(asyncio.run, bounded()).result()
        except TimeoutError:
            raise EngineError(
                f"cannot reach {address}: no Dask scheduler answered within {bound:g} s (something "
                "there accepted the connection and said nothing; a scheduler listens on 8786 "
                "by default), or give a longer connect timeout"
            ) from None
        except OSError as exc:  # refused, unreachable, closed mid-handshake
            text = " ".join(str(exc).split()) or type(exc).__name__
            raise EngineError(f"cannot reach {address}: {text}") from None
        except Exception as exc:  # a garbage answer: huge frame lengths, undecodable frames
            raise EngineError(
                f"cannot reach {address}: what answers there does not speak Dask's protocol "
                f"({type(exc).__name__}); give the address of a Dask scheduler (tcp://HOST:8786)"
            ) from None
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        what = f"is a Dask {kind}" if isinstance(kind, str) else "speaks Dask's protocol"
        raise EngineError(
            f"{address} {what} but is not a scheduler: give the scheduler's address (the one "
            "its workers were started with)"
        )
    return dict(reply)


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
#: the logging level of Dask in the local cluster's worker processes (:func:`quiet_logs`)
_QUIET_WORKERS = "distributed.nanny.pre-spawn-environ.DASK_LOGGING__DISTRIBUTED"


def _identity(value: T) -> T:
    return value


@contextmanager
def _without_sigint() -> Iterator[None]:
    """SIGINT blocked in this thread for the block.

    Threads inherit the signal mask of the thread that starts them, and
    processes that of the thread that forks them: the local cluster's event
    loop, started here, and every worker process it starts (restarts included)
    never see a Ctrl-C, which the terminal sends to the whole process group.
    Only this client does: it cancels the tasks and closes the cluster, instead
    of every worker dying with a traceback of its own.
    """
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    # multiprocessing's resource tracker, started on a worker's first spawn, *unblocks*
    # SIGINT in the thread that starts it (the cluster's loop): start it here first
    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class DaskExecutor:
    """A Dask client for the duration of a ``with`` block.

    ``scheduler``: the address of a running scheduler (``tcp://host:port``),
    whose workers import forestnav; it is asked who it is first (:func:`identify`),
    and a scheduler without workers is waited for ``timeout_s`` to get one.
    ``timeout_s`` bounds each of those steps (default :func:`connect_timeout`).
    Without ``scheduler``, a LocalCluster of ``workers`` processes with one
    thread each, on 127.0.0.1, without a dashboard. The cluster is started (or
    the scheduler reached) when the first chunks are run, and closed when the
    ``with`` block ends.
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
        self._quiet: ExitStack | None = None  # Dask's loggers muted until close()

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
                t = connect_timeout(self.timeout_s)
                identify(self.scheduler, t)  # bounded: Client() may wait for ever
                self.client = Client(self.scheduler, timeout=t)
                n = len(self.client.scheduler_info(n_workers=-1).get("workers", {}))
                if n == 0:
                    try:
                        self.client.wait_for_workers(1, timeout=t)
                    except TimeoutError:
                        raise EngineError(
                            f"the scheduler at {self.scheduler} has no workers (waited {t:g} "
                            f"s): start some with 'dask worker {self.scheduler}'"
                        ) from None
                    n = len(self.client.scheduler_info(n_workers=-1).get("workers", {}))
                self.workers = max(1, n)
            else:
                with _without_sigint(), dask.config.set({_TRIM: None}):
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
        except EngineError:
            self.close()
            raise
        except Exception as exc:  # OSError, TimeoutError, and whatever a peer's answer raises
            self.close()
            where = self.scheduler or "a local cluster"
            text = " ".join(str(exc).split()) or type(exc).__name__
            raise EngineError(f"cannot reach {where}: {text[:300]}") from None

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
        finished = False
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
            finished = True
        finally:
            if self.client is not None:  # not yet closed under a later finalisation
                if not finished:
                    # interrupted (Ctrl-C, a failing caller): the scheduler and the client's
                    # gathering thread log the keys cancelled here as errors, from other
                    # threads and until the cluster is closed
                    self._mute()
                for fut in futures:
                    fut.cancel()
                for fut in map_futures.values():
                    fut.release()

    def _mute(self) -> None:
        if self._quiet is None:
            self._quiet = ExitStack()
            self._quiet.enter_context(_silenced("distributed", "tornado", "asyncio"))

    def close(self) -> None:
        """Close the client and the local cluster (if this executor started one).

        Loggers muted by an interrupted :meth:`run` get their levels back afterwards.
        """
        try:
            if self.client is not None:
                self.client.close()
                self.client = None
            if self._cluster is not None:
                self._cluster.close()
                self._cluster = None
        finally:
            if self._quiet is not None:
                self._quiet.close()
                self._quiet = None

    def __exit__(
        self,
        typ: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if typ is None:
            self.close()
            return
        # an interrupted (or failed) campaign: what Dask logs while the cluster is torn
        # down mid-task (comms closed, workers lost) is not news; the caller reports the
        # interruption or the error itself, in one line
        self._mute()
        self.close()
