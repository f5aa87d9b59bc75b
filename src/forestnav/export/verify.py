"""Fly a mission over the map: the check a pilot runs before a flight under the canopy.

:func:`verify_flight` takes any mission (one forestnav wrote, or one made in a
ground station: :func:`read_mission` reads QGroundControl ``.plan`` and QGC WPL
``.waypoints`` files) and flies it over a map, its ground model and, when given,
the cloud's own returns in the flight band, under the flight model of
:mod:`forestnav.export.corners`:

* the vehicle takes off at home and flies **straight legs** between the
  position items (``NAV_WAYPOINT``; a ``NAV_TAKEOFF`` climbs where it is; a
  ``NAV_LAND`` descends at its position), its altitude linear along each leg in
  the item's frame: above home (``GLOBAL_RELATIVE_ALT``: home on the ground
  model at the take-off), above mean sea level (``GLOBAL``, only with a ground
  model of known vertical datum), or above the terrain (``GLOBAL_TERRAIN_ALT``,
  the height itself linear);
* at each interior waypoint it may fly anywhere in the **corner triangle** of
  the item's acceptance radius (``param2``; 0 means the autopilot's default,
  ``--default-acceptance-radius``, 2 m, PX4's ``NAV_ACC_RAD`` for multicopters
  in ``ROMFS/px4fmu_common/init.d/rc.mc_defaults``), capped at half of each leg;
  for ArduPilot, the triangle of its braking distance unless the item holds
  (``param1 > 0``), where it stops;
* in a corner its altitude is linear over the triangle (the plane through the
  altitudes of its vertices), as it is along each leg.

What is measured, per leg and per corner:

* the **clearance to the map's obstacle cells**: the exact distance from the
  leg (a segment) or the corner (a triangle, inside included) to the nearest
  point of a raw obstacle cell's square, unknown cells included
  (:func:`forestnav.collision.clearance.polygon_clearance`);
* with returns, the **clearance to the returns**: the exact distance to the
  nearest return of the cloud whose height above ground lies in the flight band;
* the **height above ground**, lowest and highest: along each leg sampled as
  the export verifies it (a quarter ground cell and every crossing of the lines
  through the ground cells' centres), and in each corner from the extremes of
  the ground under the triangle (:func:`~forestnav.export.corners.triangle_ground`),
  against the band less the vertical margin widened with the ground gap at each
  sample (:func:`~forestnav.export.altitude.gap_margin`; ground farther than
  ``max_ground_gap_m`` from a ground return, or extrapolated, is not flown over);
* the **unknown cells** each leg and corner touches.

A mission *fails* when any leg or corner comes closer than ``clearance_m`` to
an obstacle cell or a return, leaves the band less the vertical margin, flies
over ground without data, or leaves the map.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.clearance import polygon_clearance
from forestnav.collision.triangle import triangle_free3
from forestnav.collision.voxel import VoxelChecker, segment_blocker3
from forestnav.errors import ForestnavError, InvalidParameterError, MapFormatError
from forestnav.export._checks import parse_band
from forestnav.export.altitude import (
    DEFAULT_MAX_GROUND_GAP_M,
    SAMPLES_PER_GROUND_CELL,
    AltitudeMode,
    VerticalBound,
    flight_step,
    gap_margin,
    plane_of,
)
from forestnav.export.corners import (
    DEFAULT_WPNAV_ACCEL_MPS2,
    corner_triangles,
    plane_at,
    triangle_ground,
)
from forestnav.export.formats import MAX_MISSION_ITEMS, MissionData
from forestnav.export.geo import Georeference
from forestnav.geometry import as_points
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap

__all__ = [
    "DEFAULT_ACCEPTANCE_M",
    "FlightPlan",
    "VerifyReport",
    "flight_of",
    "read_mission",
    "verify_flight",
]

#: The acceptance radius of an item whose ``param2`` is 0: PX4's ``NAV_ACC_RAD``
#: for multicopters (``rc.mc_defaults``), metres.
DEFAULT_ACCEPTANCE_M = 2.0
#: How far clearances are measured, metres: a leg farther than this from every
#: obstacle reports this value (it is a lower bound).
CLEARANCE_CAP_M = 20.0

#: :func:`read_mission`'s note on a map without a ground model
NO_GROUND_NOTE = "the map has no ground model: heights are above take-off (flat ground)"

_NAV_WAYPOINT, _NAV_LAND, _NAV_TAKEOFF = 16, 21, 22
_MAV_FRAME_GLOBAL = (0, 5)
_RELATIVE = (3, 6)
_TERRAIN = (10, 11)
#: NAV commands at or above this number are DO/CONDITION commands without a position
_FIRST_NON_NAV = 80
#: the position commands forestnav flies as waypoints (loiters hold at their position)
_POSITION_COMMANDS = {16: "NAV_WAYPOINT", 17: "NAV_LOITER_UNLIM", 18: "NAV_LOITER_TURNS",
                      19: "NAV_LOITER_TIME", 21: "NAV_LAND", 22: "NAV_TAKEOFF"}  # fmt: skip


@dataclass(frozen=True, eq=False)
class FlightPlan:
    """A mission in the map's frame, as the flight model flies it.

    Attributes
    ----------
    xy
        ``(M, 2)`` world positions of the waypoints the vehicle flies through, in order
        (the take-off position first).
    altitude
        ``(M,)`` their altitudes: elevations in metres of the ground's datum
        (``reference="elevation"``) or heights above ground (``"height"``).
    reference
        ``"elevation"`` (relative and global frames) or ``"height"`` (terrain frame).
    acceptance_m, hold_s
        ``(M,)`` each waypoint's acceptance radius and delay.
    items
        ``(M,)`` the mission item number of each waypoint (for messages).
    speed_mps
        Cruise speed, m/s (the ArduPilot corner model).
    relative
        True when the file gives altitudes above home (MAVLink's relative frames):
        they are judged over a ground model that must be the terrain.
    """

    xy: NDArray[np.float64]
    altitude: NDArray[np.float64]
    reference: str
    acceptance_m: NDArray[np.float64]
    hold_s: NDArray[np.float64]
    items: NDArray[np.int64]
    speed_mps: float = 2.0
    relative: bool = False

    @property
    def count(self) -> int:
        """Number of waypoints."""
        return int(self.xy.shape[0])


@dataclass(frozen=True, eq=False)
class VerifyReport:
    """What :func:`verify_flight` measured (JSON-able through :meth:`as_dict`).

    Attributes
    ----------
    legs, corners
        One dict per leg and per interior waypoint (see the module docstring).
    failures
        One line per failure; empty when the mission keeps everything.
    clearance_m, window_m
        The clearance and the band less the margin the mission was held to.
    cut_m
        ``(M,)`` the corner radius flown at each waypoint, metres.
    """

    legs: list[dict[str, Any]]
    corners: list[dict[str, Any]]
    failures: list[str]
    clearance_m: float
    window_m: tuple[float, float] | None
    cut_m: NDArray[np.float64]
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when nothing failed."""
        return not self.failures

    def minimum(self, key: str) -> float | None:
        """The smallest ``key`` over legs and corners (``None`` when none has it)."""
        vals = [r[key] for r in (*self.legs, *self.corners) if r.get(key) is not None]
        return float(min(vals)) if vals else None

    def maximum(self, key: str) -> float | None:
        """The largest ``key`` over legs and corners."""
        vals = [r[key] for r in (*self.legs, *self.corners) if r.get(key) is not None]
        return float(max(vals)) if vals else None

    def summary(self) -> dict[str, Any]:
        """The safety summary: minimum clearances, heights, the closest legs."""
        closest = sorted(self.legs, key=lambda r: r["clearance_cells_m"])[:3]
        return {
            "ok": self.ok,
            "clearance_m": self.clearance_m,
            "min_clearance_cells_m": self.minimum("clearance_cells_m"),
            "min_clearance_returns_m": self.minimum("clearance_returns_m"),
            "min_height_above_ground_m": self.minimum("min_agl_m"),
            "max_height_above_ground_m": self.maximum("max_agl_m"),
            "window_m": self.window_m,
            "unknown_cells_touched": int(sum(r["unknown_cells"] for r in self.legs))
            + int(sum(r["unknown_cells"] for r in self.corners)),
            "nearest_unknown_m": self.minimum("clearance_unknown_m"),
            "closest_legs": [
                {"leg": r["leg"], "clearance_cells_m": r["clearance_cells_m"]} for r in closest
            ],
            "failures": list(self.failures),
            "notes": list(self.notes),
        }

    def as_dict(self) -> dict[str, Any]:
        """Everything, JSON-able."""
        return {"summary": self.summary(), "legs": self.legs, "corners": self.corners}


# ---------------------------------------------------------------- the mission
def flight_of(data: Any) -> FlightPlan:
    """The :class:`FlightPlan` of a mission forestnav built (``MissionData``)."""

    d: MissionData = data
    m = d.count
    if d.mode.frame == "terrain":
        altitude = np.asarray(d.agl_m, dtype=np.float64)
        reference = "height"
    elif d.ground_m is not None and d.mode.follows_ground:
        altitude = np.asarray(d.ground_m[0] + d.altitude_m, dtype=np.float64)
        reference = "elevation"
    else:  # no ground model: heights above take-off over the flat ground assumed
        altitude = np.asarray(d.altitude_m, dtype=np.float64)
        reference = "height"
    c = d.corners
    return FlightPlan(
        xy=np.asarray(d.world, dtype=np.float64),
        altitude=altitude,
        reference=reference,
        acceptance_m=np.full(m, d.acceptance_radius_m) if c is None else c.acceptance_m,
        hold_s=np.zeros(m) if c is None else c.hold_s,
        items=np.arange(m, dtype=np.int64) + 1 + int(d.takeoff),
        speed_mps=float(d.speed_mps),
    )


def _wpl_rows(path: Path) -> tuple[list[list[float]], int]:
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    if not lines or not lines[0].strip().startswith("QGC WPL"):
        raise MapFormatError(f"{path}: not a QGC WPL mission (its first line is 'QGC WPL 110')")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split("\t") if "\t" in line else line.split()
        if len(parts) < 12:
            raise MapFormatError(f"{path}: line {n} has {len(parts)} fields, a WPL item has 12")
        try:
            rows.append([float(v) for v in parts[:12]])
        except ValueError:
            raise MapFormatError(f"{path}: line {n} has a field that is not a number") from None
    if not rows:
        raise MapFormatError(f"{path}: the mission has no items")
    return rows, 0


def _plan_rows(path: Path) -> tuple[list[list[float]], float, list[float]]:
    what = f"{path}: not a QGroundControl .plan mission"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise MapFormatError(f"{what}: it is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise MapFormatError(f"{what}: it is not JSON ({exc.msg}, line {exc.lineno})") from None
    mission = doc.get("mission") if isinstance(doc, dict) else None
    if not isinstance(mission, dict) or not isinstance(mission.get("items"), list):
        raise MapFormatError(
            f'{what}: it has no "mission" with "items" (save the mission from QGroundControl, '
            "or write it with forestnav plan --export)"
        )
    try:
        home = [float(v) for v in mission["plannedHomePosition"]][:3]
        speed = float(mission.get("cruiseSpeed") or mission.get("hoverSpeed") or 0.0)
    except (KeyError, TypeError, ValueError):
        home = []
    if len(home) != 3:
        raise MapFormatError(
            f"{path}: its plannedHomePosition is not [latitude, longitude, altitude]; set the "
            "home position in QGroundControl and save the mission again"
        )
    rows: list[list[float]] = [[0, 1, 0, 16, 0, 0, 0, 0, home[0], home[1], home[2], 1]]
    for k, item in enumerate(mission["items"], start=1):
        if not isinstance(item, dict) or item.get("type") != "SimpleItem":
            kind = item.get("complexItemType", item.get("type")) if isinstance(item, dict) else item
            raise MapFormatError(
                f"{path}: item {k} is a {kind!r}; only simple items can be verified (convert "
                "surveys and corridors to waypoints in QGroundControl first)"
            )
        try:
            p = [float("nan") if v is None else float(v) for v in item["params"]]
            frame, command = float(item["frame"]), float(item["command"])
        except (KeyError, TypeError, ValueError):
            p = []
        if len(p) < 7:
            raise MapFormatError(
                f"{path}: item {k} is not a simple item with a frame, a command and 7 params "
                "(numbers or null); save the mission from QGroundControl again"
            )
        rows.append([k, 0, frame, command, *p[:7], 1])
    return rows, speed, home


def _is_position(lat: float, lon: float) -> bool:
    """True for a finite latitude and longitude in range that is not (0, 0), which
    MAVLink items use for "no position"."""
    finite = math.isfinite(lat) and math.isfinite(lon)
    return finite and abs(lat) <= 90 and abs(lon) <= 180 and not (lat == 0 and lon == 0)


def read_mission(
    path: str | os.PathLike[str], georeference: Georeference, grid: GridMap
) -> tuple[FlightPlan, list[str]]:
    """A ``.plan`` or ``.waypoints`` file as a :class:`FlightPlan` in ``grid``'s frame.

    Returns the plan and notes (commands that were skipped). Relative altitudes
    are placed on the ground model at home; without a ground model they stay
    heights above take-off (flat ground assumed, noted).

    Raises
    ------
    MapFormatError
        A malformed file, a complex item, a command that is not modelled, frames
        that mix references, AMSL altitudes without a ground datum.
    """
    p = Path(path)
    if not p.is_file():
        raise MapFormatError(f"mission file not found: {p}")
    speed = 0.0
    if p.suffix.lower() == ".plan":
        rows, speed, _ = _plan_rows(p)
    else:
        rows, _ = _wpl_rows(p)
    notes: list[str] = []
    home = rows[0]
    if not _is_position(home[8], home[9]):
        raise MapFormatError(
            f"{p}: the home position has no valid latitude and longitude ({home[8]!r}, "
            f"{home[9]!r}); set the home position and save the mission again"
        )
    lonlat_home = np.array([[home[9], home[8]]])
    home_xy = georeference.to_world(lonlat_home)[0]
    g = grid.ground
    home_ground = math.nan
    if g is not None:
        home_ground = float(g.elevation_at([home_xy])[0] * g.to_metres)
    xy: list[NDArray[np.float64]] = []
    alt: list[float] = []
    acc: list[float] = []
    hold: list[float] = []
    seqs: list[int] = []
    refs: set[str] = set()
    relative = False
    here = home_xy
    for row in rows[1:]:
        seq, frame, cmd = int(row[0]), int(row[2]), int(row[3])
        p1, p2, lat, lon, a = row[4], row[5], row[8], row[9], row[10]
        if cmd >= _FIRST_NON_NAV:
            notes.append(f"item {seq}: command {cmd} has no position, skipped")
            continue
        if cmd not in _POSITION_COMMANDS:
            raise MapFormatError(
                f"{p}: item {seq} is command {cmd}, which forestnav's flight model does not fly "
                "(only NAV_WAYPOINT, NAV_TAKEOFF, NAV_LAND and the loiters at a position)"
            )
        has_pos = _is_position(lat, lon)
        if not math.isfinite(a):
            raise MapFormatError(
                f"{p}: item {seq} has no altitude ({a!r}); nothing can be verified of a "
                "flight to it (give every item with a position its altitude)"
            )
        if not has_pos and cmd not in (_NAV_TAKEOFF, _NAV_LAND):
            # only a take-off or a landing may stand for "where the vehicle is"; a
            # waypoint or loiter without one is flown (or refused) as each autopilot sees fit
            raise MapFormatError(
                f"{p}: item {seq} ({_POSITION_COMMANDS[cmd]}) has no valid latitude and "
                f"longitude ({lat!r}, {lon!r}); give every waypoint its position"
            )
        pos = georeference.to_world([[lon, lat]])[0] if has_pos else here
        if frame in _TERRAIN:
            ref, value = "height", a
        elif frame in _RELATIVE:
            relative = True
            if g is None or not math.isfinite(home_ground):
                ref, value = "height", a  # above take-off, on flat ground
            else:
                ref, value = "elevation", home_ground + a
        elif frame in _MAV_FRAME_GLOBAL:
            if g is None or not g.vertical_datum:
                raise MapFormatError(
                    f"{p}: item {seq} is in MAV_FRAME_GLOBAL (above mean sea level), but the "
                    "map's ground model has no known vertical datum to compare it with"
                )
            ref, value = "elevation", a
        else:
            raise MapFormatError(f"{p}: item {seq} uses MAVLink frame {frame}, not modelled")
        if cmd == _NAV_LAND:
            # flown to at the altitude it has, then straight down: the descent is not a leg
            notes.append(f"item {seq}: the landing's descent is not verified")
            if not has_pos or not alt:
                continue
            value = alt[-1]
        if cmd == _NAV_TAKEOFF and not xy:
            # the take-off climbs where the vehicle stands (home) to its altitude; a
            # take-off position elsewhere is then flown to at that altitude
            refs.add(ref)
            xy.append(np.asarray(here, dtype=np.float64))
            alt.append(float(value))
            acc.append(0.0)
            hold.append(0.0)
            seqs.append(seq)
            if not has_pos or float(np.hypot(*(pos - here))) < 1e-6:
                continue
        refs.add(ref)
        if xy and float(np.hypot(*(np.asarray(pos) - xy[-1]))) < 1e-6:
            # a waypoint where the vehicle already is (the take-off's): one point, its item
            xy.pop(), alt.pop(), acc.pop(), hold.pop(), seqs.pop()
        xy.append(np.asarray(pos, dtype=np.float64))
        alt.append(float(value))
        acc.append(float(p2) if math.isfinite(p2) else 0.0)
        hold.append(float(p1) if math.isfinite(p1) and cmd == _NAV_WAYPOINT else 0.0)
        seqs.append(seq)
        here = pos
    if not xy:
        raise MapFormatError(f"{p}: the mission has no item with a position")
    if len(refs) > 1:
        raise MapFormatError(
            f"{p}: the items mix terrain-frame heights with altitudes above home or sea "
            "level; use one frame"
        )
    if g is None:
        notes.append(NO_GROUND_NOTE)
    return (
        FlightPlan(
            xy=np.asarray(xy),
            altitude=np.asarray(alt),
            reference=refs.pop(),
            acceptance_m=np.asarray(acc),
            hold_s=np.asarray(hold),
            items=np.asarray(seqs, dtype=np.int64),
            speed_mps=speed if speed > 0 else 2.0,
            relative=relative,
        ),
        notes,
    )


# ------------------------------------------------------------------ flying it
def _cuts(
    plan: FlightPlan,
    autopilot: str,
    default_acceptance_m: float,
    wpnav_accel_mps2: float,
) -> NDArray[np.float64]:
    """The corner radius the model flies at each waypoint, metres (module docstring)."""
    m = plan.count
    cut = np.zeros(m)
    legs = np.hypot(*np.diff(plan.xy, axis=0).T) if m > 1 else np.zeros(0)
    braking = plan.speed_mps**2 / (2.0 * wpnav_accel_mps2)
    for k in range(1, m - 1):
        half = 0.5 * min(legs[k - 1], legs[k])
        if autopilot == "ardupilot":
            cut[k] = 0.0 if plan.hold_s[k] > 0 else min(braking, half)
        else:
            r = plan.acceptance_m[k]
            r = default_acceptance_m if not r > 0.001 else r
            cut[k] = min(r, half)
    return cut


def _leg_heights(
    grid: GridMap, plan: FlightPlan, k: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Heights above ground along leg ``k`` (samples as the export's verification) and xy."""
    a, b = plan.xy[k], plan.xy[k + 1]
    g = grid.ground
    if g is not None:
        step = g.resolution / SAMPLES_PER_GROUND_CELL
        d, xy, z = g.sample_along(np.stack([a, b]), step, breaks=True)
        z = z * g.to_metres
    else:
        xy = np.stack([a, b])
        d = np.array([0.0, float(np.hypot(*(b - a)))])
        z = np.zeros(2)
    t = d / d[-1] if d[-1] > 0 else np.zeros_like(d)
    h0, h1 = plan.altitude[k], plan.altitude[k + 1]
    line = h0 + t * (h1 - h0)
    heights = line if plan.reference == "height" else line - z
    return np.asarray(heights, dtype=np.float64), np.asarray(xy, dtype=np.float64)


def _corner_heights(
    grid: GridMap, plan: FlightPlan, k: int, tri_world: NDArray[np.float64], r: float
) -> tuple[float, float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Lowest and highest height above ground the corner at ``k`` can fly (module docs),
    the ground samples they were found at, and the lowest and highest height at each."""
    p = plan.altitude
    la = float(np.hypot(*(plan.xy[k] - plan.xy[k - 1])))
    lb = float(np.hypot(*(plan.xy[k + 1] - plan.xy[k])))
    f = np.array([p[k], p[k] + (r / la) * (p[k - 1] - p[k]), p[k] + (r / lb) * (p[k + 1] - p[k])])
    if plan.reference == "height" or grid.ground is None:
        return float(f.min()), float(f.max()), tri_world, np.full(3, f.min()), np.full(3, f.max())
    g = grid.ground
    xy, z = triangle_ground(g, tri_world, g.resolution / SAMPLES_PER_GROUND_CELL)
    if not np.isfinite(z).all():
        return math.nan, math.nan, xy, z, z
    h = plane_at(tri_world, f, xy) - z  # the altitude linear over the triangle, as on a leg
    return float(h.min()), float(h.max()), xy, h, h


def _returns_distance(
    tree: Any, pts: NDArray[np.float64], poly: NDArray[np.float64], cap: float
) -> float:
    """Exact distance (world units) from a segment or triangle to the nearest return."""
    centre = poly.mean(axis=0)
    radius = float(np.max(np.hypot(*(poly - centre).T))) + cap
    idx = tree.query_ball_point(centre, radius)
    if not idx:
        return cap
    q = pts[np.asarray(idx)]
    best = np.full(q.shape[0], np.inf)
    n = poly.shape[0]
    for e in range(n if n == 3 else 1):
        a, b = poly[e], poly[(e + 1) % n]
        ab = b - a
        ll = float(ab @ ab)
        t = np.clip(((q - a) @ ab) / ll, 0.0, 1.0) if ll > 0 else np.zeros(q.shape[0])
        best = np.minimum(best, np.hypot(*(a + t[:, None] * ab - q).T))
    if n == 3:
        a, b, c = poly
        det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        if abs(det) > 1e-15:

            def side(u: Any, v: Any) -> Any:
                return (v[0] - u[0]) * (q[:, 1] - u[1]) - (v[1] - u[1]) * (q[:, 0] - u[0])

            s = np.sign(det)
            inside = (s * side(a, b) >= 0) & (s * side(b, c) >= 0) & (s * side(c, a) >= 0)
            best[inside] = 0.0
    return float(min(best.min(), cap))


def verify_flight(
    grid: GridMap,
    plan: FlightPlan,
    *,
    clearance_m: float,
    band_m: tuple[float, float] | None,
    margin_m: float = 0.5,
    max_ground_gap_m: float = DEFAULT_MAX_GROUND_GAP_M,
    autopilot: str = "px4",
    default_acceptance_m: float = DEFAULT_ACCEPTANCE_M,
    wpnav_accel_mps2: float = DEFAULT_WPNAV_ACCEL_MPS2,
    returns_xy: ArrayLike | None = None,
    notes: list[str] | None = None,
    ground: Any = "map",
) -> VerifyReport:
    """Fly ``plan`` over ``grid`` under the flight model; measure and judge (module docstring).

    Parameters
    ----------
    grid
        The map: its raw obstacles (unknown cells included) are what the
        clearance is measured to; its ground model gives the heights above ground.
    plan
        The mission (:func:`flight_of`, :func:`read_mission`).
    clearance_m
        The clearance every leg and corner must keep, metres.
    band_m
        The flight band in metres above ground, or ``None`` (heights not judged).
    margin_m, max_ground_gap_m
        The vertical margin kept inside the band (widened with the ground gap
        where the ground model records it; unknown gaps count as larger than
        any), and the largest ground gap flown over.
    autopilot, default_acceptance_m, wpnav_accel_mps2
        The corner model (:mod:`forestnav.export.corners`).
    returns_xy
        ``(N, 2)`` world positions of the cloud's returns in the flight band, or ``None``.
    ground
        The :class:`~forestnav.maps.terrain.GroundRaster` the altitudes refer to
        (a terrain model given for the export), ``None`` for level ground, or
        ``"map"`` (default): the map's own ground model.

    Raises
    ------
    InvalidParameterError
        A bound that is not a finite number >= 0 (a NaN would pass every
        comparison of the verdict), or a band that is not two finite numbers.
    """
    bounds = {"clearance_m": clearance_m, "margin_m": margin_m,
              "max_ground_gap_m": max_ground_gap_m, "default_acceptance_m": default_acceptance_m,
              "wpnav_accel_mps2": wpnav_accel_mps2}  # fmt: skip
    for name, v in bounds.items():
        if not (math.isfinite(float(v)) and float(v) >= 0):
            raise InvalidParameterError(f"{name} must be a finite number >= 0, got {v!r}")
    if band_m is not None:
        parse_band(band_m, "band_m", InvalidParameterError)
    res = grid.resolution
    raw = np.ascontiguousarray(grid.raw_occupancy)
    unknown = grid.meta.get("unknown")
    unknown = None if unknown is None else np.ascontiguousarray(np.asarray(unknown, bool))
    tree = pts = None
    if returns_xy is not None:
        from scipy.spatial import cKDTree

        pts = np.asarray(returns_xy, dtype=np.float64).reshape(-1, 2)
        tree = cKDTree(pts) if pts.shape[0] else None
    cut = _cuts(plan, autopilot, default_acceptance_m, wpnav_accel_mps2)
    window_m = None if band_m is None else (band_m[0] + margin_m, band_m[1] - margin_m)
    if isinstance(ground, str):
        ground = grid.ground
    if ground is not grid.ground:
        grid = dataclasses.replace(grid, ground=ground)
    follow = band_m is not None and ground is not None and plan.reference == "elevation"

    def margins(xy: NDArray[np.float64]) -> tuple[float, float]:
        """The widest margin and the largest gap over the samples ``xy``."""
        if not follow or ground is None or xy.shape[0] == 0:
            return margin_m, 0.0
        if ground.gap is None:  # a map written before gaps were kept: the largest trusted
            return float(gap_margin(margin_m, max_ground_gap_m)), max_ground_gap_m
        worst = float(np.max(ground.gap_at(xy)))  # inf: extrapolated; NaN: no data
        if math.isnan(worst):
            worst = math.inf
        return float(gap_margin(margin_m, worst)), worst

    failures: list[str] = []
    cells = grid.world_to_cell(plan.xy)
    legs: list[dict[str, Any]] = []
    h, w = grid.shape

    def on_map(poly: NDArray[np.float64]) -> bool:
        return bool(
            (poly >= -0.5).all() and (poly[:, 0] <= w - 0.5).all() and (poly[:, 1] <= h - 0.5).all()
        )

    def exact(occ: NDArray[np.bool_], poly_cells: NDArray[np.float64]) -> float:
        # widening searches: the cost grows with the search's reach, and most legs
        # have an obstacle within the first
        poly = np.ascontiguousarray(poly_cells)
        for cap in (1.0, 4.0, CLEARANCE_CAP_M):
            d = float(polygon_clearance(occ, poly, cap / res))
            if d < cap / res:
                return d * res
        return CLEARANCE_CAP_M

    def clearances(poly_cells: NDArray[np.float64], poly_world: NDArray[np.float64]) -> Any:
        c = exact(raw, poly_cells)
        r = None
        if tree is not None and pts is not None:
            r = _returns_distance(tree, pts, poly_world, CLEARANCE_CAP_M)
        u_d = None
        touched = 0
        if unknown is not None:
            u_d = exact(unknown, poly_cells)
            touched = int(u_d <= 0.0)
        return c, r, u_d, touched

    for k in range(max(plan.count - 1, 0)):
        seg_c = cells[k : k + 2]
        seg_w = plan.xy[k : k + 2]
        c, r, u_d, touched = clearances(seg_c, seg_w)
        heights, xy = _leg_heights(grid, plan, k)
        widest, gap = margins(xy)
        # the band at each sample, with the margin widened for the gap there
        excess = _excess(heights, xy, band_m, margin_m, ground if follow else None)
        row = {
            "leg": k + 1,
            "from_item": int(plan.items[k]),
            "to_item": int(plan.items[k + 1]),
            "length_m": float(np.hypot(*(seg_w[1] - seg_w[0]))),
            "clearance_cells_m": c,
            "clearance_returns_m": r,
            "clearance_unknown_m": u_d,
            "min_agl_m": _finite(np.min(heights)) if heights.size else None,
            "max_agl_m": _finite(np.max(heights)) if heights.size else None,
            "unknown_cells": touched,
            "margin_m": widest,
            "ground_gap_m": gap if follow else None,
            "band_excess_m": excess,
        }
        legs.append(row)
        name = f"leg {k + 1} (items {row['from_item']}-{row['to_item']})"
        _judge(failures, name, row, clearance_m, band_m, max_ground_gap_m, on_map(seg_c))
    corners: list[dict[str, Any]] = []
    tris_world = corner_triangles(plan.xy, cut)
    for k in range(1, plan.count - 1):
        if cut[k] <= 0:
            continue
        tri_w = tris_world[k]
        tri_c = grid.world_to_cell(tri_w)
        c, r, u_d, touched = clearances(tri_c, tri_w)
        lo, hi, xy, lows, highs = _corner_heights(grid, plan, k, tri_w, cut[k])
        widest, gap = margins(xy)
        excess = None
        if band_m is not None and np.isfinite(lows).all():
            e_lo = _excess(lows, xy, band_m, margin_m, ground if follow else None)
            e_hi = _excess(highs, xy, band_m, margin_m, ground if follow else None)
            excess = max(v for v in (e_lo, e_hi) if v is not None) if e_lo is not None else None
        row = {
            "waypoint": k + 1,
            "item": int(plan.items[k]),
            "radius_m": float(cut[k]),
            "hold_s": float(plan.hold_s[k]),
            "clearance_cells_m": c,
            "clearance_returns_m": r,
            "clearance_unknown_m": u_d,
            "min_agl_m": None if math.isnan(lo) else lo,
            "max_agl_m": None if math.isnan(hi) else hi,
            "unknown_cells": touched,
            "margin_m": widest,
            "ground_gap_m": gap if follow else None,
            "band_excess_m": excess,
        }
        corners.append(row)
        name = f"the corner at item {row['item']} (radius {cut[k]:.2f} m)"
        _judge(failures, name, row, clearance_m, band_m, max_ground_gap_m, on_map(tri_c))
    return VerifyReport(
        legs=legs,
        corners=corners,
        failures=failures,
        clearance_m=float(clearance_m),
        window_m=window_m,
        cut_m=cut,
        notes=list(notes or []),
    )


def _excess(
    heights: NDArray[np.float64],
    xy: NDArray[np.float64],
    band_m: tuple[float, float] | None,
    margin_m: float,
    ground: Any,
) -> float | None:
    """How far the heights leave the band less the margin at their own samples (<= 0: inside).

    The margin is widened with the ground gap at each sample (unknown gaps: none
    here; :func:`verify_flight` refuses those from the gap itself).
    """
    if band_m is None or heights.size == 0:
        return None
    m = np.full(heights.shape, margin_m)
    if ground is not None and ground.gap is not None:
        gap = ground.gap_at(xy)
        m = gap_margin(margin_m, np.where(np.isfinite(gap), gap, 0.0))
    lo = band_m[0] + m - heights
    hi = heights - (band_m[1] - m)
    worst = np.maximum(lo, hi)
    return float(np.nanmax(worst)) if np.isfinite(worst).any() else None


def _finite(v: Any) -> float | None:
    f = float(v)
    return f if math.isfinite(f) else None


def _judge(
    failures: list[str],
    name: str,
    row: dict[str, Any],
    clearance_m: float,
    band_m: tuple[float, float] | None,
    max_gap: float,
    on_map: bool,
) -> None:
    """Add one line to ``failures`` for each way ``row`` breaks the mission's bounds."""
    tol = 1e-9
    if not on_map:
        failures.append(f"{name} leaves the map")
    c = row["clearance_cells_m"]
    if c < clearance_m - tol:
        failures.append(
            f"{name} comes {c:.3f} m from an obstacle cell, closer than the clearance "
            f"{clearance_m:g} m"
        )
    r = row.get("clearance_returns_m")
    if r is not None and r < clearance_m - tol:
        failures.append(
            f"{name} comes {r:.3f} m from a return of the cloud in the band, closer than the "
            f"clearance {clearance_m:g} m"
        )
    if band_m is not None:
        lo, hi = row.get("min_agl_m"), row.get("max_agl_m")
        gap = row.get("ground_gap_m")
        m = row.get("margin_m", 0.0)
        if lo is None or hi is None:
            failures.append(f"{name} flies over ground without data (height above ground unknown)")
        elif gap is not None and not gap <= max_gap:
            far = "unknown" if not math.isfinite(gap) else f"{gap:.1f} m"
            failures.append(
                f"{name} flies over ground {far} from the nearest ground return, farther than "
                f"the {max_gap:g} m the ground model is trusted for (or extrapolated)"
            )
        elif band_m[0] + m > band_m[1] - m + 1e-6:
            failures.append(
                f"{name} flies where the margin, widened to {m:.2f} m for a ground gap of "
                f"{gap or 0:.1f} m, leaves no room in the band {band_m[0]:g}..{band_m[1]:g} m"
            )
        elif (
            row["band_excess_m"] > 1e-6
            if row.get("band_excess_m") is not None
            else (lo < band_m[0] + m - 1e-6 or hi > band_m[1] - m + 1e-6)
        ):
            failures.append(
                f"{name} flies {lo:.2f}..{hi:.2f} m above ground, outside "
                f"{band_m[0] + m:g}..{band_m[1] - m:g} m (the band less the {m:.2f} m margin)"
            )


def raise_if_failed(report: VerifyReport) -> None:
    """Raise the first failure of ``report`` as a one-line :class:`ForestnavError`."""
    if report.failures:
        more = f" (and {len(report.failures) - 1} more)" if len(report.failures) > 1 else ""
        raise ForestnavError(
            f"the flight verification refused the mission: {report.failures[0]}{more}; "
            "nothing was written"
        )


#: How far (voxels) the ground may depart from a leg's chord before the leg is split.
GROUND_TOLERANCE_VOXELS = 0.25


#: Shortest leg (voxels, horizontal) the splitting still cuts.
_MIN_SPLIT_VOXELS = 1e-3


def _leg_samples(
    vmap: VoxelMap, mode: AltitudeMode, a: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float
]:
    """``t, xy (world), ground (m, NaN unknown), flown height above ground (m), length``.

    The flight of the leg ``a -> b`` (voxels) as the vehicle flies it (module docstring).
    """
    w = vmap.voxel_to_world(np.stack([a, b]))
    length = float(np.hypot(*(w[1, :2] - w[0, :2])))
    g = mode.ground
    step = flight_step(vmap)
    if g is not None and length > 0:
        d, xy, z = g.sample_along(w[:, :2], step, breaks=True)
        t = d / d[-1]
        ground = np.asarray(z * g.to_metres, dtype=np.float64)
    else:
        n = max(int(math.ceil(length / step - 1e-9)), 1)
        t = np.linspace(0.0, 1.0, n + 1)
        xy = w[0, :2] + t[:, None] * (w[1, :2] - w[0, :2])
        ground = (
            np.asarray(g.elevation_at(xy) * g.to_metres, dtype=np.float64)
            if g is not None
            else np.full(t.size, np.nan)
        )
    planned = w[0, 2] + t * (w[1, 2] - w[0, 2])
    if mode.follows_ground:
        chord = ground[0] + t * (ground[-1] - ground[0])
        flown = planned + chord - ground
    else:
        flown = planned
    return t, xy, ground, np.asarray(flown, dtype=np.float64), length


@nb.njit(cache=True)
def _first_blocked(occ: NDArray[np.bool_], pts: NDArray[np.float64]) -> tuple[int, int, int, int]:
    """First piece ``k`` of the polyline ``pts`` (voxels) that touches a blocked voxel."""
    if pts.shape[0] == 1:
        r = segment_blocker3(occ, pts[0, 0], pts[0, 1], pts[0, 2], pts[0, 0], pts[0, 1], pts[0, 2])
        if not r[0]:
            return 0, r[1], r[2], r[3]
    for k in range(pts.shape[0] - 1):
        p = pts[k]
        q = pts[k + 1]
        r = segment_blocker3(occ, p[0], p[1], p[2], q[0], q[1], q[2])
        if not r[0]:
            return k, r[1], r[2], r[3]
    return -1, 0, 0, 0


def _to_voxels(
    vmap: VoxelMap,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    t: NDArray[np.float64],
    flown: NDArray[np.float64],
) -> NDArray[np.float64]:
    pts = np.empty((t.size, 3))
    pts[:, 0] = a[0] + t * (b[0] - a[0])
    pts[:, 1] = a[1] + t * (b[1] - a[1])
    pts[:, 2] = (flown - vmap.origin[2]) / vmap.resolution - 0.5
    return np.ascontiguousarray(pts)


@dataclass(frozen=True, eq=False)
class FlownProfile:
    """The verified flight along a 3D mission's legs, sampled.

    Attributes
    ----------
    distance_m
        ``(S,)`` horizontal distance of each sample from the start, world units.
    xy
        ``(S, 2)`` world position of each sample.
    leg
        ``(S,)`` index of the leg each sample lies on.
    ground_m
        ``(S,)`` ground elevation, metres (``NaN`` without a ground model).
    height_m
        ``(S,)`` height above ground the vehicle flies, metres.
    voxels
        ``(S, 3)`` the samples in voxel coordinates, as checked.
    step
        Largest horizontal gap between samples (before the ground's breaks), world units.
    """

    distance_m: NDArray[np.float64]
    xy: NDArray[np.float64]
    leg: NDArray[np.int64]
    ground_m: NDArray[np.float64]
    height_m: NDArray[np.float64]
    voxels: NDArray[np.float64]
    step: float


def _blocked_reason(checker: VoxelChecker, x: int, y: int, z: int) -> str:
    vmap = checker.grid
    lo, hi = vmap.band_m
    if not 0 <= z < vmap.nz:
        return f"outside the map's layers {lo:g}..{hi:g} m above ground"
    if not (0 <= x < vmap.nx and 0 <= y < vmap.ny):
        return "off the map"
    if not checker.height_ok[z]:
        return "outside the height limits (min_height_m, max_height_m)"
    if vmap.raw_occupancy[z, y, x]:
        return "into an obstacle (or unknown) voxel"
    return f"inside the {checker.clearance_m:g} m clearance margin of an obstacle"


def verify_flight3d(
    checker: VoxelChecker, mode: AltitudeMode, waypoints: ArrayLike
) -> FlownProfile:
    """Sample and check the flight of every leg of ``waypoints`` (voxels); see the module.

    Raises
    ------
    ForestnavError
        The ground model has no data under a sample (relative frame), or the
        flight touches a blocked voxel of ``checker`` (an obstacle or its
        margin, the height limits, the layers, the map's edge); one line
        naming the leg, the place and the height, nothing written.
    """
    vmap = checker.grid
    pts = as_points(waypoints, 3, what="waypoints", unit="voxels")
    legs = max(pts.shape[0] - 1, 1)
    parts: list[tuple[Any, ...]] = []
    start = 0.0
    for k in range(legs):
        a, b = pts[k], pts[min(k + 1, pts.shape[0] - 1)]
        t, xy, ground, flown, length = _leg_samples(vmap, mode, a, b)
        dist = start + t * length
        if mode.follows_ground:
            bad = np.flatnonzero(np.isnan(flown))
            if bad.size:
                i = int(bad[0])
                raise ForestnavError(
                    f"the ground model has no data under the path near ({xy[i, 0]:.2f}, "
                    f"{xy[i, 1]:.2f}) on leg {k + 1}, {dist[i]:.1f} m from the start: the "
                    "height above ground is unknown there, so nothing was written (plan "
                    "around it, or ingest with a larger ground window)"
                )
            gap = mode.gaps(xy)
            far = np.flatnonzero(~(gap <= mode.max_gap_m))
            if far.size:
                i = int(far[0])
                what = (
                    "is extrapolated past the last ground returns"
                    if math.isinf(gap[i])
                    else f"is {gap[i]:.1f} m from the nearest ground return, more than "
                    f"max_ground_gap_m {mode.max_gap_m:g} m"
                )
                raise ForestnavError(
                    f"the ground under the path near ({xy[i, 0]:.2f}, {xy[i, 1]:.2f}) on leg "
                    f"{k + 1}, {dist[i]:.1f} m from the start, {what}: the height above ground "
                    "is not known well enough there, so nothing was written (plan around it, "
                    "or give a terrain model, ground_model)",
                    field="max_ground_gap_m",
                    also=("ground_model",),
                )
        vox = _to_voxels(vmap, a, b, t, flown)
        hit, x, y, z = _first_blocked(checker.occupancy, vox)
        if hit >= 0:
            i = min(hit + 1, t.size - 1)
            raise ForestnavError(
                f"the flight of leg {k + 1} would go {_blocked_reason(checker, x, y, z)} near "
                f"({xy[i, 0]:.2f}, {xy[i, 1]:.2f}), {dist[i]:.1f} m from the start, at "
                f"{flown[i]:.2f} m above ground (voxel {x},{y},{z}); nothing was written"
            )
        parts.append((dist, xy, np.full(t.size, k, dtype=np.int64), ground, flown, vox))
        start += length
    cols = list(zip(*parts, strict=True))
    return FlownProfile(
        distance_m=np.concatenate(cols[0]),
        xy=np.concatenate(cols[1]),
        leg=np.concatenate(cols[2]),
        ground_m=np.concatenate(cols[3]),
        height_m=np.concatenate(cols[4]),
        voxels=np.concatenate(cols[5]),
        step=flight_step(vmap),
    )


# ----------------------------------------------------------------- splitting
def _on_leg(a: NDArray[np.float64], b: NDArray[np.float64], xy: NDArray[np.float64]) -> Any:
    """Points of the leg ``a -> b`` (voxels) above the horizontal points ``xy`` (cells)."""
    d = b[:2] - a[:2]
    ll = float(d @ d)
    t = np.clip((xy - a[:2]) @ d / ll, 0.0, 1.0) if ll > 0 else np.zeros(len(xy))
    return a + t[:, None] * (b - a)


def split_for_ground(
    checker: VoxelChecker, mode: AltitudeMode, waypoints: NDArray[np.float64]
) -> tuple[NDArray[np.float64], int, int]:
    """Split the legs whose flight departs from the plan; returns ``(waypoints, split, added)``.

    When the altitudes follow the ground, every leg whose ground departs from
    its chord by more than :data:`GROUND_TOLERANCE_VOXELS` is split
    (:meth:`~forestnav.export.altitude.VerticalBound.split`); then every leg
    whose flight :func:`verify_flight3d` would refuse is split where it fails,
    until it passes, is shorter than a thousandth of a voxel, or fails where its
    plan is itself blocked (which no cut can clear). All cuts lie on
    the planned legs (checked free), so the track and the planned heights do not change.
    """
    vmap = checker.grid
    pts = np.asarray(waypoints, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] < 2:
        return pts, 0, 0
    out = [pts[:1]]
    split = added = 0
    bound = None
    if mode.follows_ground and mode.ground is not None:
        tol = GROUND_TOLERANCE_VOXELS * vmap.resolution
        bound = VerticalBound(plane_of(vmap), mode.ground, tol, tol, flight_step(vmap))
    budget = MAX_MISSION_ITEMS
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        if bound is not None:
            cells, _, _, _ = bound.split(np.stack([a[:2], b[:2]]))
            seq = _on_leg(a, b, cells)
            seq[0], seq[-1] = a, b
        else:
            seq = np.stack([a, b])
        stack = [(seq[k], seq[k + 1]) for k in range(len(seq) - 2, -1, -1)]
        before = added
        added += len(seq) - 2
        while stack:
            s, e = stack.pop()
            t, _, _, flown, _ = _leg_samples(vmap, mode, s, e)
            hit = -1
            if np.isfinite(flown).all():
                hit = _first_blocked(checker.occupancy, _to_voxels(vmap, s, e, t, flown))[0]
            short = float(np.hypot(*(e[:2] - s[:2]))) < _MIN_SPLIT_VOXELS
            if (
                hit < 0
                or short
                or added >= budget
                or t.size < 2
                or _plan_blocked(checker, s, e, t, hit)
            ):
                out.append(e[None, :])
                continue
            u = 0.5 * (t[hit] + t[min(hit + 1, t.size - 1)])
            if not 0.0 < u < 1.0:
                u = 0.5
            p = s + u * (e - s)
            added += 1
            stack.append((p, e))
            stack.append((s, p))
        split += int(added > before)
    return np.concatenate(out), split, added


def _plan_blocked(
    checker: VoxelChecker,
    s: NDArray[np.float64],
    e: NDArray[np.float64],
    t: NDArray[np.float64],
    hit: int,
) -> bool:
    """Whether the planned leg ``s -> e`` is itself blocked where its flight is (the
    piece ``hit`` of its samples ``t``): cuts there bring the flight onto the plan, so
    no cut can clear it, and the verification refuses the leg as it is (at once,
    instead of after the item budget's worth of cuts)."""
    u = t[[hit, min(hit + 1, t.size - 1)]]
    planned = np.ascontiguousarray(s + u[:, None] * (e - s))
    return bool(_first_blocked(checker.occupancy, planned)[0] >= 0)


def corner_ok3d(checker: VoxelChecker, mode: AltitudeMode, pts: NDArray[np.float64]) -> Any:
    """``ok(k, r)`` of the 3D corners: the flown surface of the cut is free (module docs)."""
    vmap = checker.grid
    g = mode.ground
    follows = mode.follows_ground and g is not None
    step = flight_step(vmap)

    def ok(k: int, r: float) -> bool:
        a, w, b = pts[k - 1], pts[k], pts[k + 1]
        la = float(np.hypot(*(a[:2] - w[:2])))
        lb = float(np.hypot(*(b[:2] - w[:2])))
        if la <= 0 or lb <= 0:
            return True
        tri = np.stack([w, w + (a - w) * (r / la), w + (b - w) * (r / lb)])
        xy = vmap.voxel_to_world(tri)[:, :2]
        edge = max(float(np.hypot(*(xy[i] - xy[j]))) for i, j in ((0, 1), (1, 2), (2, 0)))
        n = max(int(math.ceil(edge / step - 1e-9)), 1)
        # the barycentric lattice of the triangle, n parts a side
        idx = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
        bary = np.array([[i / n, j / n, 1.0 - (i + j) / n] for i, j in idx])
        q_xy = bary @ xy
        planned = bary @ vmap.voxel_to_world(tri)[:, 2]
        if follows and g is not None:
            z = np.asarray(g.elevation_at(q_xy) * g.to_metres, dtype=np.float64)
            corner_ground = z[[idx.index((n, 0)), idx.index((0, n)), idx.index((0, 0))]]
            if not np.isfinite(z).all():
                return False
            flown = planned + bary @ corner_ground - z
        else:
            flown = planned
        vox = np.column_stack(
            [bary @ tri[:, 0], bary @ tri[:, 1], (flown - vmap.origin[2]) / vmap.resolution - 0.5]
        )
        pos = {ij: t for t, ij in enumerate(idx)}
        occ = checker.occupancy
        for i, j in idx:
            here = pos[(i, j)]
            if (i + 1, j) in pos and (i, j + 1) in pos:
                up = np.ascontiguousarray(vox[[here, pos[(i + 1, j)], pos[(i, j + 1)]]])
                if not triangle_free3(occ, up):
                    return False
            if (i + 1, j - 1) in pos and (i + 1, j) in pos and j > 0:
                down = np.ascontiguousarray(vox[[here, pos[(i + 1, j - 1)], pos[(i + 1, j)]]])
                if not triangle_free3(occ, down):
                    return False
        return True

    return ok
