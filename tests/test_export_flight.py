"""Flight estimate: speed profile, closed-form times and the hover-power model."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav.errors import InvalidParameterError
from forestnav.export.flight import (
    GRAVITY,
    QuadrotorPowerModel,
    flight_summary,
    segment_times,
    speed_profile,
)


def _straight_time(distance: float, v: float, a: float) -> float:
    """Rest to rest on a straight line: trapezoid when cruise is reached, else triangle."""
    if distance >= v * v / a:
        return distance / v + v / a
    return 2.0 * math.sqrt(distance / a)


@pytest.mark.parametrize(
    ("distance", "v", "a"), [(10.0, 2.0, 1.0), (2.0, 2.0, 1.0), (100.0, 5.0, 0.5), (4.0, 2.0, 1.0)]
)
def test_straight_line_analytic(distance: float, v: float, a: float) -> None:
    s = flight_summary([[0.0, 0.0], [distance, 0.0]], speed=v, max_accel=a)
    assert s["distance_m"] == pytest.approx(distance)
    assert s["time_s"] == pytest.approx(_straight_time(distance, v, a), rel=1e-12)
    assert s["mean_speed_mps"] == pytest.approx(distance / s["time_s"])
    assert s["max_speed_mps"] == pytest.approx(min(v, math.sqrt(a * distance)))


@settings(max_examples=50, deadline=None)
@given(
    distance=st.floats(0.1, 500.0),
    v=st.floats(0.2, 15.0),
    a=st.floats(0.1, 8.0),
    n=st.integers(2, 60),
    angle=st.floats(0, 2 * math.pi),
)
def test_densely_sampled_straight_line(
    distance: float, v: float, a: float, n: int, angle: float
) -> None:
    """Collinear intermediate samples (any direction) change nothing."""
    t = np.linspace(0.0, distance, n)
    path = np.column_stack([3.0 + t * math.cos(angle), -2.0 + t * math.sin(angle)])
    s = flight_summary(path, speed=v, max_accel=a, max_lateral_accel=0.5)
    assert s["time_s"] == pytest.approx(_straight_time(distance, v, a), rel=1e-9)


def test_corner_is_slower_than_straight() -> None:
    leg = 10.0
    corner = flight_summary(
        [[0.0, 0.0], [leg, 0.0], [leg, leg]], speed=3.0, max_accel=2.0, max_lateral_accel=1.0
    )
    straight = flight_summary([[0.0, 0.0], [2 * leg, 0.0]], speed=3.0, max_accel=2.0)
    assert corner["distance_m"] == pytest.approx(straight["distance_m"])
    assert corner["time_s"] > straight["time_s"]
    v, lengths = speed_profile(
        [[0.0, 0.0], [leg, 0.0], [leg, leg]], speed=3.0, max_accel=2.0, max_lateral_accel=1.0
    )
    # kappa = (pi/2) / leg, v = sqrt(a_lat / kappa)
    assert v[1] == pytest.approx(math.sqrt(1.0 / ((math.pi / 2) / leg)))
    assert v[0] == v[2] == 0.0
    assert lengths.tolist() == [leg, leg]


def test_circle_speed_is_curvature_limited() -> None:
    radius, a_lat = 4.0, 1.0
    t = np.linspace(0, 2 * math.pi, 2001)
    path = np.column_stack([radius * np.cos(t), radius * np.sin(t)])
    v, _ = speed_profile(path, speed=10.0, max_lateral_accel=a_lat, max_accel=1.0)
    mid = v[len(v) // 4 : 3 * len(v) // 4]
    np.testing.assert_allclose(mid, math.sqrt(a_lat * radius), rtol=1e-4)


def test_profile_respects_acceleration_bounds() -> None:
    rng = np.random.default_rng(5)
    path = np.cumsum(rng.uniform(-3, 3, (40, 2)), axis=0)
    a = 1.5
    v, lengths = speed_profile(path, speed=4.0, max_accel=a, max_lateral_accel=2.0)
    assert np.all(v <= 4.0 + 1e-12)
    assert np.all(np.abs(np.diff(v**2)) <= 2 * a * lengths + 1e-9)


def test_segment_times_closed_form() -> None:
    # cruise reached: 1 s up from 1 to 2 m/s (1.5 m), 2 s down to 0 (2 m), 6.5 m at 2 m/s
    t = segment_times([1.0, 0.0], [10.0], speed=2.0, max_accel=1.0)
    assert t.tolist() == pytest.approx([1.0 + 2.0 + 6.5 / 2.0])
    # triangle: peak sqrt((2*1*1 + 0 + 0)/2) = 1 m/s
    assert segment_times([0.0, 0.0], [1.0], speed=2.0, max_accel=1.0).tolist() == [2.0]


def test_hover_power_momentum_theory() -> None:
    m = QuadrotorPowerModel(
        mass_kg=2.0, disc_area_m2=0.3, air_density_kg_m3=1.2, figure_of_merit=0.5
    )
    thrust = 2.0 * GRAVITY
    expected = thrust**1.5 / math.sqrt(2 * 1.2 * 0.3) / 0.5
    assert m.hover_power_w() == pytest.approx(expected, rel=1e-12)
    s = flight_summary([[0, 0], [10, 0]], power_model=m)
    assert s["energy_j"] == pytest.approx(expected * s["time_s"])
    assert s["energy_wh"] == pytest.approx(s["energy_j"] / 3600)
    assert s["power_model"]["mass_kg"] == 2.0
    assert "energy_j" not in flight_summary([[0, 0], [10, 0]])


def test_single_point_and_repeats() -> None:
    s = flight_summary([[1.0, 1.0]])
    assert s["distance_m"] == 0.0 and s["time_s"] == 0.0 and s["mean_speed_mps"] == 0.0
    r = flight_summary([[0, 0], [0, 0], [10, 0], [10, 0]])
    assert r["time_s"] == pytest.approx(7.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"speed": 0.0},
        {"speed": float("nan")},
        {"max_accel": -1.0},
        {"max_lateral_accel": float("inf")},
    ],
)
def test_bad_limits(kwargs: dict[str, Any]) -> None:
    with pytest.raises(InvalidParameterError) as info:
        flight_summary([[0, 0], [1, 0]], **kwargs)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "kwargs", [{"mass_kg": 0.0}, {"disc_area_m2": -1.0}, {"figure_of_merit": 1.5}]
)
def test_bad_power_model(kwargs: dict[str, float]) -> None:
    with pytest.raises(InvalidParameterError):
        QuadrotorPowerModel(**kwargs)


# ------------------------------------------------------------ climb and descent
def test_climb_and_descent_of_a_profile() -> None:
    pts = [[0.0, 0.0], [10.0, 0.0], [10.0, 0.0], [10.0, 20.0], [30.0, 20.0]]
    alt = [2.0, 4.0, 4.0, 3.0, 6.0]  # the repeated vertex goes with its altitude
    model = QuadrotorPowerModel()
    s = flight_summary(pts, altitudes=alt, power_model=model, speed=2.0, max_accel=1.0)
    assert s["ascent_m"] == pytest.approx(2.0 + 3.0)
    assert s["descent_m"] == pytest.approx(1.0)
    assert s["max_climb_gradient"] == pytest.approx(0.2)  # 2 m over 10 m
    assert s["max_descent_gradient"] == pytest.approx(0.05)  # 1 m over 20 m
    # momentum theory: the climb adds at most m g h of ideal work, over the figure of merit
    climb = model.mass_kg * GRAVITY * 5.0 / model.figure_of_merit
    assert s["climb_energy_j"] == pytest.approx(climb)
    flat = flight_summary(pts, power_model=model, speed=2.0, max_accel=1.0)
    assert s["energy_j"] == pytest.approx(flat["energy_j"] + climb)
    assert s["time_s"] == flat["time_s"]  # the speeds are horizontal
    assert (flat["ascent_m"], flat["max_climb_gradient"], flat["climb_energy_j"]) == (0, 0, 0)
    # the fastest vertical speed: a gradient times the peak speed of its leg
    assert 0 < s["max_vertical_speed_mps"] <= 2.0 * 0.2 + 1e-12


def test_climb_energy_bounds_the_momentum_theory_power() -> None:
    """Leishman Eq. 2.39: P_c/P_h = Vc/(2 v_h) + sqrt((Vc/(2 v_h))^2 + 1); the extra
    ideal energy of climbing h at any constant rate is below T h."""
    model = QuadrotorPowerModel()
    thrust = model.mass_kg * GRAVITY
    v_h = math.sqrt(thrust / (2 * model.air_density_kg_m3 * model.disc_area_m2))
    p_h = thrust * v_h  # ideal hover power
    h = 7.0
    for rate in (0.05, 0.5, 3.0, 20.0):
        x = rate / (2 * v_h)
        extra = p_h * (x + math.sqrt(x * x + 1) - 1) * (h / rate)
        assert extra <= thrust * h
        assert model.climb_energy_j(h) == pytest.approx(thrust * h / model.figure_of_merit)


def test_a_climb_only_descends_zero_metres() -> None:
    s = flight_summary([[0, 0], [5, 0], [9, 0]], altitudes=[0.0, 1.0, 3.0])
    assert (s["ascent_m"], s["descent_m"], s["max_descent_gradient"]) == (3.0, 0.0, 0.0)
    assert math.copysign(1.0, s["descent_m"]) == 1.0  # not -0.0 in the JSON


def test_altitudes_must_match_the_vertices() -> None:
    with pytest.raises(InvalidParameterError, match="one per vertex"):
        flight_summary([[0, 0], [1, 0]], altitudes=[1.0])
    with pytest.raises(InvalidParameterError, match="finite"):
        flight_summary([[0, 0], [1, 0]], altitudes=[1.0, float("nan")])
