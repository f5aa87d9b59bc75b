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

Table 4's runs on voxel maps (:class:`~forestnav.batch.spec.MapSpec` of kind
``cloud3d``) go through the store the same way: their key holds the voxel
map's content (:func:`voxel_digest`) and, for the runs in 3D, the 3D planner's
resolved parameters; their rows have the store's voxel columns (``start_z``,
``variant``, climbs, heights). Workers build a voxel map from its cloud
themselves (the client sends only 2D maps), so they need the cloud's file.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np

from forestnav.batch.campaign import BatchRun, resolved_params, run_key
from forestnav.batch.engine import Executor, run_batch
from forestnav.batch.rows import format_row
from forestnav.batch.spec import RunSpec, build_map, build_voxels, map_digest
from forestnav.batch.store import Store
from forestnav.batch.tasks import FLOWN
from forestnav.errors import InvalidParameterError
from forestnav.fileio import atomic_write, jsonable
from forestnav.maps.grid import occupancy_digest
from forestnav.maps.voxel import VoxelMap
from forestnav.registry import get_planner
from forestnav.reproduce.common import COLUMNS

__all__ = ["StoreRunner", "batch_run", "csv_row", "voxel_digest"]

_BOOL = {"success", "collision", "smoothing_fallback"}
#: CSV column -> store column, where they differ
_STORE_NAME = {"nodes": "expanded", "optimal_cost": "optimal"}


def voxel_digest(vm: VoxelMap) -> str:
    """A hash of a voxel map's content: shape, voxel size, origin, margin, occupancy, ground.

    Examples
    --------
    >>> a = VoxelMap(np.zeros((2, 3, 4), bool), resolution=0.2)
    >>> occ = np.zeros((2, 3, 4), bool); occ[1, 2, 3] = True
    >>> voxel_digest(a) == voxel_digest(VoxelMap(np.zeros((2, 3, 4), bool), resolution=0.2))
    True
    >>> voxel_digest(a) == voxel_digest(VoxelMap(occ, resolution=0.2))
    False
    """
    h = hashlib.blake2b(digest_size=16)
    doc = [list(vm.occupancy.shape), vm.resolution, list(vm.origin), vm.inflation_m]
    h.update(json.dumps(doc).encode())
    h.update(occupancy_digest(vm.occupancy))
    if vm.obstacles is not None:
        h.update(b"obstacles" + occupancy_digest(vm.obstacles))
    if vm.ground is not None:
        g = vm.ground
        h.update(json.dumps([g.resolution, list(g.origin), list(g.elevation.shape)]).encode())
        h.update(np.ascontiguousarray(g.elevation, dtype=np.float64).tobytes())
    return h.hexdigest()


def _resolved3d(planner: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """Every field a 3D plan with these parameters runs with (the 3D registry's defaults)."""
    search, validity, post = get_planner(planner).configs(dict(params), "voxel")
    doc: dict[str, Any] = jsonable({**search.as_dict(), **validity.as_dict(), **post.as_dict()})
    return doc


def batch_run(spec: RunSpec, *, keep_path: bool = False) -> BatchRun:
    """The store run of an experiment's spec (its key covers the labels and repeats too)."""
    params = dict(spec.params)
    start: Sequence[int]
    goal: Sequence[int]
    if spec.map.kind == "cloud3d":  # a voxel map: 3D queries; 2D planners on its slices
        if spec.start is None or spec.goal is None:
            raise InvalidParameterError(
                f"a run on the voxel map {spec.map.label} needs a start and a goal"
            )
        start, goal = spec.start, spec.goal
        digest = voxel_digest(build_voxels(spec.map))
        in3d = dict(spec.labels).get("variant", "3d") == "3d"
        resolved = (_resolved3d if in3d else resolved_params)(spec.planner, params)
    else:
        start, goal = spec.query()
        digest = map_digest(build_map(spec.map).grid)
        resolved = resolved_params(spec.planner, params)
    extra = {
        "experiment": spec.experiment,
        "labels": [list(x) for x in spec.labels],
        "repeats": spec.repeats,
        "reference": spec.reference,
        "is_reference": spec.is_reference,
    }
    key = run_key(digest, start, goal, spec.planner, resolved, extra)
    label = spec.planner + "".join(f" {k}={v}" for k, v in sorted(params.items()))
    if spec.map.kind == "cloud3d":  # the same planner in 3D and on the 2D maps: apart
        label = f"{dict(spec.labels).get('variant', '3d')}:{label}"
    return BatchRun(
        spec,
        key,
        label,
        json.dumps(resolved, sort_keys=True),
        source=spec.experiment,
        keep_path=keep_path,
        extra=(("map_digest", digest),),
    )


def csv_row(row: dict[str, Any], columns: Iterable[str] = COLUMNS) -> dict[str, Any]:
    """A store row as a row of an experiment's CSV (``COLUMNS``, or table 4's ``COLUMNS4``).

    Columns typed ``bool`` (in a ``{column: type}`` mapping; else the usual
    flags) come back as booleans from the store's 0/1.
    """
    types = columns if isinstance(columns, Mapping) else {}
    out: dict[str, Any] = {}
    for col in columns:
        v = row.get(_STORE_NAME.get(col, col))
        flag = types.get(col) is bool if types else col in _BOOL
        out[col] = bool(v) if flag and v is not None else v
    return out


def _write_csv(
    path: str | os.PathLike[str], rows: Sequence[dict[str, Any]], cols: list[str]
) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(format_row(r, cols))
    with atomic_write(path, "w") as fh:
        fh.write(buf.getvalue())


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
        # 2D maps go to the workers; a voxel map each worker builds from its cloud
        maps = {s.map: build_map(s.map) for s in specs if s.map.kind != "cloud3d"}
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
        cols = list(columns)
        rows = [csv_row(by_key[r.key], columns) for r in runs]
        _write_csv(csv_path, rows, cols)
        if on_result is not None:
            paths = self.store.paths(r.key for r in runs)
            for spec, run, row in zip(specs, runs, rows, strict=True):
                p = paths.get(run.key)
                if p is None:
                    continue
                stages = {k: _points(v) for k, v in p["stages"].items()}
                flown = stages.pop(FLOWN, None)
                result = SimpleNamespace(
                    path=_points(p["path"]),
                    stages=stages,
                    flags={} if flown is None else {"flown": flown},
                    ok=bool(by_key[run.key].get("success")),
                )
                on_result(spec, row, result)
        return rows


def _points(values: Any) -> np.ndarray:
    """A stored path as ``(N, 2)`` or ``(N, 3)`` points (an empty one as ``(0, 2)``)."""
    a = np.asarray(values, dtype=np.float64)
    return a if a.ndim == 2 else a.reshape(-1, 2)
