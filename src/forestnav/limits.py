"""Hard limits: memory budgets checked *before* a large allocation is made.

A typo in a command (``--cell 0.001`` instead of ``0.1``) must cost a one-line
error in milliseconds, not minutes of swapping. Every place that allocates in
proportion to a user-controlled size (a grid, a voxel array, a raster, a
header-declared count, a waypoint list) estimates the bytes first and calls
:func:`check_allocation`, which raises :class:`~forestnav.errors.ResourceLimitError`
above the limit, naming what drives the size and what would fit.

The limit is, in order: the value given to :func:`set_memory_limit` (the CLI's
``--max-memory``), the environment variable ``FORESTNAV_MAX_MEMORY`` (bytes, or
a size such as ``8G``), or half of the memory available when the limit is first
read (``MemAvailable`` of ``/proc/meminfo``; 4 GiB where that cannot be read).
"""

from __future__ import annotations

import math
import os
import re

from forestnav.errors import InvalidParameterError, ResourceLimitError

__all__ = [
    "DEFAULT_FRACTION",
    "MAX_COORDINATE",
    "available_memory",
    "check_allocation",
    "check_planner_memory",
    "format_bytes",
    "memory_limit",
    "parse_size",
    "set_memory_limit",
]

#: Largest absolute coordinate a cloud or a map may hold (a million kilometres): far beyond
#: any Earth-bound frame (ECEF reaches 6.4e6 m), and small enough that every
#: extent, square and voxel index computed from it stays finite and exact.
MAX_COORDINATE = 1e9

#: share of the available memory that one run may allocate by default
DEFAULT_FRACTION = 0.5
_FALLBACK_AVAILABLE = 4 << 30
_limit: int | None = None

_UNITS = {"": 1, "B": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def parse_size(text: str | int | float, what: str = "--max-memory") -> int:
    """A byte count from ``"512M"``, ``"8G"``, ``"1.5T"`` or a plain number of bytes.

    Examples
    --------
    >>> parse_size("8G"), parse_size("512m"), parse_size(1000)
    (8589934592, 536870912, 1000)
    """
    if isinstance(text, int | float) and not isinstance(text, bool):
        value, unit = float(text), ""
    else:
        m = re.fullmatch(
            r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([KMGTB]?)i?B?\s*", str(text), re.I
        )
        if m is None:
            raise InvalidParameterError(
                f"{what} must be a size such as 512M, 8G or a number of bytes, got {text!r}"
            )
        value, unit = float(m.group(1)), m.group(2).upper()
    nbytes = value * _UNITS[unit]
    if not math.isfinite(nbytes) or nbytes < 1 or nbytes > 1 << 62:
        raise InvalidParameterError(f"{what} must be between 1 byte and 4 EiB, got {text!r}")
    return int(nbytes)


def format_bytes(n: float) -> str:
    """A byte count for messages: ``1.5 GiB``, ``300 MiB``, ``12 KiB``, ``10 B``.

    >>> format_bytes(3 << 30), format_bytes(1536), format_bytes(10)
    ('3.0 GiB', '1.5 KiB', '10 B')
    """
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} B"


def available_memory() -> int:
    """Bytes of memory available now (``MemAvailable``), or 4 GiB when it cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return _FALLBACK_AVAILABLE


def set_memory_limit(nbytes: int | str | None) -> None:
    """Set the limit for this process (``None``: back to the default rule)."""
    global _limit
    _limit = None if nbytes is None else parse_size(nbytes)


def memory_limit() -> int:
    """The current limit in bytes (see the module docstring)."""
    global _limit
    if _limit is None:
        env = os.environ.get("FORESTNAV_MAX_MEMORY")
        if env:
            _limit = parse_size(env, "FORESTNAV_MAX_MEMORY")
        else:
            _limit = int(DEFAULT_FRACTION * available_memory())
    return _limit


def check_allocation(nbytes: float, what: str, *, hint: str = "") -> None:
    """Raise :class:`ResourceLimitError` when ``nbytes`` exceed :func:`memory_limit`.

    Parameters
    ----------
    nbytes
        Estimated bytes of the allocation (peak, including temporaries).
    what
        What would be allocated, with the option that drives its size, e.g.
        ``"a 30000x30000 grid (--grid)"``.
    hint
        What would fit, e.g. ``"use --cell 0.05 or larger"``.

    Examples
    --------
    >>> check_allocation(1024, "a small grid")
    >>> set_memory_limit(1 << 20)
    >>> try:
    ...     check_allocation(8 << 20, "a grid (--cell)", hint="use --cell 0.2 or larger")
    ... except ResourceLimitError as exc:
    ...     print(str(exc).replace(": ", ":\\n  "))
    a grid (--cell) would need 8.0 MiB, more than the memory limit of 1.0 MiB:
      use --cell 0.2 or larger, or raise the limit with --max-memory
    >>> set_memory_limit(None)
    """
    if not math.isfinite(nbytes) or nbytes > memory_limit():
        need = "an unbounded amount" if not math.isfinite(nbytes) else format_bytes(nbytes)
        tail = f": {hint}, or raise" if hint else "; raise"
        raise ResourceLimitError(
            f"{what} would need {need}, more than the memory limit of "
            f"{format_bytes(memory_limit())}{tail} the limit with --max-memory"
        )


def check_planner_memory(nbytes: float, planner: str, shape: tuple[int, ...]) -> None:
    """:func:`check_allocation` for a planner's arrays on a map of ``shape`` (rows, cols)."""
    if nbytes <= memory_limit():  # the common case: no message to format
        return
    size = "x".join(str(v) for v in reversed(shape))
    check_allocation(
        nbytes,
        f"{planner} on the {size} map",
        hint="plan on a coarser or cropped map (forestnav ingest --cell or --bounds)",
    )
