"""Altitude semantics of every exported mission, stated once.

``--altitude M`` (``ExportOptions.altitude_m``) is the **flight height above
ground**. A map built from a point cloud is a slice of a band of heights above
ground (``height_band_m: [lo, hi]`` in its YAML): only obstacles within the band
were looked at, so the vehicle must stay inside it, and ``M`` must lie in the
band less a vertical margin on each side (:func:`altitude_mode` refuses it
otherwise, naming the band).

Modes
-----
*The map has a ground model* (``GridMap.ground``, written by ``forestnav ingest``)
and the frame is ``relative`` (the default): every waypoint ``k`` is written in
``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3) at::

    alt_k = M + ground(waypoint_k) - ground(home)

with ``home`` the start of the path, the ground in metres (a ground model in
feet is converted; MAVLink altitudes are metres). An autopilot flies the straight
3D line between two waypoints (ArduPilot's and PX4's waypoint navigation do), so
between waypoints the height above ground is ``M`` plus the straight altitude
line minus the ground under it. The thinning
(:func:`~forestnav.export.waypoints.thin_waypoints`) splits every leg where the
ground departs from that line by more than the band allows, and
:func:`vertical_profile` verifies every leg of the mission again, sampling the
ground every quarter of a ground cell (at most one cell, as the issue asks),
before any file is written. Home's altitude above mean sea level (the WPL's item
0, the ``.plan``'s ``plannedHomePosition``) is the ground elevation at the start
when the vertical datum is known (a gravity-related height such as NAVD88), and
0 otherwise, as before. The CLI says: ``altitudes follow the ground model
(NAVD88, m)``.

*The map has no ground model* (Moving AI, plain images, height-normalised
clouds): every waypoint flies ``M`` above take-off in the relative frame, which
is ``M`` above ground only on level ground: ``constant altitude above take-off:
the map has no ground model``.

*The terrain frame* (``altitude_frame="terrain"``, ``--altitude-frame terrain``),
for a vehicle that follows the terrain itself with a rangefinder: every item is
``MAV_FRAME_GLOBAL_TERRAIN_ALT`` (10) at the constant ``M``; the autopilot holds
the height between waypoints, so legs are not split for the ground (ArduPilot
supports the frame; PX4 does not fly it).

Band, margin and datum
----------------------
``M`` must lie in ``[lo + margin, hi - margin]``, and so must the height above
ground all along every leg. ``vertical_margin_m`` (default 0.5 m,
:data:`DEFAULT_VERTICAL_MARGIN_M`) absorbs two errors that the planner cannot
see: the ground model's own (measured against the class-2 returns of the shared
clouds: 0.18 m at the 99th percentile on the sparse ALS ground of
``lidR_Topography.laz``, 0.08 m on the drone cloud ``spanner_UAS_Clip.laz``; so
0.25 m) and the autopilot's altitude hold, a barometer's few decimetres under a
canopy (0.25 m). With the default band 1..3 m and ``M = 2`` the ground may then
depart 0.5 m from a leg's altitude line either way.

The band is read from the map: the in-memory ``meta["band_m"]`` of an ingest, or
the YAML's ``height_band_m``. Ingest slices it in the cloud's vertical unit, so
it is converted to metres with the ground model's ``to_metres`` (the identity
for every metric cloud). A map with a ground model but no recorded band is
refused unless the band is given (``height_band_m``, ``--height-band LO:HI``):
without it nothing says which heights the map's obstacles cover. A map without
a ground model but with a band (a height-normalised cloud) still has ``M``
checked against it.

No data: where the ground model has no value under a part of the path (``NaN``:
no ground return within the ingest's window, under a lake), the height above
ground is unknown and the mission is refused, naming the place; nothing is
written.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import ForestnavError, InvalidParameterError, MapFormatError
from forestnav.maps.grid import GridMap
from forestnav.maps.terrain import GroundRaster, bilinear

if TYPE_CHECKING:
    from forestnav.export.mission import ExportOptions

__all__ = [
    "ALTITUDE_FRAMES",
    "DEFAULT_VERTICAL_MARGIN_M",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_GLOBAL_TERRAIN_ALT",
    "AltitudeMode",
    "VerticalBound",
    "VerticalProfile",
    "altitude_mode",
    "flight_band",
    "leg_in_band",
    "parse_band",
    "vertical_profile",
]

MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
#: ``altitude_frame`` values -> MAVLink frame.
ALTITUDE_FRAMES = {
    "relative": MAV_FRAME_GLOBAL_RELATIVE_ALT,
    "terrain": MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
#: Default vertical margin, metres: ground model error plus altitude hold (module docstring).
DEFAULT_VERTICAL_MARGIN_M = 0.5
#: Ground samples per ground cell along a leg (the verification and the thinning).
SAMPLES_PER_GROUND_CELL = 4
#: Slack of the band test for rounding, metres.
_EPS = 1e-9


# ------------------------------------------------------------------ the band
def flight_band(grid: GridMap) -> tuple[float, float] | None:
    """The band of heights above ground the map was sliced at, as recorded, or ``None``.

    From ``grid.meta["band_m"]`` (a map built in memory by ingest) or the map
    YAML's ``height_band_m`` (``grid.meta["yaml"]``), in the unit ingest sliced
    it in (the cloud's vertical unit).

    Raises
    ------
    MapFormatError
        When the recorded band is not two finite numbers ``lo < hi``.

    Examples
    --------
    >>> import numpy as np
    >>> g = GridMap(np.zeros((2, 2), bool), meta={"yaml": {"height_band_m": [1, 3]}})
    >>> flight_band(g)
    (1.0, 3.0)
    """
    value: Any = grid.meta.get("band_m")
    where = "the map's band_m"
    doc = grid.meta.get("yaml")
    if value is None and isinstance(doc, dict) and doc.get("height_band_m") is not None:
        value = doc["height_band_m"]
        where = f"{grid.meta.get('source', 'the map YAML')}: 'height_band_m'"
    if value is None:
        return None
    return parse_band(value, where, MapFormatError)


def parse_band(
    value: Any, where: str, error: type[ForestnavError], field: str | None = None
) -> tuple[float, float]:
    """``value`` as a band ``(lo, hi)``, finite and ``lo < hi``; else ``error`` naming ``where``.

    >>> parse_band([1, 3], "height_band_m", InvalidParameterError)
    (1.0, 3.0)
    """
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise error(f"{where} must be two numbers [LO, HI], got {value!r}", field=field) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise error(f"{where} must be two finite numbers LO < HI, got {value!r}", field=field)
    return (lo, hi)


def _datum_label(datum: str | None) -> str:
    """``"EPSG:5703"`` -> ``"NAVD88"``: the vertical CRS's name without ``height (unit)``."""
    if not datum:
        return "unknown vertical datum"
    name = datum
    try:
        import pyproj

        name = str(pyproj.CRS.from_user_input(datum).name)
    except Exception:  # a name that is not a CRS pyproj knows: keep it
        pass
    return re.sub(r"\s+height\b.*$", "", name) or datum


# ------------------------------------------------------------------ the mode
@dataclass(frozen=True, eq=False)
class AltitudeMode:
    """How the altitudes of one export are set (see the module docstring).

    Attributes
    ----------
    frame
        ``"relative"`` or ``"terrain"`` (``ExportOptions.altitude_frame``).
    height_m
        ``M``, the flight height above ground, metres.
    ground
        The map's ground model, or ``None``.
    band_m
        The flight band ``(lo, hi)`` in metres above ground, or ``None`` when unknown.
    margin_m
        The vertical margin, metres.
    """

    frame: str
    height_m: float
    ground: GroundRaster | None
    band_m: tuple[float, float] | None
    margin_m: float

    @property
    def mav_frame(self) -> int:
        """The MAVLink frame of the mission items (3 or 10)."""
        return ALTITUDE_FRAMES[self.frame]

    @property
    def follows_ground(self) -> bool:
        """True when the altitudes come from the ground model (relative frame, ground known)."""
        return self.ground is not None and self.frame == "relative"

    @property
    def window_m(self) -> tuple[float, float] | None:
        """Heights above ground the vehicle must keep: the band less the margin, metres."""
        if self.band_m is None:
            return None
        return (self.band_m[0] + self.margin_m, self.band_m[1] - self.margin_m)

    @property
    def datum_known(self) -> bool:
        """True when the ground's elevations are heights above a known vertical datum."""
        return self.ground is not None and bool(self.ground.vertical_datum)

    def describe(self) -> str:
        """The one line the CLI prints about the altitudes of the mission."""
        band = ""
        if self.band_m is not None:
            lo, hi = self.band_m
            band = f", band {lo:g}..{hi:g} m less {self.margin_m:g} m margin"
        if self.frame == "terrain":
            return (
                f"constant height above terrain held by the vehicle "
                f"(MAV_FRAME_GLOBAL_TERRAIN_ALT): {self.height_m:g} m{band}"
            )
        if self.ground is None:
            return (
                "constant altitude above take-off: the map has no ground model "
                f"({self.height_m:g} m{band})"
            )
        g = self.ground
        unit = "m" if g.to_metres == 1.0 else f"{g.vertical_unit} as m"
        return (
            f"altitudes follow the ground model ({_datum_label(g.vertical_datum)}, {unit}): "
            f"{self.height_m:g} m above ground{band}"
        )

    def ground_m(self, xy_world: ArrayLike) -> NDArray[np.float64]:
        """Ground elevation in metres at world points ``(N, 2)`` (``NaN`` without data)."""
        if self.ground is None:
            return np.full(np.asarray(xy_world).reshape(-1, 2).shape[0], np.nan)
        return np.asarray(self.ground.elevation_at(xy_world) * self.ground.to_metres)

    def leg_limits(self) -> tuple[float, float]:
        """``(up, down)``: how far the ground may rise above / fall below a leg's line, metres.

        The height above ground along a leg is ``M - d`` where ``d`` is the ground
        above the straight line between its ends, so the window ``[a, b]`` allows
        ``d <= M - a`` and ``-d <= b - M``.
        """
        window = self.window_m
        if window is None:  # no band (only in the terrain frame): hold M within the margin
            return (self.margin_m, self.margin_m)
        return (self.height_m - window[0], window[1] - self.height_m)

    def vertical_bound(self, grid: GridMap) -> VerticalBound | None:
        """The bound the thinning keeps, in the map's cells; ``None`` unless following ground."""
        if not self.follows_ground or self.ground is None:
            return None
        g = self.ground
        up, down = self.leg_limits()
        # ground lattice coordinates as affine functions of the map's cell coordinates
        k = grid.resolution / g.resolution
        ax = (grid.origin[0] - g.origin[0]) / g.resolution + 0.5 * k - 0.5
        ay = (grid.origin[1] - g.origin[1]) / g.resolution + (grid.height - 0.5) * k - 0.5
        return VerticalBound(
            ground_m=np.ascontiguousarray(g.bottom_up * g.to_metres),
            affine=np.array([ax, k, ay, -k]),
            up_m=up,
            down_m=down,
            step_cells=g.resolution / SAMPLES_PER_GROUND_CELL / grid.resolution,
        )


def altitude_mode(grid: GridMap, options: ExportOptions) -> AltitudeMode:
    """The :class:`AltitudeMode` of exporting from ``grid`` with ``options``, validated.

    Raises
    ------
    InvalidParameterError
        ``altitude_m`` outside the band less the margin (naming the band), a band
        too thin for the margin, a ground model without a band, or a band given
        for a map that records a different one.
    MapFormatError
        A malformed band in the map.
    """
    ground = grid.ground
    factor = 1.0 if ground is None else ground.to_metres
    recorded = flight_band(grid)
    given = options.height_band_m
    band: tuple[float, float] | None
    if recorded is not None:
        band = (recorded[0] * factor, recorded[1] * factor)
        if given is not None and not np.allclose(given, band, rtol=0, atol=1e-9):
            raise InvalidParameterError(
                f"height_band_m {given[0]:g}:{given[1]:g} differs from the band the map "
                f"records ({band[0]:g}..{band[1]:g} m); drop it",
                field="height_band_m",
            )
    else:
        band = given
    if band is None and ground is not None and options.altitude_frame == "relative":
        raise InvalidParameterError(
            "the map has a ground model but records no flight band (height_band_m); give "
            "the heights above ground its obstacles were sliced at with height_band_m LO:HI",
            field="height_band_m",
        )
    mode = AltitudeMode(
        frame=options.altitude_frame,
        height_m=options.altitude_m,
        ground=ground,
        band_m=band,
        margin_m=options.vertical_margin_m,
    )
    window = mode.window_m
    if window is not None and band is not None:
        lo, hi = band
        m = options.vertical_margin_m
        if window[0] > window[1] + _EPS:
            raise InvalidParameterError(
                f"the map's flight band {lo:g}..{hi:g} m above ground is thinner than twice "
                f"the vertical margin of {m:g} m; lower vertical_margin_m",
                field="vertical_margin_m",
            )
        if not window[0] - _EPS <= options.altitude_m <= window[1] + _EPS:
            raise InvalidParameterError(
                f"altitude_m {options.altitude_m:g} m is outside the map's flight band "
                f"{lo:g}..{hi:g} m above ground less the {m:g} m vertical margin: fly "
                f"between {window[0]:g} and {window[1]:g} m",
                field="altitude_m",
            )
    return mode


# ------------------------------------------------------------ the thinning
@dataclass(frozen=True, eq=False)
class VerticalBound:
    """The ground bound of the thinning, in the map's cell coordinates.

    Attributes
    ----------
    ground_m
        The ground model in metres, row 0 at the bottom (``GroundRaster.bottom_up``).
    affine
        ``(ax, bx, ay, by)``: the ground lattice coordinates of map cell ``(x, y)``
        are ``(ax + bx x, ay + by y)``.
    up_m, down_m
        How far the ground may rise above / fall below a leg's altitude line, metres.
    step_cells
        Largest distance between ground samples along a leg, map cells.
    """

    ground_m: NDArray[np.float64]
    affine: NDArray[np.float64]
    up_m: float
    down_m: float
    step_cells: float


@nb.njit(cache=True)
def _ground_at(e: NDArray[np.float64], aff: NDArray[np.float64], x: float, y: float) -> float:
    return bilinear(e, aff[0] + aff[1] * x, aff[2] + aff[3] * y)


@nb.njit(cache=True)
def leg_in_band(
    e: NDArray[np.float64],
    aff: NDArray[np.float64],
    ax: float,
    ay: float,
    bx: float,
    by: float,
    up: float,
    down: float,
    step: float,
) -> bool:
    """True when the ground under the leg ``a -> b`` (cells) stays within the bound.

    The altitude line joins the heights ``M`` above the ground at both ends; the
    ground is sampled at ``ceil(length / step) + 1`` evenly spaced points (both
    ends included) and must lie no more than ``up`` above and ``down`` below the
    line, and have data everywhere.
    """
    ga = _ground_at(e, aff, ax, ay)
    gb = _ground_at(e, aff, bx, by)
    if math.isnan(ga) or math.isnan(gb):
        return False
    length = math.hypot(bx - ax, by - ay)
    n = max(1, int(math.ceil(length / step - 1e-9)))
    for k in range(1, n):
        t = k / n
        g = _ground_at(e, aff, ax + t * (bx - ax), ay + t * (by - ay))
        if math.isnan(g):
            return False
        d = g - (ga + t * (gb - ga))
        if d > up + 1e-9 or -d > down + 1e-9:
            return False
    return True


# ---------------------------------------------------------- the verification
@dataclass(frozen=True, eq=False)
class VerticalProfile:
    """The ground and the flight along a mission's legs, sampled; what was verified.

    Attributes
    ----------
    distance_m
        ``(S,)`` horizontal distance of each sample from the start, metres.
    xy
        ``(S, 2)`` world position of each sample.
    leg
        ``(S,)`` index of the leg each sample lies on.
    ground_m
        ``(S,)`` ground elevation, metres (of the vertical datum, when known).
    flight_m
        ``(S,)`` altitude of the flight in the same reference: ``M`` above the
        ground at the waypoints, straight in between.
    waypoint_distance_m, waypoint_ground_m
        ``(M,)`` the same at the waypoints.
    window_m
        The heights above ground the flight must keep, or ``None``.
    """

    distance_m: NDArray[np.float64]
    xy: NDArray[np.float64]
    leg: NDArray[np.int64]
    ground_m: NDArray[np.float64]
    flight_m: NDArray[np.float64]
    waypoint_distance_m: NDArray[np.float64]
    waypoint_ground_m: NDArray[np.float64]
    window_m: tuple[float, float] | None

    @property
    def height_m(self) -> NDArray[np.float64]:
        """``(S,)`` height above ground of the flight at each sample, metres."""
        return np.asarray(self.flight_m - self.ground_m)


def _where(xy: NDArray[np.float64], d: float, leg: int) -> str:
    return f"near ({xy[0]:.2f}, {xy[1]:.2f}) on leg {leg + 1}, {d:.1f} m from the start"


def vertical_profile(mode: AltitudeMode, world: ArrayLike) -> VerticalProfile:
    """Sample the ground along every leg of the waypoints ``world``; verify the band.

    Samples are at most a quarter of a ground cell apart
    (:meth:`~forestnav.maps.terrain.GroundRaster.sample_along`), both ends of
    every leg included. When the altitudes follow the ground, the flight along
    every leg is the straight line between the heights ``M`` above the ground at
    its ends, and it is verified: ground data everywhere, the height above ground
    inside the band less the margin everywhere. In the terrain frame the vehicle
    holds ``M`` above the ground itself: the flight is the ground plus ``M``,
    nothing is verified and samples without data stay ``NaN`` (for a figure).

    Raises
    ------
    ForestnavError
        When the mode has no ground model; when the ground has no data under a
        sample (naming where); when the height above ground leaves the band less
        the margin anywhere (naming where and by how much).

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav.export.mission import ExportOptions
    >>> xs = np.arange(10) + 0.5
    >>> ground = GroundRaster(np.tile(0.1 * xs, (4, 1)), 1.0, (0.0, 0.0))  # a 10 % slope
    >>> grid = GridMap(np.zeros((4, 10), bool), 1.0, ground=ground,
    ...                meta={"band_m": (1.0, 3.0)})
    >>> mode = altitude_mode(grid, ExportOptions(altitude_m=2.0))
    >>> p = vertical_profile(mode, [[0.5, 2.0], [9.5, 2.0]])
    >>> round(float(p.height_m.min()), 9), round(float(p.height_m.max()), 9), p.distance_m.size
    (2.0, 2.0, 37)
    """
    g = mode.ground
    if g is None:
        raise ForestnavError("a vertical profile needs a ground model")
    verify = mode.follows_ground
    pts = np.asarray(world, dtype=np.float64).reshape(-1, 2)
    step = g.resolution / SAMPLES_PER_GROUND_CELL
    wp_ground = mode.ground_m(pts)
    legs = max(pts.shape[0] - 1, 1)
    dist_parts, xy_parts, leg_parts, ground_parts, flight_parts = [], [], [], [], []
    start = 0.0
    wp_dist = [0.0]
    for k in range(legs):
        a, b = pts[k], pts[min(k + 1, pts.shape[0] - 1)]
        d, xy, z = g.sample_along(np.stack([a, b]), step)
        z = z * g.to_metres
        bad = np.flatnonzero(np.isnan(z))
        if verify and bad.size:
            i = int(bad[0])
            where = _where(xy[i], start + d[i], k)
            raise ForestnavError(
                f"the ground model has no data under the path {where}: the height above "
                "ground is unknown there, so nothing was written (plan around it, or "
                "ingest with a larger ground window)"
            )
        t = d / d[-1] if d[-1] > 0 else np.zeros_like(d)
        flight = mode.height_m + (z[0] + t * (z[-1] - z[0]) if verify else z)
        dist_parts.append(start + d)
        xy_parts.append(xy)
        leg_parts.append(np.full(d.size, k, dtype=np.int64))
        ground_parts.append(z)
        flight_parts.append(flight)
        start += float(d[-1])
        wp_dist.append(start)
    profile = VerticalProfile(
        distance_m=np.concatenate(dist_parts),
        xy=np.concatenate(xy_parts),
        leg=np.concatenate(leg_parts),
        ground_m=np.concatenate(ground_parts),
        flight_m=np.concatenate(flight_parts),
        waypoint_distance_m=np.asarray(wp_dist[: pts.shape[0]], dtype=np.float64),
        waypoint_ground_m=np.asarray(wp_ground, dtype=np.float64),
        window_m=mode.window_m,
    )
    window = mode.window_m
    if verify and window is not None:
        h = profile.height_m
        low = h < window[0] - 1e-6
        high = h > window[1] + 1e-6
        if low.any() or high.any():
            i = int(np.flatnonzero(low | high)[0])
            where = _where(profile.xy[i], float(profile.distance_m[i]), int(profile.leg[i]))
            raise ForestnavError(
                f"the mission cannot keep the flight band {where}: the height above ground "
                f"would be {h[i]:.2f} m, outside {window[0]:g}..{window[1]:g} m (the band "
                f"less the {mode.margin_m:g} m margin) even with the shortest legs; nothing "
                "was written (lower vertical_margin_m, or fly altitude_frame terrain with a "
                "rangefinder)"
            )
    return profile
