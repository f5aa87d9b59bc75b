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

*The map has no ground model* (Moving AI, plain images): every waypoint flies
``M`` above take-off in the relative frame, which is ``M`` above ground only on
level ground: ``constant altitude above take-off: the map has no ground model``.

*The map's ground is not the terrain* (see *Height-normalised clouds* below):
the export is refused in the relative frame unless a terrain model is given
(``ground_model``) or the user vouches that the site is flat (``flat_ground``:
``M`` above take-off, recorded in the summary as ``flat_ground: true``).

*The terrain frame* (``altitude_frame="terrain"``, ``--altitude-frame terrain``),
for a vehicle that follows the terrain itself with a rangefinder: every item is
``MAV_FRAME_GLOBAL_TERRAIN_ALT`` (10) at the constant ``M``; the autopilot holds
the height between waypoints, so legs are not split for the ground (ArduPilot
supports the frame; PX4 does not fly it).

*A 3D path* (a plan on a voxel map, :func:`forestnav.export.mission.build_mission3d`) carries
its own heights: waypoint ``k`` flies its planned height ``h_k`` instead of ``M``
(``alt_k = h_k + ground(waypoint_k) - ground(home)``, the same frames and home),
and its flight is verified against the voxels rather than a band.

Band, margin and datum
----------------------
``M`` must lie in ``[lo + margin, hi - margin]``, and so must the height above
ground all along every leg. ``vertical_margin_m`` (default 0.5 m,
:data:`DEFAULT_VERTICAL_MARGIN_M`) absorbs two errors that the planner cannot
see: the ground model's own where returns are close (0.25 m,
:data:`GROUND_SHARE_M`: the 99th percentile of the leave-out below is 0.07 m
on the drone cloud ``spanner_UAS_Clip.laz`` at gaps under 0.5 m, and the sparse
ALS of ``lidR_Topography.laz`` has no ground that dense), widened with the gap
beyond 0.5 m (*Ground gaps*), and the autopilot's altitude hold, a barometer's
few decimetres under a canopy (0.25 m). With the default band 1..3 m and
``M = 2`` the ground may then depart 0.5 m from a leg's altitude line either
way where the returns are dense, less where they are not.

The band is read from the map: the in-memory ``meta["band_m"]`` of an ingest, or
the YAML's ``height_band_m``. Ingest slices it in the cloud's vertical unit, so
it is converted to metres with the ground model's ``to_metres`` (the identity
for every metric cloud). A map with a ground model but no recorded band is
refused unless the band is given (``height_band_m``, ``--height-band LO:HI``):
without it nothing says which heights the map's obstacles cover. A map without
a ground model but with a band (a height-normalised cloud) still has ``M``
checked against it.

No data: where the ground model has no value under a part of the path (``NaN``:
no ground return within the ingest's window outside the ground returns' hull),
the height above ground is unknown and the mission is refused, naming the
place; nothing is written.

Ground gaps
-----------
Inside the ground returns' convex hull the ground model is a TIN across every
gap between them, and its error grows with the gap, the distance to the
nearest ground sample (:meth:`~forestnav.maps.terrain.GroundRaster.gap_at`).
The leave-out experiment ``scripts/ground_gap_error.py`` holds out class-2
returns of the shared clouds (random thinning to 50..2 %, and crown-sized holes
of 0.5..10 m radius), rebuilds the ground from the rest as ingest does, and
compares it with the held-out returns. 99th percentile of the error (metres)
by the gap at the held-out return, inside the hull:

========================  =====  =====  =====  =====  =====  =====  =====  =====
gap (m)                   0.5-1  1-1.5  1.5-2  2-3    3-4    4-5    6-8    8-10
========================  =====  =====  =====  =====  =====  =====  =====  =====
Topography, thinned       0.33   0.41   0.53   0.81   1.11   1.49   2.35   2.91
Topography, holes         --     0.39   0.53   0.80   1.09   1.35   1.84   2.17
UAS_Clip, thinned/holes   0.09   0.14   0.17   0.15   0.19   0.19   0.19   0.27
MixedConifer (flat)       0.16   0.17   0.18   0.19   0.18   0.20   0.19   0.19
========================  =====  =====  =====  =====  =====  =====  =====  =====

The hilly sparse ALS of ``lidR_Topography.laz`` sets the rule; the drone and
the (normalised, flat) clouds stay within the unwidened share. At each sample
of the verification the margin is::

    margin(gap) = vertical_margin_m + GAP_ERROR_PER_M * max(0, gap - GAP_FREE_M)

with :data:`GAP_ERROR_PER_M` = 0.35 m per m and :data:`GAP_FREE_M` = 0.5 m: the
smallest rate for which at most 1 % of the held-out returns of every gap bin
(of at least 200) err by more than the ground's 0.25 m share of the default
margin plus the widening, in both schemes (0.35 thinned, 0.34 holes). Beyond
``max_ground_gap_m`` (:data:`DEFAULT_MAX_GROUND_GAP_M` = 10 m, the largest gap
the crown-sized holes measured; there the margin is already 3.8 m, so only
bands over 7.6 m wide can use it) the ground is not used: a sample there is
refused, naming where. Outside the hull the ground is only extrapolated, and
the same experiment with the last 1..8 m of the plot held out finds it worse
than the rule on the hilly plot (99th percentile 0.95 m at 1.5..2 m from the
last return, 1.35 m at 2..3 m, 2.31 m at 6..8 m: up to 5.5 % of the returns
above the widened margin): extrapolated ground has no gap (``NaN`` in the gap
grid) and is never flown over. The leg splitting
(:class:`VerticalBound`) keeps the same widened margin at each sample, so a
mission it splits passes this verification. A ground model whose gaps are not
known (a map written before gaps were recorded) is taken at the largest usable
gap everywhere, ``max_ground_gap_m``, and says so.

:meth:`AltitudeMode.usable_cells` gives a planner the map cells over whose whole
square the ground is usable for ``M``: a gap at most ``max_ground_gap_m`` and
small enough that ``M`` stays inside the band less the widened margin
(:attr:`AltitudeMode.usable_gap_m`). ``forestnav plan --export`` blocks the
others, so it never plans a path its own export refuses for the ground.

Height-normalised clouds
------------------------
A cloud whose z already are heights above ground (class 2 at z = 0:
:func:`~forestnav.pointcloud.ground.normalised_check`, or ingested with
``--ground none``) gives a map whose ground is flat whatever the terrain: its
ground model is marked ``normalised``, or it has a band but no ground model.
Following that ground would fly flat above take-off over the real hills, so
the relative frame refuses it, in one line, unless:

* ``ground_model`` names a real terrain model (a GeoTIFF or an ESRI ASCII
  grid with its ``.prj``, :func:`~forestnav.maps.terrain.read_dtm`), resampled
  onto the map and reprojected when its CRS differs
  (:func:`~forestnav.maps.terrain.dtm_on_map`). It replaces the map's ground
  for the altitudes: the obstacles are already heights above ground, the DTM
  gives the elevations, and its datum makes home's AMSL as for an ingested
  ground. A DTM's cells count as measured (gap 0). It may replace any map's
  ground;
* ``flat_ground`` is the user's word that the site is flat: ``M`` above
  take-off, recorded as ``flat_ground: true``. It is refused for a map whose
  ground model is real terrain (that model says the site is not flat).

The terrain frame needs neither (the vehicle measures its own height).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import ForestnavError, InvalidParameterError, MapFormatError
from forestnav.export._checks import parse_band
from forestnav.export.options import (
    DEFAULT_MAX_GROUND_GAP_M,
    DEFAULT_VERTICAL_MARGIN_M,
    ExportOptions,
)
from forestnav.maps.grid import GridMap
from forestnav.maps.terrain import GroundRaster, dtm_on_map, read_dtm
from forestnav.maps.voxel import VoxelMap

__all__ = [
    "ALTITUDE_FRAMES",
    "DEFAULT_MAX_GROUND_GAP_M",
    "DEFAULT_VERTICAL_MARGIN_M",
    "GAP_ERROR_PER_M",
    "GAP_FREE_M",
    "GROUND_SHARE_M",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_GLOBAL_TERRAIN_ALT",
    "AltitudeMode",
    "VerticalBound",
    "VerticalProfile",
    "altitude_mode",
    "export_ground",
    "flight_band",
    "gap_margin",
    "not_terrain",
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
#: The ground model's share of the default margin, metres (module docstring).
GROUND_SHARE_M = 0.25
#: The gap up to which the margin is not widened, metres (*Ground gaps*).
GAP_FREE_M = 0.5
#: Metres of margin added per metre of gap beyond :data:`GAP_FREE_M` (*Ground gaps*).
GAP_ERROR_PER_M = 0.35


def gap_margin(margin_m: float, gap: ArrayLike) -> NDArray[np.float64]:
    """The vertical margin widened for the ground gap ``gap`` (metres), see *Ground gaps*.

    >>> gap_margin(0.5, [0.0, 0.5, 2.5]).round(3).tolist()
    [0.5, 0.5, 1.2]
    """
    g = np.asarray(gap, dtype=np.float64)
    return np.asarray(margin_m + GAP_ERROR_PER_M * np.maximum(0.0, g - GAP_FREE_M))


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
        The ground the altitudes follow (the map's ground model, or the terrain
        model of ``ground_model`` resampled onto the map), or ``None``.
    band_m
        The flight band ``(lo, hi)`` in metres above ground, or ``None`` when unknown.
    margin_m
        The vertical margin at gap 0, metres (widened with the gap: :func:`gap_margin`).
    planned_m
        For a path that carries its own heights (a 3D plan): the lowest and
        highest planned height above ground of its waypoints, metres; ``None``
        for a 2D path flown at ``height_m``.
    max_gap_m
        The largest ground gap flown over, in the map's horizontal units
        (``ExportOptions.max_ground_gap_m``).
    flat_ground
        The user's word that the site is flat (``ExportOptions.flat_ground``):
        no ground followed, ``M`` above take-off.
    ground_source
        Where :attr:`ground` comes from: ``"map"``, or the terrain model's file.
    """

    frame: str
    height_m: float
    ground: GroundRaster | None
    band_m: tuple[float, float] | None
    margin_m: float
    planned_m: tuple[float, float] | None = None
    max_gap_m: float = DEFAULT_MAX_GROUND_GAP_M
    flat_ground: bool = False
    ground_source: str = "map"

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
        """Heights above ground the vehicle must keep at gap 0: the band less the margin, metres."""
        if self.band_m is None:
            return None
        return (self.band_m[0] + self.margin_m, self.band_m[1] - self.margin_m)

    @property
    def datum_known(self) -> bool:
        """True when the ground's elevations are heights above a known vertical datum."""
        return self.ground is not None and bool(self.ground.vertical_datum)

    @property
    def gaps_known(self) -> bool:
        """True when the ground says how far each of its cells is from a ground sample."""
        return self.ground is not None and self.ground.gap is not None

    def gaps(self, xy_world: ArrayLike) -> NDArray[np.float64]:
        """The ground gap at world points ``(N, 2)``, in the map's horizontal units.

        :meth:`~forestnav.maps.terrain.GroundRaster.gap_at` (``NaN`` without
        ground, ``inf`` over extrapolated ground); with unknown gaps, the
        largest usable one, :attr:`max_gap_m`, wherever there is ground.
        """
        pts = np.asarray(xy_world, dtype=np.float64).reshape(-1, 2)
        if self.ground is None:
            return np.zeros(len(pts))
        if self.ground.gap is None:
            z = self.ground.elevation_at(pts)
            return np.where(np.isfinite(z), self.max_gap_m, np.nan)
        return self.ground.gap_at(pts)

    @property
    def usable_gap_m(self) -> float:
        """The largest gap over which ``M`` stays inside the band less the widened margin.

        At most :attr:`max_gap_m`; ``-inf`` when ``M`` leaves the window at gap 0
        already; :attr:`max_gap_m` without a band.
        """
        if self.band_m is None:
            return self.max_gap_m
        room = min(self.height_m - self.band_m[0], self.band_m[1] - self.height_m) - self.margin_m
        if room < -_EPS:
            return -math.inf
        return min(self.max_gap_m, GAP_FREE_M + max(room, 0.0) / GAP_ERROR_PER_M)

    def usable_cells(self, grid: GridMap) -> NDArray[np.bool_]:
        """``(H, W)`` cells of ``grid`` over whose whole square this export can use the ground.

        :meth:`~forestnav.maps.terrain.GroundRaster.usable_cells` with
        :attr:`usable_gap_m`; every cell when the altitudes do not follow a
        ground. With unknown gaps, taken at :attr:`max_gap_m`, the cells with
        ground if that gap is usable, else none.
        """
        if not self.follows_ground or self.ground is None:
            return np.ones(grid.shape, dtype=np.bool_)
        limit = self.usable_gap_m
        if self.ground.gap is None and limit < self.max_gap_m:
            return np.zeros(grid.shape, dtype=np.bool_)
        return self.ground.usable_cells(grid, limit)

    def unusable_reason(self, xy_world: ArrayLike) -> str:
        """Why the ground at the worst of some world points ``(N, 2)`` cannot be used.

        For a one-line error: no data first, then the largest gap.
        """
        pts = np.asarray(xy_world, dtype=np.float64).reshape(-1, 2)
        if self.ground is None:
            return "there is no ground model"
        if not np.isfinite(self.ground.elevation_at(pts)).all():
            return "the ground model has no data there"
        if self.ground.gap is None:
            return (
                "the ground model's gaps are unknown (a map written before gaps were "
                f"recorded), so they count as max_ground_gap_m {self.max_gap_m:g} m"
            )
        g = float(self.ground.gap_at(pts).max())
        if math.isinf(g):
            return "the ground there is extrapolated past the last ground returns"
        if g > self.max_gap_m:
            return (
                f"the nearest ground return is {g:.1f} m away, more than max_ground_gap_m "
                f"{self.max_gap_m:g} m"
            )
        return (
            f"the nearest ground return is {g:.1f} m away: the margin there, "
            f"{float(gap_margin(self.margin_m, g)):.2f} m, leaves no room for "
            f"{self.height_m:g} m in the band (gaps up to {max(self.usable_gap_m, 0):.2f} m "
            "are usable)"
        )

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
        if self.flat_ground:
            return (
                "constant altitude above take-off: the site is flat on the user's word "
                f"({self.height_m:g} m{band})"
            )
        if self.ground is None:
            return (
                "constant altitude above take-off: the map has no ground model "
                f"({self.height_m:g} m{band})"
            )
        g = self.ground
        unit = "m" if g.to_metres == 1.0 else f"{g.vertical_unit} as m"
        model = (
            "ground model" if self.ground_source == "map" else f"terrain model {self.ground_source}"
        )
        return (
            f"altitudes follow the {model} ({_datum_label(g.vertical_datum)}, {unit}): "
            f"{self.height_m:g} m above ground{band}{self._gap_note()}"
        )

    def _gap_note(self) -> str:
        if not self.follows_ground or self.band_m is None:
            return ""
        widen = f" + {GAP_ERROR_PER_M:g} m per m of ground gap beyond {GAP_FREE_M:g} m"
        if not self.gaps_known:
            return f"{widen} (gaps unknown: taken as {self.max_gap_m:g} m)"
        return f"{widen} (gaps up to {max(self.usable_gap_m, 0.0):.2f} m usable)"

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
        if self.flat_ground:
            return (
                "heights above take-off: the site is flat on the user's word (each waypoint "
                f"at its planned height, {heights}{band})"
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
        ``d <= M - a`` and ``-d <= b - M``. These are the limits at gap 0; the
        bound narrows both by the widening of the margin at each sample.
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
        return VerticalBound(
            grid,
            g,
            up,
            down,
            g.resolution / SAMPLES_PER_GROUND_CELL,
            gap_rate=GAP_ERROR_PER_M,
            max_gap_m=self.max_gap_m,
        )


def export_ground(grid: GridMap, options: ExportOptions) -> tuple[GroundRaster | None, str]:
    """The ground the altitudes of an export from ``grid`` follow, and where it comes from.

    ``options.ground_model``: that terrain model resampled onto the map
    (:func:`~forestnav.maps.terrain.read_dtm`, :func:`~forestnav.maps.terrain.dtm_on_map`;
    read once per file version and map frame), source its path; ``flat_ground``:
    none; otherwise the map's own ground model, source ``"map"``.

    Raises
    ------
    MapFormatError
        A terrain model that cannot be read or placed on the map (``field`` is
        ``ground_model``).
    """
    if options.ground_model is not None:
        return _dtm_for(str(options.ground_model), grid), str(options.ground_model)
    if options.flat_ground:
        return None, "map"
    return grid.ground, "map"


def _dtm_for(path: str, grid: GridMap) -> GroundRaster:
    from pathlib import Path

    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        raise MapFormatError(f"ground_model file not found: {p}", field="ground_model") from None
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size, grid.shape, grid.resolution,
           grid.origin, grid.crs)  # fmt: skip
    hit = _DTM_CACHE.get(key)
    if hit is None:
        try:
            hit = dtm_on_map(read_dtm(p), grid)
        except MapFormatError as exc:
            raise MapFormatError(str(exc), field="ground_model") from None
        if len(_DTM_CACHE) >= 4:
            _DTM_CACHE.pop(next(iter(_DTM_CACHE)))
        _DTM_CACHE[key] = hit
    return hit


#: Terrain models resampled onto a map frame, by file version and frame (a few).
_DTM_CACHE: dict[tuple[Any, ...], GroundRaster] = {}


def not_terrain(grid: GridMap) -> str | None:
    """Why the map's ground is not the terrain (a height-normalised cloud), or ``None``."""
    g = grid.ground
    if g is not None:
        if g.normalised:
            return (
                "the map's ground model is flat because its cloud was height-normalised "
                "(its ground returns lie at z = 0), so it says nothing of the terrain"
            )
        return None
    if flight_band(grid) is not None:
        return (
            "the map has a band of heights above ground but no ground model (its cloud was "
            "ingested with --ground none: z already heights above ground), so nothing "
            "says where the terrain is"
        )
    return None


#: what following a ground that is not the terrain would do, for :func:`terrain_needed`
_FLIES_FLAT = "following it would fly flat over the real terrain; nothing was written"


def flat_ground_refused(which: str) -> InvalidParameterError:
    """The refusal of ``flat_ground`` for ``which`` map, whose ground model is the terrain."""
    return InvalidParameterError(
        "flat_ground is for a map whose ground is not the terrain (a height-normalised "
        f"cloud); {which} has a ground model of the terrain; drop flat_ground",
        field="flat_ground",
    )


def terrain_needed(why: str, consequence: str) -> InvalidParameterError:
    """The refusal of altitudes above home over a ground that is not the terrain (``why``,
    :func:`not_terrain`) without ``ground_model`` or ``flat_ground``: ``consequence`` says
    what following it would do (the export) or what cannot be done (a verification)."""
    return InvalidParameterError(
        f"{why}: {consequence} (give a terrain model of the site with ground_model "
        "DTM.tif|DTM.asc, or flat_ground if the site is flat)",
        field="ground_model",
        also=("flat_ground",),
    )


def altitude_mode(grid: GridMap, options: ExportOptions) -> AltitudeMode:
    """The :class:`AltitudeMode` of exporting from ``grid`` with ``options``, validated.

    Raises
    ------
    InvalidParameterError
        ``altitude_m`` outside the band less the margin (naming the band), a band
        too thin for the margin, a ground model without a band, a band given
        for a map that records a different one; in the relative frame, a map
        whose ground is not the terrain (a height-normalised cloud) without
        ``ground_model`` or ``flat_ground``, and ``flat_ground`` for a map with a
        real ground model.
    MapFormatError
        A malformed band in the map, or a terrain model that cannot be used.
    """
    relative = options.altitude_frame == "relative"
    why = not_terrain(grid)
    if relative and options.flat_ground and grid.ground is not None and why is None:
        raise flat_ground_refused("this map")
    if relative and why is not None and options.ground_model is None and not options.flat_ground:
        raise terrain_needed(why, _FLIES_FLAT)
    # the terrain frame follows no ground of ours: the map's, for a figure only
    ground, source = export_ground(grid, options) if relative else (grid.ground, "map")
    factor = 1.0 if grid.ground is None else grid.ground.to_metres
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
    if band is None and ground is not None and relative:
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
        max_gap_m=options.max_ground_gap_m,
        flat_ground=bool(options.flat_ground and relative),
        ground_source=source,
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
    if mode.follows_ground and not mode.gaps_known and mode.usable_gap_m < mode.max_gap_m:
        wide = float(gap_margin(mode.margin_m, mode.max_gap_m))
        raise InvalidParameterError(
            "the map's ground model has no gap grid (written before gaps were recorded), so "
            f"its gaps count as max_ground_gap_m {mode.max_gap_m:g} m, whose {wide:.2f} m "
            f"margin leaves no room for {mode.height_m:g} m in the band; re-ingest the "
            "cloud, or lower max_ground_gap_m to the largest gap you trust it for",
            field="max_ground_gap_m",
        )
    return mode


# ------------------------------------------------------------ the thinning
def _gaps_of(ground: GroundRaster, xy: NDArray[np.float64], assumed: float) -> NDArray[np.float64]:
    """:meth:`~forestnav.maps.terrain.GroundRaster.gap_at`, or ``assumed`` when gaps are unknown."""
    if ground.gap is None:
        return np.where(np.isfinite(ground.elevation_at(xy)), assumed, np.nan)
    return ground.gap_at(xy)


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
        How far the ground may rise above / fall below a leg's altitude line at
        gap 0, metres.
    step
        Largest distance between ground samples along a leg, in the map's
        horizontal units (a quarter of a ground cell).
    gap_rate
        Metres by which both bounds narrow per metre of ground gap beyond
        :data:`GAP_FREE_M` at a sample (:data:`GAP_ERROR_PER_M` for a 2D export,
        where the margin widens with the gap; 0: no widening).
    max_gap_m
        Samples with a larger gap (or over extrapolated ground) cannot be flown:
        a leg over one is kept whole, as over ground without data. Unknown gaps
        count as this gap.
    """

    grid: GridMap
    ground: GroundRaster
    up_m: float
    down_m: float
    step: float
    gap_rate: float = 0.0
    max_gap_m: float = math.inf

    def __post_init__(self) -> None:
        # a negative bound has no leg that keeps it: the splitting would never end
        if not (self.up_m >= 0 and self.down_m >= 0 and self.step > 0):
            raise InvalidParameterError(
                f"the vertical bound needs up_m, down_m >= 0 and step > 0, got "
                f"{self.up_m:g}, {self.down_m:g}, {self.step:g} (altitude outside the band?)"
            )

    def _profile(
        self, a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Distances, ground (metres) and the bounds ``up``, ``down`` at each sample of ``a -> b``.

        Sampled as :func:`vertical_profile` samples; the ground is ``NaN`` at a
        sample that cannot be flown (no data, or a gap beyond ``max_gap_m``).
        """
        w = self.grid.cell_to_world(np.stack([a, b]))
        d, xy, z = self.ground.sample_along(w, self.step, breaks=True)
        z = np.asarray(z * self.ground.to_metres)
        up = np.full(d.shape, self.up_m)
        down = np.full(d.shape, self.down_m)
        if self.gap_rate > 0 or math.isfinite(self.max_gap_m):
            gap = _gaps_of(self.ground, xy, self.max_gap_m)
            z = np.where(gap <= self.max_gap_m, z, np.nan)  # NaN gaps compare False
            extra = self.gap_rate * np.maximum(0.0, np.nan_to_num(gap) - GAP_FREE_M)
            up -= extra
            down -= extra
        return d, z, up, down

    def worst(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float | None:
        """Where on the leg ``a -> b`` (cells) the ground leaves the bound the most.

        The ground is sampled as :func:`vertical_profile` samples it (at most
        ``step`` apart, both ends included). Returns the fraction ``t`` of the
        leg at the sample of the largest excess, ``None`` when the leg keeps the
        bound, or ``NaN`` when it cannot: a sample that cannot be flown, or an
        end where the widened margin leaves no room for the flight height (a
        waypoint flies exactly ``M`` above the ground).
        """
        d, z, up, down = self._profile(a, b)
        if np.isnan(z).any() or min(up[0], down[0], up[-1], down[-1]) < -1e-9:
            return math.nan
        t = d / d[-1] if d[-1] > 0 else np.zeros_like(d)
        d = z - (z[0] + t * (z[-1] - z[0]))  # the ground above the leg's altitude line
        if d.size < 3:
            return None  # the ends lie on the line; nothing between them to split at
        excess = np.maximum(d[1:-1] - up[1:-1], -d[1:-1] - down[1:-1])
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
        horizontal track never changes. Legs over ground without data, or that
        cannot keep the bound at all (:meth:`worst` is ``NaN``), are kept whole.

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
            d, z, up, down = self._profile(a, b)
            cuts = _reach(d, z, up, down)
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


def _reach(s: NDArray[np.float64], z: NDArray[np.float64], up: ArrayLike, down: ArrayLike) -> Any:
    """:func:`_reach_kernel` with ``up`` and ``down`` per sample (scalars are broadcast)."""
    n = len(s)
    u = np.ascontiguousarray(np.broadcast_to(np.asarray(up, dtype=np.float64), (n,)))
    w = np.ascontiguousarray(np.broadcast_to(np.asarray(down, dtype=np.float64), (n,)))
    return _reach_kernel(np.asarray(s, np.float64), np.asarray(z, np.float64), u, w)


@nb.njit(cache=True)
def _reach_kernel(
    s: NDArray[np.float64],
    z: NDArray[np.float64],
    up: NDArray[np.float64],
    down: NDArray[np.float64],
) -> Any:
    """Cuts of a profile ``z(s)`` (``s`` increasing): farthest reach within ``[-down, up]``.

    From each cut ``i`` the next is the farthest sample ``j`` such that every
    sample ``k`` between lies no more than ``up[k]`` above and ``down[k]`` below
    the straight line from ``(s_i, z_i)`` to ``(s_j, z_j)``. That holds exactly
    when the line's slope lies between ``max_k (z_k - z_i - up[k]) / (s_k - s_i)``
    and ``min_k (z_k - z_i + down[k]) / (s_k - s_i)``, bounds that only tighten
    as ``j`` grows: one pass per cut, and it stops when they cross. The next
    sample is always reachable, so the pass ends. Returns the indices of the
    cuts, first and last sample included.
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
            lo = max(lo, (z[j] - z[i] - up[j]) / ds)
            hi = min(hi, (z[j] - z[i] + down[j]) / ds)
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
        The heights above ground the flight must keep at gap 0, or ``None``.
    gap_m
        ``(S,)`` the ground gap at each sample (:meth:`AltitudeMode.gaps`), or
        ``None`` when the altitudes do not follow the ground.
    margin_m
        ``(S,)`` the vertical margin kept at each sample (widened with the gap,
        :func:`gap_margin`), or ``None``.
    """

    distance_m: NDArray[np.float64]
    xy: NDArray[np.float64]
    leg: NDArray[np.int64]
    ground_m: NDArray[np.float64]
    flight_m: NDArray[np.float64]
    waypoint_distance_m: NDArray[np.float64]
    waypoint_ground_m: NDArray[np.float64]
    window_m: tuple[float, float] | None
    gap_m: NDArray[np.float64] | None = None
    margin_m: NDArray[np.float64] | None = None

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
    everywhere, a ground gap of at most ``max_gap_m`` everywhere (never over
    extrapolated ground), and the height above ground inside the band less the
    margin widened for the gap at that sample (:func:`gap_margin`) everywhere.
    In the terrain frame the vehicle holds ``M`` above the ground itself: the
    flight is the ground plus ``M``, nothing is verified and samples without
    data stay ``NaN`` (for a figure).

    Raises
    ------
    ForestnavError
        When the mode has no ground model; when the ground has no data under a
        sample, or a gap beyond ``max_gap_m`` (naming where); when the height
        above ground leaves the band less the margin anywhere (naming where and
        by how much).

    Examples
    --------
    >>> import numpy as np
    >>> from forestnav.export.options import ExportOptions
    >>> xs = np.arange(10) + 0.5
    >>> ground = GroundRaster(np.tile(0.1 * xs, (4, 1)), 1.0, (0.0, 0.0),  # a 10 % slope
    ...                       gap=np.full((4, 10), 0.5))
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
    gap_parts = []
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
        if verify:
            gap = mode.gaps(xy)
            far = np.flatnonzero(~(gap <= mode.max_gap_m))
            if far.size:
                i = int(far[0])
                where = _where(xy[i], start + d[i], k)
                what = (
                    "is extrapolated past the last ground returns"
                    if math.isinf(gap[i])
                    else f"is {gap[i]:.1f} m from the nearest ground return, more than "
                    f"max_ground_gap_m {mode.max_gap_m:g} m"
                )
                raise ForestnavError(
                    f"the ground under the path {where} {what}: the height above ground is "
                    "not known well enough there, so nothing was written (plan around it: "
                    "plan --export blocks such cells; or give a terrain model, ground_model)",
                    field="max_ground_gap_m",
                    also=("ground_model",),
                )
            gap_parts.append(gap)
        t = d / d[-1] if d[-1] > 0 else np.zeros_like(d)
        flight = mode.height_m + (z[0] + t * (z[-1] - z[0]) if verify else z)
        dist_parts.append(start + d)
        xy_parts.append(xy)
        leg_parts.append(np.full(d.size, k, dtype=np.int64))
        ground_parts.append(z)
        flight_parts.append(flight)
        start += float(d[-1])
        wp_dist.append(start)
    gaps = np.concatenate(gap_parts) if verify else None
    margins = None if gaps is None else gap_margin(mode.margin_m, gaps)
    profile = VerticalProfile(
        distance_m=np.concatenate(dist_parts),
        xy=np.concatenate(xy_parts),
        leg=np.concatenate(leg_parts),
        ground_m=np.concatenate(ground_parts),
        flight_m=np.concatenate(flight_parts),
        waypoint_distance_m=np.asarray(wp_dist[: pts.shape[0]], dtype=np.float64),
        waypoint_ground_m=np.asarray(wp_ground, dtype=np.float64),
        window_m=mode.window_m,
        gap_m=gaps,
        margin_m=margins,
    )
    band = mode.band_m
    if verify and band is not None and margins is not None and gaps is not None:
        h = profile.height_m
        lo, hi = band[0] + margins, band[1] - margins
        low = h < lo - 1e-6
        high = h > hi + 1e-6
        if low.any() or high.any():
            i = int(np.flatnonzero(low | high)[0])
            where = _where(profile.xy[i], float(profile.distance_m[i]), int(profile.leg[i]))
            widened = ""
            if margins[i] > mode.margin_m + 1e-9:
                widened = (
                    f", widened from {mode.margin_m:g} m for a ground gap of {float(gaps[i]):.1f} m"
                )
            raise ForestnavError(
                f"the mission cannot keep the flight band {where}: the height above ground "
                f"would be {h[i]:.2f} m, outside {lo[i]:.2f}..{hi[i]:.2f} m (the band "
                f"less the {margins[i]:.2f} m margin{widened}) even with the shortest legs; "
                "nothing was written (lower vertical_margin_m, or fly altitude_frame terrain "
                "with a rangefinder)"
            )
    return profile


#: Samples per voxel (and per ground cell) of the flight verification.
SAMPLES_PER_VOXEL = 4


def plane_of(vmap: VoxelMap) -> GridMap:
    """The map's x/y frame as a :class:`GridMap` (same cells, origin, CRS and ground)."""
    return vmap.project(0, vmap.nz - 1)


# ------------------------------------------------------------------ the mode
def altitude_mode3d(
    vmap: VoxelMap, options: ExportOptions, heights_m: NDArray[np.float64]
) -> AltitudeMode:
    """The :class:`AltitudeMode` of a 3D path with planned heights ``heights_m``.

    As in 2D (:func:`~forestnav.export.altitude.altitude_mode`), a voxel map of a
    height-normalised cloud (its ground model marked ``normalised``, or ingested
    from a cloud without a ground model: ``--ground none``) is refused in the relative frame unless
    ``ground_model`` gives the terrain (it replaces the map's ground) or
    ``flat_ground`` vouches for a flat site (heights above take-off).

    Raises
    ------
    InvalidParameterError
        ``height_band_m`` given (the voxel layers are the band), a ground
        model not in metres (the voxel heights are metres), a height-normalised
        map without ``ground_model`` or ``flat_ground``, or ``flat_ground`` for a
        map with a real ground model.
    """
    if options.height_band_m is not None:
        raise InvalidParameterError(
            "height_band_m does not apply to a 3D path: the voxel map's layers are its band; "
            "drop it",
            field="height_band_m",
        )
    relative = options.altitude_frame == "relative"
    own = vmap.ground
    normalised = own.normalised if own is not None else _from_cloud(vmap)
    if relative and options.flat_ground and not normalised:
        raise flat_ground_refused("this voxel map")
    if relative and normalised and options.ground_model is None and not options.flat_ground:
        what = (
            "ground model is flat because its cloud was height-normalised"
            if own is not None
            else "heights are above a ground it does not hold (--ground none)"
        )
        raise terrain_needed(
            f"the voxel map's {what}, so nothing says where the terrain is", _FLIES_FLAT
        )
    g, source = export_ground(plane_of(vmap), options) if relative else (own, "map")
    if g is not None and g.to_metres != 1.0:
        raise InvalidParameterError(
            f"the voxel map's ground model is in {g.vertical_unit}, not metres; a 3D mission "
            "needs metric heights (re-ingest the cloud in metres)"
        )
    h = np.asarray(heights_m, dtype=np.float64)
    return AltitudeMode(
        frame=options.altitude_frame,
        height_m=float(h[0]),
        ground=g,
        band_m=vmap.band_m,
        margin_m=0.0,
        planned_m=(float(h.min()), float(h.max())),
        max_gap_m=options.max_ground_gap_m,
        flat_ground=bool(options.flat_ground and relative),
        ground_source=source,
    )


def _from_cloud(vmap: VoxelMap) -> bool:
    """True for a voxel map ingested from a cloud (in memory, or its YAML names the source)."""
    doc = vmap.meta.get("yaml")
    return vmap.meta.get("format") == "ingest" or (isinstance(doc, dict) and "source" in doc)


# -------------------------------------------------------- the flown samples
def flight_step(vmap: VoxelMap) -> float:
    """Largest horizontal gap between verification samples, world units."""
    step = vmap.resolution / SAMPLES_PER_VOXEL
    if vmap.ground is not None:
        step = min(step, vmap.ground.resolution / SAMPLES_PER_GROUND_CELL)
    return step
