"""Flight estimate along a polyline: speed profile, time and (optionally) energy.

Speed profile
-------------
The vehicle starts and ends at rest and flies the polyline ``P_0 .. P_{n-1}``
(world metres). At each interior vertex the speed is limited by the cruise speed
``speed`` and by the lateral acceleration ``a_lat`` on the local curvature::

    kappa_k = theta_k / ((l_{k-1} + l_k) / 2)        (turning angle per dual length)
    v_k    <= sqrt(a_lat / kappa_k)

where ``theta_k`` is the turning angle at ``P_k`` (radians) and ``l_k = |P_{k+1} - P_k|``.
This discrete curvature converges to the curvature of a smooth curve as it is
sampled densely; on thinned waypoints it is the curvature of a turn spread over
half of each adjacent leg. Longitudinal acceleration and deceleration are
bounded by ``a_max``: a forward pass ``v_{k+1} <= sqrt(v_k^2 + 2 a_max l_k)`` and a
backward pass ``v_k <= sqrt(v_{k+1}^2 + 2 a_max l_k)``. Within each segment the
fastest profile between its end speeds (accelerate at ``a_max``, cruise at
``speed``, decelerate at ``a_max``) gives the segment time in closed form, so a
straight line of length ``D >= speed^2 / a_max`` takes ``D / speed + speed / a_max``.
The speeds are horizontal (ArduPilot's ``WPNAV_SPEED`` and PX4's cruise speed are);
take-off and landing are not included.

Climb and descent
-----------------
With the altitude of each vertex (a mission that follows the ground), every leg
climbs or descends ``dz_k`` over its horizontal length ``l_k``: the summary adds
the total ascent and descent, the steepest climb and descent gradients
``dz_k / l_k`` and the fastest vertical speed (the gradient times the leg's peak
speed).

Energy
------
Optional, with a hover-power model from momentum theory (Leishman, *Principles of
Helicopter Aerodynamics*, 2nd ed., Cambridge University Press 2006, Eqs. 2.14 and
2.64)::

    T = m g,   P_ideal = T^(3/2) / sqrt(2 rho A),   P = P_ideal / FM

held for the whole flight time. At the low speeds of flight under a canopy
(a few m/s) the induced power stays close to its hover value and parasitic
power is small, so hover power is a fair, slightly conservative estimate.

A climb at rate ``V_c`` needs, by the same momentum theory (Leishman Eq. 2.39),
``P_c / P_h = V_c / (2 v_h) + sqrt((V_c / (2 v_h))^2 + 1)`` with ``v_h`` the hover
induced velocity, so the extra ideal power is at most ``T V_c`` whatever the
rate; over the flight it adds at most ``T * ascent = m g * ascent`` of ideal
energy, counted in full and divided by the figure of merit like the hover
power (``climb_energy_j``). Descents are credited nothing (momentum theory does
not hold in the vortex-ring state of a slow descent), so the estimate stays an
upper bound. The result is power at the rotor shafts; divide by the motor/ESC
efficiency (about 0.8) for battery energy.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError
from forestnav.export._checks import points, positive
from forestnav.geometry import REPEAT_TOL, dedupe, heading_changes, segment_lengths

__all__ = [
    "DEFAULT_ACCEL_MPS2",
    "DEFAULT_LATERAL_ACCEL_MPS2",
    "DEFAULT_SPEED_MPS",
    "GRAVITY",
    "QuadrotorPowerModel",
    "flight_summary",
    "segment_times",
    "speed_profile",
]

#: Standard gravity, m/s^2.
GRAVITY = 9.80665
#: Default cruise speed, m/s: walking pace, cautious under a canopy.
DEFAULT_SPEED_MPS = 2.0
#: Default lateral (centripetal) acceleration limit, m/s^2.
DEFAULT_LATERAL_ACCEL_MPS2 = 1.0
#: Default longitudinal acceleration limit, m/s^2 (PX4's MPC_ACC_HOR default is 3).
DEFAULT_ACCEL_MPS2 = 1.0


@dataclass(frozen=True)
class QuadrotorPowerModel:
    """Hover power of a multirotor from momentum theory (see the module docstring).

    Parameters
    ----------
    mass_kg
        Take-off mass, kg. Default 1.5 kg: a small survey quadrotor with a camera.
    disc_area_m2
        Total rotor disc area, m^2. Default 0.2027 m^2: four 10-inch (0.254 m) rotors,
        ``4 pi 0.127^2``.
    air_density_kg_m3
        Air density, kg/m^3. Default 1.225: ISA sea level, 15 degC.
    figure_of_merit
        Rotor figure of merit (ideal / actual hover power), 0..1. Default 0.6, within
        the 0.5-0.7 range of small rotors (Leishman 2006, section 2.15).

    Examples
    --------
    >>> round(QuadrotorPowerModel().hover_power_w(), 1)
    133.4
    """

    mass_kg: float = 1.5
    disc_area_m2: float = 0.2027
    air_density_kg_m3: float = 1.225
    figure_of_merit: float = 0.6

    def __post_init__(self) -> None:
        positive("mass_kg", self.mass_kg)
        positive("disc_area_m2", self.disc_area_m2)
        positive("air_density_kg_m3", self.air_density_kg_m3)
        if not 0 < float(self.figure_of_merit) <= 1:
            raise InvalidParameterError(
                f"figure_of_merit must be within (0, 1], got {self.figure_of_merit!r}"
            )

    def hover_power_w(self) -> float:
        """Shaft power in hover, watts: ``(m g)^1.5 / sqrt(2 rho A) / FM``."""
        thrust = self.mass_kg * GRAVITY
        ideal = thrust**1.5 / math.sqrt(2.0 * self.air_density_kg_m3 * self.disc_area_m2)
        return ideal / self.figure_of_merit

    def climb_energy_j(self, ascent_m: float) -> float:
        """Shaft energy of climbing ``ascent_m`` metres beyond hovering, joules: ``m g h / FM``.

        An upper bound of the momentum-theory climb power integrated over the
        climb (see the module docstring).

        >>> round(QuadrotorPowerModel().climb_energy_j(10.0), 1)
        245.2
        """
        return self.mass_kg * GRAVITY * float(ascent_m) / self.figure_of_merit


def _polyline(path_world: ArrayLike) -> NDArray[np.float64]:
    return dedupe(points(path_world, "flight path", "metres"))


def _limits(speed: float, max_lateral_accel: float, max_accel: float) -> tuple[float, float, float]:
    return (
        positive("speed_mps", speed),
        positive("max_lateral_accel_mps2", max_lateral_accel),
        positive("max_accel_mps2", max_accel),
    )


def speed_profile(
    path_world: ArrayLike,
    *,
    speed: float = DEFAULT_SPEED_MPS,
    max_lateral_accel: float = DEFAULT_LATERAL_ACCEL_MPS2,
    max_accel: float = DEFAULT_ACCEL_MPS2,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Vertex speeds (m/s) and segment lengths (m) of the polyline, at rest at both ends.

    Parameters
    ----------
    path_world
        ``(N, 2)`` polyline in metres; repeated points are dropped.
    speed
        Cruise speed limit, m/s.
    max_lateral_accel
        Lateral (centripetal) acceleration limit, m/s^2.
    max_accel
        Longitudinal acceleration and deceleration limit, m/s^2.

    Returns
    -------
    (speeds, lengths)
        ``speeds`` has one entry per (de-duplicated) vertex, ``lengths`` one per segment.
    """
    return _profile(_polyline(path_world), *_limits(speed, max_lateral_accel, max_accel))


def _profile(
    p: NDArray[np.float64], v_max: float, a_lat: float, a_max: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    n = p.shape[0]
    lengths = segment_lengths(p)
    limit = np.full(n, v_max)
    if n > 2:
        turn = heading_changes(p)
        dual = 0.5 * (lengths[:-1] + lengths[1:])
        kappa = turn / dual
        with np.errstate(divide="ignore"):
            curve_limit = np.where(
                kappa > 0, np.sqrt(a_lat / np.where(kappa > 0, kappa, 1.0)), np.inf
            )
        limit[1:-1] = np.minimum(v_max, curve_limit)
    limit[0] = 0.0
    limit[-1] = 0.0
    v = limit.copy()
    for k in range(n - 1):
        v[k + 1] = min(v[k + 1], math.sqrt(v[k] ** 2 + 2 * a_max * lengths[k]))
    for k in range(n - 2, -1, -1):
        v[k] = min(v[k], math.sqrt(v[k + 1] ** 2 + 2 * a_max * lengths[k]))
    return v, lengths


def segment_times(
    speeds: ArrayLike, lengths: ArrayLike, *, speed: float, max_accel: float
) -> NDArray[np.float64]:
    """Time (s) of each segment for the fastest accelerate-cruise-decelerate profile.

    With end speeds ``v0, v1``, length ``l``, cruise limit ``V`` and acceleration
    ``a``: the peak speed is ``vp = sqrt((2 a l + v0^2 + v1^2) / 2)``; if ``vp <= V``
    the time is ``(2 vp - v0 - v1) / a``, otherwise
    ``(2V - v0 - v1) / a + (l - (2V^2 - v0^2 - v1^2) / (2a)) / V``.

    Examples
    --------
    >>> segment_times([0.0, 0.0], [10.0], speed=2.0, max_accel=1.0).tolist()
    [7.0]
    """
    v = np.asarray(speeds, dtype=np.float64)
    length = np.asarray(lengths, dtype=np.float64)
    return _times(v, length, positive("speed_mps", speed), positive("max_accel_mps2", max_accel))


def _times(
    v: NDArray[np.float64], length: NDArray[np.float64], v_max: float, a: float
) -> NDArray[np.float64]:
    v0, v1 = v[:-1], v[1:]
    peak = np.sqrt((2 * a * length + v0**2 + v1**2) / 2)
    tri = (2 * peak - v0 - v1) / a
    cruise_len = length - (2 * v_max**2 - v0**2 - v1**2) / (2 * a)
    trap = (2 * v_max - v0 - v1) / a + cruise_len / v_max
    return np.asarray(np.where(peak <= v_max, tri, trap), dtype=np.float64)


def flight_summary(
    path_world: ArrayLike,
    *,
    speed: float = DEFAULT_SPEED_MPS,
    max_lateral_accel: float = DEFAULT_LATERAL_ACCEL_MPS2,
    max_accel: float = DEFAULT_ACCEL_MPS2,
    power_model: QuadrotorPowerModel | None = None,
    altitudes: ArrayLike | None = None,
) -> dict[str, Any]:
    """Estimate flight time, distance and mean speed along a polyline (world metres).

    Parameters
    ----------
    path_world
        ``(N, 2)`` polyline in metres, flown from rest to rest; repeated points
        are dropped (with their altitudes).
    speed, max_lateral_accel, max_accel
        Cruise speed (m/s), lateral and longitudinal acceleration limits (m/s^2);
        see :func:`speed_profile`.
    power_model
        When given, also estimate energy with :class:`QuadrotorPowerModel`.
    altitudes
        ``(N,)`` altitude of each vertex, metres (any common reference); ``None``:
        constant altitude.

    Returns
    -------
    dict
        ``distance_m`` (horizontal), ``time_s``, ``mean_speed_mps``,
        ``max_speed_mps`` (highest speed reached), the limits used;
        ``ascent_m``, ``descent_m``, ``max_climb_gradient``,
        ``max_descent_gradient`` (rise over run, >= 0) and
        ``max_vertical_speed_mps`` (all 0 at constant altitude); and with a
        power model ``hover_power_w``, ``climb_energy_j``, ``energy_j``
        (hover over the flight time plus the climb), ``energy_wh`` and
        ``power_model`` (its parameters).

    Examples
    --------
    >>> s = flight_summary([[0, 0], [10, 0]], speed=2.0, max_accel=1.0)
    >>> s["distance_m"], s["time_s"]
    (10.0, 7.0)
    >>> s = flight_summary([[0, 0], [10, 0], [20, 0]], altitudes=[0.0, 1.0, 0.5])
    >>> s["ascent_m"], s["descent_m"], s["max_climb_gradient"], s["max_descent_gradient"]
    (1.0, 0.5, 0.1, 0.05)
    """
    speed, max_lateral_accel, max_accel = _limits(speed, max_lateral_accel, max_accel)
    pts = points(path_world, "flight path", "metres")
    alt = None
    if altitudes is not None:
        alt = np.asarray(altitudes, dtype=np.float64).reshape(-1)
        if alt.shape[0] != pts.shape[0] or not np.isfinite(alt).all():
            raise InvalidParameterError(
                f"altitudes must be {pts.shape[0]} finite numbers, one per vertex",
                field="altitudes",
            )
        # the vertices dedupe() keeps: those that differ from the one before
        keep = np.r_[True, np.any(np.abs(np.diff(pts, axis=0)) > REPEAT_TOL, axis=1)]
        alt = alt[keep]
    return summary_of(_polyline(pts), speed, max_lateral_accel, max_accel, power_model, alt)


def summary_of(
    p: NDArray[np.float64],
    speed: float,
    max_lateral_accel: float,
    max_accel: float,
    power_model: QuadrotorPowerModel | None,
    altitudes: NDArray[np.float64] | None = None,
) -> dict[str, Any]:
    """:func:`flight_summary` of a de-duplicated polyline with limits already validated.

    For callers that validated the limits once (:class:`~forestnav.export.ExportOptions`);
    ``altitudes`` (one per vertex of ``p``) are finite metres or ``None``.
    """
    v, lengths = _profile(p, speed, max_lateral_accel, max_accel)
    times = _times(v, lengths, speed, max_accel)
    distance = float(lengths.sum())
    total = float(times.sum())
    peak = np.minimum(np.sqrt((2 * max_accel * lengths + v[:-1] ** 2 + v[1:] ** 2) / 2), speed)
    # highest speed reached inside any segment (peak of its profile)
    top = float(np.max(peak)) if lengths.size else 0.0
    dz = np.zeros(lengths.size) if altitudes is None else np.diff(altitudes)
    with np.errstate(divide="ignore", invalid="ignore"):
        grade = np.where(lengths > 0, dz / np.where(lengths > 0, lengths, 1.0), 0.0)
    ascent = float(dz[dz > 0].sum())
    out: dict[str, Any] = {
        "distance_m": distance,
        "time_s": total,
        "mean_speed_mps": distance / total if total > 0 else 0.0,
        "max_speed_mps": top,
        "speed_limit_mps": float(speed),
        "max_lateral_accel_mps2": float(max_lateral_accel),
        "max_accel_mps2": float(max_accel),
        "ascent_m": ascent,
        "descent_m": float(np.sum(-dz[dz < 0])),  # no -0.0 for a climb only
        "max_climb_gradient": float(max(grade.max(initial=0.0), 0.0)),
        "max_descent_gradient": float(max(-grade.min(initial=0.0), 0.0)),
        "max_vertical_speed_mps": float(np.max(np.abs(grade) * peak, initial=0.0)),
    }
    if power_model is not None:
        power = power_model.hover_power_w()
        climb = power_model.climb_energy_j(ascent)
        out["hover_power_w"] = power
        out["climb_energy_j"] = climb
        out["energy_j"] = power * total + climb
        out["energy_wh"] = out["energy_j"] / 3600.0
        out["power_model"] = asdict(power_model)
    return out
