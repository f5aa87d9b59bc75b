"""The options of a mission export, declared once: default, unit, range and doc per field.

:class:`ExportOptions` is a :class:`~forestnav.config.BaseConfig`: every field
is a :func:`~forestnav.config.param`, so ``forestnav plan``'s export options, the
page's mission form and the errors read their units, ranges and docs from the
field itself. The ranges (:data:`LIMITS`) are sane bounds, not physics: a value
outside one (``--altitude 1e308``) is a typo, not a mission.

* altitude: 500 m, far above any forest mission (regulations stop at 120 m);
* speed: 30 m/s, above the horizontal speed limits of ArduPilot and PX4 (20 m/s);
* acceptance radius: 100 m; its floor above PX4's 0.001 m (below it PX4 takes
  its own ``NAV_ACC_RAD`` instead);
* accelerations, ArduPilot's ``WPNAV_ACCEL``: 50 m/s^2 (5 g);
* waypoint spacing: 0.1 m (below GNSS accuracy) to 100 km; deviation 1 mm to 100 m;
* vertical margin 0 to 10 m; the vehicle's radius 0 to 10 m;
* ground gap: above 0 to 100 m (beyond the 10 m default the margin is over
  3.8 m, and the leave-out experiment of :mod:`forestnav.export.altitude`
  measured nothing beyond 30 m).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Literal

from forestnav.config import BaseConfig, param, parameters
from forestnav.errors import InvalidParameterError
from forestnav.export._checks import parse_band
from forestnav.export.corners import DEFAULT_MIN_ACCEPTANCE_M, DEFAULT_WPNAV_ACCEL_MPS2
from forestnav.export.flight import (
    DEFAULT_ACCEL_MPS2,
    DEFAULT_LATERAL_ACCEL_MPS2,
    DEFAULT_SPEED_MPS,
    QuadrotorPowerModel,
)
from forestnav.export.geo import parse_geo_origin
from forestnav.export.vehicle import DEFAULT_UAV_RADIUS_M

__all__ = [
    "DEFAULT_ALTITUDE_M",
    "DEFAULT_MAX_GROUND_GAP_M",
    "DEFAULT_VERTICAL_MARGIN_M",
    "LIMITS",
    "ExportOptions",
]

#: Default flight height above ground, metres.
DEFAULT_ALTITUDE_M = 2.0
#: Default vertical margin, metres: ground model error plus altitude hold
#: (:mod:`forestnav.export.altitude`).
DEFAULT_VERTICAL_MARGIN_M = 0.5
#: Default largest gap to the nearest ground sample the export flies over, metres
#: (*Ground gaps* in :mod:`forestnav.export.altitude`).
DEFAULT_MAX_GROUND_GAP_M = 10.0


@dataclass(frozen=True)
class ExportOptions(BaseConfig):
    """Options of a mission export; validated on construction (see the module docstring).

    Each field's doc below is its ``param`` doc; the modules that use a field
    say what it does: altitudes and bands :mod:`forestnav.export.altitude`,
    corners :mod:`forestnav.export.corners`, the vehicle's margin
    :mod:`forestnav.export.vehicle`, georeferencing :mod:`forestnav.export.geo`,
    thinning :mod:`forestnav.export.waypoints`, the estimate
    :mod:`forestnav.export.flight`.
    """

    altitude_m: float = param(
        DEFAULT_ALTITUDE_M,
        "flight height above ground, inside the map's band less the vertical margin",
        unit="m",
        min=0,
        max=500,
        min_open=True,
    )
    speed_mps: float = param(
        DEFAULT_SPEED_MPS,
        "cruise speed (the .plan's and the estimate's)",
        unit="m/s",
        min=0,
        max=30,
        min_open=True,
    )
    acceptance_radius_m: float = param(
        0.5,
        "largest waypoint acceptance radius: each waypoint gets the largest whose corner "
        "cut keeps the clearance and the band",
        unit="m",
        min=0,
        max=100,
        min_open=True,
    )
    geo_origin: str | None = param(
        None,
        "LAT,LON[,HEADING] of the lower-left corner of a map without a CRS "
        "(LAT,LON[,HEADING]@X,Y: of the map point X,Y)",
    )
    waypoint_spacing_m: float | None = param(
        None, "longest leg (none: no bound)", unit="m", min=0.1, max=100_000
    )
    max_deviation_m: float | None = param(
        None,
        "largest distance of a leg from the smoothed path (none: a quarter cell)",
        unit="m",
        min=0.001,
        max=100,
    )
    max_lateral_accel_mps2: float = param(
        DEFAULT_LATERAL_ACCEL_MPS2,
        "lateral acceleration limit of the flight estimate",
        unit="m/s^2",
        min=0,
        max=50,
        min_open=True,
    )
    max_accel_mps2: float = param(
        DEFAULT_ACCEL_MPS2,
        "acceleration limit of the flight estimate",
        unit="m/s^2",
        min=0,
        max=50,
        min_open=True,
    )
    power_model: QuadrotorPowerModel | None = param(
        None, "energy model of the flight estimate (none: no energy)", factory=QuadrotorPowerModel
    )
    takeoff: bool = param(True, "begin with a take-off to the flight height at the start")
    land: bool = param(False, "end with a landing at the goal (else hold at the last waypoint)")
    altitude_frame: Literal["relative", "terrain"] = param(
        "relative",
        "relative: altitudes above home from the ground model; terrain: the constant height "
        "above terrain, held by the vehicle (a rangefinder)",
    )
    vertical_margin_m: float = param(
        DEFAULT_VERTICAL_MARGIN_M,
        "kept inside the flight band on each side (ground model error plus altitude hold)",
        unit="m",
        min=0,
        max=10,
    )
    height_band_m: tuple[float, float] | None = param(
        None,
        "LO:HI flight band above ground, for a map with a ground model that records none",
        unit="m",
    )
    min_acceptance_radius_m: float = param(
        DEFAULT_MIN_ACCEPTANCE_M,
        "smallest acceptance radius a corner may get before the mission is refused",
        unit="m",
        min=0.001,
        max=100,
        min_open=True,
    )
    autopilot: Literal["px4", "ardupilot"] = param(
        "px4", "whose corner rule the mission is checked and written for"
    )
    wpnav_accel_mps2: float = param(
        DEFAULT_WPNAV_ACCEL_MPS2,
        "ArduPilot's WPNAV_ACCEL: its corner blend starts speed^2 / (2 a) before a corner",
        unit="m/s^2",
        min=0,
        max=50,
        min_open=True,
    )
    uav_radius_m: float = param(
        DEFAULT_UAV_RADIUS_M, "the vehicle's radius, propellers included", unit="m", min=0, max=10
    )
    max_ground_gap_m: float = param(
        DEFAULT_MAX_GROUND_GAP_M,
        "largest distance from the ground under the path to a ground return",
        unit="m",
        min=0,
        max=100,
        min_open=True,
    )
    ground_model: str | None = param(
        None, "a terrain model file (GeoTIFF or .asc) the altitudes follow instead"
    )
    flat_ground: bool = param(False, "the user's word that the site is flat")

    def __post_init__(self) -> None:
        # numbers given as text or integers (a page, a YAML) become floats first
        for info in parameters(type(self)):
            v = getattr(self, info.name)
            if info.type.startswith("float") and v is not None and not isinstance(v, float):
                object.__setattr__(self, info.name, _number(info.name, v, info.unit))
        super().__post_init__()
        if self.height_band_m is not None:
            name = "height_band_m"
            band = parse_band(self.height_band_m, name, InvalidParameterError, name)
            if band[0] < 0 or band[1] > 500.0:
                raise InvalidParameterError(
                    f"height_band_m must lie within 0..500 m above ground, got "
                    f"{band[0]:g}:{band[1]:g}",
                    field="height_band_m",
                )
            object.__setattr__(self, "height_band_m", band)
        if self.geo_origin is not None:
            parse_geo_origin(self.geo_origin)
        if self.ground_model is not None:
            if not isinstance(self.ground_model, str | os.PathLike) or not str(self.ground_model):
                raise InvalidParameterError(
                    f"ground_model must name a terrain model file, got {self.ground_model!r}",
                    field="ground_model",
                )
            object.__setattr__(self, "ground_model", os.fspath(self.ground_model))
            if self.flat_ground:
                raise InvalidParameterError(
                    "ground_model and flat_ground exclude each other: a terrain model says "
                    "where the ground is, flat_ground that it is level; give one",
                    field="ground_model",
                    also=("flat_ground",),
                )
        object.__setattr__(self, "flat_ground", bool(self.flat_ground))


def _number(name: str, value: object, unit: str) -> float:
    unit_text = f" of {unit}" if unit else ""
    try:
        if isinstance(value, bool):  # JSON's true is no number of metres
            raise TypeError
        v = float(value)  # type: ignore[arg-type]
    except OverflowError:  # an integer beyond any float (10**400 from JSON)
        v = math.inf
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"parameter {name} must be a number{unit_text}, got {_shown(value)}", field=name
        ) from None
    if not math.isfinite(v):
        raise InvalidParameterError(
            f"parameter {name} must be finite, got {_shown(value)}", field=name
        )
    return v


def _shown(value: object) -> str:
    """``value`` for a message, a huge one cut short."""
    text = repr(value) if not isinstance(value, int) or abs(value) < 10**30 else "a huge integer"
    return text if len(text) <= 40 else text[:37] + "..."


#: ``(low, high, unit)`` of every bounded number of :class:`ExportOptions` (from its fields).
LIMITS: dict[str, tuple[float, float, str]] = {
    p.name: (float(p.min), float(p.max), p.unit)
    for p in parameters(ExportOptions)
    if p.min is not None and p.max is not None
}
