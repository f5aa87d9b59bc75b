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
ground departs from that line by more than the band allows, at points on the
leg (:meth:`VerticalBound.split`: the horizontal track stays the one checked
for obstacles), and :func:`vertical_profile` verifies every leg of the mission
again before any file is written, sampling the ground every quarter of a ground
cell (at most one cell) and at every crossing of the lines through the ground
cells' centres, where the bilinear model can bend. Home's altitude above mean
sea level (the WPL's item 0, the ``.plan``'s ``plannedHomePosition``) is the
ground elevation at the start when the vertical datum is known (a
gravity-related height such as NAVD88), and 0 otherwise, as before. The CLI
says: ``altitudes follow the ground model (NAVD88, m)``.

*The map has no ground model* (Moving AI, plain images, height-normalised
clouds): every waypoint flies ``M`` above take-off in the relative frame, which
is ``M`` above ground only on level ground: ``constant altitude above take-off:
the map has no ground model``.

*The terrain frame* (``altitude_frame="terrain"``, ``--altitude-frame terrain``),
for a vehicle that follows the terrain itself with a rangefinder: every item is
``MAV_FRAME_GLOBAL_TERRAIN_ALT`` (10) at the constant ``M``; the autopilot holds
the height between waypoints, so legs are not split for the ground (ArduPilot
supports the frame; PX4 does not fly it).

*A 3D path* (a plan on a voxel map, :mod:`forestnav.export.mission3d`) carries
its own heights: waypoint ``k`` flies its planned height ``h_k`` instead of ``M``
(``alt_k = h_k + ground(waypoint_k) - ground(home)``, the same frames and home),
and its flight is verified against the voxels rather than a band.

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
from forestnav.maps.terrain import GroundRaster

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
    planned_m
        For a path that carries its own heights (a 3D plan): the lowest and
        highest planned height above ground of its waypoints, metres; ``None``
        for a 2D path flown at ``height_m``.
    """

    frame: str
    height_m: float
    ground: GroundRaster | None
    band_m: tuple[float, float] | None
    margin_m: float
    planned_m: tuple[float, float] | None = None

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
        if self.planned_m is not None:
            return self._describe_planned(self.planned_m)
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

    def _describe_planned(self, planned: tuple[float, float]) -> str:
        heights = f"{planned[0]:.2f}..{planned[1]:.2f} m"
        band = ""
        if self.band_m is not None:
            band = f", layers {self.band_m[0]:g}..{self.band_m[1]:g} m"
        if self.frame == "terrain":
            return (
                "heights above terrain held by the vehicle (MAV_FRAME_GLOBAL_TERRAIN_ALT): "
                f"each waypoint at its planned height, {heights}{band}"
            )
        if self.ground is None:
            return (
                "heights above take-off: the map has no ground model (flat ground assumed; "
                f"each waypoint at its planned height, {heights}{band})"
            )
        g = self.ground
        unit = "m" if g.to_metres == 1.0 else f"{g.vertical_unit} as m"
        return (
            f"altitudes follow the ground model ({_datum_label(g.vertical_datum)}, {unit}): "
            f"each waypoint at its planned height above ground, {heights}{band}"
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
        """The bound the thinning keeps; ``None`` unless the altitudes follow the ground."""
        if not self.follows_ground or self.ground is None:
            return None
        g = self.ground
        up, down = self.leg_limits()
        return VerticalBound(grid, g, up, down, g.resolution / SAMPLES_PER_GROUND_CELL)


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
    """The ground bound of the waypoint thinning: legs that break it are split on themselves.

    Attributes
    ----------
    grid
        The map (its cells are the waypoints' coordinates).
    ground
        The ground model.
    up_m, down_m
        How far the ground may rise above / fall below a leg's altitude line, metres.
    step
        Largest distance between ground samples along a leg, in the map's
        horizontal units (a quarter of a ground cell).
    """

    grid: GridMap
    ground: GroundRaster
    up_m: float
    down_m: float
    step: float

    def __post_init__(self) -> None:
        # a negative bound has no leg that keeps it: the splitting would never end
        if not (self.up_m >= 0 and self.down_m >= 0 and self.step > 0):
            raise InvalidParameterError(
                f"the vertical bound needs up_m, down_m >= 0 and step > 0, got "
                f"{self.up_m:g}, {self.down_m:g}, {self.step:g} (altitude outside the band?)"
            )

    def _profile(
        self, a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Distances and ground in metres along the leg ``a -> b`` (cells), as verified."""
        w = self.grid.cell_to_world(np.stack([a, b]))
        d, _, z = self.ground.sample_along(w, self.step, breaks=True)
        return d, np.asarray(z * self.ground.to_metres)

    def worst(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float | None:
        """Where on the leg ``a -> b`` (cells) the ground leaves the bound the most.

        The ground is sampled as :func:`vertical_profile` samples it (at most
        ``step`` apart, both ends included). Returns the fraction ``t`` of the
        leg at the sample of the largest excess, ``None`` when the leg keeps the
        bound, or ``NaN`` when a sample has no ground data.
        """
        d, z = self._profile(a, b)
        if np.isnan(z).any():
            return math.nan
        t = d / d[-1] if d[-1] > 0 else np.zeros_like(d)
        d = z - (z[0] + t * (z[-1] - z[0]))  # the ground above the leg's altitude line
        if d.size < 3:
            return None  # the ends lie on the line; nothing between them to split at
        excess = np.maximum(d[1:-1] - self.up_m, -d[1:-1] - self.down_m)
        k = int(np.argmax(excess))
        if excess[k] <= 1e-9:
            return None
        return float(t[k + 1])

    def split(self, cells: NDArray[np.float64]) -> tuple[NDArray[np.float64], int, int, int]:
        """Split every leg of the waypoints ``cells`` until each keeps the bound.

        Along a leg that breaks it, the ground is sampled (at most ``step``
        apart) and the leg is cut at samples by a farthest-reach pass
        (:func:`_reach`: from each cut, the farthest sample whose straight
        altitude line keeps every sample in between within the bound). Each
        part is then checked once more as :func:`vertical_profile` samples it
        and, should it still break the bound between the samples, split at its
        worst sample until it keeps it (a part shorter than the step has only
        its ends as samples, so this ends). The cuts lie on the leg: the
        horizontal track never changes. Legs over ground without data are kept
        whole.

        Returns
        -------
        cells, split, added, no_data
            The waypoints with the added ones, the legs split, the waypoints
            added, the legs over ground without data.
        """
        pts = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        out = [pts[:1]]
        split = added = no_data = 0
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            t = self.worst(a, b)
            if t is None or math.isnan(t):
                no_data += int(t is not None)
                out.append(b[None, :])
                continue
            d, z = self._profile(a, b)
            cuts = _reach(d, z, self.up_m, self.down_m)
            frac = d[cuts] / d[-1]
            parts = a + frac[:, None] * (b - a)
            stack = [(parts[k], parts[k + 1]) for k in range(len(parts) - 2, -1, -1)]
            before = added
            added += len(parts) - 2
            while stack:
                s, e = stack.pop()
                u = self.worst(s, e)
                if u is None or math.isnan(u):
                    no_data += int(u is not None)
                    out.append(e[None, :])
                    continue
                p = s + u * (e - s)
                added += 1
                stack.append((p, e))
                stack.append((s, p))  # the first part first: waypoints stay in order
            split += int(added > before)
        return np.concatenate(out), split, added, no_data


@nb.njit(cache=True)
def _reach(s: NDArray[np.float64], z: NDArray[np.float64], up: float, down: float) -> Any:
    """Cuts of a profile ``z(s)`` (``s`` increasing): farthest reach within ``[-down, up]``.

    From each cut ``i`` the next is the farthest sample ``j`` such that every
    sample ``k`` between lies no more than ``up`` above and ``down`` below the
    straight line from ``(s_i, z_i)`` to ``(s_j, z_j)``. That holds exactly when
    the line's slope lies between ``max_k (z_k - z_i - up) / (s_k - s_i)`` and
    ``min_k (z_k - z_i + down) / (s_k - s_i)``, bounds that only tighten as ``j``
    grows: one pass per cut, and it stops when they cross. The next sample is
    always reachable, so the pass ends. Returns the indices of the cuts, first
    and last sample included.
    """
    n = s.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    m = 1
    i = 0
    while i < n - 1:
        lo = -math.inf
        hi = math.inf
        best = i + 1
        for j in range(i + 1, n):
            ds = s[j] - s[i]
            slope = (z[j] - z[i]) / ds
            if lo - 1e-12 <= slope <= hi + 1e-12:
                best = j
            lo = max(lo, (z[j] - z[i] - up) / ds)
            hi = min(hi, (z[j] - z[i] + down) / ds)
            if lo > hi:
                break
        keep[m] = best
        m += 1
        i = best
    return keep[:m]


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

    Samples are at most a quarter of a ground cell apart, both ends of every leg
    included, plus every point where a leg crosses a line through the ground
    cells' centres, where the bilinear ground can bend
    (:meth:`~forestnav.maps.terrain.GroundRaster.sample_along` with ``breaks``):
    between two samples the ground is one smooth quadratic, exact for a ground
    that is linear between the centres along the leg. When the altitudes follow
    the ground, the flight along every leg is the straight line between the
    heights ``M`` above the ground at its ends, and it is verified: ground data
    everywhere, the height above ground inside the band less the margin
    everywhere. In the terrain frame the vehicle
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
        d, xy, z = g.sample_along(np.stack([a, b]), step, breaks=True)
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
