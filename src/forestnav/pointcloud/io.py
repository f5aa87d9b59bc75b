"""Point clouds in the formats forestry and robotics users already have.

Formats
-------
* LAS / LAZ (ASPRS 1.0-1.4) through laspy with the lazrs backend, read in chunks so
  that large files never need a second full-size copy. The CRS of the header
  (GeoTIFF keys or WKT VLR) is kept as ``"EPSG:n"`` when it has an EPSG code, else
  as WKT; classification and intensity are kept.
* PLY (``ascii 1.0``, ``binary_little_endian 1.0``, ``binary_big_endian 1.0``): the
  ``vertex`` element with ``x y z`` and optionally ``intensity`` /
  ``scalar_Intensity`` and ``classification`` / ``class`` /
  ``scalar_Classification`` (CloudCompare's names).
* PCD (PCL, ``DATA ascii``, ``binary`` and ``binary_compressed``): fields ``x y z``
  and optionally ``intensity`` and ``label`` / ``classification``.
* Text (``.xyz``, ``.txt``, ``.csv``, ``.asc``, ``.pts``): one point a row, the
  first three columns x y z, separated by whitespace, ``,`` or ``;``. A header row
  (``x,y,z,intensity,classification``, CloudCompare's ``//X,Y,Z``) names the
  columns; a first row holding a single integer (Leica ``.pts``) is skipped.
* OctoMap ``.bt`` (read natively): the centres of the
  occupied voxels, see :func:`forestnav.pointcloud.voxel.read_octomap`.

All coordinates are metres in the cloud's own frame (projected CRS or the scanner's
local frame); z points up. Every reader returns a :class:`PointCloud` or raises
:class:`~forestnav.errors.PointCloudError` with a one-line message. Writers (used
to exchange clouds and by the tests) create a temporary file beside the target and
rename it into place.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.errors import PointCloudError
from forestnav.fileio import atomic_write

__all__ = [
    "CLOUD_EXTENSIONS",
    "PointCloud",
    "read_cloud",
    "read_las",
    "read_pcd",
    "read_ply",
    "read_xyz",
    "write_las",
    "write_pcd",
    "write_ply",
    "write_xyz",
]

#: File extensions :func:`read_cloud` understands (lower case, with the dot).
CLOUD_EXTENSIONS = (".las", ".laz", ".ply", ".pcd", ".xyz", ".txt", ".csv", ".asc", ".pts", ".bt")

_INTENSITY_NAMES = ("intensity", "scalar_intensity", "i")
_CLASS_NAMES = ("classification", "class", "scalar_classification", "label", "classes")


@dataclass(frozen=True, eq=False)
class PointCloud:
    """A 3D point cloud.

    Parameters
    ----------
    xyz
        ``(N, 3)`` coordinates in metres (x east, y north, z up) in the frame named
        by ``crs``. Stored as float64; must be finite.
    classification
        Optional ``(N,)`` ASPRS class codes (2 = ground, 9 = water).
    intensity
        Optional ``(N,)`` return intensity (sensor units).
    crs
        Coordinate reference system of ``xyz`` as a string pyproj understands
        (``"EPSG:26912"`` or WKT), or ``None`` for a local frame.
    source
        Where the cloud came from (a file path), for messages and map metadata.

    The arrays are exposed read-only; filtering makes new clouds with :meth:`subset`.

    Examples
    --------
    >>> import numpy as np
    >>> c = PointCloud(np.array([[0.0, 0.0, 1.0], [2.0, 1.0, 3.0]]))
    >>> len(c), c.bounds
    (2, (0.0, 0.0, 1.0, 2.0, 1.0, 3.0))
    >>> len(c.subset(c.xyz[:, 2] > 2.0))
    1
    """

    xyz: NDArray[np.float64]
    classification: NDArray[np.uint8] | None = None
    intensity: NDArray[Any] | None = None
    crs: str | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        xyz = np.asarray(self.xyz, dtype=np.float64)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise PointCloudError(f"point coordinates must have shape (N, 3), got {xyz.shape}")
        where = f" in {self.source}" if self.source else ""
        bad = ~np.isfinite(xyz).all(axis=1)
        if bad.any():
            raise PointCloudError(
                f"{int(bad.sum())} of {len(xyz)} points{where} have NaN or infinite coordinates;"
                " remove them before ingesting"
            )
        object.__setattr__(self, "xyz", _readonly(np.ascontiguousarray(xyz)))
        n = len(xyz)
        for name, dtype in (("classification", np.uint8), ("intensity", None)):
            arr = getattr(self, name)
            if arr is None:
                continue
            a = np.asarray(arr) if dtype is None else np.asarray(arr).astype(dtype, copy=False)
            if a.shape != (n,):
                raise PointCloudError(f"{name} must have shape ({n},), got {a.shape}")
            object.__setattr__(self, name, _readonly(a))

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    @property
    def bounds(self) -> tuple[float, float, float, float, float, float]:
        """``(xmin, ymin, zmin, xmax, ymax, zmax)`` in metres; raises on an empty cloud."""
        if len(self) == 0:
            raise PointCloudError(
                f"point cloud {self.source or ''} has no points".replace("  ", " ")
            )
        lo = self.xyz.min(axis=0)
        hi = self.xyz.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(lo[2]), float(hi[0]), float(hi[1]), float(hi[2]))

    def subset(self, keep: ArrayLike) -> PointCloud:
        """Return the points selected by a boolean mask or an index array."""
        k = np.asarray(keep)
        return PointCloud(
            self.xyz[k],
            None if self.classification is None else self.classification[k],
            None if self.intensity is None else self.intensity[k],
            self.crs,
            self.source,
        )

    def with_xyz(self, xyz: ArrayLike) -> PointCloud:
        """Return a cloud with the same attributes and new coordinates (same N)."""
        return PointCloud(
            np.asarray(xyz, dtype=np.float64),
            self.classification,
            self.intensity,
            self.crs,
            self.source,
        )


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    # A read-only *view*: the caller's own array keeps its flags.
    v = a.view()
    v.flags.writeable = False
    return v


def _open_error(path: Path, exc: OSError) -> PointCloudError:
    if isinstance(exc, FileNotFoundError):
        return PointCloudError(f"point cloud file not found: {path}")
    if isinstance(exc, IsADirectoryError):
        return PointCloudError(f"point cloud path is a folder, not a file: {path}")
    return PointCloudError(f"cannot read point cloud {path}: {exc.strerror or exc}")


def _check_file(path: Path) -> None:
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise _open_error(path, exc) from None
    if path.is_dir():
        raise PointCloudError(f"point cloud path is a folder, not a file: {path}")
    if size == 0:
        raise PointCloudError(f"point cloud file is empty (0 bytes): {path}")


def _read_bytes(path: Path) -> bytes:
    _check_file(path)
    try:
        return path.read_bytes()
    except OSError as exc:
        raise _open_error(path, exc) from None


def _no_points(path: Path) -> PointCloudError:
    return PointCloudError(f"point cloud has no points: {path}")


# ------------------------------------------------------------------------ LAS
def _crs_string(header: Any) -> str | None:
    try:
        crs = header.parse_crs()
    except Exception:  # a malformed GeoTIFF/WKT VLR must not stop the read
        return None
    if crs is None:
        return None
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else str(crs.to_wkt())


def read_las(
    path: str | os.PathLike[str],
    *,
    chunk_size: int = 500_000,
    progress: Callable[[int, int], None] | None = None,
) -> PointCloud:
    """Read a LAS or LAZ file with laspy (lazrs backend for LAZ).

    Parameters
    ----------
    path
        ``.las`` or ``.laz`` file.
    chunk_size
        Points decoded per chunk; the coordinates are scaled straight into one
        preallocated ``(N, 3)`` array.
    progress
        Called as ``progress(done, total)`` with the points decoded so far after
        every chunk.

    Returns
    -------
    PointCloud
        Scaled coordinates in metres in the file's CRS (``crs`` from the header,
        ``None`` when it has none), classification and intensity.
    """
    import laspy

    p = Path(path)
    _check_file(p)
    if chunk_size < 1:
        raise PointCloudError(f"chunk_size must be >= 1 point, got {chunk_size}")
    backends = [
        b for b in (laspy.LazBackend.LazrsParallel, laspy.LazBackend.Lazrs) if b.is_available()
    ]
    try:
        with laspy.open(p, laz_backend=backends or None) as reader:
            header = reader.header
            n = int(header.point_count)
            if n == 0:
                raise _no_points(p)
            xyz = np.empty((n, 3), dtype=np.float64)
            cls = np.empty(n, dtype=np.uint8)
            inten = np.empty(n, dtype=np.uint16)
            i = 0
            for chunk in reader.chunk_iterator(chunk_size):
                m = len(chunk)
                if i + m > n:
                    raise PointCloudError(
                        f"{p}: more points than the header's {n}; the file is corrupt"
                    )
                xyz[i : i + m, 0] = chunk.x
                xyz[i : i + m, 1] = chunk.y
                xyz[i : i + m, 2] = chunk.z
                cls[i : i + m] = chunk.classification
                inten[i : i + m] = chunk.intensity
                i += m
                if progress is not None:
                    progress(i, n)
            crs = _crs_string(header)
    except PointCloudError:
        raise
    except OSError as exc:
        raise _open_error(p, exc) from None
    except Exception as exc:  # laspy / lazrs raise LaspyException, LazrsError, ValueError
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise PointCloudError(
            f"cannot read {p} as LAS/LAZ (truncated or corrupt?): {msg}"
        ) from None
    if i != n:
        raise PointCloudError(
            f"{p}: header promises {n} points but only {i} could be read; the file is truncated"
        )
    return PointCloud(xyz, cls, inten, crs, str(p))


def write_las(cloud: PointCloud, path: str | os.PathLike[str], *, scale: float = 0.001) -> None:
    """Write a LAS 1.4 (point format 6) or, for ``.laz``, a LAZ file.

    ``scale`` is the coordinate quantum in metres; offsets are the cloud's minimum.
    A ``crs`` is written as a WKT VLR.
    """
    import laspy

    p = Path(path)
    if len(cloud) == 0:
        raise PointCloudError("cannot write an empty point cloud")
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([scale, scale, scale])
    header.offsets = np.floor(cloud.xyz.min(axis=0))
    if cloud.crs:
        import pyproj

        header.add_crs(pyproj.CRS.from_user_input(cloud.crs))
    las = laspy.LasData(header)
    las.x = cloud.xyz[:, 0]
    las.y = cloud.xyz[:, 1]
    las.z = cloud.xyz[:, 2]
    if cloud.classification is not None:
        las.classification = cloud.classification
    if cloud.intensity is not None:
        las.intensity = np.asarray(cloud.intensity).astype(np.uint16)
    buf = io.BytesIO()
    las.write(buf, do_compress=p.suffix.lower() == ".laz")
    with atomic_write(p, "wb") as fh:
        fh.write(buf.getvalue())


# ------------------------------------------------------------------------ PLY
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
            try:
                elements.append((tok[1], int(tok[2]), [], False))
            except ValueError:
                raise PointCloudError(f"{p}: malformed PLY element line {raw!r}") from None
        elif tok[0] == "property" and elements:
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
        text = data[body:].decode("latin-1").splitlines()
        skip = sum(e[1] for e in elements[:vi])
        rows = text[skip : skip + n]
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


def _from_columns(cols: dict[str, NDArray[Any]], p: Path, crs: str | None = None) -> PointCloud:
    xyz = np.column_stack([np.asarray(cols[k], dtype=np.float64) for k in ("x", "y", "z")])
    inten = next((cols[k] for k in _INTENSITY_NAMES if k in cols), None)
    cls_col = next((cols[k] for k in _CLASS_NAMES if k in cols), None)
    cls = None
    if cls_col is not None:
        c = np.asarray(cls_col)
        if c.dtype.kind == "f":
            c = np.where(np.isfinite(c), c, 0)
        cls = np.clip(c, 0, 255).astype(np.uint8)
    return PointCloud(xyz, cls, None if inten is None else np.asarray(inten), crs, str(p))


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


# ------------------------------------------------------------------------ PCD
def _lzf_decompress(src: bytes, out_len: int, p: Path) -> bytes:
    """Decompress an LZF block (the ``binary_compressed`` PCD payload)."""
    from forestnav.pointcloud._lzf import lzf_decompress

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
    try:
        names = [f.lower() for f in header["FIELDS"]]
        sizes = [int(s) for s in header.get("SIZE", ["4"] * len(names))]
        types = [t.upper() for t in header.get("TYPE", ["F"] * len(names))]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(names))]
        if "POINTS" in header:
            n = int(header["POINTS"][0])
        else:
            n = int(header["WIDTH"][0]) * int(header.get("HEIGHT", ["1"])[0])
    except (KeyError, ValueError, IndexError):
        raise PointCloudError(
            f"{p}: malformed PCD header (FIELDS, SIZE, TYPE, COUNT, POINTS)"
        ) from None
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
        if table.shape[1] < sum(counts):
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
    LZF-compressed (:func:`forestnav.pointcloud._lzf.lzf_compress`).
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
        from forestnav.pointcloud._lzf import lzf_compress

        comp = lzf_compress(np.frombuffer(raw, np.uint8)).tobytes()
        out.write(np.array([len(comp), len(raw)], dtype="<u4").tobytes())
        out.write(comp)
    else:
        raise PointCloudError(
            f"PCD data mode must be ascii, binary or binary_compressed, got {data!r}"
        )
    with atomic_write(path, "wb") as fh:
        fh.write(out.getvalue())


# ----------------------------------------------------------------------- text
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
        for ln in text.replace("\r", "").split("\n")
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


# ------------------------------------------------------------------- dispatch
def read_cloud(
    path: str | os.PathLike[str], *, progress: Callable[[int, int], None] | None = None
) -> PointCloud:
    """Read a point cloud, choosing the reader by extension, else by the first bytes.

    Parameters
    ----------
    path
        A file with one of :data:`CLOUD_EXTENSIONS`.
    progress
        For LAS/LAZ, called as ``progress(done, total)`` after every decoded chunk.
    """
    p = Path(path)
    _check_file(p)
    ext = p.suffix.lower()
    if ext in {".las", ".laz"}:
        return read_las(p, progress=progress)
    if ext == ".ply":
        return read_ply(p)
    if ext == ".pcd":
        return read_pcd(p)
    if ext == ".bt":
        from forestnav.pointcloud.voxel import read_octomap

        return read_octomap(p)
    if ext in {".xyz", ".txt", ".csv", ".asc", ".pts"}:
        return read_xyz(p)
    try:
        with p.open("rb") as fh:
            head = fh.read(64)
    except OSError as exc:
        raise _open_error(p, exc) from None
    if head.startswith(b"LASF"):
        return read_las(p, progress=progress)
    if head.startswith(b"ply"):
        return read_ply(p)
    if b"VERSION" in head or b"FIELDS" in head or head.startswith(b"# .PCD"):
        return read_pcd(p)
    raise PointCloudError(
        f"cannot tell the point cloud format of {p}: use .las/.laz, .ply, .pcd, .xyz/.csv or .bt"
    )
