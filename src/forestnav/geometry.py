"""Polyline geometry, written once for paths in any dimension.

A path is an ``(N, D)`` float array of points (``D = 2`` for grid cells
``(x, y)``, ``D = 3`` for voxels ``(x, y, z)``), in flight order. Metrics,
pruning, smoothing and the exporters all call these functions, so a length, a
heading change or a resampling means the same thing everywhere.

Conventions
-----------
* *Repeated points* are consecutive points that differ by at most ``1e-12``
  in every coordinate (:data:`REPEAT_TOL`); :func:`dedupe` drops them.
* The *heading change* at an interior vertex is the unsigned angle in
  ``[0, pi]`` between the incoming and the outgoing segment. In 2D it is
  ``|atan2(cross, dot)|``; in higher dimensions ``atan2(|a x b|, a . b)`` with
  ``|a x b|`` from the Lagrange identity.
* :func:`resample` keeps every vertex and splits each segment into
  ``max(1, ceil(length / spacing))`` equal pieces.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError

__all__ = [
    "REPEAT_TOL",
    "TURN_EPS",
    "as_points",
    "climb_angles",
    "corner_indices",
    "dedupe",
    "heading_changes",
    "path_length",
    "point_segment_distance",
    "resample",
    "segment_lengths",
]

#: coordinates closer than this (per axis) count as the same point
REPEAT_TOL = 1e-12
#: a vertex whose heading changes by more than this (rad) is a turning point
TURN_EPS = 1e-6


def as_points(
    path: ArrayLike, dim: int | None = None, *, what: str = "path", unit: str = "cells"
) -> NDArray[np.float64]:
    """``path`` as a finite ``(N, D)`` float array with ``N >= 1``.

    A flat sequence of ``dim`` numbers (2 when ``dim`` is ``None``) is one
    point; otherwise the input must be 2D, with ``dim`` columns when given.

    Raises
    ------
    InvalidParameterError
        Not numeric, the wrong shape, no points, or NaN / infinite coordinates.

    Examples
    --------
    >>> as_points([[0, 0], [1, 2]]).tolist()
    [[0.0, 0.0], [1.0, 2.0]]
    >>> as_points([1, 2, 3], dim=3).shape
    (1, 3)
    """
    try:
        p = np.asarray(path, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{what} must be an array of {unit}") from None
    if p.ndim == 1 and p.size == (dim or 2):
        p = p.reshape(1, -1)
    if p.ndim != 2 or p.shape[0] < 1 or (dim is not None and p.shape[1] != dim):
        want = f"(N, {dim})" if dim is not None else "(N, D)"
        raise InvalidParameterError(
            f"{what} must be an {want} array of {unit}, got shape {p.shape}"
        )
    if not np.isfinite(p).all():
        raise InvalidParameterError(f"{what} contains NaN or infinite coordinates")
    return p


def _pts(path: ArrayLike) -> NDArray[np.float64]:
    """A path as a C-contiguous float ``(N, D)`` array without validation (internal callers)."""
    p = np.asarray(path, dtype=np.float64)
    return np.ascontiguousarray(p.reshape(-1, 2) if p.ndim < 2 else p)


def dedupe(path: ArrayLike, tol: float = REPEAT_TOL) -> NDArray[np.float64]:
    """Drop consecutive repeated points (within ``tol`` per coordinate).

    >>> dedupe([[0, 0], [0, 0], [1, 0], [1, 1e-13]]).tolist()
    [[0.0, 0.0], [1.0, 0.0]]
    """
    p = _pts(path)
    if p.shape[0] < 2:
        return p.copy()
    return _dedupe(p, float(tol))


@nb.njit(cache=True)
def _dedupe(p: NDArray[np.float64], tol: float) -> NDArray[np.float64]:
    """:func:`dedupe` in one compiled pass: a point is kept when any coordinate moved > tol."""
    n, dim = p.shape
    out = np.empty((n, dim), np.float64)
    out[0] = p[0]
    k = 1
    for i in range(1, n):
        moved = False
        for c in range(dim):
            if abs(p[i, c] - p[i - 1, c]) > tol:
                moved = True
                break
        if moved:
            out[k] = p[i]
            k += 1
    return out[:k].copy()


def segment_lengths(path: ArrayLike) -> NDArray[np.float64]:
    """Euclidean length of each segment, ``(N - 1,)``.

    >>> segment_lengths([[0, 0], [3, 4], [3, 4]]).tolist()
    [5.0, 0.0]
    """
    p = _pts(path)
    d = np.diff(p, axis=0)
    if p.shape[1] == 2:
        return np.hypot(d[:, 0], d[:, 1])
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def path_length(path: ArrayLike) -> float:
    """Polyline length (sum of segment lengths; 0 for fewer than two points).

    >>> path_length([[0, 0], [3, 4], [3, 5]]), path_length([[0, 0, 0], [1, 2, 2]])
    (6.0, 3.0)
    """
    p = _pts(path)
    if p.shape[0] < 2:
        return 0.0
    return float(segment_lengths(p).sum())


def _turn_angles(d0: NDArray[np.float64], d1: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unsigned angles between the rows of ``d0`` and ``d1`` (segment vectors)."""
    dot = np.einsum("ij,ij->i", d0, d1)
    if d0.shape[1] == 2:
        cross = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]
        return np.abs(np.arctan2(cross, dot))
    n0 = np.einsum("ij,ij->i", d0, d0)
    n1 = np.einsum("ij,ij->i", d1, d1)
    cross = np.sqrt(np.maximum(n0 * n1 - dot * dot, 0.0))
    return np.arctan2(cross, dot)


def heading_changes(path: ArrayLike) -> NDArray[np.float64]:
    """Unsigned heading change (rad, in ``[0, pi]``) at each interior vertex, repeats dropped.

    >>> np.degrees(heading_changes([[0, 0], [1, 0], [1, 0], [1, 1]])).round(6).tolist()
    [90.0]
    """
    p = dedupe(path)
    if p.shape[0] < 3:
        return np.zeros(0)
    d = np.diff(p, axis=0)
    return _turn_angles(d[:-1], d[1:])


def climb_angles(path: ArrayLike) -> NDArray[np.float64]:
    """Climb angle (rad, in ``[0, pi/2]``) of each segment of an ``(N, D)`` path, repeats dropped.

    The last coordinate is up: a segment ``d`` climbs (or descends) at
    ``atan(|d_up| / |d_horizontal|)``, 90 degrees for a vertical one.

    >>> np.degrees(climb_angles([[0, 0, 0], [1, 0, 1], [1, 0, 1], [3, 0, 1]])).round(6).tolist()
    [45.0, 0.0]
    """
    p = dedupe(path)
    if p.shape[0] < 2:
        return np.zeros(0)
    d = np.diff(p, axis=0)
    horizontal = np.sqrt(np.einsum("ij,ij->i", d[:, :-1], d[:, :-1]))
    return np.arctan2(np.abs(d[:, -1]), horizontal)


def corner_indices(path: ArrayLike, eps: float) -> NDArray[np.int64]:
    """Indices of the endpoints and of the vertices whose heading changes by more than ``eps``.

    A vertex beside a zero-length segment is not a corner (the indices refer to
    ``path`` as given, repeats included).

    >>> corner_indices([[0, 0], [1, 0], [2, 0], [2, 1]], 1e-6).tolist()
    [0, 2, 3]
    """
    return _corners(_pts(path), float(eps))


@nb.njit(cache=True)
def _corners(p: NDArray[np.float64], eps: float) -> NDArray[np.int64]:
    """:func:`corner_indices` in one compiled pass (the angle as :func:`_turn_angles` has it)."""
    n, dim = p.shape
    out = np.empty(max(n, 0), np.int64)
    if n <= 2:
        for i in range(n):
            out[i] = i
        return out
    k = 1
    out[0] = 0
    for i in range(1, n - 1):
        dot = 0.0
        a0 = 0.0
        a1 = 0.0
        n0 = 0.0
        n1 = 0.0
        for c in range(dim):
            u = p[i, c] - p[i - 1, c]
            v = p[i + 1, c] - p[i, c]
            dot += u * v
            a0 += abs(u)
            a1 += abs(v)
            n0 += u * u
            n1 += v * v
        if a0 == 0.0 or a1 == 0.0:
            continue  # beside a zero-length segment: not a corner
        if dim == 2:
            ux = p[i, 0] - p[i - 1, 0]
            uy = p[i, 1] - p[i - 1, 1]
            vx = p[i + 1, 0] - p[i, 0]
            vy = p[i + 1, 1] - p[i, 1]
            ang = abs(math.atan2(ux * vy - uy * vx, dot))
        else:
            ang = math.atan2(math.sqrt(max(n0 * n1 - dot * dot, 0.0)), dot)
        if ang > eps:
            out[k] = i
            k += 1
    out[k] = n - 1
    return out[: k + 1].copy()


def resample(path: ArrayLike, spacing: float) -> NDArray[np.float64]:
    """Points along the polyline at most ``spacing`` apart, every vertex kept.

    Each segment of length ``l`` is split into ``max(1, ceil(l / spacing))``
    equal pieces; repeated points stay (a zero-length segment adds its end).

    >>> resample([[0, 0], [0, 0], [3, 0]], 1.0).tolist()
    [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]
    """
    p = _pts(path)
    if not (spacing > 0):
        raise InvalidParameterError(f"resampling spacing must be > 0, got {spacing}")
    if p.shape[0] < 2:
        return p.copy()
    if not math.isfinite(spacing):
        return p.copy()
    pieces = np.maximum(np.ceil(segment_lengths(p) / spacing), 1).astype(np.int64)
    out = [p[:1]]
    for a, b, k in zip(p[:-1], p[1:], pieces, strict=True):
        t = np.arange(1, k + 1, dtype=np.float64)[:, None] / k
        out.append(a + t * (b - a))
    return np.concatenate(out)


@nb.njit(cache=True)
def point_segment_distance(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> float:
    """Distance from point ``p`` to the closed segment ``ab`` (2D, compiled)."""
    dx = bx - ax
    dy = by - ay
    ll = dx * dx + dy * dy
    t = 0.0
    if ll > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / ll
        t = min(max(t, 0.0), 1.0)
    ex = ax + t * dx - px
    ey = ay + t * dy - py
    return math.sqrt(ex * ex + ey * ey)
