"""One served map: the plan, map, layer and mission answers of ``forestnav serve``, without HTTP.

A :class:`MapSession` holds the map and a small cache of its validity
checkers (one per clearance and corner rule, built once under a lock and fully
warmed before other threads see it, so concurrent plans only read them). Every
method takes the decoded JSON of a request and returns the JSON-able answer, or
raises :class:`RequestError` with the HTTP status and a one-line message; the
web layer (:mod:`forestnav.serve.app`) only moves bytes.

The plan answer is exactly the object ``forestnav plan --json`` prints for the
same query (:func:`plan_document`). A start or goal off the map is a bad
request; a blocked start, a start inside the margin or no path are expected
failures, answered with their status.
"""

from __future__ import annotations

import base64
import math
import re
import threading
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from forestnav.collision.checker import GridChecker
from forestnav.config import ParamInfo, make_config, parameters
from forestnav.errors import ForestnavError
from forestnav.export.geo import georeference_for
from forestnav.export.mission import (
    build_mission,
    check_export_request,
    export_mission,
    ground_blocked,
    mission_checker,
)
from forestnav.export.options import ExportOptions
from forestnav.export.vehicle import DEFAULT_UAV_RADIUS_M, mission_clearance
from forestnav.fileio import OutputSet, jsonable
from forestnav.maps.grid import GridMap
from forestnav.metrics import path_metrics
from forestnav.planning.config import ValidityConfig
from forestnav.planning.grid_search import SETUPS, expanded_cells
from forestnav.planning.problem import PlanningProblem, Status
from forestnav.planning.result import PlanResult
from forestnav.planning.workspace import template
from forestnav.registry import RECOMMENDED, VALIDITY_FIELDS, get_planner, run_planner
from forestnav.serialize import map_json, param_json, result_json

__all__ = [
    "MISSION_TYPES",
    "MapSession",
    "RequestError",
    "pack_mask",
    "plan_document",
    "unpack_mask",
]

#: download extension -> media type
MISSION_TYPES = {
    ".plan": "application/json",
    ".waypoints": "text/plain",
    ".geojson": "application/geo+json",
    ".csv": "text/csv",
}

#: checkers kept per session (distinct clearance / corner rule pairs)
_MAX_CHECKERS = 8
_PLAN_KEYS = ("start", "goal", "planner", "params")
_MISSION_KEYS = (*_PLAN_KEYS, "format", "options")


class RequestError(ForestnavError):
    """A request the server answers with a 4xx status and ``{"error": message}``."""

    def __init__(self, message: str, status: int = 400, *, field: str | None = None) -> None:
        super().__init__(" ".join(message.split()), field=field)
        self.status = status


def pack_mask(mask: NDArray[np.bool_]) -> str:
    """A boolean ``(H, W)`` mask as base64 of its row-major bits, most significant bit first.

    Examples
    --------
    >>> pack_mask(np.array([[True, False, False], [False, False, True]]))
    'hA=='
    >>> unpack_mask('hA==', 3, 2).tolist()
    [[True, False, False], [False, False, True]]
    """
    bits = np.packbits(np.ascontiguousarray(mask, dtype=bool).ravel(), bitorder="big")
    return base64.b64encode(bits.tobytes()).decode("ascii")


def unpack_mask(text: str, width: int, height: int) -> NDArray[np.bool_]:
    """Inverse of :func:`pack_mask` for a ``width`` x ``height`` map."""
    raw = np.frombuffer(base64.b64decode(text), dtype=np.uint8)
    bits = np.unpackbits(raw, bitorder="big")[: width * height]
    return bits.reshape(height, width).astype(bool)


def plan_document(grid: GridMap, checker: GridChecker, result: PlanResult) -> dict[str, Any]:
    """The JSON object of one plan, as ``forestnav plan --json`` prints it.

    Metrics of a successful path are :func:`~forestnav.metrics.path_metrics`;
    a failed plan reports its search counts and time only.
    """
    metrics = (
        path_metrics(checker, result.path, result)
        if result.ok
        else {
            "nodes_expanded": result.stats.expanded,
            "nodes_generated": result.stats.generated,
            "time_s": result.stats.time_s,
        }
    )
    return result_json(grid, result, metrics)


def _short(v: int) -> str:
    """An integer for a message: a long one by its sign, first digits and length."""
    t = str(v)
    return t if len(t) <= 12 else f"{t[:7]}...({len(t.lstrip('-'))} digits)"


def _cell(value: Any, what: str, grid: GridMap) -> tuple[int, int]:
    ok = isinstance(value, list) and len(value) == 2
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    if not ok:
        raise RequestError(f"{what} must be [x, y], two integer cell numbers, got {value!r}")
    # a JSON integer may have thousands of digits: never made a float
    if not all(isinstance(v, int) or (math.isfinite(v) and v.is_integer()) for v in value):
        raise RequestError(f"{what} must be integer cells [x, y], got {value!r}")
    x, y = int(value[0]), int(value[1])
    if not (0 <= x < grid.width and 0 <= y < grid.height):
        raise RequestError(
            f"{what} {_short(x)},{_short(y)} is off the {grid.width}x{grid.height} map "
            f"(x must be 0..{grid.width - 1}, y 0..{grid.height - 1})",
            field=what,
        )
    return x, y


def _object(body: Any, keys: tuple[str, ...], what: str) -> dict[str, Any]:
    if not isinstance(body, dict):
        raise RequestError(f"{what} must be a JSON object, got {type(body).__name__}")
    unknown = sorted(set(body) - set(keys))
    if unknown:
        raise RequestError(
            f"unknown field {unknown[0]!r} in {what}; known: {', '.join(keys)}", field=unknown[0]
        )
    return body


def _params(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise RequestError(f"params must be a JSON object, got {type(value).__name__}")
    for k, v in value.items():
        if v is not None and not isinstance(v, str | int | float | bool):
            raise RequestError(f"parameter {k} must be a number, a boolean or a string", field=k)
    return dict(value)


class _MemoryOutput(OutputSet):
    """An :class:`OutputSet` that keeps the staged files in memory and never writes."""

    def __init__(self) -> None:
        super().__init__()
        self.files: dict[Path, bytes] = {}

    def add(self, target: Any) -> Path:
        return Path(target)

    def write_bytes(self, target: Any, data: bytes) -> None:
        self.files[Path(target)] = bytes(data)

    def commit(self) -> list[Path]:  # pragma: no cover - nothing to rename
        return list(self.files)


class MapSession:
    """The served map and everything derived from it.

    Parameters
    ----------
    grid
        The map (never modified).
    name
        Shown on the page and used in download file names.

    Examples
    --------
    >>> occ = np.zeros((4, 6), bool); occ[0:3, 2] = True
    >>> s = MapSession(GridMap(occ, 0.5), name="demo")
    >>> doc = s.plan({"start": [0, 0], "goal": [5, 0], "planner": "astar"})
    >>> doc["status"], round(doc["metrics"]["length"], 3), doc["path"][0]
    ('success', 9.243, [0.0, 0.0])
    >>> s.plan({"start": [2, 0], "goal": [5, 0]})["status"]
    'start_blocked'
    >>> s.plan({"start": [9, 0], "goal": [5, 0]})
    Traceback (most recent call last):
    ...
    forestnav.serve.session.RequestError: start 9,0 is off the 6x4 map (x must be 0..5, y 0..3)
    """

    def __init__(self, grid: GridMap, *, name: str = "map") -> None:
        self.grid = grid
        self.name = name
        unknown = grid.meta.get("unknown")
        self.unknown = (
            np.zeros(grid.shape, bool)
            if unknown is None or np.shape(unknown) != grid.shape
            else np.asarray(unknown, dtype=bool)
        )
        self._lock = threading.Lock()
        self._checkers: OrderedDict[tuple[float, bool], GridChecker] = OrderedDict()
        self._distance: dict[str, Any] | None = None
        # the exporter asks the map's shared checkers without clearance: build them now
        for cc in (False, True):
            _warm(GridChecker.for_map(grid, 0.0, corner_cutting=cc))

    # ----------------------------------------------------------------- checkers
    def checker(self, clearance_m: float, corner_cutting: bool) -> GridChecker:
        """The checker for this clearance and rule, built once and warmed (thread-safe)."""
        key = (float(clearance_m), bool(corner_cutting))
        with self._lock:
            ch = self._checkers.get(key)
            if ch is None:
                ch = _warm(GridChecker(self.grid, key[0], corner_cutting=key[1]))
                self._checkers[key] = ch
                while len(self._checkers) > _MAX_CHECKERS:
                    self._checkers.popitem(last=False)
            else:
                self._checkers.move_to_end(key)
            return ch

    # -------------------------------------------------------------------- plans
    def _query(self, body: dict[str, Any]) -> tuple[str, dict[str, Any], PlanningProblem]:
        planner = body.get("planner", RECOMMENDED)
        if not isinstance(planner, str):
            raise RequestError(f"planner must be a name, got {planner!r}", field="planner")
        spec = get_planner(planner)
        params = _params(body.get("params"))
        _, validity, _ = spec.configs(params)
        if "start" not in body or "goal" not in body:
            raise RequestError('a plan needs start and goal, e.g. {"start": [0, 0], ...}')
        start = _cell(body["start"], "start", self.grid)
        goal = _cell(body["goal"], "goal", self.grid)
        ch = self.checker(validity.clearance_m, validity.corner_cutting)
        # the checker already carries the validity settings: the planner gets the rest
        rest = {k: v for k, v in params.items() if k not in VALIDITY_FIELDS}
        return spec.name, rest, PlanningProblem(ch, start, goal)

    def _run(self, body: Any, keys: tuple[str, ...], what: str) -> tuple[PlanResult, Any]:
        body = _object(body, keys, what)
        name, params, problem = self._query(body)
        return run_planner(problem, name, **params), problem

    def plan(self, body: Any) -> dict[str, Any]:
        """Answer ``POST /api/plan``: the ``forestnav plan --json`` object of the query.

        ``body`` is ``{"start": [x, y], "goal": [x, y], "planner": NAME, "params": {...}}``
        (``planner`` defaults to ``astar``, ``params`` to none).
        """
        result, problem = self._run(body, _PLAN_KEYS, "a plan request")
        if result.status is Status.OUT_OF_BOUNDS:  # pragma: no cover - _cell catches it first
            raise RequestError(result.message)
        return plan_document(self.grid, problem.checker, result)

    def expanded_document(self, body: Any) -> dict[str, Any]:
        """Answer ``POST /api/expanded``: the cells the planner's search expanded.

        ``body`` is a plan request. The search of the planner (the A* family and
        the presets built on it) runs again with its expansions recorded
        (:func:`~forestnav.planning.grid_search.expanded_cells`): ``expanded`` is
        its count, the very ``nodes_expanded`` of the plan, and ``mask`` the
        cells, packed as the margin is. Other planners (Theta*, RRT, APF) have no
        such record: 422.
        """

        body = _object(body, _PLAN_KEYS, "an expanded-nodes request")
        name, params, problem = self._query(body)
        spec = get_planner(name)
        if spec.func not in SETUPS:
            raise RequestError(
                f"{name} records no expanded cells (the A* family and its presets do)",
                status=422,
                field="planner",
            )
        search, _, _ = spec.configs(params)
        result, cells = expanded_cells(problem, spec.func, search)
        mask = np.zeros(self.grid.shape, dtype=bool)
        mask[cells[:, 1], cells[:, 0]] = True
        return {
            "planner": name,
            "status": result.status.value,
            "expanded": int(result.stats.expanded),
            "mask": pack_mask(mask),
        }

    # ------------------------------------------------------------------ mission
    def mission_options(self) -> dict[str, Any]:
        """Answer ``GET /api/mission``: the download formats and the export options.

        The options are the fields of :class:`~forestnav.export.ExportOptions`
        (JSON-typed ones), with their defaults and docs, so options added there
        appear on the page without changes here.
        """
        options = {p.name: param_json(p) for p in _export_fields().values()}

        try:
            georeferenced = georeference_for(self.grid) is not None
        except ForestnavError:
            georeferenced = False
        return {
            "formats": list(MISSION_TYPES),
            "options": options,
            "georeferenced": georeferenced,
            # what a mission keeps from the obstacles when the plan sets no clearance
            "default_clearance_m": mission_clearance(None, DEFAULT_UAV_RADIUS_M),
        }

    def mission(self, body: Any) -> tuple[bytes, str, str]:
        """Answer ``POST /api/mission``: ``(content, media type, file name)``.

        ``body`` is a plan request plus ``"format"`` (``.plan``, ``.waypoints``,
        ``.geojson`` or ``.csv``) and ``"options"`` (fields of
        :class:`~forestnav.export.ExportOptions`). The query is planned again
        and the path goes through :func:`~forestnav.export.export_mission`,
        rendered in memory.
        """
        body = _object(body, _MISSION_KEYS, "a mission request")
        fmt = body.get("format")
        if not isinstance(fmt, str) or ("." + fmt.lstrip(".")).lower() not in MISSION_TYPES:
            raise RequestError(
                f"format must be one of {', '.join(MISSION_TYPES)}, got {fmt!r}", field="format"
            )
        ext = "." + fmt.lstrip(".").lower()
        options, result, checker, _ = self._mission_plan(body)
        base = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{self.name}_{result.planner}")
        # a bare name: the exporter checks its folder (".") and stages it in memory
        target = Path(f"{base}{ext}")
        out = _MemoryOutput()
        metrics = path_metrics(checker, result.path, result)
        export_mission(checker, result.path, [target], options, metrics=metrics, out=out)
        return out.files[target], MISSION_TYPES[ext], target.name

    def _mission_plan(
        self, body: dict[str, Any]
    ) -> tuple[ExportOptions, PlanResult, GridChecker, NDArray[np.bool_] | None]:
        """The options, the plan, its checker and the usable-ground mask (``None``: the
        altitudes follow no ground) of a mission request, as ``plan --export`` makes
        them: the vehicle's margin by default, and planned on the mission's checker (the
        cells over ground the export cannot use blocked, a start or goal there refused)."""
        options = _export_options(body.get("options"))
        query = {k: v for k, v in body.items() if k in _PLAN_KEYS}
        params = query.get("params")
        if params is None or (isinstance(params, dict) and "clearance_m" not in params):
            # as plan --export: a mission never flies without the vehicle's margin
            default = mission_clearance(None, options.uav_radius_m)
            query["params"] = {**(params or {}), "clearance_m": default}
        name, rest, problem = self._query(_object(query, _PLAN_KEYS, "a mission request"))
        ch = problem.checker
        assert isinstance(ch, GridChecker)  # the session's own, from self.checker()
        checker, usable = mission_checker(
            self.grid, ch.clearance_m, options, corner_cutting=ch.corner_cutting,
            endpoints=(problem.start, problem.goal), given=ch,
        )  # fmt: skip
        if checker is not ch:
            problem = PlanningProblem(checker, problem.start, problem.goal)
        result = run_planner(problem, name, **rest)
        if not result.ok:
            raise RequestError(f"no path to export: {result.message}", status=422)
        return options, result, checker, usable

    def mission_preview(self, body: Any) -> dict[str, Any]:
        """Answer ``POST /api/mission/preview``: the mission of a plan, as the page shows it.

        The request is a mission request without ``format``. The answer is the
        export's summary (waypoints, flight time and energy, altitudes, corners,
        safety), the waypoints (cell, world metres, lat/lon when the map is
        georeferenced, altitude in the mission's frame, ground elevation,
        acceptance radius) and the vertical profile along the legs (distance,
        ground, flight), from the same :func:`~forestnav.export.mission.build_mission`
        as the files. ``route`` is the path (cells) the mission was planned on, which
        differs from ``/api/plan``'s when the mission goes round ground the export
        cannot use: ``ground_blocked`` (present when the altitudes follow a ground)
        counts those cells, as ``plan --export --json`` does.
        """
        body = _object(body, (*_PLAN_KEYS, "options"), "a mission preview request")
        options, result, checker, usable = self._mission_plan(body)
        georef = check_export_request(checker.grid, [], options)
        metrics = path_metrics(checker, result.path, result)
        mission = build_mission(checker, result.path, options, georeference=georef,
                                metrics=metrics)  # fmt: skip
        d = mission.data
        radii = (
            np.full(len(d.cells), d.acceptance_radius_m)
            if d.corners is None
            else np.asarray(d.corners.acceptance_m, dtype=np.float64)
        )
        waypoints = []
        for k in range(len(d.cells)):
            w: dict[str, Any] = {
                "cell": d.cells[k].tolist(),
                "world": d.world[k].tolist(),
                "altitude_m": float(d.altitude_m[k]),
                "acceptance_radius_m": float(radii[k]),
            }
            if d.lonlat is not None:
                w["lon"], w["lat"] = (float(v) for v in d.lonlat[k])
            if d.ground_m is not None:
                w["ground_m"] = float(d.ground_m[k])
            waypoints.append(w)
        prof = d.profile
        profile = (
            None
            if prof is None
            else {
                "distance_m": prof.distance_m.tolist(),
                "ground_m": prof.ground_m.tolist(),
                "flight_m": prof.flight_m.tolist(),
                "waypoint_distance_m": prof.waypoint_distance_m.tolist(),
            }
        )
        doc: dict[str, Any] = jsonable(
            {
                "planner": result.planner,
                "summary": mission.summary,
                "waypoints": waypoints,
                "profile": profile,
                # the path the waypoints were thinned from, to tell it from the plan shown
                "route": result.path,
            }
        )
        if usable is not None:
            doc["ground_blocked"] = ground_blocked(self.grid, usable)
        return doc

    # -------------------------------------------------------------------- layers
    def map_document(self) -> dict[str, Any]:
        """Answer ``GET /api/map``: the frame and the occupancy, unknown apart.

        Masks are :func:`pack_mask` strings: ``occupancy`` (blocked, known:
        obstacles and the map's own inflation), ``obstacles`` (before that
        inflation; ``null`` when the map is not inflated), ``unknown``
        (``null`` when nothing is unknown). ``georef`` fits lon/lat as affine
        functions of the map's metres, for pointer read-outs (``null`` without a CRS).
        """
        g = self.grid
        known = ~self.unknown
        inflated = g.obstacles is not None and g.inflation_m > 0
        return jsonable(
            {
                **map_json(g),
                "name": self.name,
                "encoding": "base64 of row-major bits, most significant first",
                "occupancy": pack_mask(g.occupancy & known),
                "obstacles": pack_mask(g.raw_occupancy & known) if inflated else None,
                "unknown": pack_mask(self.unknown) if self.unknown.any() else None,
                "georef": _georef_fit(g),
            }
        )

    def margin_document(self, query: Mapping[str, str]) -> dict[str, Any]:
        """Answer ``GET /api/margin?clearance_m=..&corner_cutting=..``: cells the clearance adds."""

        unknown = sorted(set(query) - VALIDITY_FIELDS)
        if unknown:
            raise RequestError(
                f"unknown parameter {unknown[0]}; known: clearance_m, corner_cutting",
                field=unknown[0],
            )
        validity = make_config(ValidityConfig, dict(query))
        ch = self.checker(validity.clearance_m, validity.corner_cutting)
        margin = ch.occupancy & ~self.grid.occupancy
        return {"clearance_m": ch.clearance_m, "margin": pack_mask(margin)}

    def distance_document(self) -> dict[str, Any]:
        """Answer ``GET /api/distance``: metres from each cell to the nearest raw obstacle.

        Measured like the checker's clearance (cell centre to the nearest point
        of an obstacle cell, obstacles and unknown cells counted, the map's edge
        not; :meth:`~forestnav.maps.grid.GridMap.distance_field`), and
        sent as base64 bytes ``round(255 * min(d, max_m) / max_m)``; ``null``
        data for a map without obstacles.
        """
        with self._lock:
            if self._distance is None:
                raw = self.grid.raw_occupancy
                if not raw.any():
                    self._distance = {"max_m": None, "data": None}
                else:
                    d = self.grid.with_occupancy(raw).distance_field(edge=False)
                    top = float(d.max()) or 1.0
                    q = np.round(255.0 * d / top).astype(np.uint8)
                    self._distance = {
                        "max_m": top,
                        "data": base64.b64encode(q.tobytes()).decode("ascii"),
                    }
            return dict(self._distance)


def _warm(ch: GridChecker) -> GridChecker:
    """Build a checker's lazy parts now, so that threads sharing it only read."""
    template(ch)
    ch.components()
    ch.clearance_at([[0.0, 0.0]])
    return ch


#: ExportOptions fields a page may not set: ``ground_model`` names a file on the server.
_SERVER_ONLY = frozenset({"ground_model"})


def _export_fields() -> dict[str, ParamInfo]:
    """The ExportOptions fields a page sets: one JSON value each (a number, a flag, a text)."""
    out: dict[str, ParamInfo] = {}
    for p in parameters(ExportOptions):
        base = p.type.removesuffix(" | None")
        if p.name not in _SERVER_ONLY and (base in _JSON_TYPES or p.choices is not None):
            out[p.name] = p
    return out


#: the JSON values each field type takes (``bool`` is not a number here)
_JSON_TYPES: dict[str, tuple[type, ...]] = {
    "float": (int, float),
    "int": (int,),
    "bool": (bool,),
    "str": (str,),
}


def _export_options(value: Any) -> ExportOptions:
    if value is None:
        return ExportOptions()
    if not isinstance(value, dict):
        raise RequestError(f"options must be a JSON object, got {type(value).__name__}")
    fields = _export_fields()
    for k, v in value.items():
        if k not in fields:
            raise RequestError(f"unknown export option {k}; known: {', '.join(fields)}", field=k)
        p = fields[k]
        base = p.type.removesuffix(" | None")
        if (v is None and p.type.endswith(" | None")) or p.choices is not None:
            continue  # ExportOptions checks the choices
        types = _JSON_TYPES[base]
        if isinstance(v, bool) != (base == "bool") or not isinstance(v, types):
            raise RequestError(f"export option {k} must be a {base}, got {v!r}", field=k)
    return ExportOptions(**value)


def _georef_fit(grid: GridMap) -> dict[str, Any] | None:
    """lon, lat ~ c0 + c1 X + c2 Y over the map (least squares on a 9 x 9 lattice)."""
    if not grid.crs:
        return None

    try:
        geo = georeference_for(grid)
    except ForestnavError as exc:
        return {"crs": grid.crs, "error": str(exc)}
    if geo is None:  # pragma: no cover - a map with a CRS always has one
        return None
    w, h = grid.width * grid.resolution, grid.height * grid.resolution
    xs, ys = np.meshgrid(np.linspace(0, w, 9), np.linspace(0, h, 9))
    world = np.column_stack([xs.ravel() + grid.origin[0], ys.ravel() + grid.origin[1]])
    lonlat = np.asarray(geo.to_lonlat(world), dtype=np.float64)
    a = np.column_stack([np.ones(len(world)), world])
    coef, *_ = np.linalg.lstsq(a, lonlat, rcond=None)
    err = float(np.abs(a @ coef - lonlat).max())
    return {
        "crs": grid.crs,
        "lon": coef[:, 0].tolist(),
        "lat": coef[:, 1].tolist(),
        "max_error_deg": err,
    }
