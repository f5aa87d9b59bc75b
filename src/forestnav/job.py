"""One query on one map file, as ``forestnav plan`` runs it: plan, measure, build
the mission, then write every output or none.

:func:`run_plan_job` takes a :class:`PlanJob` (its values already parsed: the
planner's parameters as text, start and goal as numbers in their frame, the
export options) and returns a :class:`PlanOutcome` (the map, the result, its
metrics and JSON document) for a front end to print.

A grid and a voxel map go through the same stages, in this order:

1. the planner and its configs (the mission's margin added when it exports);
2. the map, and start and goal as cells or voxels (metres and lat/lon go to the
   nearest one);
3. the outputs checked (:class:`~forestnav.fileio.OutputSet`), and the checker
   the mission flies: on a grid the export's altitude mode is built once and
   the cells over ground it cannot use are blocked; on voxels the layers that
   the vertical margin leaves;
4. the search, its compiled code loaded first and timed apart
   (:func:`load_compiled`), and the metrics;
5. the mission, the figure, and the one commit of all outputs.

What differs between the two kinds of map is one function per stage in
:data:`KINDS`.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forestnav.collision.checker import GridChecker
from forestnav.collision.voxel import VoxelChecker
from forestnav.errors import ForestnavError, InvalidParameterError, ProblemError
from forestnav.export.altitude import plane_of
from forestnav.export.formats import check_export_paths, write_exports
from forestnav.export.geo import georeference_for
from forestnav.export.mission import (
    Mission,
    build_mission,
    check_vehicle_margin,
    export_checker3d,
    ground_blocked,
    mission_checker,
    prepare_export,
)
from forestnav.export.options import ExportOptions
from forestnav.export.vehicle import mission_clearance
from forestnav.fileio import OutputSet, jsonable
from forestnav.maps.grid import GridMap
from forestnav.maps.io import is_voxel_map_file, load_grid, load_map
from forestnav.maps.voxel import VoxelMap
from forestnav.metrics import path_metrics
from forestnav.planning.problem import PlanningProblem
from forestnav.planning.result import PlanResult
from forestnav.registry import RECOMMENDED, PlannerSpec, get_planner, run_planner
from forestnav.serialize import result_json

__all__ = ["KINDS", "PlanJob", "PlanOutcome", "load_compiled", "run_plan_job"]

#: how start and goal are read: cells (voxels), world metres, or WGS84 lat/lon
FRAMES = ("cells", "world", "latlon")


@dataclass(frozen=True)
class PlanJob:
    """One query on one map file, its values parsed.

    ``start``/``goal`` are two numbers on a grid, three on a voxel map (the third
    the layer, or metres above ground outside ``frame="cells"``). ``params`` are
    the planner's parameters (text, as ``--set`` gives them, or values).
    ``labels`` name start and goal in messages (the CLI's ``--start``/``--goal``).
    ``kind`` is the map's kind (``"grid"`` or ``"voxel"``, a key of :data:`KINDS`)
    when the caller has already told it from the file; ``None``: told here.
    """

    map: str | os.PathLike[str]
    start: tuple[float, ...]
    goal: tuple[float, ...]
    planner: str = RECOMMENDED
    params: Mapping[str, Any] = field(default_factory=dict)
    frame: str = "cells"
    files: tuple[str | os.PathLike[str], ...] = ()
    options: ExportOptions = field(default_factory=ExportOptions)
    plot: str | os.PathLike[str] | None = None
    labels: tuple[str, str] = ("start", "goal")
    kind: str | None = None


@dataclass
class PlanOutcome:
    """What :func:`run_plan_job` planned: ``doc`` is the JSON document (with
    ``export`` when files were written); ``margin_m`` the clearance chosen for
    the mission (``None`` when the parameters gave one or nothing is exported);
    ``figure_error`` why the figure has no profile panel (``None`` when it has one
    or needs none); ``notes`` what the front end should tell (a voxel height moved to
    its layer's centre)."""

    map: GridMap | VoxelMap
    result: PlanResult
    metrics: dict[str, Any]
    doc: dict[str, Any]
    margin_m: str | None = None
    figure_error: ForestnavError | None = None
    notes: tuple[str, ...] = ()


@dataclass
class _Flight:
    """What stage 3 hands on: the checker to plan and fly on, the parameters (a
    voxel export pins the height limits), the georeference, the altitude mode
    (grid) and the usable-ground mask (grid, when the export follows a ground)."""

    checker: GridChecker | VoxelChecker
    params: dict[str, Any]
    georef: Any = None
    mode: Any = None
    usable: np.ndarray | None = None


def run_plan_job(job: PlanJob) -> PlanOutcome:
    """Plan ``job``; raise :class:`~forestnav.errors.ForestnavError` (one line) on bad
    input, before any file is written. A search that finds no path is no error:
    the outcome's result says why.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from forestnav.maps import save_map
    >>> d = tempfile.mkdtemp(); occ = np.zeros((6, 8), bool); occ[1:5, 3] = True
    >>> save_map(GridMap(occ, resolution=0.5), os.path.join(d, "m.yaml"))
    >>> out = run_plan_job(PlanJob(os.path.join(d, "m.yaml"), (0, 3), (7, 3), "astar"))
    >>> out.result.status.name, out.metrics["turning_points"] > 0
    ('SUCCESS', True)
    """
    if job.frame not in FRAMES:
        raise InvalidParameterError(f"frame must be one of {', '.join(FRAMES)}, got {job.frame!r}")
    if job.plot is not None and os.path.splitext(os.fspath(job.plot))[1].lower() != ".png":
        raise InvalidParameterError(
            f"plot must name a .png file (the figure is a PNG), got {os.fspath(job.plot)!r}",
            field="plot",
        )
    if job.kind is not None and job.kind not in KINDS:
        raise InvalidParameterError(f"kind must be one of {', '.join(KINDS)}, got {job.kind!r}")
    kind = KINDS[job.kind or ("voxel" if is_voxel_map_file(job.map) else "grid")]
    # 1. the planner; a mission never flies without the vehicle's margin
    spec = get_planner(job.planner)
    if kind.name == "voxel":
        spec.on("voxel")
    params, files, options = dict(job.params), list(job.files), job.options
    margin = None
    if files and "clearance_m" not in params:
        margin = params["clearance_m"] = repr(mission_clearance(None, options.uav_radius_m))
    _, validity, _ = spec.configs(params, kind.name)
    # 2. the map and the query
    vmap = kind.load(job.map)
    notes: list[str] = []
    start, goal = (
        kind.query(vmap, xy, what, job.frame, options.geo_origin, notes)
        for xy, what in zip((job.start, job.goal), job.labels)
    )
    # 3.-5. every output checked before planning, written only when all are ready
    with OutputSet([*files, *([job.plot] if job.plot else [])]) as out:
        flight = kind.prepare(vmap, validity, params, files, options, (start, goal), job.labels)
        problem = PlanningProblem(flight.checker, start, goal)
        result, metrics, doc = _plan_measured(problem, spec, flight.params, vmap, flight.checker)
        if flight.usable is not None:
            doc["ground_blocked"] = ground_blocked(vmap, flight.usable)
        mission, figure_error = None, None
        if result.ok:
            # a plot over a ground model shows the mission's profile too, when one can be made
            profile_only = kind.name == "grid" and not files and bool(job.plot)
            profile_only = profile_only and vmap.ground is not None
            if files or profile_only:
                try:
                    mission = kind.mission(flight, result, options, metrics, profile_only)
                except ForestnavError as exc:
                    if files:
                        raise
                    figure_error = exc  # only the figure wanted it: it is drawn without
            if mission is not None:
                written = write_exports(files, mission.data, out)
                doc["export"] = jsonable({**mission.summary, "files": written})
            if job.plot:
                out.write_bytes(job.plot, kind.figure(vmap, result, mission))
            out.commit()
    return PlanOutcome(vmap, result, metrics, doc, margin, figure_error, tuple(notes))


# ------------------------------------------------------------------ the stages
def _plan_measured(
    problem: PlanningProblem, spec: PlannerSpec, params: dict[str, Any], vmap: Any, checker: Any
) -> tuple[PlanResult, dict[str, Any], dict[str, Any]]:
    """Plan ``problem`` (the compiled code loaded first and timed apart) and measure it:
    ``(result, metrics, JSON document)``, for a grid or a voxel map alike."""
    load_s = load_compiled(problem.dim, spec, params)
    result = run_planner(problem, spec, **params)  # resolved once, by the caller
    if result.status.bad_input:
        raise InvalidParameterError(result.message)
    if result.ok:
        measured_on = _checker_of(result, checker) if problem.dim == 3 else checker
        metrics = path_metrics(measured_on, result.path, result)
    else:
        metrics = {
            "nodes_expanded": result.stats.expanded,
            "nodes_generated": result.stats.generated,
            "time_s": result.stats.time_s,
        }
    doc = result_json(vmap, result, metrics)
    doc["compiled_code_load_s"] = load_s
    return result, metrics, doc


def load_compiled(dim: int, planner: Any, params: Mapping[str, Any]) -> float:
    """Seconds to load (or compile) the planner's compiled code, apart from the search.

    numba loads a kernel's cached machine code at its first call in a process,
    which costs far more than a search on a small map; so the job first runs the
    same planner with the same parameters on a tiny map of the same kind
    (same argument types, so the real search then loads nothing) and reports
    that time beside the search's own. A tiny run that fails says nothing: the
    real one reports its error.
    """
    occ = np.zeros((8, 8) if dim == 2 else (3, 8, 8), bool)
    occ[..., 1:7, 4] = True  # a wall to go round: the path has corners to prune and smooth
    tiny = GridMap(occ) if dim == 2 else VoxelMap(occ)
    start, goal = ((0, 4), (7, 4)) if dim == 2 else ((0, 4, 1), (7, 4, 1))
    # margins and height limits would block the tiny map; they change no compiled code
    keep = {
        k: v for k, v in params.items() if k not in ("clearance_m", "min_height_m", "max_height_m")
    }
    t0 = time.perf_counter()
    try:
        run_planner(PlanningProblem(tiny, start, goal), planner, **keep)
    except ForestnavError:
        pass
    return time.perf_counter() - t0


def _checker_of(result: PlanResult, given: VoxelChecker) -> VoxelChecker:
    """The checker the result was planned on (an entry's defaults may differ from ``given``)."""
    p = result.params
    return VoxelChecker.for_map(
        given.grid,
        float(p.get("clearance_m", given.clearance_m)),
        min_height_m=p.get("min_height_m", given.min_height_m),
        max_height_m=p.get("max_height_m", given.max_height_m),
        max_climb_deg=float(p.get("max_climb_deg", given.max_climb_deg)),
    )


# ------------------------------------------------------------------ reading a query
def _from_latlon(plane: GridMap, lat: float, lon: float, what: str, geo_origin: Any) -> np.ndarray:
    """``lat, lon`` as world metres of the map's x/y frame (its CRS, else ``geo_origin``)."""
    geo = georeference_for(plane, geo_origin)
    if geo is None:
        raise ProblemError(
            f"{what} {lat:g},{lon:g} is a latitude and longitude, but the map has no CRS: "
            "give --geo-origin LAT,LON of its lower-left corner, or cells without --latlon"
        )
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise ProblemError(f"{what} must be LAT,LON in degrees (lat -90..90, lon -180..180)")
    return geo.to_world([[lon, lat]])[0]


def _off_map(plane: GridMap, what: str, given: str, frame: str, geo_origin: Any) -> ProblemError:
    """The off-map error in the units the point was given in."""
    w, h = plane.width, plane.height
    if frame == "latlon":
        geo = georeference_for(plane, geo_origin)
        assert geo is not None
        ll = geo.to_lonlat(
            plane.cell_to_world(np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5],
                                          [w - 0.5, h - 0.5]]))
        )  # fmt: skip
        return ProblemError(
            f"{what} {given} lies off the map, which spans lat {ll[:, 1].min():.6f}.."
            f"{ll[:, 1].max():.6f}, lon {ll[:, 0].min():.6f}..{ll[:, 0].max():.6f}"
        )
    corners = plane.cell_to_world(np.array([[-0.5, h - 0.5], [w - 0.5, -0.5]]))
    (x0, y0), (x1, y1) = corners
    return ProblemError(
        f"{what} {given} m lies off the map, which spans X {x0:.2f}..{x1:.2f}, "
        f"Y {y0:.2f}..{y1:.2f} m"
    )


def _nearest(to_index: Callable[[np.ndarray], np.ndarray], world: np.ndarray, what: str,
             given: str) -> np.ndarray:  # fmt: skip
    """The nearest cell (voxel) index of one world point, refused when far off the map."""
    c = to_index(np.array([world]))[0]
    if not np.isfinite(c).all() or np.abs(c).max() > 2**62:
        raise ProblemError(f"{what} {given} is far off the map")
    return np.floor(c + 0.5)


def query_cell(
    grid: GridMap, xy: tuple[float, ...], what: str, frame: str, geo_origin: Any = None,
    notes: list[str] | None = None,
) -> tuple[int, int]:  # fmt: skip
    """A start or goal as a cell (metres and lat/lon go to the nearest cell; ``notes``
    as :func:`query_voxel`'s, none here)."""
    if frame == "cells":
        if not (float(xy[0]).is_integer() and float(xy[1]).is_integer()):
            raise ProblemError(
                f"{what} must be integer cell coordinates X,Y, got {xy[0]:g},{xy[1]:g}"
            )
        return int(xy[0]), int(xy[1])
    given = f"{xy[0]:g},{xy[1]:g}"
    world = (
        _from_latlon(grid, xy[0], xy[1], what, geo_origin)
        if frame == "latlon"
        else np.array(xy[:2], dtype=np.float64)
    )
    c = _nearest(grid.world_to_cell, world, what, given)
    x, y = int(c[0]), int(c[1])
    if not (0 <= x < grid.width and 0 <= y < grid.height):
        raise _off_map(grid, what, given, frame, geo_origin)
    return x, y


def query_voxel(
    vmap: VoxelMap, xyz: tuple[float, ...], what: str, frame: str, geo_origin: Any = None,
    notes: list[str] | None = None,
) -> tuple[int, int, int]:  # fmt: skip
    """A start or goal as a voxel (metres and lat/lon go to the nearest voxel; the
    height is metres above ground). A height planned at its layer's centre instead is
    told in ``notes`` when given."""
    if frame == "cells":
        if not all(float(v).is_integer() for v in xyz):
            raise ProblemError(
                f"{what} must be integer voxel coordinates X,Y,Z, got "
                f"{xyz[0]:g},{xyz[1]:g},{xyz[2]:g} (or pass --world for metres)"
            )
        return int(xyz[0]), int(xyz[1]), int(xyz[2])
    given = f"{xyz[0]:g},{xyz[1]:g},{xyz[2]:g}"
    if frame == "latlon":
        x, y = _from_latlon(plane_of(vmap), xyz[0], xyz[1], what, geo_origin)
        world = np.array([x, y, xyz[2]], dtype=np.float64)
    else:
        world = np.array(xyz[:3], dtype=np.float64)
    c = _nearest(vmap.world_to_voxel, world, what, given)
    v = (int(c[0]), int(c[1]), int(c[2]))
    if not (0 <= v[0] < vmap.nx and 0 <= v[1] < vmap.ny):
        raise _off_map(plane_of(vmap), what, given, frame, geo_origin)
    if not 0 <= v[2] < vmap.nz:
        lo, hi = vmap.band_m
        raise ProblemError(
            f"{what} {given}: its height {xyz[2]:g} m lies outside the map's layers "
            f"({lo:g} to {hi:g} m above ground)"
        )
    layer_mid = vmap.origin[2] + (v[2] + 0.5) * vmap.resolution
    if abs(layer_mid - xyz[2]) > 1e-9 and notes is not None:
        notes.append(
            f"{what} height {xyz[2]:g} m is in layer {v[2]}, planned at its centre "
            f"{layer_mid:g} m above ground"
        )
    return v


# ------------------------------------------------------------------ the flight, per kind
def _grid_flight(
    grid: GridMap, validity: Any, params: dict[str, Any], files: list[Any],
    options: ExportOptions, query: tuple[Any, Any], labels: tuple[str, str],
) -> _Flight:  # fmt: skip
    """The grid's checker: the export's altitude mode built once, and where it follows a
    ground, the cells over ground it cannot use blocked (a start or goal there refused)."""
    georef, mode = prepare_export(grid, files, options)
    if not files:
        checker = GridChecker.for_map(
            grid, validity.clearance_m, corner_cutting=validity.corner_cutting
        )
        return _Flight(checker, params, georef, mode)
    # plan only where the export can fly (the mission's checker)
    checker, usable = mission_checker(
        grid, validity.clearance_m, options, corner_cutting=validity.corner_cutting, mode=mode,
        endpoints=query, labels=labels,
    )  # fmt: skip
    return _Flight(checker, params, georef, mode, usable)


def _voxel_flight(
    vmap: VoxelMap, validity: Any, params: dict[str, Any], files: list[Any],
    options: ExportOptions, query: tuple[Any, Any], labels: tuple[str, str],
) -> _Flight:  # fmt: skip
    """The voxel map's checker; an export's keeps the vehicle's margin and the layers
    its vertical margin leaves (the search's height limits pinned to them)."""
    checker = VoxelChecker.for_map(vmap, **validity.as_dict())
    if not files:
        return _Flight(checker, params)
    check_vehicle_margin(checker.margin_to_raw_m, options)
    checker = export_checker3d(checker, options)
    params = {k: v for k, v in params.items() if k not in ("min_height_m", "max_height_m")}
    params["min_height_m"] = repr(checker.min_height_m)
    params["max_height_m"] = repr(checker.max_height_m)
    georef = georeference_for(plane_of(vmap), options.geo_origin)
    check_export_paths(files, georef is not None)
    return _Flight(checker, params, georef)


def _grid_mission(
    flight: _Flight, result: PlanResult, options: ExportOptions, metrics: dict[str, Any],
    profile_only: bool,
) -> Mission:  # fmt: skip
    """The grid's mission (for a figure only: the legs drawn as the plan keeps them)."""
    if profile_only:
        options = dataclasses.replace(options, uav_radius_m=0.0)
    return build_mission(flight.checker, result.path, options, georeference=flight.georef,
                         metrics=metrics, mode=flight.mode)  # fmt: skip


def _voxel_mission(
    flight: _Flight, result: PlanResult, options: ExportOptions, metrics: dict[str, Any],
    profile_only: bool,
) -> Mission:  # fmt: skip
    """The voxel map's mission, on the checker the result was planned on."""
    checker = flight.checker
    assert isinstance(checker, VoxelChecker)
    return build_mission(_checker_of(result, checker), result.path, options,
                         georeference=flight.georef, metrics=metrics)  # fmt: skip


def _grid_figure(grid: Any, result: PlanResult, mission: Mission | None) -> bytes:
    from forestnav.plotting import render_plan_png  # matplotlib: only for a figure

    return render_plan_png(grid, result, mission=mission)


def _voxel_figure(vmap: Any, result: PlanResult, mission: Mission | None) -> bytes:
    from forestnav.plotting3d import render_plan3d_png  # matplotlib: only for a figure

    return render_plan3d_png(vmap, result)


def _load_voxels(path: str | os.PathLike[str]) -> VoxelMap:
    vmap = load_map(path)
    if not isinstance(vmap, VoxelMap):  # pragma: no cover - dispatched on voxel files only
        raise InvalidParameterError(f"{path} is not a voxel map")
    return vmap


@dataclass(frozen=True)
class Kind:
    """The stages of :func:`run_plan_job` that differ between the kinds of map."""

    name: str  # the registry's kind: "grid" or "voxel"
    load: Callable[..., Any]
    query: Callable[..., Any]
    prepare: Callable[..., _Flight]
    mission: Callable[..., Mission]
    figure: Callable[..., bytes]


#: map kind -> its stages
KINDS: dict[str, Kind] = {
    "grid": Kind("grid", load_grid, query_cell, _grid_flight, _grid_mission, _grid_figure),
    "voxel": Kind("voxel", _load_voxels, query_voxel, _voxel_flight, _voxel_mission,
                  _voxel_figure),
}  # fmt: skip
