"""Input checks shared by the export modules: positive numbers, bands and ``(N, 2)`` paths.

Errors name the field (``altitude_m``), and carry it as ``field``, so the CLI
can speak of its option (``--altitude``) instead.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.geometry import as_points

__all__ = ["bounded", "parse_band", "points", "positive"]


def positive(
    name: str, value: Any, unit: str = "", *, allow_zero: bool = False, allow_inf: bool = False
) -> float:
    """``value`` as a float that is > 0 (>= 0 with ``allow_zero``; ``inf`` only with ``allow_inf``).

    Raises
    ------
    InvalidParameterError
        One line naming ``name`` (a field such as ``altitude_m``) and ``unit``.
    """
    of_unit = f" of {unit}" if unit else ""
    in_unit = f" {unit}" if unit else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{name} must be a number{of_unit}, got {value!r}", field=name
        ) from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidParameterError(
            f"{name} must be a finite number {bound}{in_unit}, got {value!r}", field=name
        )
    return v


def bounded(
    name: str, value: Any, lo: float, hi: float, unit: str = "", *, lo_open: bool = True
) -> float:
    """``value`` as a float within ``(lo, hi]`` (``[lo, hi]`` when ``lo_open`` is false).

    The sane range of an export number: a value outside it (``--altitude 1e308``)
    is a typo, not a mission.

    Raises
    ------
    InvalidParameterError
        One line naming ``name``, the range and ``unit``.

    Examples
    --------
    >>> bounded("speed_mps", "2.5", 0.0, 30.0, "m/s")
    2.5
    >>> bounded("speed_mps", 1e308, 0.0, 30.0, "m/s")
    Traceback (most recent call last):
    ...
    forestnav.errors.InvalidParameterError: speed_mps must be within (0, 30] m/s, got 1e+308
    """
    in_unit = f" {unit}" if unit else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{name} must be a number{in_unit}, got {value!r}", field=name
        ) from None
    low_ok = v > lo if lo_open else v >= lo
    if not (math.isfinite(v) and low_ok and v <= hi):
        left = "(" if lo_open else "["
        raise InvalidParameterError(
            f"{name} must be within {left}{lo:g}, {hi:g}]{in_unit}, got {value!r}", field=name
        )
    return v


def points(value: ArrayLike, what: str, unit: str) -> NDArray[np.float64]:
    """``value`` as a finite ``(N, 2)`` float array with ``N >= 1`` (``what``: for messages)."""
    return as_points(value, 2, what=what, unit=unit)


def parse_band(
    value: Any, where: str, error: type[ForestnavError], field: str | None = None
) -> tuple[float, float]:
    """``value`` as a band ``(lo, hi)``, finite and ``lo < hi``; else ``error`` naming ``where``.

    >>> parse_band([1, 3], "height_band_m", InvalidParameterError)
    (1.0, 3.0)
    """
    typed = isinstance(value, list | tuple) and all(isinstance(v, str) for v in value)
    got = ":".join(value) if typed else repr(value)  # the command line's LO:HI as typed
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise error(f"{where} must be two numbers [LO, HI], got {got}", field=field) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise error(f"{where} must be two finite numbers LO < HI, got {got}", field=field)
    return (lo, hi)
