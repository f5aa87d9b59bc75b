"""Metrics: definitions checked on hand-computed paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forestnav import GridMap
from forestnav.metrics import (
    clearances,
    max_curvature,
    min_clearance,
    path_length,
    path_metrics,
    resample,
    total_turning_angle_deg,
    turning_points,
)


def test_length_turns_angle():
    p = [[0, 0], [1, 0], [2, 0], [3, 1], [3, 1], [3, 3]]
    assert path_length(p) == pytest.approx(2 + math.sqrt(2) + 2)
    assert turning_points(p) == 2  # the straight vertex and the repeated point do not count
    assert total_turning_angle_deg(p) == pytest.approx(90.0)


def test_curve_kinks():
    t = np.linspace(0, math.pi / 2, 200)
    arc = np.stack([10 * np.cos(t), 10 * np.sin(t)], axis=1)
    assert turning_points(arc) == 198
    assert turning_points(arc, curve=True) == 0
    # 199 chords of an arc of 90 degrees: heading changes at 198 vertices of 90/199 each
    assert total_turning_angle_deg(arc) == pytest.approx(90.0 * 198 / 199)
    assert max_curvature(arc, resolution=2.0) == pytest.approx(1 / 20.0, rel=1e-3)


def test_clearance_exact():
    occ = np.zeros((5, 5), bool)
    occ[2, 2] = True
    g = GridMap(occ, 0.5)
    # to the obstacle cell's square [1.5, 2.5]^2, not its centre
    assert clearances(g, [[2, 0]]).tolist() == [pytest.approx(0.75)]
    assert clearances(g, [[0.5, 2]])[0] == pytest.approx(0.5)
    assert clearances(g, [[0, 0]])[0] == pytest.approx(0.5 * math.hypot(1.5, 1.5))
    assert clearances(g, [[2.2, 1.6]])[0] == 0.0  # inside the cell
    # the map edge does not count: the nearest obstacle of (0, 4)-(4, 4) is (2, 2)
    assert min_clearance(g, [[0, 4], [4, 4]]) == pytest.approx(0.75)
    assert min_clearance(GridMap(np.zeros((3, 3), bool)), [[0, 0], [2, 2]]) == math.inf
    assert resample([[0, 0], [1, 0]], 0.1).shape[0] == 11


def test_path_metrics_keys():
    g = GridMap(np.zeros((4, 4), bool), 0.25)
    m = path_metrics(g, [[0, 0], [3, 3]])
    assert m["length_m"] == pytest.approx(3 * math.sqrt(2) * 0.25)
    assert {
        "length",
        "length_m",
        "turning_points",
        "total_turning_angle_deg",
        "min_clearance_m",
        "max_curvature_per_m",
    } <= set(m)
