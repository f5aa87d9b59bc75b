"""Writers for mission and GIS files: QGC WPL 110, QGroundControl ``.plan``, GeoJSON, CSV.

The format is chosen by the file extension (:data:`FORMATS`):

=================== ========== ==============================================
extension           format     needs latitude/longitude
=================== ========== ==============================================
``.waypoints``      ``wpl``    yes: QGC WPL 110 text (MAVProxy, Mission Planner,
``.txt``                       pymavlink ``mavwp``)
``.plan``           ``plan``   yes: QGroundControl JSON plan
``.geojson``        ``geojson`` yes: a GeoJSON Feature with a WGS84 LineString
``.csv``            ``csv``    no: lat/lon columns are empty without a georeference
=================== ========== ==============================================

Mission conventions (WPL and ``.plan``): the home position is the first
waypoint at altitude 0 (its height above mean sea level is unknown to the
planner; ArduPilot and PX4 replace home with the arming position anyway). The
mission items are, in order: a ``MAV_CMD_NAV_TAKEOFF`` (22) at the first
waypoint to the flight altitude (unless ``takeoff`` is off, for a vehicle that is
already airborne: ArduCopter starts AUTO from the ground only with a take-off
item, and PX4 wants one too); one item per waypoint; and a ``MAV_CMD_NAV_LAND``
(21) at the last waypoint when ``land`` is on (otherwise the vehicle holds there
when the mission ends). All items are in ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3),
i.e. altitude in metres above take-off. Every waypoint is one
``MAV_CMD_NAV_WAYPOINT`` (16) with params ``hold = 0 s``,
``acceptance radius``, ``pass radius = 0`` (fly through) and ``yaw`` = the
geodesic bearing of the leg leaving the waypoint (the arrival bearing at the
last one; 0 for a one-waypoint path), degrees clockwise from true north, so the
vehicle faces along its track. Latitude and longitude are written with 12
decimals (about 0.1 micrometre) in the text formats and at full double
precision in the JSON formats.

Everything is rendered to text first; files are written only after all of them
rendered, all together through one :class:`forestnav.fileio.OutputSet`, so a
failure never leaves a partial file or a part of the set.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyproj
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError
from forestnav.export._checks import positive
from forestnav.export.geo import Georeference
from forestnav.fileio import OutputSet
from forestnav.geometry import as_points
from forestnav.maps.grid import GridMap
from forestnav.serialize import jsonable

__all__ = [
    "FORMATS",
    "GEO_FORMATS",
    "MAV_CMD_NAV_LAND",
    "MAV_CMD_NAV_TAKEOFF",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MissionData",
    "check_export_paths",
    "export_format",
    "jsonable",
    "mission_data",
    "mission_data_of",
    "mission_items",
    "render",
    "render_csv",
    "render_geojson",
    "render_plan",
    "render_wpl",
    "write_exports",
]

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
#: ``MAV_AUTOPILOT_PX4``; QGroundControl loads the plan for any firmware.
MAV_AUTOPILOT_PX4 = 12
#: ``MAV_TYPE_QUADROTOR``.
MAV_TYPE_QUADROTOR = 2

#: Extension (lower case) -> format name.
FORMATS: dict[str, str] = {
    ".waypoints": "wpl",
    ".txt": "wpl",
    ".plan": "plan",
    ".geojson": "geojson",
    ".csv": "csv",
}
#: Formats that need latitude and longitude.
GEO_FORMATS = frozenset({"wpl", "plan", "geojson"})

_FORMAT_NAMES = {"wpl": "a WPL mission", "plan": "a QGroundControl .plan", "geojson": "GeoJSON"}
_CSV_COLUMNS = ("cell_x", "cell_y", "world_x", "world_y", "lat", "lon", "alt_m")
_NO_GEO_HINT = (
    "give a geo origin (geo_origin; --geo-origin LAT,LON[,HEADING] on the command line) "
    "or use a map with a CRS"
)


def export_format(path: str | os.PathLike[str]) -> str:
    """Format name of ``path`` from its extension (case-insensitive).

    Raises
    ------
    InvalidParameterError
        For an unknown extension; the message lists the supported ones.

    Examples
    --------
    >>> export_format("mission.WAYPOINTS"), export_format("route.geojson")
    ('wpl', 'geojson')
    """
    ext = Path(path).suffix.lower()
    if ext not in FORMATS:
        raise InvalidParameterError(
            f"cannot export to {os.fspath(path)!r}: unknown extension {ext or '(none)'}; "
            f"use one of {', '.join(FORMATS)}"
        )
    return FORMATS[ext]


def check_export_paths(
    paths: Sequence[str | os.PathLike[str]], georeferenced: bool
) -> list[tuple[Path, str]]:
    """Validate export targets; return ``(path, format)`` pairs.

    Checks the extension, that formats needing lat/lon have a georeference,
    that the folder exists, that the target is not a folder, and that no file
    is named twice.
    """
    out: list[tuple[Path, str]] = []
    seen: set[Path] = set()
    for raw in paths:
        p = Path(raw)
        fmt = export_format(p)
        if fmt in GEO_FORMATS and not georeferenced:
            raise InvalidParameterError(
                f"cannot write {p}: {_FORMAT_NAMES[fmt]} needs latitude/longitude but the map "
                "has no CRS; "
                f"{_NO_GEO_HINT} (CSV works without)"
            )
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise InvalidParameterError(f"cannot write {p}: folder {parent} does not exist")
        if p.is_dir():
            raise InvalidParameterError(f"cannot write {p}: it is a folder; give a file name")
        key = p.resolve()
        if key in seen:
            raise InvalidParameterError(f"{p} is named twice; give each file once", field="export")
        seen.add(key)
        out.append((p, fmt))
    return out


@dataclass(frozen=True, eq=False)
class MissionData:
    """Everything a writer needs, decided before any file is opened.

    Attributes
    ----------
    cells, world
        ``(M, 2)`` waypoints in cell coordinates and in the map's world metres.
    lonlat
        ``(M, 2)`` WGS84 ``(lon, lat)`` degrees, or ``None`` without a georeference.
    yaw_deg
        ``(M,)`` yaw per waypoint, degrees clockwise from true north (zeros without
        a georeference).
    altitude_m
        Flight altitude in metres above take-off (> 0).
    acceptance_radius_m
        Waypoint acceptance radius in metres (> 0).
    speed_mps
        Cruise speed written to ``.plan`` (``cruiseSpeed``, ``hoverSpeed``), m/s.
    georeference
        The :class:`Georeference` used, or ``None``.
    map_crs
        The map's CRS string (``None`` when the map has none).
    properties
        JSON-able metrics and summaries for the GeoJSON properties.
    takeoff
        Begin the mission with a take-off item (see the module docstring).
    land
        End the mission with a landing item at the last waypoint.
    """

    cells: NDArray[np.float64]
    world: NDArray[np.float64]
    lonlat: NDArray[np.float64] | None
    yaw_deg: NDArray[np.float64]
    altitude_m: float
    acceptance_radius_m: float
    speed_mps: float
    georeference: Georeference | None
    map_crs: str | None
    properties: dict[str, Any] = field(default_factory=dict)
    takeoff: bool = True
    land: bool = False

    @property
    def count(self) -> int:
        """Number of waypoints."""
        return int(self.cells.shape[0])


def _yaws(lonlat: NDArray[np.float64]) -> NDArray[np.float64]:
    m = lonlat.shape[0]
    yaw = np.zeros(m)
    if m < 2:
        return yaw
    geod = pyproj.Geod(ellps="WGS84")
    az12, az21, _ = geod.inv(lonlat[:-1, 0], lonlat[:-1, 1], lonlat[1:, 0], lonlat[1:, 1])
    yaw[:-1] = np.asarray(az12, dtype=np.float64)
    yaw[-1] = float(np.asarray(az21, dtype=np.float64)[-1]) + 180.0
    return np.mod(np.round(yaw, 6), 360.0)


def mission_data(
    grid: GridMap,
    waypoint_cells: ArrayLike,
    *,
    georeference: Georeference | None,
    altitude_m: float,
    acceptance_radius_m: float,
    speed_mps: float,
    properties: Mapping[str, Any] | None = None,
    takeoff: bool = True,
    land: bool = False,
) -> MissionData:
    """Convert waypoints (cells) to world metres and lat/lon and validate the mission values.

    Raises
    ------
    InvalidParameterError
        Altitude, acceptance radius or speed not finite and > 0; waypoints malformed.
    """
    alt = positive("altitude_m", altitude_m, "metres above take-off")
    acc = positive("acceptance_radius_m", acceptance_radius_m, "metres")
    spd = positive("speed_mps", speed_mps, "m/s")
    return mission_data_of(
        grid,
        as_points(waypoint_cells, 2, what="waypoints"),
        georeference=georeference,
        altitude_m=alt,
        acceptance_radius_m=acc,
        speed_mps=spd,
        properties=properties,
        takeoff=takeoff,
        land=land,
    )


def mission_data_of(
    grid: GridMap,
    cells: NDArray[np.float64],
    *,
    georeference: Georeference | None,
    altitude_m: float,
    acceptance_radius_m: float,
    speed_mps: float,
    properties: Mapping[str, Any] | None = None,
    takeoff: bool = True,
    land: bool = False,
) -> MissionData:
    """:func:`mission_data` for values validated before (by ``ExportOptions``)."""
    alt, acc, spd = altitude_m, acceptance_radius_m, speed_mps
    world = grid.cell_to_world(cells)
    lonlat = None if georeference is None else georeference.to_lonlat(world)
    yaw = np.zeros(cells.shape[0]) if lonlat is None else _yaws(lonlat)
    return MissionData(
        cells=cells,
        world=world,
        lonlat=lonlat,
        yaw_deg=yaw,
        altitude_m=alt,
        acceptance_radius_m=acc,
        speed_mps=spd,
        georeference=georeference,
        map_crs=None if grid.crs is None else str(grid.crs),
        properties=jsonable(dict(properties or {})),
        takeoff=bool(takeoff),
        land=bool(land),
    )


def _need_lonlat(data: MissionData, fmt: str) -> NDArray[np.float64]:
    if data.lonlat is None:
        raise InvalidParameterError(
            f"{fmt} needs latitude/longitude but the map has no CRS; {_NO_GEO_HINT}"
        )
    return data.lonlat


def mission_items(
    data: MissionData,
) -> list[tuple[int, float, float, float, float, float, float, float]]:
    """The mission items after home, as ``(command, p1, p2, p3, p4, lat, lon, alt)``.

    Take-off (if on), one ``NAV_WAYPOINT`` per waypoint, landing (if on); see the
    module docstring. Both mission formats are written from this one list.
    """
    ll = _need_lonlat(data, "a mission")
    alt = data.altitude_m
    yaw = [float(v) for v in data.yaw_deg]
    items = []
    if data.takeoff:
        # param1: minimum pitch (planes only); param4: yaw, along the first leg
        items.append(
            (MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, yaw[0], float(ll[0, 1]), float(ll[0, 0]), alt)
        )
    for k in range(data.count):
        items.append(
            (
                MAV_CMD_NAV_WAYPOINT,
                0.0,
                data.acceptance_radius_m,
                0.0,
                yaw[k],
                float(ll[k, 1]),
                float(ll[k, 0]),
                alt,
            )
        )
    if data.land:
        # param1: abort altitude (0: the autopilot's default); param2: no precision landing
        items.append(
            (MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0, yaw[-1], float(ll[-1, 1]), float(ll[-1, 0]), 0.0)
        )
    return items


def render_wpl(data: MissionData) -> str:
    """QGC WPL 110 text: a home line (index 0, current 1), then the :func:`mission_items`.

    Columns (tab separated): index, current, frame, command, param1, param2,
    param3, param4, latitude, longitude, altitude (m), autocontinue.
    """
    ll = _need_lonlat(data, "WPL")
    lines = ["QGC WPL 110"]
    home = (
        0,
        1,
        MAV_FRAME_GLOBAL,
        MAV_CMD_NAV_WAYPOINT,
        0.0,
        0.0,
        0.0,
        0.0,
        ll[0, 1],
        ll[0, 0],
        0.0,
    )
    rows = [home]
    for k, (cmd, p1, p2, p3, p4, lat, lon, alt) in enumerate(mission_items(data), start=1):
        rows.append((k, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, cmd, p1, p2, p3, p4, lat, lon, alt))
    for seq, cur, frame, cmd, p1, p2, p3, p4, lat, lon, alt in rows:
        lines.append(
            f"{seq}\t{cur}\t{frame}\t{cmd}\t{p1:.6f}\t{p2:.6f}\t{p3:.6f}\t{p4:.6f}"
            f"\t{lat:.12f}\t{lon:.12f}\t{alt:.6f}\t1"
        )
    return "\n".join(lines) + "\n"


def render_plan(data: MissionData, *, firmware_type: int = MAV_AUTOPILOT_PX4) -> str:
    """QGroundControl ``.plan`` JSON (``fileType: Plan``, version 1, mission version 2)."""
    ll = _need_lonlat(data, "QGroundControl .plan")
    items = []
    for k, (cmd, p1, p2, p3, p4, lat, lon, alt) in enumerate(mission_items(data), start=1):
        items.append(
            {
                "AMSLAltAboveTerrain": None,
                "Altitude": alt,
                "AltitudeMode": 1,
                "autoContinue": True,
                "command": cmd,
                "doJumpId": k,
                "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
                "params": [p1, p2, p3, p4, lat, lon, alt],
                "type": "SimpleItem",
            }
        )
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": data.speed_mps,
            "firmwareType": int(firmware_type),
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": data.speed_mps,
            "items": items,
            "plannedHomePosition": [float(ll[0, 1]), float(ll[0, 0]), 0.0],
            "vehicleType": MAV_TYPE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, allow_nan=False) + "\n"


def render_geojson(data: MissionData) -> str:
    """A GeoJSON Feature: WGS84 ``[lon, lat]`` LineString and the metrics as properties.

    A one-waypoint path is written as a LineString of that point twice (a
    LineString needs two positions). Altitude is a property (metres above
    take-off), not a third coordinate, because GeoJSON heights are ellipsoidal.
    """
    ll = _need_lonlat(data, "GeoJSON")
    coords = [[float(lon), float(lat)] for lon, lat in ll]
    if len(coords) == 1:
        coords = coords * 2
    props: dict[str, Any] = {
        "name": "forestnav path",
        "coordinates": "WGS84 (EPSG:4326) longitude, latitude in degrees",
        "map_crs": data.map_crs,
        "georeference": None if data.georeference is None else data.georeference.description,
        "altitude_m_above_takeoff": data.altitude_m,
        "acceptance_radius_m": data.acceptance_radius_m,
        "waypoint_count": data.count,
    }
    props.update(data.properties)
    doc = {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords},
        "properties": jsonable(props),
    }
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def render_csv(data: MissionData) -> str:
    """CSV, one row per waypoint: ``cell_x, cell_y, world_x, world_y, lat, lon, alt_m``.

    World coordinates are in the map's frame (metres); ``lat``/``lon`` (WGS84
    degrees) are empty without a georeference. Numbers are written at full
    double precision.
    """
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(_CSV_COLUMNS)
    for k in range(data.count):
        lat = "" if data.lonlat is None else repr(float(data.lonlat[k, 1]))
        lon = "" if data.lonlat is None else repr(float(data.lonlat[k, 0]))
        writer.writerow(
            [
                repr(float(data.cells[k, 0])),
                repr(float(data.cells[k, 1])),
                repr(float(data.world[k, 0])),
                repr(float(data.world[k, 1])),
                lat,
                lon,
                repr(data.altitude_m),
            ]
        )
    return buf.getvalue()


_RENDERERS = {
    "wpl": render_wpl,
    "plan": render_plan,
    "geojson": render_geojson,
    "csv": render_csv,
}


def render(fmt: str, data: MissionData) -> str:
    """Render ``data`` in format ``fmt`` (a value of :data:`FORMATS`)."""
    if fmt not in _RENDERERS:
        raise InvalidParameterError(
            f"unknown export format {fmt!r}; use one of {', '.join(_RENDERERS)}"
        )
    return _RENDERERS[fmt](data)


def write_exports(
    paths: Sequence[str | os.PathLike[str]], data: MissionData, out: OutputSet | None = None
) -> list[Path]:
    """Validate all targets, render every file, then write them all or none.

    With ``out`` the files are staged into that :class:`~forestnav.fileio.OutputSet`
    (the caller commits it with its other outputs); otherwise they are written
    here, together. Returns the target paths in order. Nothing is written when
    any target is invalid or any rendering fails.
    """
    targets = check_export_paths(paths, data.lonlat is not None)
    texts = [(p, render(fmt, data)) for p, fmt in targets]
    if out is not None:
        for p, text in texts:
            out.write_bytes(p, text.encode("utf-8"))
        return [p for p, _ in texts]
    with OutputSet([p for p, _ in texts]) as own:
        for p, text in texts:
            own.write_bytes(p, text.encode("utf-8"))
        return own.commit()
