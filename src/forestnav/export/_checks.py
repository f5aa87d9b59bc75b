"""Input checks shared by the export modules: positive numbers and ``(N, 2)`` paths.

Errors name the field (``altitude_m``), and carry it as ``field``, so the CLI
can speak of its option (``--altitude``) instead.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import InvalidParameterError
from forestnav.geometry import as_points

__all__ = ["points", "positive"]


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


def points(value: ArrayLike, what: str, unit: str) -> NDArray[np.float64]:
    """``value`` as a finite ``(N, 2)`` float array with ``N >= 1`` (``what``: for messages)."""
    return as_points(value, 2, what=what, unit=unit)
