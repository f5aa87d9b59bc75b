"""PLY (``ascii 1.0``, ``binary_little_endian 1.0``, ``binary_big_endian 1.0``).

The ``vertex`` element with ``x y z`` and optionally ``intensity`` /
``scalar_Intensity`` and ``classification`` / ``class`` /
``scalar_Classification`` (CloudCompare's names).
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path
from typing import Any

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

__all__ = ["read_ply", "write_ply"]

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


def _split_header(data: bytes, end_token: bytes, p: Path, kind: str) -> tuple[list[str], int]:
    """Return the header lines and the byte offset where the body starts."""
    m = re.search(end_token, data[: 1 << 20])
    if m is None:
        raise PointCloudError(f"{p}: no end of {kind} header found; not a {kind} file or truncated")
    text = data[: m.start()].decode("latin-1")
    return text.replace("\r", "").split("\n"), m.end()


def read_ply(path: str | os.PathLike[str]) -> PointCloud:
    """Read the ``vertex`` element of a PLY file (ascii or binary, either byte order)."""
    p = Path(path)
    data = _read_bytes(p)
    if not data.startswith(b"ply"):
        raise PointCloudError(f"{p}: not a PLY file (it must start with 'ply')")
    lines, body = _split_header(data, rb"end_header[ \t]*\r?\n", p, "PLY")
    fmt = ""
    elements: list[tuple[str, int, list[tuple[str, str]], bool]] = []
    for raw in lines[1:]:
        tok = raw.split()
        if not tok or tok[0] in {"comment", "obj_info"}:
            continue
        if tok[0] == "format" and len(tok) >= 2:
            fmt = tok[1]
        elif tok[0] == "element" and len(tok) == 3:
            count = _check_count(tok[2], f"PLY element {tok[1]!r} count", p)
            elements.append((tok[1], count, [], False))
        elif tok[0] == "element":
            raise PointCloudError(f"{p}: malformed PLY element line {raw!r}")
        elif tok[0] == "property" and (not elements or len(tok) < 3):
            raise PointCloudError(
                f"{p}: malformed PLY property line {raw!r} (needs a type and a name,"
                " after an element line)"
            )
        elif tok[0] == "property":
            name, count, props, has_list = elements[-1]
            if tok[1] == "list" and len(tok) == 5:
                props.append((tok[4], "list"))
                elements[-1] = (name, count, props, True)
            elif len(tok) == 3 and tok[1] in _PLY_TYPES:
                props.append((tok[2], _PLY_TYPES[tok[1]]))
            else:
                raise PointCloudError(f"{p}: unsupported PLY property line {raw!r}")
    if fmt not in {"ascii", "binary_little_endian", "binary_big_endian"}:
        raise PointCloudError(
            f"{p}: unknown PLY format {fmt!r} (ascii, binary_little_endian or binary_big_endian)"
        )
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise PointCloudError(f"{p}: PLY file has no 'vertex' element")
    vi = names.index("vertex")
    _, n, props, has_list = elements[vi]
    if has_list:
        raise PointCloudError(f"{p}: PLY vertex element with list properties is not supported")
    pnames = [name.lower() for name, _ in props]
    if not {"x", "y", "z"} <= set(pnames):
        raise PointCloudError(
            f"{p}: PLY vertex element needs x, y and z properties, has {', '.join(pnames)}"
        )
    if n == 0:
        raise _no_points(p)
    if fmt == "ascii":
        # every row takes at least two bytes: bound the promised count by the file size
        if n > len(data) - body:
            raise PointCloudError(
                f"{p}: PLY promises {n} vertices in {len(data) - body} bytes; the file is truncated"
            )
        text = data[body:].decode("latin-1").splitlines()
        skip = sum(e[1] for e in elements[:vi])
        rows = [r for r in text[skip : skip + n] if r.strip()]
        if len(rows) < n:
            raise PointCloudError(
                f"{p}: PLY promises {n} vertices but has {len(rows)} rows; the file is truncated"
            )
        try:
            table = np.loadtxt(rows, dtype=np.float64, ndmin=2, usecols=range(len(props)))
        except ValueError as exc:
            raise PointCloudError(
                f"{p}: malformed PLY vertex row ({str(exc).splitlines()[0]})"
            ) from None
        if table.shape[0] != n:
            raise PointCloudError(f"{p}: PLY vertex rows are malformed ({table.shape[0]} of {n})")
        cols = {name: table[:, j] for j, name in enumerate(pnames)}
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        offset = body
        for _, count, eprops, elist in elements[:vi]:
            if elist:
                raise PointCloudError(
                    f"{p}: binary PLY with a list element before 'vertex' is not supported"
                )
            offset += (
                count * np.dtype([(f"f{j}", order + t) for j, (_, t) in enumerate(eprops)]).itemsize
            )
        dt = np.dtype([(f"f{j}", order + t) for j, (_, t) in enumerate(props)])
        if len(data) - offset < n * dt.itemsize:
            have = max(0, (len(data) - offset) // dt.itemsize)
            raise PointCloudError(
                f"{p}: PLY promises {n} vertices but holds {have}; the file is truncated"
            )
        rec = np.frombuffer(data, dtype=dt, count=n, offset=offset)
        cols = {name: rec[f"f{j}"] for j, name in enumerate(pnames)}
    return _from_columns(cols, p)


def write_ply(
    cloud: PointCloud, path: str | os.PathLike[str], *, binary: bool = True, byte_order: str = "<"
) -> None:
    """Write a PLY file with ``x y z`` (double) and the optional attributes."""
    n = len(cloud)
    fields: list[tuple[str, str, str, NDArray[Any]]] = [
        ("x", "double", "f8", cloud.xyz[:, 0]),
        ("y", "double", "f8", cloud.xyz[:, 1]),
        ("z", "double", "f8", cloud.xyz[:, 2]),
    ]
    if cloud.intensity is not None:
        fields.append(("intensity", "float", "f4", np.asarray(cloud.intensity)))
    if cloud.classification is not None:
        fields.append(("classification", "uchar", "u1", cloud.classification))
    fmt = (
        ("binary_little_endian" if byte_order == "<" else "binary_big_endian")
        if binary
        else "ascii"
    )
    head = ["ply", f"format {fmt} 1.0", "comment written by forestnav", f"element vertex {n}"]
    head += [f"property {t} {name}" for name, t, _, _ in fields]
    head.append("end_header")
    out = io.BytesIO()
    out.write(("\n".join(head) + "\n").encode("ascii"))
    if binary:
        rec = np.empty(n, dtype=[(name, byte_order + code) for name, _, code, _ in fields])
        for name, _, _, arr in fields:
            rec[name] = arr
        out.write(rec.tobytes())
    else:
        table = np.column_stack([np.asarray(a, dtype=np.float64) for *_, a in fields])
        fmts = [
            "%.17g" if code == "f8" else ("%.9g" if code == "f4" else "%d")
            for _, _, code, _ in fields
        ]
        np.savetxt(out, table, fmt=fmts)
    with atomic_write(path, "wb") as fh:
        fh.write(out.getvalue())
