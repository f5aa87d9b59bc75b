"""What every map reader shares: bounded reads of regular files, YAML, sniffing, checks.

Every reader opens a map file through :func:`_open_regular` (a regular file, not
a device or a FIFO), reads at most what its size allows (:func:`_read_bytes`),
parses YAML with one one-line error (:func:`parse_yaml`), tells a file of the
wrong format by its first bytes (:func:`_sniff`, :func:`_refuse_other_format`)
and checks resolutions, origins and extents the same way.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import reprlib
import stat
from pathlib import Path
from typing import Any

import yaml

from forestnav.errors import (
    InvalidParameterError,
    MapFormatError,
)
from forestnav.fileio import read_yaml_text, yaml_problem
from forestnav.limits import check_allocation, format_bytes

_IMAGE_EXT = {
    ".png",
    ".pgm",
    ".ppm",
    ".pbm",
    ".pnm",
    ".bmp",
    ".jpg",
    ".jpeg",
    ".tif",
    ".tiff",
    ".gif",
}


# --------------------------------------------------------------------- helpers
#: bounds of a map's resolution in metres per cell: finite, invertible, and a map
#: that fits in any geographic frame (coordinates stay far from overflow)
_MIN_RES, _MAX_RES = 1e-9, 1e9


def _open_regular(path: Path, what: str) -> tuple[int, int]:
    """``(fd, size)`` of a regular, non-empty file opened for reading.

    Folders, FIFOs and devices are refused before anything is read (reading a
    FIFO would block, ``/dev/zero`` never ends); the file is opened non-blocking
    so that a FIFO swapped in after a check cannot hang the reader either.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise MapFormatError(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise MapFormatError(f"{what} is a folder, not a file: {path}") from None
    except ValueError:  # an embedded NUL byte
        raise MapFormatError(f"{what} name contains a NUL byte: {str(path)!r}") from None
    except OSError as exc:
        raise MapFormatError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise MapFormatError(f"{what} is a folder, not a file: {path}")
        if not stat.S_ISREG(st.st_mode):
            raise MapFormatError(f"{what} is not a regular file (a FIFO or device?): {path}")
        if st.st_size == 0:
            raise MapFormatError(f"{what} is empty: {path}")
    except BaseException:
        os.close(fd)
        raise
    return fd, int(st.st_size)


def _read_fd(fd: int, size: int, path: Path, what: str) -> bytes:
    chunks = []
    try:
        while size > 0:
            chunk = os.read(fd, min(size, 1 << 24))
            if not chunk:
                break
            chunks.append(chunk)
            size -= len(chunk)
    except OSError as exc:
        raise MapFormatError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    data = b"".join(chunks)
    if not data:
        raise MapFormatError(f"{what} is empty: {path}")
    return data


def _read_bytes(path: Path, *, factor: float = 1.0, what: str = "map file") -> bytes:
    """The bytes of a regular file, after checking its size against the memory limit.

    ``factor`` is the peak memory of the reader per byte of the file.
    """
    fd, size = _open_regular(path, what)
    try:
        check_allocation(size * max(1.0, factor), f"reading the {format_bytes(size)} file {path}")
        return _read_fd(fd, size, path, what)
    finally:
        os.close(fd)


def _read_head(path: Path, n: int, what: str = "map file") -> tuple[bytes, int]:
    """The first ``n`` bytes of a regular file and its size."""
    fd, size = _open_regular(path, what)
    try:
        return _read_fd(fd, min(n, size), path, what), size
    finally:
        os.close(fd)


def _short(value: Any) -> str:
    """``repr`` of a value for a message, bounded (a YAML alias bomb must not print)."""
    return _REPR.repr(value)


_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 40
_REPR.maxlevel = 2


def parse_yaml(raw: bytes, p: Path) -> Any:
    """The document of a map YAML; any failure of the parser is one :class:`MapFormatError`.

    PyYAML raises more than ``YAMLError``: an escape beyond Unicode
    (``"\\U10010000"``) is a ``ValueError`` from ``chr``, deep nesting a
    ``RecursionError``.
    """
    try:
        return read_yaml_text(raw.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError, ValueError, OverflowError) as exc:
        raise MapFormatError(f"{p}: not valid YAML ({yaml_problem(exc)})") from None
    except RecursionError:
        raise MapFormatError(f"{p}: not valid YAML (nested too deeply)") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _lines(text: str) -> list[str]:
    """Lines of a text file whatever its line ends (LF, CRLF or CR)."""
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _check_resolution(resolution: Any) -> float:
    """A reader's ``resolution`` option as a positive finite float."""
    if isinstance(resolution, bool) or not isinstance(resolution, numbers.Real):
        raise InvalidParameterError(
            f"resolution must be a number of metres per cell, got {_short(resolution)}"
        )
    res = float(resolution)
    if not (_MIN_RES <= res <= _MAX_RES):
        raise InvalidParameterError(
            f"resolution must be between {_MIN_RES:g} and {_MAX_RES:g} metres per cell, got {res}"
        )
    return res


_MAGIC = (
    (b"\x93NUMPY", "npy"),
    (b"PK\x03\x04", "zip"),
    (b"PK\x05\x06", "zip"),
    (b"\x89PNG\r\n\x1a\n", "png"),
    (b"\xff\xd8\xff", "jpeg"),
    (b"GIF87a", "gif"),
    (b"GIF89a", "gif"),
    (b"BM", "bmp"),
    (b"II*\x00", "tiff"),
    (b"MM\x00*", "tiff"),
    (b"LASF", "las"),
    (b"ply\n", "ply"),
    (b"ply\r\n", "ply"),
    (b"# .PCD", "pcd"),
)


_DESCRIBE = {
    "npy": "a .npy array",
    "zip": "a zip archive (an .npz?)",
    "png": "a PNG image",
    "jpeg": "a JPEG image",
    "gif": "a GIF image",
    "bmp": "a BMP image",
    "tiff": "a TIFF image",
    "netpbm": "a Netpbm (PGM/PPM/PBM) image",
    "movingai": "a Moving AI .map",
    "scen": "a Moving AI .scen scenario file",
    "yaml": "a ROS map YAML",
    "las": "a LAS/LAZ point cloud",
    "ply": "a PLY point cloud",
    "pcd": "a PCD point cloud",
}


#: what a file's first bytes show to be a point cloud (:func:`_sniff`), and the extensions
#: that name one unambiguously (``.csv``, ``.txt`` and ``.asc`` also name other tables)
_CLOUD_KINDS = frozenset({"las", "ply", "pcd"})
_CLOUD_EXT = frozenset({".las", ".laz", ".ply", ".pcd", ".xyz", ".pts"})


def cloud_not_map(p: Path) -> MapFormatError:
    """The one-line refusal of a point cloud given where a map is expected."""
    return MapFormatError(
        f"{p} is a point cloud, not a map: run forestnav ingest first "
        f"(forestnav ingest {p} --out MAP.yaml) and plan on MAP.yaml"
    )


_IMAGE_KINDS = frozenset({"png", "jpeg", "gif", "bmp", "tiff", "netpbm"})


_RENAME = {"npy": ".npy", "movingai": ".map", "yaml": ".yaml", "png": ".png", "netpbm": ".pgm"}


def _sniff(data: bytes) -> str | None:
    """The format a file's first bytes show (a key of ``_DESCRIBE``), or ``None``."""
    for magic, kind in _MAGIC:
        if data.startswith(magic):
            return kind
    if re.match(rb"P[1-6][ \t\n\r\v\f#]", data[:3]):
        return "netpbm"
    head = data[:4096]
    first = head.lstrip().split(b"\n", 1)[0].strip().lower()
    if first.startswith(b"type ") or first == b"type":
        return "movingai"
    if re.fullmatch(rb"version\s+[0-9.]+", first):
        return "scen"
    if re.search(rb"(?m)^(?:image|resolution)\s*:", head):
        return "yaml"
    return None


def _refuse_other_format(p: Path, data: bytes, expected: str) -> None:
    """Raise when ``data`` is recognisably another format than ``expected``.

    ``expected`` is a key of ``_DESCRIBE``, or ``"image"`` for any image kind.
    Text formats are only told apart from binary ones: a text file with an
    unusual first line is left to the reader, which names what is wrong.
    """
    kind = _sniff(data)
    if kind is None or kind == expected or (expected == "image" and kind in _IMAGE_KINDS):
        return
    if expected in ("movingai", "scen", "yaml") and kind in ("movingai", "scen", "yaml"):
        return  # a text file: its own reader says which line is wrong
    if kind in _CLOUD_KINDS:
        raise cloud_not_map(p)
    want = "an image" if expected == "image" else _DESCRIBE[expected]
    if kind == "zip" and expected == "npy":
        hint = "save one 2D array with numpy.save"
    elif kind in _RENAME:
        hint = f"rename it to {_RENAME[kind]} or pass the right file"
    else:
        hint = "pass the right file"
    raise MapFormatError(f"{p} is {_DESCRIBE[kind]}, not {want}; {hint}")


def _check_origin(origin: Any) -> tuple[float, float]:
    """A reader's ``origin`` option as two finite floats."""
    try:
        ox, oy = origin
        vals = (float(ox), float(oy))
        if isinstance(ox, bool) or isinstance(oy, bool):
            raise TypeError
    except (TypeError, ValueError, OverflowError):
        raise InvalidParameterError(
            f"origin must be two numbers (x, y) in metres, got {_short(origin)}"
        ) from None
    if not all(math.isfinite(v) and abs(v) <= _MAX_RES for v in vals):
        raise InvalidParameterError(
            f"origin must be finite and within +-{_MAX_RES:g} m, got {_short(origin)}"
        )
    return vals


# ------------------------------------------------------------------------- ROS
#: a ROS map YAML is a dozen short keys; anything this large is not one
_YAML_MAX_BYTES = 1 << 20


_NUMBER = re.compile(r"\s*[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?\s*")


def _number(value: Any, what: str, p: Path) -> float:
    """A YAML scalar as a finite float (PyYAML leaves ``5e-2`` a string: accepted)."""
    if isinstance(value, str) and _NUMBER.fullmatch(value):
        value = float(value)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapFormatError(f"{p}: {what} must be a number, got {_short(value)}")
    try:
        v = float(value)
    except OverflowError:  # an integer with hundreds of digits
        v = math.inf
    if not math.isfinite(v):
        raise MapFormatError(f"{p}: {what} must be finite, got {_short(value)}")
    return v


def _check_extent(p: Path, res: float, shape: tuple[int, ...]) -> None:
    span = res * max(shape)
    if span > _MAX_RES:
        raise MapFormatError(
            f"{p}: the map spans {span:g} m ({shape[1]}x{shape[0]} cells of {res:g} m), more "
            f"than {_MAX_RES:g} m; check 'resolution'"
        )


def _beside(yaml_path: Path, name: str, key: str = "image") -> Path:
    """The file a map YAML's ``key`` names: beside the YAML or below its folder, never outside.

    A map's files travel with its YAML: the name is taken relative to the YAML's
    folder and must stay inside it once resolved (``..``, an absolute path, or a
    symbolic link that leads out of the folder, to ``/dev/zero`` or another
    user's file, are refused). That the file is a regular one is checked when it
    is opened (:func:`_open_regular`).
    """
    where = f"{yaml_path}: '{key}' names {_short(name)}"
    if any(ord(c) < 32 or c == "\x7f" for c in name):
        raise MapFormatError(f"{where}: a file name has no control characters (NUL, newline)")
    f = Path(name)
    rule = "a map's files lie beside its YAML or below its folder; name it relative to the YAML"
    if f.is_absolute():
        raise MapFormatError(f"{where}, an absolute path: {rule}")
    target = yaml_path.parent / f
    folder = os.path.realpath(yaml_path.parent)
    real = os.path.realpath(target)
    if os.path.commonpath([folder, real]) != folder:
        raise MapFormatError(f"{where}, which lies outside the YAML's folder ({real}): {rule}")
    return target
