"""PCD (PCL, ``DATA ascii``, ``binary`` and ``binary_compressed``).

Fields ``x y z`` and optionally ``intensity`` and ``label`` / ``classification``;
``binary_compressed`` payloads are LZF (:mod:`forestnav.pointcloud.formats._lzf`).
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from forestnav.errors import PointCloudError
from forestnav.fileio import atomic_write
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats._common import (
    _check_count,
    _from_columns,
    _no_points,
    _read_bytes,
)

__all__ = ["read_pcd", "write_pcd"]


def _lzf_decompress(src: bytes, out_len: int, p: Path) -> bytes:
    """Decompress an LZF block (the ``binary_compressed`` PCD payload)."""
    from forestnav.pointcloud.formats._lzf import lzf_decompress

    arr = np.frombuffer(src, dtype=np.uint8)
    out = np.empty(out_len, dtype=np.uint8)
    got = int(lzf_decompress(arr, out))
    if got != out_len:
        raise PointCloudError(f"{p}: compressed PCD data is corrupt or truncated")
    return out.tobytes()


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
            if usize != n * dt.itemsize:
                raise PointCloudError(
                    f"{p}: compressed PCD holds {usize} bytes, header needs {n * dt.itemsize}"
                )
            if len(data) - body - 8 < csize:
                raise PointCloudError(f"{p}: compressed PCD data is truncated")
            from forestnav.limits import check_allocation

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
    return _from_columns({name: cols[key] for name, key in first.items()}, p)


def write_pcd(
    cloud: PointCloud,
    path: str | os.PathLike[str],
    *,
    data: Literal["ascii", "binary", "binary_compressed"] = "binary",
) -> None:
    """Write a PCL ``.pcd`` v0.7 file: ``x y z`` as float64, then intensity and label.

    ``binary_compressed`` stores the fields one after another (PCL's layout),
    LZF-compressed (:func:`forestnav.pointcloud.formats._lzf.lzf_compress`).
    """
    n = len(cloud)
    fields: list[tuple[str, str, int, NDArray[Any]]] = [
        ("x", "F", 8, cloud.xyz[:, 0]),
        ("y", "F", 8, cloud.xyz[:, 1]),
        ("z", "F", 8, cloud.xyz[:, 2]),
    ]
    if cloud.intensity is not None:
        fields.append(("intensity", "F", 4, np.asarray(cloud.intensity)))
    if cloud.classification is not None:
        fields.append(("label", "U", 4, cloud.classification))
    head = [
        "# .PCD v0.7 - Point Cloud Data file format",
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
        table = np.column_stack([np.asarray(a, dtype=np.float64) for *_, a in fields])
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
        from forestnav.pointcloud.formats._lzf import lzf_compress

        comp = lzf_compress(np.frombuffer(raw, np.uint8)).tobytes()
        out.write(np.array([len(comp), len(raw)], dtype="<u4").tobytes())
        out.write(comp)
    else:
        raise PointCloudError(
            f"PCD data mode must be ascii, binary or binary_compressed, got {data!r}"
        )
    with atomic_write(path, "wb") as fh:
        fh.write(out.getvalue())
