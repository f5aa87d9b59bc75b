"""What a worker runs: a chunk of runs on one map, each run turned into a store row.

This module is all a worker needs (besides forestnav itself): it imports no
engine. Every exception of a run is caught and becomes a row with status
``error`` and the exception's one-line message, so a failing run neither stops
its chunk nor the campaign.
"""

from __future__ import annotations

import hashlib
import os
import socket
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from forestnav import __version__
from forestnav.batch.campaign import BatchRun
from forestnav.batch.spec import BuiltMap, MapSpec, execute, provide_map
from forestnav.batch.store import RUN_COLUMNS
from forestnav.errors import is_interrupt
from forestnav.maps.grid import GridMap
from forestnav.registry import plan

__all__ = [
    "ERROR",
    "FLOWN",
    "Chunk",
    "Outcome",
    "error_row",
    "one_line",
    "run_chunk",
    "run_task",
    "warm_up",
]

#: status of a run that raised, or whose task was lost
ERROR = "error"

#: the stage a kept path's record holds a 2D path flown on a voxel map under
FLOWN = "flown"

#: a store row and, for runs that keep it, their path (``{"path", "stages"}``)
Outcome = tuple[dict[str, Any], dict[str, Any] | None]


@dataclass(frozen=True)
class Chunk:
    """Runs that one task executes, all on the same map."""

    map: MapSpec
    runs: tuple[BatchRun, ...]

    @property
    def key(self) -> str:
        """A name for the task: a hash of its runs' keys."""
        h = hashlib.blake2b(digest_size=10)
        for r in self.runs:
            h.update(r.key.encode())
        return h.hexdigest()


def one_line(exc: BaseException, limit: int = 300) -> str:
    """``Type: message`` on one line, at most ``limit`` characters."""
    text = " ".join(str(exc).split())
    text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _base_row(run: BatchRun) -> dict[str, Any]:
    spec = run.spec
    start = spec.start or (None, None)
    goal = spec.goal or (None, None)
    return {
        "key": run.key,
        "experiment": spec.experiment,
        "map": spec.map.label,
        "map_digest": spec.map.digest or None,
        "source": run.source or None,
        "query": run.query,
        "planner": spec.planner,
        "config": run.config,
        "params": run.params,
        "start_x": start[0],
        "start_y": start[1],
        "goal_x": goal[0],
        "goal_y": goal[1],
        "optimal": spec.optimal,
        "repeats": spec.repeats,
        "worker": _worker(),
        "finished": time.time(),
        "forestnav": __version__,
        **{k: v for k, v in spec.labels if k in RUN_COLUMNS},
        **dict(run.extra),
    }


def error_row(run: BatchRun, message: str) -> dict[str, Any]:
    """The row of a run that could not produce a result: status ``error`` and why."""
    return {**_base_row(run), "status": ERROR, "success": False, "message": message}


_RENAMED = {"nodes": "expanded", "optimal_cost": "optimal"}


def run_task(run: BatchRun) -> Outcome:
    """Run one :class:`~forestnav.batch.campaign.BatchRun`; its store row (and path, if kept)."""
    try:
        row, result = execute(run.spec)
    except Exception as exc:  # a failed run is a row, not a failed campaign
        if is_interrupt(exc):  # a Ctrl-C inside compiled code: the campaign stops
            raise KeyboardInterrupt from exc
        return error_row(run, one_line(exc)), None
    out = _base_row(run)
    for k, v in row.items():
        if v is not None:
            out[_RENAMED.get(k, k)] = v
    out["waypoints"] = int(result.path.shape[0])
    if not result.ok:
        out["message"] = result.message
    path = None
    if run.keep_path:
        stages = {k: np.asarray(v).tolist() for k, v in result.stages.items()}
        if "flown" in result.flags:  # a 2D path flown on a voxel map, (N, 3) voxels
            stages[FLOWN] = np.asarray(result.flags["flown"]).tolist()
        path = {"path": result.path.tolist(), "stages": stages}
    return out, path


#: planner configurations this process has run once (compiled kernels loaded)
_WARM: set[tuple[str, tuple[tuple[str, Any], ...]]] = set()


def warm_up(planner: str, params: tuple[tuple[str, Any], ...]) -> None:
    """Run a configuration once on a small free map, so no stored time holds the kernel's load.

    The first call of a compiled search in a process loads (or compiles) it,
    which takes far longer than a query; each worker does it once per
    configuration, before its first timed run.
    """
    key = (planner, params)
    if key in _WARM:
        return
    _WARM.add(key)

    try:
        plan(GridMap(np.zeros((8, 8), bool)), (0, 0), (7, 7), planner, **dict(params))
    except Exception as exc:  # the timed run reports whatever is wrong with the configuration
        if is_interrupt(exc):
            raise KeyboardInterrupt from exc


def run_chunk(chunk: Chunk, grid: GridMap | BuiltMap | None = None) -> list[Outcome]:
    """Run every run of a chunk, in order; ``grid`` is the chunk's map when the client sent it."""
    if grid is not None:
        provide_map(chunk.map, grid)
    out = []
    for r in chunk.runs:
        try:
            warm_up(r.spec.planner, r.spec.params)
        except TypeError:  # unhashable parameter values: no warm-up
            pass
        out.append(run_task(r))
    return out
