"""PCD (PCL, ``DATA ascii``, ``binary`` and ``binary_compressed``).

Fields ``x y z`` and optionally ``intensity`` and ``label`` / ``classification``;
``binary_compressed`` payloads are LZF (:mod:`forestnav.pointcloud.formats._lzf`).
Written with float32 coordinates by default (what PCL's ``PointXYZ`` and Open3D
read), relative to an offset for georeferenced clouds that the header records
as ``# forestnav offset X Y Z`` and the reader adds back.
"""

from __future__ import annotations

import io
import math
import os
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from forestnav.errors import PointCloudError
from forestnav.fileio import atomic_write
from forestnav.limits import check_allocation
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats._common import (
    _check_count,
    _from_columns,
    _no_points,
    _read_bytes,
)
from forestnav.pointcloud.formats._lzf import lzf_compress, lzf_decompress

__all__ = ["OFFSET_THRESHOLD", "pcd_offset", "read_pcd", "write_pcd"]


def _lzf_decompress(src: bytes, out_len: int, p: Path) -> bytes:
    """Decompress an LZF block (the ``binary_compressed`` PCD payload)."""

    arr = np.frombuffer(src, dtype=np.uint8)
    out = np.empty(out_len, dtype=np.uint8)
    got = int(lzf_decompress(arr, out))
    if got != out_len:
        raise PointCloudError(f"{p}: compressed PCD data is corrupt or truncated")
    return out.tobytes()


#: LZF expands at most 264 bytes from a 2-byte back-reference (ratio 132).
_LZF_MAX_RATIO = 133


def read_pcd(path: str | os.PathLike[str]) -> PointCloud:
    """Read a PCL ``.pcd`` file (``DATA ascii``, ``binary`` or ``binary_compressed``)."""
    p = Path(path)
    data = _read_bytes(p)
    m = re.search(rb"(?m)^DATA[ \t]+(\w+)[ \t]*\r?\n", data[: 1 << 20])
    if m is None:
        raise PointCloudError(f"{p}: not a PCD file (no DATA line in the header)")
    header: dict[str, list[str]] = {}
    for line in data[: m.start()].decode("latin-1").replace("\r", "").split("\n"):
        tok = line.split()
        if tok and not tok[0].startswith("#"):
            header[tok[0].upper()] = tok[1:]
    mode = m.group(1).decode("latin-1").lower()
    body = m.end()
    if "FIELDS" not in header or not header["FIELDS"]:
        raise PointCloudError(f"{p}: malformed PCD header (no FIELDS line)")
    names = [f.lower() for f in header["FIELDS"]]
    sizes = [
        _check_count(v, "PCD SIZE", p, minimum=1) for v in header.get("SIZE", ["4"] * len(names))
    ]
    types = [t.upper() for t in header.get("TYPE", ["F"] * len(names))]
    counts = [
        _check_count(v, "PCD COUNT", p, minimum=1) for v in header.get("COUNT", ["1"] * len(names))
    ]
    n = None
    if header.get("WIDTH") or header.get("HEIGHT"):
        width = _check_count((header.get("WIDTH") or ["1"])[0], "PCD WIDTH", p)
        height = _check_count((header.get("HEIGHT") or ["1"])[0], "PCD HEIGHT", p)
        n = width * height
    if header.get("POINTS"):
        points = _check_count(header["POINTS"][0], "PCD POINTS", p)
        if n is not None and points != n:
            raise PointCloudError(
                f"{p}: PCD POINTS {points} differs from WIDTH x HEIGHT = {n}; the header is corrupt"
            )
        n = points
    if n is None:
        raise PointCloudError(f"{p}: malformed PCD header (no POINTS or WIDTH)")
    if not (len(names) == len(sizes) == len(types) == len(counts)):
        raise PointCloudError(f"{p}: PCD header FIELDS, SIZE, TYPE and COUNT differ in length")
    if not {"x", "y", "z"} <= set(names):
        raise PointCloudError(f"{p}: PCD file needs x, y and z fields, has {', '.join(names)}")
    if n == 0:
        raise _no_points(p)
    # bound the declared layout by the file before any dtype or array is built
    record = sum(size * count for size, count in zip(sizes, counts, strict=True))
    if mode == "ascii":
        record = sum(counts)  # at least one character per value
    if record > len(data):
        raise PointCloudError(
            f"{p}: a PCD point of {record} bytes (SIZE x COUNT) does not fit in the "
            f"{len(data)}-byte file; the header is corrupt"
        )
    try:
        codes = [
            {"F": "f", "I": "i", "U": "u"}[t] + str(s) for t, s in zip(types, sizes, strict=True)
        ]
        for c in codes:
            np.dtype(c)
    except (KeyError, TypeError):
        raise PointCloudError(
            f"{p}: unsupported PCD TYPE/SIZE combination {types} {sizes}"
        ) from None
    # Unique names for the structured dtype: PCL pads with repeated "_" fields.
    keys = [f"{name}#{j}" for j, name in enumerate(names)]
    first = {name: keys[j] for j, name in reversed(list(enumerate(names)))}
    cols: dict[str, NDArray[Any]] = {}
    if mode == "ascii":
        # every row takes at least two bytes: bound the promised count by the file size
        if n > len(data) - body:
            raise PointCloudError(
                f"{p}: PCD promises {n} points in {len(data) - body} bytes; the file is truncated"
            )
        text = data[body:].decode("latin-1").splitlines()
        rows = [r for r in text if r.strip()][:n]
        if len(rows) < n:
            raise PointCloudError(
                f"{p}: PCD promises {n} points but has {len(rows)} rows; the file is truncated"
            )
        try:
            table = np.loadtxt(rows, dtype=np.float64, ndmin=2)
        except ValueError as exc:
            raise PointCloudError(
                f"{p}: malformed PCD data row ({str(exc).splitlines()[0]})"
            ) from None
        if table.shape[0] != n or table.shape[1] < sum(counts):
            raise PointCloudError(
                f"{p}: PCD rows have {table.shape[1]} values, header needs {sum(counts)}"
            )
        starts = np.cumsum([0, *counts])
        for j, key in enumerate(keys):
            cols[key] = table[:, starts[j]]
    elif mode in {"binary", "binary_compressed"}:
        dt = np.dtype([(k, "<" + c, (cnt,)) for k, c, cnt in zip(keys, codes, counts, strict=True)])
        if mode == "binary":
            if len(data) - body < n * dt.itemsize:
                have = max(0, (len(data) - body) // dt.itemsize)
                raise PointCloudError(
                    f"{p}: PCD promises {n} points but holds {have}; the file is truncated"
                )
            rec = np.frombuffer(data, dtype=dt, count=n, offset=body)
            for key in keys:
                cols[key] = rec[key][:, 0]
        else:
            if len(data) - body < 8:
                raise PointCloudError(f"{p}: compressed PCD data is missing; the file is truncated")
            csize, usize = (int(v) for v in np.frombuffer(data, "<u4", 2, body))
            if usize > _LZF_MAX_RATIO * csize + 64:
                raise PointCloudError(
                    f"{p}: compressed PCD claims {usize} bytes from {csize}, more than LZF can"
                    " expand; the file is corrupt"
                )
            if usize != n * dt.itemsize:
                raise PointCloudError(
                    f"{p}: compressed PCD holds {usize} bytes, header needs {n * dt.itemsize}"
                )
            if len(data) - body - 8 < csize:
                raise PointCloudError(f"{p}: compressed PCD data is truncated")

            check_allocation(
                2.0 * usize, f"decompressing {usize} bytes of {p.name}", hint="use a smaller cloud"
            )
            raw = _lzf_decompress(data[body + 8 : body + 8 + csize], usize, p)
            # binary_compressed stores the fields one after another (structure of arrays).
            off = 0
            for key, c, cnt in zip(keys, codes, counts, strict=True):
                fdt = np.dtype("<" + c)
                cols[key] = np.frombuffer(raw, fdt, n * cnt, off).reshape(n, cnt)[:, 0]
                off += n * cnt * fdt.itemsize
    else:
        raise PointCloudError(
            f"{p}: unknown PCD DATA mode {mode!r} (ascii, binary or binary_compressed)"
        )
    cloud_cols = {name: cols[key] for name, key in first.items()}
    m_off = _OFFSET_COMMENT.search(data[: m.start()])
    if m_off is not None:
        try:
            shift = [float(v) for v in m_off.groups()]
        except ValueError:
            raise PointCloudError(
                f"{p}: malformed forestnav offset comment in the header"
            ) from None
        if not all(math.isfinite(v) for v in shift):
            raise PointCloudError(f"{p}: the forestnav offset in the header is not finite")
        for k, name in enumerate(("x", "y", "z")):
            cloud_cols[name] = np.asarray(cloud_cols[name], dtype=np.float64) + shift[k]
    return _from_columns(cloud_cols, p)


#: A coordinate above this magnitude gets an offset in a float32 PCD: float32
#: keeps about 1 mm up to 8 km (2**23 steps of 1 mm) and 0.06 m at 500 km.
OFFSET_THRESHOLD = 10_000.0

_OFFSET_COMMENT = re.compile(rb"(?m)^#[ \t]*forestnav offset[ \t]+(\S+)[ \t]+(\S+)[ \t]+(\S+)")


def pcd_offset(cloud: PointCloud) -> tuple[float, float, float]:
    """The offset a float32 PCD of ``cloud`` is written relative to.

    Per axis: 0 when every coordinate lies within ``OFFSET_THRESHOLD``, else the
    cloud's centre rounded to the kilometre (a georeferenced cloud in UTM:
    ``(481000, 3813000, 0)``), as CloudCompare's global shift does.

    Examples
    --------
    >>> import numpy as np
    >>> pcd_offset(PointCloud(np.array([[481260.0, 3812921.0, 30.0]])))
    (481000.0, 3813000.0, 0.0)
    """
    if len(cloud) == 0:
        return (0.0, 0.0, 0.0)
    lo = cloud.xyz.min(axis=0)
    hi = cloud.xyz.max(axis=0)
    out = []
    for k in range(3):
        big = max(abs(float(lo[k])), abs(float(hi[k]))) > OFFSET_THRESHOLD
        out.append(
            float(round(0.5 * (float(lo[k]) + float(hi[k])) / 1000.0) * 1000.0) if big else 0.0
        )
    return (out[0], out[1], out[2])


def write_pcd(
    cloud: PointCloud,
    path: str | os.PathLike[str],
    *,
    data: Literal["ascii", "binary", "binary_compressed"] = "binary",
    precision: Literal["float32", "float64"] = "float32",
    offset: tuple[float, float, float] | None = None,
) -> tuple[float, float, float]:
    """Write a PCL ``.pcd`` v0.7 file: ``x y z``, then intensity and label.

    Parameters
    ----------
    cloud
        The cloud.
    path
        Target ``.pcd`` (written to a temporary file and renamed).
    data
        ``ascii``, ``binary`` or ``binary_compressed`` (the fields one after another,
        PCL's layout, LZF-compressed by
        :func:`forestnav.pointcloud.formats._lzf.lzf_compress`).
    precision
        ``float32`` (default): x, y, z as ``SIZE 4 TYPE F``, the type PCL's
        ``pcl::PointXYZ`` and Open3D's reader expect (they read a float64 PCD as
        zeros), relative to ``offset``. ``float64``: ``SIZE 8`` doubles, exact.
    offset
        Subtracted from the coordinates before they are stored; recorded in the
        header as the comment ``# forestnav offset X Y Z``, which :func:`read_pcd`
        adds back (other readers see the shifted cloud, as with CloudCompare's
        global shift). Default: :func:`pcd_offset` for float32, none for float64.

    Returns
    -------
    tuple
        The offset used, ``(0, 0, 0)`` when none.
    """
    if precision not in {"float32", "float64"}:
        raise PointCloudError(f"PCD precision must be float32 or float64, got {precision!r}")
    if offset is None:
        offset = pcd_offset(cloud) if precision == "float32" else (0.0, 0.0, 0.0)
    off = tuple(float(v) for v in offset)
    if len(off) != 3 or not all(math.isfinite(v) for v in off):
        raise PointCloudError(f"PCD offset must be three finite numbers, got {offset!r}")
    n = len(cloud)
    size = 4 if precision == "float32" else 8
    rel = cloud.xyz - np.asarray(off) if any(off) else cloud.xyz
    fields: list[tuple[str, str, int, NDArray[Any]]] = [
        ("x", "F", size, rel[:, 0]),
        ("y", "F", size, rel[:, 1]),
        ("z", "F", size, rel[:, 2]),
    ]
    if cloud.intensity is not None:
        fields.append(("intensity", "F", 4, np.asarray(cloud.intensity)))
    if cloud.classification is not None:
        fields.append(("label", "U", 4, cloud.classification))
    head = [
        "# .PCD v0.7 - Point Cloud Data file format",
        *([f"# forestnav offset {off[0]!r} {off[1]!r} {off[2]!r}"] if any(off) else []),
        "VERSION 0.7",
        "FIELDS " + " ".join(f[0] for f in fields),
        "SIZE " + " ".join(str(f[2]) for f in fields),
        "TYPE " + " ".join(f[1] for f in fields),
        "COUNT " + " ".join("1" for _ in fields),
        f"WIDTH {n}",
        "HEIGHT 1",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {n}",
        f"DATA {data}",
    ]
    out = io.BytesIO()
    out.write(("\n".join(head) + "\n").encode("ascii"))
    codes = ["<" + {"F": "f", "U": "u"}[t] + str(s) for _, t, s, _ in fields]
    if data == "ascii":
        # each column as the type it is declared, so ascii and binary hold the same values
        table = np.column_stack(
            [
                np.asarray(a).astype(c).astype(np.float64)
                for (*_, a), c in zip(fields, codes, strict=True)
            ]
        )
        fmts = ["%.17g" if c == "<f8" else ("%.9g" if c == "<f4" else "%d") for c in codes]
        np.savetxt(out, table, fmt=fmts)
    elif data == "binary":
        rec = np.empty(n, dtype=[(f[0], c) for f, c in zip(fields, codes, strict=True)])
        for name, _, _, arr in fields:
            rec[name] = arr
        out.write(rec.tobytes())
    elif data == "binary_compressed":
        raw = b"".join(
            np.asarray(a).astype(c).tobytes() for (*_, a), c in zip(fields, codes, strict=True)
        )

        comp = lzf_compress(np.frombuffer(raw, np.uint8)).tobytes()
        out.write(np.array([len(comp), len(raw)], dtype="<u4").tobytes())
        out.write(comp)
    else:
        raise PointCloudError(
            f"PCD data mode must be ascii, binary or binary_compressed, got {data!r}"
        )
    with atomic_write(path, "wb") as fh:
        fh.write(out.getvalue())
    return (off[0], off[1], off[2])
