"""Corner cuts: where an autopilot really flies at a waypoint, and the radius it may use there.

A multicopter does not fly through its waypoints. It switches to the next leg
once it is close enough to the waypoint and turns across the inside of the
corner, which is where the trunk that the path bends around usually stands.
forestnav checks that region and writes each waypoint's own acceptance radius.

The flight model
----------------
*PX4* (multicopter). A mission item is reached when the vehicle is within its
acceptance radius ``R``: the item's ``param2`` when it is above 0.001 m, else
the parameter ``NAV_ACC_RAD`` (``src/modules/navigator/mission_block.cpp``,
``MissionBlock::is_mission_item_reached_or_completed``;
``src/modules/navigator/navigator_main.cpp``, ``Navigator::get_acceptance_radius``,
which only fixed-wing vehicles raise). The position smoothing of
``FlightTaskAuto`` (``src/modules/flight_mode_manager/tasks/Auto/FlightTaskAuto.cpp``,
``src/lib/motion_planning/PositionSmoothing.cpp``, ``_getMaxXYSpeed`` with
``xy_accept_rad``) slows the vehicle so that the turn onto the next leg fits in
that radius, and then tracks the new leg. forestnav assumes that the vehicle
flown this way stays inside the **corner triangle**: the waypoint ``W`` and the
points at distance ``R`` before it on the incoming leg and after it on the
outgoing leg. Each interior waypoint gets the largest ``R`` up to
``acceptance_radius_m`` (and half of each adjacent leg, so that two corners never
share a stretch of leg) whose triangle keeps the plan's clearance (every cell it
touches is free for the plan's checker, :mod:`forestnav.collision.triangle`)
and, when the altitudes follow the ground, the flight band (below), down to
``min_acceptance_radius_m`` (:data:`DEFAULT_MIN_ACCEPTANCE_M`, 0.05 m, the
smallest ``NAV_ACC_RAD`` PX4 accepts: a small radius makes the vehicle slow
down to nearly a stop at that corner, which is what a corner with no room
needs). The waypoint thinning already keeps only waypoints whose corner has
room for that floor (:func:`~forestnav.export.waypoints.thin_waypoints`), so
a corner whose triangle fails even at the floor, refused in one line naming
the waypoint, comes from waypoints given as they are. The first and last
waypoints have no corner.

*ArduPilot Copter* ignores ``param2``: ``AC_WPNav`` blends the two legs of a
waypoint whose delay ``param1`` is 0 (a "fast waypoint":
``ArduCopter/mode_auto.cpp``, ``ModeAuto::wp_start`` and
``set_wp_destination_next``; ``libraries/AC_WPNav/AC_WPNav.cpp``,
``libraries/AP_Math/SCurve.cpp``, where the next leg's S-curve starts while this
one brakes), and stops at a waypoint with a delay. forestnav assumes that the
blend starts no earlier than the braking distance at the cruise speed,
``v^2 / (2 WPNAV_ACCEL)`` (``wpnav_accel_mps2``, ArduPilot's default 2.5 m/s^2), before
the waypoint (half of each leg at most) and stays inside the corner triangle of
that radius. A corner whose triangle is not clear gets a delay of
:data:`ARDUPILOT_HOLD_S` (1 s): the vehicle stops there and flies the checked
legs exactly. ``param2`` is written as for PX4, so the file flies safely on both.

In both models the vehicle is assumed to reach the first waypoint (after its
take-off there) before the first leg, and to fly straight legs between the
corners, the altitude linear along each leg and, in a corner, between the
altitudes of the triangle's three vertices. What the model does not cover
(position and altitude-hold error, wind, a controller tuned to overshoot) is what
the clearance and the vertical margin must still absorb.

The band in corners
-------------------
When the altitudes follow the ground, the altitude over a corner's triangle is
taken linear, as it is along each leg: the plane through the altitudes of the
triangle's vertices (on the legs' altitude lines; :func:`plane_at`). At every
ground sample under the triangle (along its edges sampled as the legs are,
:meth:`~forestnav.maps.terrain.GroundRaster.sample_along` with breaks, and at
every ground-cell centre inside it: a bilinear surface has its extremes on the
lines through the centres), that altitude less the ground must lie in the band
less the margin there.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.collision.triangle import triangle_free
from forestnav.errors import ForestnavError

__all__ = [
    "ARDUPILOT_HOLD_S",
    "AUTOPILOTS",
    "DEFAULT_MIN_ACCEPTANCE_M",
    "DEFAULT_WPNAV_ACCEL_MPS2",
    "Corners",
    "corner_triangles",
    "plan_corners",
    "plane_at",
    "triangle_band_ok",
    "triangle_cells_free",
    "triangle_ground",
]

#: Autopilots whose corner rules forestnav models (the module docstring).
AUTOPILOTS = ("px4", "ardupilot")
#: Smallest acceptance radius written, metres (``min_acceptance_radius_m``): the
#: lower bound of PX4's own ``NAV_ACC_RAD`` (``navigator_params.c``, ``@min 0.05``).
DEFAULT_MIN_ACCEPTANCE_M = 0.05
#: ArduPilot's ``WPNAV_ACCEL`` default, m/s^2 (250 cm/s^2).
DEFAULT_WPNAV_ACCEL_MPS2 = 2.5
#: Delay (``param1``, s) that makes ArduPilot stop at a corner whose cut is not clear.
ARDUPILOT_HOLD_S = 1.0
#: Bisection steps of the largest clear radius (a relative 2^-12 below the optimum).
_BISECTIONS = 12


@dataclass(frozen=True, eq=False)
class Corners:
    """The corner of every waypoint: the radius written, the hold, the cut flown.

    Attributes
    ----------
    acceptance_m
        ``(M,)`` acceptance radius of each waypoint's item (``param2``), metres.
    hold_s
        ``(M,)`` delay of each item (``param1``), seconds: 0 except where the
        ArduPilot model stops at a corner.
    cut_m
        ``(M,)`` radius of the corner triangle the flight model flies at each
        waypoint, metres (0 at the ends, and where the vehicle stops).
    requested_m, floor_m
        The ``acceptance_radius_m`` asked for and the floor, metres.
    autopilot
        ``"px4"`` or ``"ardupilot"``.
    reduced
        Interior waypoints whose radius is below both the one asked for and
        half of their legs: their corner would not have been clear.
    held
        Waypoints where the ArduPilot model stops.
    below_floor
        Interior waypoints whose radius is below the floor: half of a leg shorter
        than twice the floor (two corners never share a stretch of leg).
    """

    acceptance_m: NDArray[np.float64]
    hold_s: NDArray[np.float64]
    cut_m: NDArray[np.float64]
    requested_m: float
    floor_m: float
    autopilot: str
    reduced: int
    held: int
    below_floor: int = 0

    def summary(self) -> dict[str, object]:
        """The JSON summary of the corners."""
        inner = self.acceptance_m[1:-1]
        return {
            "autopilot": self.autopilot,
            "acceptance_radius_m": self.requested_m,
            "min_acceptance_radius_m": self.floor_m,
            "smallest_acceptance_radius_m": float(inner.min()) if inner.size else None,
            "corners_reduced": self.reduced,
            "corners_held": self.held,
            "corners_below_floor": self.below_floor,
        }

    def warnings(self) -> list[str]:
        """The warning line of corners whose radius is below the floor (none without)."""
        if not self.below_floor:
            return []
        inner = self.acceptance_m[1:-1]
        return [
            f"{self.below_floor} corners get an acceptance radius below the "
            f"{self.floor_m:g} m floor (smallest {float(inner.min()):.3f} m): their legs are "
            f"shorter than {2 * self.floor_m:g} m, where the thinned path bends tightly; an "
            "autopilot may hover until it reaches them that closely"
        ]


def corner_triangles(points: ArrayLike, cut: ArrayLike) -> NDArray[np.float64]:
    """``(M, 3, D)`` corner triangle of each waypoint: ``W``, the point ``cut`` before, after.

    ``points`` are the waypoints ``(M, D)`` and ``cut`` the radius of each corner
    in the same units; the ends, and corners of radius 0, are the point itself.

    >>> corner_triangles([[0, 0], [2, 0], [2, 2]], [0, 1, 0])[1].tolist()
    [[2.0, 0.0], [1.0, 0.0], [2.0, 1.0]]
    """
    p = np.asarray(points, dtype=np.float64)
    r = np.asarray(cut, dtype=np.float64)
    tri = np.repeat(p[:, None, :], 3, axis=1)
    for k in range(1, p.shape[0] - 1):
        if r[k] <= 0:
            continue
        a, w, b = p[k - 1], p[k], p[k + 1]
        la = float(np.linalg.norm(w - a))
        lb = float(np.linalg.norm(b - w))
        if la > 0:
            tri[k, 1] = w + (a - w) * (r[k] / la)
        if lb > 0:
            tri[k, 2] = w + (b - w) * (r[k] / lb)
    return tri


def _largest(ok: Callable[[float], bool], lo: float, hi: float) -> float | None:
    """The largest ``r`` in ``[lo, hi]`` with ``ok(r)`` (ok holds on an interval from 0)."""
    if ok(hi):
        return hi
    if not ok(lo):
        return None
    good, bad = lo, hi
    for _ in range(_BISECTIONS):
        mid = 0.5 * (good + bad)
        if ok(mid):
            good = mid
        else:
            bad = mid
    return good


def plan_corners(
    points: ArrayLike,
    ok: Callable[[int, float], bool],
    *,
    unit_m: float,
    acceptance_radius_m: float,
    min_acceptance_radius_m: float = DEFAULT_MIN_ACCEPTANCE_M,
    autopilot: str = "px4",
    speed_mps: float = 2.0,
    wpnav_accel_mps2: float = DEFAULT_WPNAV_ACCEL_MPS2,
    where: Callable[[int], str] = lambda k: f"waypoint {k + 1}",
) -> Corners:
    """The acceptance radius, hold and flown cut of every waypoint (the module docstring).

    Parameters
    ----------
    points
        ``(M, D)`` waypoints, horizontal coordinates first, in units of ``unit_m`` metres.
    ok
        ``ok(k, r)``: True when the corner triangle of waypoint ``k`` at radius
        ``r`` (the points' units) is clear for the plan (collision and band).
        Nested triangles: clear at ``r`` means clear below it.
    unit_m
        Metres per unit of ``points`` (the map's cell size).
    acceptance_radius_m, min_acceptance_radius_m, autopilot, speed_mps, wpnav_accel_mps2
        The export's options (:class:`~forestnav.export.mission.ExportOptions`).
    where
        Names waypoint ``k`` in an error.

    Raises
    ------
    ForestnavError
        A PX4 corner that is not clear even at the floor (naming the waypoint).
    """
    p = np.asarray(points, dtype=np.float64)
    m = p.shape[0]
    horizontal = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1) if m > 1 else np.zeros(0)
    acc = np.full(m, acceptance_radius_m)
    hold = np.zeros(m)
    cut = np.zeros(m)
    reduced = held = below = 0
    want = acceptance_radius_m / unit_m
    floor = min_acceptance_radius_m / unit_m
    braking = speed_mps * speed_mps / (2.0 * wpnav_accel_mps2) / unit_m
    for k in range(m):
        legs = [horizontal[j] for j in (k - 1, k) if 0 <= j < m - 1]
        half = 0.5 * min(legs) if legs else 0.0
        if k == 0 or k == m - 1:
            acc[k] = min(acceptance_radius_m, half * unit_m) if half > 0 else acceptance_radius_m
            acc[k] = max(acc[k], min(min_acceptance_radius_m, acceptance_radius_m))
            continue
        hi = min(want, half)
        lo = min(floor, hi)
        below += int(hi < floor - 1e-12)
        r = _largest(functools.partial(ok, k), lo, hi)
        if autopilot == "ardupilot":
            acc[k] = (lo if r is None else r) * unit_m
            blend = min(braking, half)
            if blend > 0 and not ok(k, blend):
                hold[k] = ARDUPILOT_HOLD_S
                held += 1
            else:
                cut[k] = blend * unit_m
            continue
        if r is None:
            raise ForestnavError(
                f"the corner at {where(k)} does not keep the clearance and the band even at an "
                f"acceptance radius of {lo * unit_m:.3g} m (the vehicle cuts across the inside "
                "of the corner there): nothing was written (plan with a larger clearance_m, "
                "lower min_acceptance_radius_m, or fly autopilot ardupilot, which stops at "
                "such corners)"
            )
        acc[k] = r * unit_m
        cut[k] = r * unit_m
        reduced += int(r < hi - 1e-12)
    return Corners(
        acceptance_m=acc,
        hold_s=hold,
        cut_m=cut,
        requested_m=float(acceptance_radius_m),
        floor_m=float(min_acceptance_radius_m),
        autopilot=autopilot,
        reduced=reduced,
        held=held,
        below_floor=below,
    )


def triangle_cells_free(checker: object, tri: NDArray[np.float64]) -> bool:
    """True when the 2D triangle ``tri`` (3 x 2 cells) touches no cell the checker blocks."""
    occ = checker.occupancy  # type: ignore[attr-defined]
    closed = bool(checker.closed)  # type: ignore[attr-defined]
    (ax, ay), (bx, by), (qx, qy) = tri.tolist()
    return bool(triangle_free(occ, ax, ay, bx, by, qx, qy, closed))


def triangle_ground(
    ground: object, tri_world: NDArray[np.float64], step: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The ground under a triangle where its extremes can lie: ``(xy (S, 2), metres (S,))``.

    Along the triangle's edges sampled as the legs are (at most ``step`` apart
    and at every crossing of the lines through the ground cells' centres) and
    at every ground-cell centre inside it: a bilinear surface has its extremes
    on those lines (the module docstring). ``NaN`` where the ground has no data.
    """
    g = ground
    loop = np.vstack([tri_world, tri_world[:1]])
    _, xy, z = g.sample_along(loop, step, breaks=True)  # type: ignore[attr-defined]
    inner = _centres_inside(g, tri_world)
    if inner.size:
        xy = np.vstack([xy, inner])
        z = np.concatenate([z, g.elevation_at(inner)])  # type: ignore[attr-defined]
    return (
        np.asarray(xy, dtype=np.float64),
        np.asarray(z, dtype=np.float64) * g.to_metres,  # type: ignore[attr-defined]
    )


def triangle_band_ok(
    ground: object,
    tri_world: NDArray[np.float64],
    flight_m: NDArray[np.float64],
    band_m: tuple[float, float],
    margin: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    step: float,
) -> bool:
    """True when the flight over the triangle keeps the band less the margin (module docs).

    Parameters
    ----------
    ground
        The :class:`~forestnav.maps.terrain.GroundRaster`.
    tri_world
        ``(3, 2)`` world corners.
    flight_m
        ``(3,)`` flown elevation at the corners, metres (in the ground's datum).
    band_m
        The flight band, metres above ground.
    margin
        The vertical margin at world points ``(S, 2)`` (widened with the ground
        gap, :func:`~forestnav.export.altitude.gap_margin`), kept at each sample.
    step
        Ground sample spacing along the edges, in world units.
    """
    xy, z = triangle_ground(ground, tri_world, step)
    if not np.isfinite(z).all():
        return False
    m = np.asarray(margin(xy), dtype=np.float64)
    if not np.isfinite(m).all():
        return False
    h = plane_at(tri_world, flight_m, xy) - z  # the flight over each ground sample
    return bool(np.all(h >= band_m[0] + m - 1e-6) and np.all(h <= band_m[1] - m + 1e-6))


def plane_at(
    tri: NDArray[np.float64], values: NDArray[np.float64], xy: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The plane through ``values`` at the corners of ``tri`` (3 x 2), at points ``xy``.

    The points are those of the triangle (its edges and inside): their
    barycentric coordinates are clipped to it, so rounding cannot extrapolate.
    A degenerate or very thin triangle (a nearly straight corner) gives the
    linear interpolation along its longest edge.

    >>> plane_at(np.array([[0., 0.], [1., 0.], [0., 1.]]), np.array([1., 2., 3.]),
    ...          np.array([[0.5, 0.5]])).tolist()
    [2.5]
    """
    a = tri[1] - tri[0]
    b = tri[2] - tri[0]
    det = a[0] * b[1] - a[1] * b[0]
    d = xy - tri[0]
    longest = max(float(a @ a), float(b @ b), float((b - a) @ (b - a)), 1e-300)
    if abs(det) > 1e-6 * longest:
        u = np.clip((d[:, 0] * b[1] - d[:, 1] * b[0]) / det, 0.0, 1.0)
        v = np.clip((a[0] * d[:, 1] - a[1] * d[:, 0]) / det, 0.0, 1.0)
        s = np.maximum(u + v, 1.0)
        u, v = u / s, v / s
        return np.asarray(values[0] + u * (values[1] - values[0]) + v * (values[2] - values[0]))
    edges = [(0, 1), (0, 2), (1, 2)]
    i, j = max(edges, key=lambda e: float(np.sum((tri[e[1]] - tri[e[0]]) ** 2)))
    e = tri[j] - tri[i]
    ll = float(e @ e)
    t = np.zeros(len(xy)) if ll <= 0 else np.clip(((xy - tri[i]) @ e) / ll, 0.0, 1.0)
    return np.asarray(values[i] + t * (values[j] - values[i]))


def _centres_inside(ground: object, tri: NDArray[np.float64]) -> NDArray[np.float64]:
    """The ground raster's cell centres inside the closed triangle ``tri`` (world)."""
    g = ground
    lo = tri.min(axis=0)
    hi = tri.max(axis=0)
    res = float(g.resolution)  # type: ignore[attr-defined]
    ox, oy = g.origin  # type: ignore[attr-defined]
    rows = g.shape[0]  # type: ignore[attr-defined]
    # centre of column i: ox + (i + 0.5) res; of row j (from the top): oy + (rows - 0.5 - j) res
    i0 = math.ceil((lo[0] - ox) / res - 0.5)
    i1 = math.floor((hi[0] - ox) / res - 0.5)
    j0 = math.ceil(rows - 0.5 - (hi[1] - oy) / res)
    j1 = math.floor(rows - 0.5 - (lo[1] - oy) / res)
    if i1 < i0 or j1 < j0 or (i1 - i0 + 1) * (j1 - j0 + 1) > 1_000_000:
        return np.zeros((0, 2))
    ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1))
    pts = np.column_stack([ox + (ii.ravel() + 0.5) * res, oy + (rows - 0.5 - jj.ravel()) * res])
    a, b, c = tri
    d = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    if abs(d) < 1e-15:
        return np.zeros((0, 2))

    def side(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray((q[0] - p[0]) * (pts[:, 1] - p[1]) - (q[1] - p[1]) * (pts[:, 0] - p[0]))

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    sign = 1.0 if d > 0 else -1.0
    inside = (sign * s1 >= -1e-12) & (sign * s2 >= -1e-12) & (sign * s3 >= -1e-12)
    return np.asarray(pts[inside], dtype=np.float64)
