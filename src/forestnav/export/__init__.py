"""Georeferenced export of planned paths: WPL / QGC ``.plan`` missions, GeoJSON and CSV.

* :mod:`~forestnav.export.geo`: map world metres <-> WGS84 (map CRS or a geo origin);
* :mod:`~forestnav.export.altitude`: the altitude semantics (height above ground, band,
  ground model), stated once for every writer;
* :mod:`~forestnav.export.waypoints`: thinning a smooth path to straight legs that stay clear;
* :mod:`~forestnav.export.flight`: speed profile, flight time and energy estimate;
* :mod:`~forestnav.export.formats`: the file writers;
* :mod:`~forestnav.export.corners`: the autopilots' corner cuts and their acceptance radii;
* :mod:`~forestnav.export.verify`: the flight of a mission measured against the map and
  the scan;
* :mod:`~forestnav.export.mission`: the one-call pipeline used by ``forestnav plan --export``.

Each stage takes 2D paths (cells, one flight height) and 3D paths on voxel maps
(voxels, per-waypoint heights above ground, every flown leg verified in the voxels).
"""

from forestnav.export.altitude import AltitudeMode, altitude_mode, flight_band
from forestnav.export.flight import QuadrotorPowerModel, flight_summary, speed_profile
from forestnav.export.formats import (
    FORMATS,
    MissionData,
    export_format,
    mission_data,
    render,
    write_exports,
)
from forestnav.export.geo import Georeference, georeference_for, parse_geo_origin
from forestnav.export.mission import (
    ExportOptions,
    Mission,
    build_mission,
    check_export_request,
    export_mission,
    ground_usable_map,
)
from forestnav.export.waypoints import Waypoints, leg_clearances, thin_waypoints

__all__ = [
    "FORMATS",
    "AltitudeMode",
    "ExportOptions",
    "Georeference",
    "Mission",
    "MissionData",
    "QuadrotorPowerModel",
    "Waypoints",
    "altitude_mode",
    "build_mission",
    "check_export_request",
    "export_format",
    "export_mission",
    "flight_band",
    "flight_summary",
    "georeference_for",
    "ground_usable_map",
    "leg_clearances",
    "mission_data",
    "parse_geo_origin",
    "render",
    "speed_profile",
    "thin_waypoints",
    "write_exports",
]
