"""Experiment runs as tasks: a serialisable :class:`RunSpec` in, one CSV row out.

Every row of every experiment is one :func:`run_one` call whose output depends
only on its spec (wall times aside): the map is rebuilt from a
:class:`MapSpec` (a seeded generator, a point cloud through ingest, or a map
file; built once per process and cached), the reference cost against which
lengths are compared is computed from the same map and query (cached too), and
the row records the planner's *resolved* configuration, not the keywords the
caller passed. Specs are frozen dataclasses of plain values, so they hash,
pickle and can be sent to another process or machine.

:func:`run_specs` runs a list of specs and streams the rows into a CSV as
they finish (``<name>.csv.partial``, renamed to ``<name>.csv`` at the end).
"""

from __future__ import annotations

import csv
import functools
import hashlib
import json
import math
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from forestnav import __version__
from forestnav.batch.rows import format_row, run_row, timed
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import InvalidParameterError, MapFormatError
from forestnav.fileio import jsonable
from forestnav.maps.generate import forest_map, random_map
from forestnav.maps.grid import GridMap, occupancy_digest
from forestnav.maps.io import load_grid
from forestnav.maps.voxel import VoxelMap
from forestnav.metrics import path_metrics
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.result import PlanResult
from forestnav.pointcloud import build_forest_grid
from forestnav.pointcloud.ingest import IngestConfig
from forestnav.pointcloud.voxelmap import ingest_voxels
from forestnav.registry import plan, run_planner

__all__ = [
    "BuiltMap",
    "MapSpec",
    "RunSpec",
    "build_map",
    "execute",
    "map_digest",
    "provide_map",
    "reference_cost",
    "run_one",
    "run_specs",
]


@dataclass(frozen=True)
class MapSpec:
    """How to build an experiment's map, from plain values.

    ``kind``:

    * ``"random"``: :func:`~forestnav.maps.random_map` with ``size``, ``ratio``,
      ``seed`` and, when given, the ``start``/``goal`` it must keep free and
      connected;
    * ``"cloud"``: the point cloud ``path`` through
      :func:`~forestnav.pointcloud.build_forest_grid` onto ``shape`` (W, H) cells;
    * ``"plantation"``: :func:`~forestnav.maps.forest_map` of ``shape`` cells of
      ``resolution`` metres, seeded;
    * ``"file"``: a map file ``path`` read by :func:`~forestnav.maps.load_grid`;
      with a ``digest`` (:func:`map_digest` of the map it was planned on) a file
      whose content has changed since is an error, not a silently different map;
    * ``"cloud3d"``: the point cloud ``path`` through
      :func:`~forestnav.pointcloud.voxelmap.ingest_voxels`: a voxel map of the
      height ``band`` (metres above ground) in voxels of ``resolution`` metres.
      Its runs are executed by :func:`execute3d`, with
      voxel queries ``(x, y, z)``.
    """

    kind: str
    size: int = 0
    ratio: float = 0.0
    seed: int = 0
    start: tuple[int, int] | None = None
    goal: tuple[int, int] | None = None
    path: str = ""
    shape: tuple[int, int] | None = None
    resolution: float = 0.2
    digest: str = ""
    band: tuple[float, float] | None = None

    @property
    def label(self) -> str:
        """A short name for the map column of the rows."""
        if self.kind == "random":
            return f"random{self.size}-{round(100 * self.ratio)}-s{self.seed}"
        if self.kind in ("cloud", "file", "cloud3d"):
            return Path(self.path).name
        return f"plantation-s{self.seed}"


@dataclass(frozen=True)
class BuiltMap:
    """A built map and what its generator decided (the query it keeps, its attempt)."""

    grid: GridMap
    start: tuple[int, int] | None = None
    goal: tuple[int, int] | None = None
    attempt: int = 0
    info: dict[str, Any] = field(default_factory=dict)


def map_digest(grid: GridMap) -> str:
    """A hash of a map's content: shape, cell size, origin and occupancy (raw and blocked).

    Two files that hold the same map (a ``.map`` and its ``.npy``) have the same
    digest; a changed cell changes it.

    Examples
    --------
    >>> import numpy as np
    >>> a = GridMap(np.zeros((3, 4), bool))
    >>> occ = np.zeros((3, 4), bool); occ[1, 2] = True
    >>> map_digest(a) == map_digest(GridMap(np.zeros((3, 4), bool)))
    True
    >>> map_digest(a) == map_digest(GridMap(occ))
    False
    """
    h = hashlib.blake2b(digest_size=16)
    h.update(json.dumps([list(grid.shape), grid.resolution, list(grid.origin)]).encode())
    h.update(occupancy_digest(grid.occupancy))
    h.update(occupancy_digest(grid.raw_occupancy))
    return h.hexdigest()


#: maps handed to this process ready-built (see :func:`provide_map`), by spec
_PROVIDED: dict[MapSpec, BuiltMap] = {}
_PROVIDED_MAX = 16


def provide_map(spec: MapSpec, grid: GridMap | BuiltMap) -> None:
    """Hand this process the map of ``spec`` ready-built (a worker that got it from its client).

    :func:`build_map` then returns it instead of reading or generating the map
    (a :class:`BuiltMap` keeps the generator's query and attempt); a
    ``spec.digest`` must match the grid's content. At most 16 maps are held.
    """
    if spec in _PROVIDED:
        return
    built = grid if isinstance(grid, BuiltMap) else BuiltMap(grid, info={"source": spec.path})
    if spec.digest and map_digest(built.grid) != spec.digest:
        raise MapFormatError(f"the map handed over for {spec.label} does not match its digest")
    if len(_PROVIDED) >= _PROVIDED_MAX:
        _PROVIDED.pop(next(iter(_PROVIDED)))
    _PROVIDED[spec] = built


def build_map(spec: MapSpec) -> BuiltMap:
    """Build (once per process) the map a :class:`MapSpec` describes."""
    provided = _PROVIDED.get(spec)
    return provided if provided is not None else _build_map(spec)


@functools.lru_cache(maxsize=16)
def _build_map(spec: MapSpec) -> BuiltMap:
    if spec.kind == "random":
        rm = random_map(
            spec.size, ratio=spec.ratio, seed=spec.seed, start=spec.start, goal=spec.goal
        )
        return BuiltMap(rm.grid, rm.start, rm.goal, rm.attempt)
    if spec.kind == "cloud":
        res = build_forest_grid(spec.path, grid=spec.shape)
        info = {
            "source": spec.path,
            "band_m": list(res.config.band_m),
            "cell_m": res.grid.resolution,
            "obstacle_fraction": float(res.obstacles.mean()),
            "unknown_fraction": float(res.unknown.mean()),
            "ingest_s": res.seconds,
        }
        return BuiltMap(res.grid, info=info)
    if spec.kind == "plantation":
        w, h = spec.shape or (246, 200)
        r = spec.resolution
        g = forest_map(width_m=w * r, height_m=h * r, resolution=r, seed=spec.seed)
        return BuiltMap(
            g, info={"source": "generated", "generator": f"forest_map(seed={spec.seed})"}
        )
    if spec.kind == "file":
        grid = load_grid(spec.path)
        if spec.digest and map_digest(grid) != spec.digest:
            raise MapFormatError(
                f"map file {spec.path} has changed since the runs were planned (content digest)"
            )
        return BuiltMap(grid, info={"source": spec.path})
    raise InvalidParameterError(
        f"unknown map kind {spec.kind!r}; use random, cloud, plantation or file"
    )


@functools.lru_cache(maxsize=4096)
def reference_cost(spec: MapSpec, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """The optimal octile cost of a query (A*, no corner cutting): what lengths are compared to."""
    r = plan(build_map(spec).grid, start, goal, "astar")
    return float(r.stats.cost) if r.ok else float("nan")


@dataclass(frozen=True)
class RunSpec:
    """One run of an experiment: map, query, planner, parameters, repeats, row labels.

    ``start``/``goal`` ``None`` take the map generator's query. ``labels`` are
    extra columns of the row (``stage``, ``pair``, ...). ``reference``: compare
    the length with the optimal cost of the same query (``optimal_cost`` and
    ``rel_length``); ``is_reference``: this run *is* that optimum (its
    ``rel_length`` is 1 by definition, whatever the rounding of its own length).
    ``optimal``: the query's optimal cost when it is known beforehand (a Moving AI
    scenario's ``optimal_length``); it is then the reference, not a computed one.
    """

    experiment: str
    map: MapSpec
    planner: str
    params: tuple[tuple[str, Any], ...] = ()
    #: cells ``(x, y)``; voxels ``(x, y, z)`` on a 3D map (``MapSpec`` kind ``cloud3d``)
    start: tuple[int, ...] | None = None
    goal: tuple[int, ...] | None = None
    repeats: int = 1
    labels: tuple[tuple[str, Any], ...] = ()
    reference: bool = True
    is_reference: bool = False
    optimal: float | None = None

    @classmethod
    def make(
        cls,
        experiment: str,
        map_spec: MapSpec,
        planner: str,
        params: dict[str, Any] | None = None,
        **kw: Any,
    ) -> RunSpec:
        """A spec from a params dict and label keywords (``labels={"stage": ...}``)."""
        labels = kw.pop("labels", {})
        return cls(
            experiment,
            map_spec,
            planner,
            tuple(sorted((params or {}).items())),
            labels=tuple(labels.items()),
            **kw,
        )

    def query(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """The start and goal cells of the run."""
        built = build_map(self.map)
        s = self.start if self.start is not None else built.start
        g = self.goal if self.goal is not None else built.goal
        if s is None or g is None:
            raise InvalidParameterError(f"run on {self.map.label} needs a start and a goal")
        return cast("tuple[int, int]", s), cast("tuple[int, int]", g)

    def key(self) -> str:
        """A stable hash of everything the row depends on (and the forestnav version)."""
        doc = json.dumps([asdict(self), __version__], sort_keys=True, default=str)
        return hashlib.blake2b(doc.encode(), digest_size=16).hexdigest()


def execute(spec: RunSpec) -> tuple[dict[str, Any], PlanResult]:
    """Run one spec: the CSV row and the planner's result (for figures of example paths)."""
    if spec.map.kind == "cloud3d":  # a voxel map: the 3D runner
        return execute3d(spec)

    built = build_map(spec.map)
    start, goal = spec.query()
    labels = dict(spec.labels)
    base = {
        "experiment": spec.experiment,
        "map": labels.pop("map", spec.map.label),
        "size": spec.map.size or built.grid.width,
        "seed": spec.map.seed,
        "attempt": built.attempt,
        **labels,
    }
    if spec.optimal is not None:
        optimal: float | None = float(spec.optimal)
    else:
        optimal = reference_cost(spec.map, start, goal) if spec.reference else None
    row, result = run_row(
        built.grid,
        start,
        goal,
        spec.planner,
        dict(spec.params),
        repeats=spec.repeats,
        base=base,
        optimal_cost=optimal if optimal == optimal else None,
    )
    if spec.is_reference and result.ok:
        row.update(optimal_cost=result.stats.cost, rel_length=1.0)
    return row, result


def run_one(spec: RunSpec) -> dict[str, Any]:
    """The CSV row of one run; it depends only on ``spec`` (times aside)."""
    return execute(spec)[0]


def run_specs(
    specs: Iterable[RunSpec],
    csv_path: str | os.PathLike[str],
    columns: Iterable[str],
    *,
    on_result: Callable[[RunSpec, dict[str, Any], PlanResult], None] | None = None,
    progress: Callable[[], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every spec in order, streaming the rows to ``csv_path`` as they finish.

    Rows go to ``<csv_path>.partial`` (flushed after each row) and the file is
    renamed to ``csv_path`` when every run is done, so a finished CSV is always
    complete and an interrupted run leaves its rows so far. ``on_result`` sees
    each spec, row and result (for example paths); ``progress`` is called per run.
    """
    target = Path(csv_path)
    partial = target.with_name(target.name + ".partial")
    cols = list(columns)
    rows: list[dict[str, Any]] = []
    with open(partial, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for spec in specs:
            row, result = execute(spec)
            w.writerow(format_row(row, cols))
            fh.flush()
            rows.append(row)
            if on_result is not None:
                on_result(spec, row, result)
            if progress is not None:
                progress()
    os.replace(partial, target)
    return rows


def iter_rows(specs: Iterable[RunSpec]) -> Iterator[dict[str, Any]]:
    """The rows of ``specs``, one at a time (for callers that store rows elsewhere)."""
    for spec in specs:
        yield run_one(spec)


@functools.lru_cache(maxsize=8)
def build_voxels(spec: MapSpec) -> VoxelMap:
    """The voxel map of a ``cloud3d`` spec (once per process; the ingest's band by default)."""
    band = spec.band or IngestConfig().band_m
    cfg = IngestConfig(band_m=(float(band[0]), float(band[1])), cell_m=spec.resolution)
    return ingest_voxels(spec.path, cfg).vmap


def band_layers(vm: VoxelMap, z: int, margin_m: float) -> tuple[int, int]:
    """The layers within ``margin_m`` above and below layer ``z`` (what a ball of it reaches)."""
    k = int(math.floor(margin_m / vm.resolution + 1e-9))
    return max(0, z - k), min(vm.nz - 1, z + k)


def grid_of(vm: VoxelMap, variant: str, z: int, margin_m: float) -> GridMap:
    """The 2D map of a variant at layer ``z``: the layer itself (``slice``), or the band.

    ``band``: the layers within ``margin_m`` above and below ``z``, projected
    (what a flight at that height keeping the margin can touch).
    """
    if variant == "slice":
        return vm.layer(z)
    return vm.project(*band_layers(vm, z, margin_m))


# --------------------------------------------------------------------- runs
def _flown(result: PlanResult, z: int) -> np.ndarray:
    """A 2D path flown at layer ``z``: ``(N, 3)`` voxels."""
    p = result.path
    return np.column_stack([p[:, 0], p[:, 1], np.full(len(p), float(z))])


def execute3d(spec: RunSpec) -> tuple[dict[str, Any], PlanResult]:
    """One row of a ``cloud3d`` run: plan (in 3D, or on a 2D variant), measure and re-check in 3D.

    The label ``variant`` picks the map: ``3d`` the voxels, ``slice`` or
    ``band`` the 2D map of :func:`grid_of` at the start's layer, with the run's
    ``clearance_m`` as the band's margin; a 2D path is flown at that layer.
    """
    vm = build_voxels(spec.map)
    labels = dict(spec.labels)
    variant = labels.pop("variant", "3d")
    params = dict(spec.params)
    clearance = float(params.get("clearance_m", 0.0))
    assert spec.start is not None and spec.goal is not None
    s = tuple(int(v) for v in spec.start)
    g = tuple(int(v) for v in spec.goal)
    z = s[2]
    grid = None if variant == "3d" else grid_of(vm, variant, z, clearance)
    problem = PlanningProblem(vm, s, g) if grid is None else PlanningProblem(grid, s[:2], g[:2])
    result, time_s, search_s = timed(
        lambda: run_planner(problem, spec.planner, **params), spec.repeats
    )
    row: dict[str, Any] = {
        "experiment": spec.experiment,
        **labels,
        "variant": variant,
        "planner": spec.planner,
        "start_x": s[0], "start_y": s[1], "start_z": s[2],
        "goal_x": g[0], "goal_y": g[1], "goal_z": g[2],
        "status": result.status.value,
        "success": result.ok,
        "time_s": time_s,
        "search_time_s": search_s,
        "nodes": result.stats.expanded,
        "generated": result.stats.generated,
        "climb_limit_deg": float(result.params.get("max_climb_deg", 0.0)),
        "params": json.dumps(jsonable(result.params), sort_keys=True),
    }  # fmt: skip
    if "seed" in result.params:
        row["run_seed"] = result.params["seed"]
    if result.ok:
        path = result.path if variant == "3d" else _flown(result, z)
        check = VoxelChecker.for_map(vm, clearance)  # the same margin, no climb limit: obstacles
        m = path_metrics(check, path, result, curve=bool(result.flags.get("curve", False)))
        hits = ~check.segments_are_free(path[:-1], path[1:]) if len(path) > 1 else np.zeros(0, bool)
        row.update(
            length_m=m["length_m"],
            turning_points=m["turning_points"],
            total_turning_angle_deg=m["total_turning_angle_deg"],
            max_climb_deg=m["max_climb_deg"],
            total_ascent_m=m["total_ascent_m"],
            total_descent_m=m["total_descent_m"],
            min_height_m=m["min_height_m"],
            max_height_m=m["max_height_m"],
            min_clearance_m=m["min_clearance_m"],
            collision=bool(hits.any()),
            smoothing_fallback=bool(result.flags.get("smoothing_fallback", False)),
        )
        if variant != "3d":
            result.flags["flown"] = path  # the lifted path, for the figures
    return row, result
