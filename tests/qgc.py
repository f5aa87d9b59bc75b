"""The checks QGroundControl's loader makes on a ``.plan`` file, as an independent test oracle.

Written from QGroundControl's ``PlanMasterController::loadFromFile``,
``MissionController::_loadJsonMissionFileV2``, ``MissionItem::load`` and
``SimpleMissionItem::load`` (``JsonHelper::validateKeys`` types: ``Double`` is a
JSON number, ``Null`` a number or ``null``); raises ``AssertionError`` with
QGroundControl's message where it would refuse the file.
"""

from __future__ import annotations

import math
from typing import Any

#: QGroundControl's AltitudeFrame enum: Mixed, Relative, Absolute, CalcAboveTerrain,
#: Terrain, None -> the MAVLink frame a simple item gets for it.
ALTITUDE_FRAME_TO_MAV = {1: 3, 2: 0, 3: 0, 4: 10}


def _kind(value: Any) -> str:
    if value is None:
        return "Null"
    if isinstance(value, bool):
        return "Bool"
    if isinstance(value, int | float):
        return "Double"
    if isinstance(value, str):
        return "String"
    if isinstance(value, list):
        return "Array"
    return "Object"


def validate_keys(obj: dict[str, Any], keys: list[tuple[str, str, bool]]) -> None:
    for key, kind, required in keys:
        if key not in obj:
            assert not required, f"The following required keys are missing: {key}"
            continue
        got = _kind(obj[key])
        ok = got == kind or (kind == "Null" and got in ("Null", "Double"))
        assert ok, f"Incorrect value type - key:type:expected {key}:{got}:{kind}"


def geo_coordinate(value: Any) -> tuple[float, float, float]:
    """``JsonHelper::loadGeoCoordinate`` with the altitude required."""
    assert isinstance(value, list) and len(value) == 3, "Coordinate array must contain 3 values"
    assert all(_kind(v) in ("Double", "Null") for v in value), "Coordinate values must be numbers"
    lat, lon, alt = (math.nan if v is None else float(v) for v in value)
    assert -90 <= lat <= 90 and -180 <= lon <= 180, "Coordinate is not valid"
    return lat, lon, alt


def load_plan(doc: dict[str, Any]) -> dict[str, Any]:
    """Validate a ``.plan`` document as QGroundControl does; return what it loads.

    The result holds ``home`` (lat, lon, alt), ``global_altitude_mode`` and the
    simple items as ``(command, frame, params, altitude_mode, altitude)``.
    """
    assert doc.get("fileType") == "Plan", "File is not a Plan file"
    assert doc.get("version") == 1, "Plan file version 1 required"
    validate_keys(
        doc,
        [
            ("mission", "Object", True),
            ("geoFence", "Object", True),
            ("rallyPoints", "Object", True),
            ("groundStation", "String", False),
        ],
    )
    mission = doc["mission"]
    assert mission.get("version") == 2, "mission version 2 required"
    validate_keys(
        mission,
        [
            ("plannedHomePosition", "Array", True),
            ("items", "Array", True),
            ("firmwareType", "Double", True),
            ("vehicleType", "Double", False),
            ("cruiseSpeed", "Double", False),
            ("hoverSpeed", "Double", False),
            ("globalPlanAltitudeMode", "Double", False),
        ],
    )
    home = geo_coordinate(mission["plannedHomePosition"])
    items = []
    for i, item in enumerate(mission["items"]):
        assert isinstance(item, dict), f"Mission item {i} is not an object"
        validate_keys(item, [("type", "String", True)])
        assert item["type"] == "SimpleItem", f"Unknown item type: {item['type']}"
        validate_keys(
            item,
            [
                ("frame", "Double", True),
                ("command", "Double", True),
                ("params", "Array", True),
                ("autoContinue", "Bool", True),
                ("doJumpId", "Double", False),
            ],
        )
        params = item["params"]
        assert len(params) == 7, "params key must contains 7 values"
        for k, p in enumerate(params):
            assert _kind(p) in ("Double", "Null"), f"Param {k + 1} must be double or null"
        mode = altitude = None
        if any(k in item for k in ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain")):
            validate_keys(
                item,
                [
                    ("AltitudeMode", "Double", True),
                    ("Altitude", "Double", True),
                    ("AMSLAltAboveTerrain", "Null", True),
                ],
            )
            mode, altitude = int(item["AltitudeMode"]), float(item["Altitude"])
            assert ALTITUDE_FRAME_TO_MAV.get(mode) == item["frame"], (
                f"AltitudeMode {mode} does not match frame {item['frame']}"
            )
        items.append((int(item["command"]), int(item["frame"]), params, mode, altitude))
    return {
        "home": home,
        "global_altitude_mode": mission.get("globalPlanAltitudeMode"),
        "items": items,
    }
