"""Text clouds (``.xyz``, ``.txt``, ``.csv``, ``.asc``, ``.pts``).

One point a row, the first three columns x y z, separated by whitespace, ``,`` or
``;``. A header row (``x,y,z,intensity,classification``, CloudCompare's
``//X,Y,Z``) names the columns; a first row holding a single integer (Leica
``.pts``) is skipped.
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path

import numpy as np

from forestnav.errors import PointCloudError
from forestnav.fileio import atomic_write
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats._common import (
    _CLASS_NAMES,
    _INTENSITY_NAMES,
    _from_columns,
    _no_points,
    _read_bytes,
)

__all__ = ["read_xyz", "write_xyz"]

_NUM = re.compile(r"^[\s,;]*[-+]?(\d|\.\d|nan|inf)", re.IGNORECASE)


def read_xyz(path: str | os.PathLike[str]) -> PointCloud:
    """Read a text cloud: x y z per row, then optional columns.

    Columns are named by a header row (``x y z intensity classification`` in any
    case, CloudCompare's ``//X,Y,Z,...``); without a header the columns after z
    are ignored. Rows starting with ``#`` are comments.
    """
    p = Path(path)
    text = _read_bytes(p).decode("latin-1")
    lines = [
        ln
        # CR LF (Windows), LF and a lone CR (classic Mac OS) all end a row
        for ln in text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not lines:
        raise _no_points(p)
    names: list[str] | None = None
    first = lines[0].strip()
    if not _NUM.match(first):
        names = [
            t.strip().lstrip("/").lower() for t in re.split(r"[\s,;]+", first) if t.strip("/ ")
        ]
        lines = lines[1:]
    elif re.fullmatch(r"\d+", first):  # Leica .pts: the first row is the point count
        lines = lines[1:]
    if not lines:
        raise _no_points(p)
    delim: str | None = None
    for d in (",", ";"):
        if d in lines[0]:
            delim = d
            break
    ncol = len(lines[0].split(delim))
    if ncol < 3:
        raise PointCloudError(
            f"{p}: text cloud rows need at least 3 columns (x y z), the first has {ncol}"
        )
    want = [0, 1, 2]
    colnames = ["x", "y", "z"]
    if names is not None:
        if not {"x", "y", "z"} <= set(names):
            raise PointCloudError(
                f"{p}: text header must name x, y and z columns, got {', '.join(names)}"
            )
        want = [names.index(k) for k in ("x", "y", "z")]
        for group in (_INTENSITY_NAMES, _CLASS_NAMES):
            hit = next((names.index(k) for k in group if k in names), None)
            if hit is not None and hit < ncol:
                want.append(hit)
                colnames.append(group[0])
    try:
        table = np.loadtxt(lines, dtype=np.float64, delimiter=delim, usecols=want, ndmin=2)
    except (ValueError, IndexError) as exc:
        raise PointCloudError(
            f"{p}: malformed row in text cloud ({str(exc).splitlines()[0]})"
        ) from None
    return _from_columns({k: table[:, j] for j, k in enumerate(colnames)}, p)


def write_xyz(cloud: PointCloud, path: str | os.PathLike[str], *, delimiter: str = " ") -> None:
    """Write a text cloud with a header row ``x y z [intensity] [classification]``."""
    cols = [cloud.xyz[:, 0], cloud.xyz[:, 1], cloud.xyz[:, 2]]
    names = ["x", "y", "z"]
    fmts = ["%.6f"] * 3
    if cloud.intensity is not None:
        cols.append(np.asarray(cloud.intensity, dtype=np.float64))
        names.append("intensity")
        fmts.append("%.9g")
    if cloud.classification is not None:
        cols.append(cloud.classification.astype(np.float64))
        names.append("classification")
        fmts.append("%d")
    out = io.StringIO()
    np.savetxt(
        out,
        np.column_stack(cols),
        fmt=fmts,
        delimiter=delimiter,
        header=delimiter.join(names),
        comments="",
    )
    with atomic_write(path, "w") as fh:
        fh.write(out.getvalue())
