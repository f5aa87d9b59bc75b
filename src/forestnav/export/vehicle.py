"""The vehicle's size and the margin a mission keeps beyond it, stated once.

A mission's clearance (``clearance_m``, the distance every point of its flight
keeps from every point of every obstacle cell) must cover the airframe itself
and what the flight model does not: GNSS and position-hold error under a
canopy, wind, a controller's overshoot. forestnav therefore never exports a
mission without a margin:

* the vehicle's radius, propellers included, is ``uav_radius_m``
  (``--uav-radius``; :data:`DEFAULT_UAV_RADIUS_M`, 0.25 m: half the diagonal
  span of a 450 mm class quadrotor with 10-inch propellers is about 0.35 m, of a
  250 mm racer about 0.18 m; give your own);
* a plan made for a mission without an explicit clearance uses the radius plus
  :data:`DEFAULT_SAFETY_MARGIN_M` (0.3 m): :func:`mission_clearance`;
* an explicit clearance below the radius is refused (the airframe would touch
  the trunks it is said to clear), and one that leaves no margin beyond the
  radius is written with a warning (:func:`margin_warnings`).
"""

from __future__ import annotations

import math

from forestnav.errors import InvalidParameterError

__all__ = [
    "DEFAULT_SAFETY_MARGIN_M",
    "DEFAULT_UAV_RADIUS_M",
    "check_uav_radius",
    "margin_warnings",
    "mission_clearance",
]

#: The vehicle's radius when none is given, metres (the module docstring).
DEFAULT_UAV_RADIUS_M = 0.25
#: What a mission keeps beyond the vehicle's radius when no clearance is given, metres.
DEFAULT_SAFETY_MARGIN_M = 0.3


def check_uav_radius(uav_radius_m: float) -> float:
    """``uav_radius_m`` as a float in ``[0, 10]`` metres, else a one-line error."""
    r = float(uav_radius_m)
    if not math.isfinite(r) or not 0.0 <= r <= 10.0:
        raise InvalidParameterError(
            f"uav_radius_m must be between 0 and 10 metres, got {uav_radius_m!r}",
            field="uav_radius_m",
        )
    return r


def mission_clearance(clearance_m: float | None, uav_radius_m: float) -> float:
    """The clearance of a mission: the one given, else the radius plus the safety margin.

    Raises
    ------
    InvalidParameterError
        A clearance below the vehicle's radius.

    Examples
    --------
    >>> mission_clearance(None, 0.25), mission_clearance(0.4, 0.25)
    (0.55, 0.4)
    """
    r = check_uav_radius(uav_radius_m)
    if clearance_m is None:
        return round(r + DEFAULT_SAFETY_MARGIN_M, 12)
    c = float(clearance_m)
    if not math.isfinite(c) or c < 0:
        raise InvalidParameterError(
            f"clearance_m must be a finite number >= 0 metres, got {clearance_m!r}",
            field="clearance_m",
        )
    if c < r - 1e-12:
        raise InvalidParameterError(
            f"clearance_m {c:g} m is less than the vehicle's radius of {r:g} m (uav_radius_m): "
            "the airframe would touch what the mission is said to clear; raise clearance_m "
            "(the radius plus GNSS and position-hold error, e.g. "
            f"{r + DEFAULT_SAFETY_MARGIN_M:g} m) or give the vehicle's real radius",
            field="clearance_m",
        )
    return c


def margin_warnings(clearance_m: float, uav_radius_m: float, vertical_margin_m: float) -> list[str]:
    """The warning lines of an export whose margins are zero (none when both are kept)."""
    out = []
    if clearance_m <= uav_radius_m + 1e-12:
        out.append(
            f"the clearance of {clearance_m:g} m leaves no margin beyond the vehicle's radius "
            f"of {uav_radius_m:g} m: GNSS and position-hold error, wind and overshoot are not "
            "covered"
        )
    if vertical_margin_m <= 0:
        out.append(
            "the vertical margin is 0 m: the ground model's error and the altitude hold are "
            "not covered"
        )
    return out
