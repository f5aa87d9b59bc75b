"""Maps as ``.npy`` arrays: a 2D array, ``True`` or non-zero is an obstacle.

The header is read and checked against the file's size before the array is.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.errors import (
    ForestnavError,
    MapFormatError,
)
from forestnav.fileio import atomic_write
from forestnav.limits import check_allocation, format_bytes
from forestnav.maps.formats._read import (
    _check_resolution,
    _first_line,
    _read_bytes,
    _read_head,
    _refuse_other_format,
)
from forestnav.maps.grid import GridMap


# ------------------------------------------------------------------------- npy
def read_npy(path: str | os.PathLike[str], *, resolution: float = 1.0) -> GridMap:
    """Read a 2D boolean or numeric ``.npy`` array; non-zero is an obstacle.

    The header is read first: the declared shape and dtype must describe a
    non-empty 2D boolean, integer or float array that the file holds in full
    and that fits in the memory limit. Object (pickled), structured, complex
    and text arrays are refused; so are NaN and infinite values.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.npy"
    >>> np.save(f, np.array([[0, 3], [0, 0]], np.int16))
    >>> read_npy(f).occupancy.tolist()
    [[False, True], [False, False]]
    """
    p = Path(path)
    res = _check_resolution(resolution)
    head, size = _read_head(p, _NPY_HEAD, ".npy file")
    if not head.startswith(b"\x93NUMPY"):
        _refuse_other_format(p, head, "npy")
        raise MapFormatError(f"{p}: not a .npy file (no \\x93NUMPY magic)")
    shape, fortran, dtype, offset = _npy_header(p, head)
    if dtype.hasobject:
        raise MapFormatError(
            f"{p}: array of dtype object needs pickle to load, which is refused; save a "
            "boolean or numeric array"
        )
    if dtype.fields is not None or dtype.subdtype is not None:
        raise MapFormatError(f"{p}: structured dtype {dtype} refused; save a plain 2D array")
    if dtype.kind not in "biuf":
        raise MapFormatError(f"{p}: expected a boolean, integer or float array, got dtype {dtype}")
    if len(shape) != 2:
        raise MapFormatError(f"{p}: expected a 2D array, got shape {shape}")
    h, w = shape
    if h <= 0 or w <= 0:  # numpy's header reader lets a negative size through
        raise MapFormatError(f"{p}: the array is empty or has a negative size, shape {shape}")
    nbytes = h * w * dtype.itemsize
    if offset + nbytes > size:
        raise MapFormatError(
            f"{p}: header declares a {h}x{w} {dtype} array ({format_bytes(nbytes)}) but the "
            f"file holds {format_bytes(max(size - offset, 0))} after it; the file is truncated"
        )
    check_allocation(
        offset + nbytes + 3.0 * h * w, f"the {h}x{w} {dtype} array of {p}", hint="use a smaller map"
    )
    data = _read_bytes(p, what=".npy file")
    if len(data) < offset + nbytes:
        raise MapFormatError(f"{p}: the file shrank while it was read")
    arr = np.frombuffer(data, dtype, h * w, offset).reshape(shape, order="F" if fortran else "C")
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise MapFormatError(f"{p}: array contains NaN or infinite values")
    return GridMap(arr != 0, res, meta={"source": str(p), "format": "npy"})


#: the magic, version and length fields plus numpy's largest header it reads safely
_NPY_HEAD = 12 + 10000


def _npy_header(p: Path, head: bytes) -> tuple[tuple[int, ...], bool, np.dtype[Any], int]:
    """``(shape, fortran_order, dtype, data offset)`` from a .npy header (versions 1 and 2)."""
    fh = io.BytesIO(head)
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(fh)
        else:
            raise MapFormatError(
                f"{p}: .npy format version {version[0]}.{version[1]} is not supported "
                "(1.0 and 2.0 are; 3.0 only adds unicode field names)"
            )
    except ForestnavError:
        raise
    except Exception as exc:  # numpy's header parser fed hostile bytes (even tokenize errors)
        raise MapFormatError(f"{p}: malformed .npy header ({_first_line(exc)})") from None
    return tuple(int(n) for n in shape), bool(fortran), np.dtype(dtype), fh.tell()


def save_npy(grid: GridMap, path: str | os.PathLike[str]) -> None:
    """Write the occupancy as a boolean ``.npy`` array."""
    with atomic_write(path, "wb") as fh:
        np.save(fh, grid.occupancy)
