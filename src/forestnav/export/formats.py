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
waypoint, at the ground elevation there above mean sea level when the map's
ground model has a known vertical datum, else at 0 (unknown; ArduPilot and PX4
replace home with the arming position anyway). The mission items are, in order:
a ``MAV_CMD_NAV_TAKEOFF`` (22) at the first waypoint to the flight height
(unless ``takeoff`` is off, for a vehicle that is already airborne: ArduCopter
starts AUTO from the ground only with a take-off item, and PX4 wants one too);
one item per waypoint; and a ``MAV_CMD_NAV_LAND`` (21) at the last waypoint when
``land`` is on (otherwise the vehicle holds there when the mission ends). The
altitudes are those of :mod:`forestnav.export.altitude`: all items are in
``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3), metres above home, each waypoint at the
flight height plus the ground's rise from home when the map has a ground model;
or all in ``MAV_FRAME_GLOBAL_TERRAIN_ALT`` (10) at the flight height above
terrain (``altitude_frame="terrain"``). Every waypoint is one
``MAV_CMD_NAV_WAYPOINT`` (16) with params ``hold`` (0 s, except where the
ArduPilot model stops at a corner), the waypoint's own ``acceptance radius``
(the largest whose corner cut is clear, :mod:`forestnav.export.corners`),
``pass radius = 0`` (fly through) and ``yaw`` = the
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
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError
from forestnav.export.altitude import (
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_TERRAIN_ALT,
    AltitudeMode,
    VerticalProfile,
    altitude_mode,
    vertical_profile,
)
from forestnav.export.corners import Corners
from forestnav.export.geo import Georeference, pyproj_module
from forestnav.export.options import ExportOptions
from forestnav.fileio import OutputSet, jsonable
from forestnav.geometry import as_points
from forestnav.maps.grid import GridMap

__all__ = [
    "FORMATS",
    "GEO_FORMATS",
    "MAV_CMD_NAV_LAND",
    "MAV_CMD_NAV_TAKEOFF",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_GLOBAL_TERRAIN_ALT",
    "MissionData",
    "assemble_mission_data",
    "check_export_paths",
    "export_format",
    "jsonable",
    "mission_data",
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
#: QGroundControl's ``AltitudeMode`` per MAVLink frame (its ``AltitudeFrame`` enum:
#: 1 relative to home, 4 terrain frame).
_QGC_ALTITUDE_MODE = {MAV_FRAME_GLOBAL_RELATIVE_ALT: 1, MAV_FRAME_GLOBAL_TERRAIN_ALT: 4}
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
_CSV_COLUMNS = (
    "cell_x",
    "cell_y",
    "world_x",
    "world_y",
    "lat",
    "lon",
    "alt_m",
    "ground_m",
    "agl_m",
)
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
    """Everything a writer needs, decided (and verified) before any file is opened.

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
        ``(M,)`` altitude of each waypoint in ``frame``, metres: above home in the
        relative frame (the flight height plus the ground's rise from home when
        the ground is followed), the flight height above terrain in the terrain frame.
    frame
        MAVLink frame of the mission items: 3 (relative) or 10 (terrain).
    height_m
        The flight height above ground, metres (``ExportOptions.altitude_m``): the
        take-off altitude.
    ground_m
        ``(M,)`` ground elevation under each waypoint, metres of ``vertical_datum``;
        ``None`` without a ground model.
    home_amsl_m
        Altitude of home above mean sea level, metres: the ground at the start when
        the datum is known, else ``None`` (written as 0).
    mode
        The :class:`~forestnav.export.altitude.AltitudeMode` the altitudes follow.
    profile
        The :class:`~forestnav.export.altitude.VerticalProfile` along the legs
        (verified when the altitudes follow the ground) when the map has a ground
        model, else ``None``.
    acceptance_radius_m
        The acceptance radius asked for, metres (> 0).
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
    heights_m
        ``(M,)`` planned height above ground of each waypoint, metres, for a path
        that carries its own heights (a 3D plan, :func:`forestnav.export.mission.build_mission3d`);
        ``None``: every waypoint at ``height_m``.
    corners
        The :class:`~forestnav.export.corners.Corners` of the waypoints: each
        item's own acceptance radius (``param2``) and delay (``param1``), and the
        cut the flight model flies; ``None``: ``acceptance_radius_m`` everywhere,
        no delay.
    """

    cells: NDArray[np.float64]
    world: NDArray[np.float64]
    lonlat: NDArray[np.float64] | None
    yaw_deg: NDArray[np.float64]
    altitude_m: NDArray[np.float64]
    frame: int
    height_m: float
    ground_m: NDArray[np.float64] | None
    home_amsl_m: float | None
    mode: AltitudeMode
    profile: VerticalProfile | None
    acceptance_radius_m: float
    speed_mps: float
    georeference: Georeference | None
    map_crs: str | None
    properties: dict[str, Any] = field(default_factory=dict)
    takeoff: bool = True
    land: bool = False
    heights_m: NDArray[np.float64] | None = None
    corners: Corners | None = None

    @property
    def count(self) -> int:
        """Number of waypoints."""
        return int(self.cells.shape[0])

    @property
    def agl_m(self) -> NDArray[np.float64]:
        """``(M,)`` height above ground of each waypoint, metres (planned or ``height_m``)."""
        if self.heights_m is not None:
            return self.heights_m
        return np.full(self.count, self.height_m)

    @property
    def relative_altitude_m(self) -> NDArray[np.float64]:
        """``(M,)`` altitude above home of each waypoint, metres (the ground's rise
        added in the terrain frame when the ground model knows it)."""
        if self.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT or self.ground_m is None:
            return self.altitude_m
        return np.asarray(self.agl_m + self.ground_m - self.ground_m[0])

    @property
    def amsl_m(self) -> NDArray[np.float64] | None:
        """``(M,)`` altitude of each waypoint above mean sea level, or ``None`` when unknown
        (no datum, or a waypoint over ground without data in the terrain frame)."""
        if self.home_amsl_m is None or self.ground_m is None:
            return None
        if not np.isfinite(self.ground_m).all():
            return None
        return np.asarray(self.ground_m + self.agl_m)


def _yaws(lonlat: NDArray[np.float64]) -> NDArray[np.float64]:
    m = lonlat.shape[0]
    yaw = np.zeros(m)
    if m < 2:
        return yaw
    geod = pyproj_module().Geod(ellps="WGS84")
    az12, az21, _ = geod.inv(lonlat[:-1, 0], lonlat[:-1, 1], lonlat[1:, 0], lonlat[1:, 1])
    yaw[:-1] = np.asarray(az12, dtype=np.float64)
    yaw[-1] = float(np.asarray(az21, dtype=np.float64)[-1]) + 180.0
    return np.mod(np.round(yaw, 6), 360.0)


def mission_data(
    grid: GridMap,
    waypoint_cells: ArrayLike,
    options: ExportOptions | None = None,
    *,
    georeference: Georeference | None = None,
    properties: Mapping[str, Any] | None = None,
    corners: Corners | None = None,
    mode: AltitudeMode | None = None,
) -> MissionData:
    """The mission of the waypoints (cells) with the (already validated) ``options``.

    Converts the waypoints to world metres and lat/lon, sets the altitudes of
    :mod:`forestnav.export.altitude` and, when they follow the ground model,
    verifies every leg against it (:func:`~forestnav.export.altitude.vertical_profile`).
    The waypoints are used as given: :func:`~forestnav.export.export_mission`
    thins a path to them so that this verification passes.

    Raises
    ------
    ForestnavError
        Waypoints malformed; an altitude outside the map's band; ground without
        data under a waypoint or leg, or a leg that leaves the band (naming where).
    """

    opts = ExportOptions() if options is None else options
    cells = as_points(waypoint_cells, 2, what="waypoints")
    mode = altitude_mode(grid, opts) if mode is None else mode  # handed on by build_mission
    world = grid.cell_to_world(cells)
    profile = None if mode.ground is None else vertical_profile(mode, world)
    return assemble_mission_data(
        cells, world, mode.height_m, mode, opts, georeference=georeference, crs=grid.crs,
        properties=properties, profile=profile, corners=corners,
    )  # fmt: skip


def assemble_mission_data(
    cells: NDArray[np.float64], world: NDArray[np.float64], height_m: Any, mode: Any,
    opts: ExportOptions, *, georeference: Georeference | None, crs: Any,
    properties: Mapping[str, Any] | None, profile: Any = None, corners: Corners | None = None,
    heights_m: NDArray[np.float64] | None = None,
) -> MissionData:  # fmt: skip
    """The :class:`MissionData` of waypoints at ``world`` (2D and 3D alike).

    ``height_m`` is the height above ground the waypoints fly at: one number (a
    2D mission) or one per waypoint (a 3D path's, also given as ``heights_m``).
    Where the altitude ``mode`` follows a ground, the altitude above home is that
    height plus the ground's rise from home; else the height itself (above take-off).
    """
    lonlat = None if georeference is None else georeference.to_lonlat(world)
    yaw = np.zeros(cells.shape[0]) if lonlat is None else _yaws(lonlat)
    ground = None if mode.ground is None else mode.ground_m(world)
    if mode.follows_ground and ground is not None:
        altitude = height_m + ground - ground[0]
    else:
        altitude = np.full(cells.shape[0], height_m, dtype=np.float64)
    home = None
    if mode.datum_known and ground is not None and np.isfinite(ground[0]):
        home = float(ground[0])
    return MissionData(
        cells=cells,
        world=world,
        lonlat=lonlat,
        yaw_deg=yaw,
        altitude_m=np.asarray(altitude, dtype=np.float64),
        frame=mode.mav_frame,
        height_m=float(np.asarray(height_m, dtype=np.float64).reshape(-1)[0]),
        ground_m=ground,
        home_amsl_m=home,
        mode=mode,
        profile=profile,
        acceptance_radius_m=opts.acceptance_radius_m,
        speed_mps=opts.speed_mps,
        georeference=georeference,
        map_crs=None if crs is None else str(crs),
        properties=jsonable(dict(properties or {})),
        takeoff=bool(opts.takeoff),
        land=bool(opts.land),
        corners=corners,
        heights_m=heights_m,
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
    module docstring. Both mission formats are written from this one list; every
    item is in ``data.frame``.
    """
    ll = _need_lonlat(data, "a mission")
    alt = [float(v) for v in data.altitude_m]
    yaw = [float(v) for v in data.yaw_deg]
    items = []
    if data.takeoff:
        # param1: minimum pitch (planes only); param4: yaw, along the first leg. Home is
        # the first waypoint, on the ground: the take-off climbs to the flight height
        items.append(
            (
                MAV_CMD_NAV_TAKEOFF,
                0.0,
                0.0,
                0.0,
                yaw[0],
                float(ll[0, 1]),
                float(ll[0, 0]),
                data.height_m,
            )
        )
    c = data.corners
    for k in range(data.count):
        items.append(
            (
                MAV_CMD_NAV_WAYPOINT,
                0.0 if c is None else float(c.hold_s[k]),
                data.acceptance_radius_m if c is None else float(c.acceptance_m[k]),
                0.0,
                yaw[k],
                float(ll[k, 1]),
                float(ll[k, 0]),
                alt[k],
            )
        )
    if data.land:
        # param1: abort altitude (0: the autopilot's default); param2: no precision landing
        items.append(
            (MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0, yaw[-1], float(ll[-1, 1]), float(ll[-1, 0]), 0.0)
        )
    return items


def _home_altitude(data: MissionData) -> float:
    """Home's altitude above mean sea level, metres; 0 when unknown."""
    return 0.0 if data.home_amsl_m is None else float(data.home_amsl_m)


def render_wpl(data: MissionData) -> str:
    """QGC WPL 110 text: a home line (index 0, current 1), then the :func:`mission_items`.

    Home is in ``MAV_FRAME_GLOBAL`` (0) at its altitude above mean sea level
    (0 when unknown), the items in ``data.frame``.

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
        _home_altitude(data),
    )
    rows = [home]
    for k, (cmd, p1, p2, p3, p4, lat, lon, alt) in enumerate(mission_items(data), start=1):
        rows.append((k, 0, data.frame, cmd, p1, p2, p3, p4, lat, lon, alt))
    for seq, cur, frame, cmd, p1, p2, p3, p4, lat, lon, alt in rows:
        lines.append(
            f"{seq}\t{cur}\t{frame}\t{cmd}\t{p1:.6f}\t{p2:.6f}\t{p3:.6f}\t{p4:.6f}"
            f"\t{lat:.12f}\t{lon:.12f}\t{alt:.6f}\t1"
        )
    return "\n".join(lines) + "\n"


def render_plan(data: MissionData, *, firmware_type: int = MAV_AUTOPILOT_PX4) -> str:
    """QGroundControl ``.plan`` JSON (``fileType: Plan``, version 1, mission version 2).

    ``plannedHomePosition`` is ``[lat, lon, altitude above mean sea level]`` (0 when
    unknown); every item carries QGroundControl's ``AltitudeMode`` of its frame
    (1 relative, 4 terrain frame), as does ``globalPlanAltitudeMode``.
    """
    ll = _need_lonlat(data, "QGroundControl .plan")
    items = []
    mode = _QGC_ALTITUDE_MODE[data.frame]
    for k, (cmd, p1, p2, p3, p4, lat, lon, alt) in enumerate(mission_items(data), start=1):
        items.append(
            {
                "AMSLAltAboveTerrain": None,
                "Altitude": alt,
                "AltitudeMode": mode,
                "autoContinue": True,
                "command": cmd,
                "doJumpId": k,
                "frame": data.frame,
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
            "globalPlanAltitudeMode": mode,
            "hoverSpeed": data.speed_mps,
            "items": items,
            "plannedHomePosition": [float(ll[0, 1]), float(ll[0, 0]), _home_altitude(data)],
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
    LineString needs two positions). When the altitude above mean sea level is
    known (a ground model with a vertical datum), it is the third value of each
    position: the ground plus the flight height, in metres of that datum -- an
    orthometric height, which the ``altitude`` property states, not the
    ellipsoidal height RFC 7946 means (converting needs a geoid model the planner
    does not carry). The relative altitudes are properties in every case.
    """
    ll = _need_lonlat(data, "GeoJSON")
    amsl = data.amsl_m
    if amsl is None:
        coords = [[float(lon), float(lat)] for lon, lat in ll]
    else:
        coords = [[float(lon), float(lat), float(z)] for (lon, lat), z in zip(ll, amsl)]
    if len(coords) == 1:
        coords = coords * 2
    props: dict[str, Any] = {
        "name": "forestnav path",
        "coordinates": "WGS84 (EPSG:4326) longitude, latitude in degrees",
        "map_crs": data.map_crs,
        "georeference": None if data.georeference is None else data.georeference.description,
        "altitude": None if amsl is None else _amsl_note(data),
        "altitude_mode": data.mode.describe(),
        "height_above_ground_m": data.height_m,
        "altitude_m_above_takeoff": [float(v) for v in data.relative_altitude_m],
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


def _amsl_note(data: MissionData) -> str:
    datum = data.mode.ground.vertical_datum if data.mode.ground is not None else None
    return (
        f"third coordinate: metres above mean sea level ({datum}, an orthometric height, "
        "not the WGS84 ellipsoidal height of RFC 7946)"
    )


def render_csv(data: MissionData) -> str:
    """CSV, one row per waypoint: ``cell_x, cell_y, world_x, world_y, lat, lon, alt_m,
    ground_m, agl_m``.

    World coordinates are in the map's frame (metres); ``lat``/``lon`` (WGS84
    degrees) are empty without a georeference. ``alt_m`` is the altitude the
    mission item carries (metres above home in the relative frame; above terrain
    in the terrain frame), ``ground_m`` the ground elevation under the waypoint
    (metres of the ground model's datum) and ``agl_m`` the flight height above it;
    both are empty without a ground model (and ``ground_m`` where it has no data).
    Numbers are written at full double precision.
    """
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(_CSV_COLUMNS)
    # the height above ground is known where the ground is, or held by the vehicle
    known = data.ground_m is not None or data.frame == MAV_FRAME_GLOBAL_TERRAIN_ALT
    agl = data.agl_m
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
                repr(float(data.altitude_m[k])),
                _number(None if data.ground_m is None else data.ground_m[k]),
                _number(float(agl[k]) if known else None),
            ]
        )
    return buf.getvalue()


def _number(value: float | None) -> str:
    if value is None or not np.isfinite(value):
        return ""
    return repr(float(value))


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


#: Most items a MAVLink mission holds, home included: ``MISSION_COUNT.count`` and
#: ``MISSION_ITEM_INT.seq`` are 16-bit.
MAX_MISSION_ITEMS = 65_535
