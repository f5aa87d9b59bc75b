"""Reading and writing grid maps in the formats users already have.

Formats
-------
* ROS map_server: a YAML file (``image``, ``resolution``, ``origin``, ``negate``,
  ``occupied_thresh``, ``free_thresh``, ``mode``) beside a PGM/PNG image, read as
  nav2_map_server's ``map_io`` reads it (rules per mode below); *unknown* cells are
  treated as obstacles and kept in ``GridMap.meta["unknown"]``. Extra keys written
  by forestnav: ``crs``, ``inflation_m`` and ``raw_image`` (the obstacles before
  inflation), ``inflation_rule: cells`` (the margin keeps whole cells clear,
  :mod:`forestnav.maps.morphology`; a map written before it was grown from cell
  centres and, without its ``raw_image``, is trusted only for the margin that
  rule guaranteed, ``inflation_m - sqrt(2) * resolution``), ``ground_model``
  (the terrain under the map, an ESRI ASCII grid beside it:
  :mod:`forestnav.maps.terrain`).
* Moving AI ``.map`` (``type octile / height / width / map`` header): ``.``, ``G``,
  ``S`` passable; ``@``, ``O``, ``T``, ``W`` blocked. Only ``type octile`` (the one
  type the format defines); exactly ``height`` rows of exactly ``width`` characters;
  CRLF, trailing blank lines and spaces after a row tolerated. ``.scen`` scenario
  files via :func:`read_scen` (``version 1``, nine fields a line, cells inside the
  stated map size, a finite optimal length >= 0).
* Images (PNG, PGM/PPM/PBM, BMP, GIF, JPEG, TIFF): the grey value of a pixel,
  ``255 (R + G + B) / (3 maxval)``, below ``threshold`` is an obstacle (dark =
  obstacle); a pixel with alpha below full opacity is unknown (blocked). See
  *Pixels* below for what each image mode means.
* ``.npy``: a 2D array; ``True`` / non-zero is an obstacle.

Pixels
------
Every reader sees a pixel as its *shade* ``s = (R + G + B) / (3 maxval)`` in [0, 1]
(the plain mean of the colour samples, as ROS map_server takes it, not luma) and,
when the image has one, its alpha ``a``; ``maxval`` is the largest sample value, so
16-bit images are scaled, never clipped. Per Pillow mode:

* ``1`` (1-bit): black 0, white 1; ``L``: ``v / 255``; ``I;16`` (and ``I`` from a
  16-bit PNG): ``v / 65535``; ``RGB``: the mean of R, G, B; ``LA``, ``RGBA``: the same
  plus alpha; ``P`` (palette): the palette colours, with alpha when the file marks a
  transparent entry (``PA`` likewise); ``CMYK``, ``YCbCr``: converted to RGB by
  Pillow. Other modes (``F``, 32-bit ``I``, ...) have no defined grey scale and are
  refused.
* Netpbm files are parsed here, not by Pillow: PGM (P2, P5) ``v / maxval``; PPM (P3,
  P6) the mean of R, G, B over maxval; PBM (P1, P4) 1 is black. A header that
  declares more samples than the file holds is refused before anything is
  allocated.

Pillow opens only PNG, BMP, GIF, JPEG and TIFF (its other plugins are no map
formats), the first frame of each. Its decompression-bomb limit is lifted for our
reads: the declared size is checked against the file size (raw and PNG data) and
against :func:`forestnav.limits.check_allocation` before any pixel is decoded.

ROS modes
---------
With ``s`` the shade above and ``a`` the alpha (both over maxval), nav2's map_io
turns a pixel into an OccupancyGrid value; forestnav reads 0 as free, 100 as
occupied and -1 as unknown (blocked); values 1..99 are blocked as unknown in scale
mode and free in raw mode:

* ``trinary`` (the default): ``s' = (R + G + B + A) / (4 maxval)`` when the image
  has an alpha channel (nav2 averages the alpha in "to preserve existing
  behavior"; so a transparent white pixel has ``p = 0.25``, unknown under the usual
  thresholds), else ``s' = s``. ``p = s'`` when ``negate`` else ``1 - s'``;
  ``p > occupied_thresh`` occupied, ``p < free_thresh`` free, else unknown.
* ``scale``: a pixel with ``a`` below full opacity is unknown; otherwise ``p`` from
  ``s`` (alpha not averaged in) as above, and a ``p`` between the thresholds gets
  nav2's cost ``rint(100 (p - free_thresh) / (occupied_thresh - free_thresh))``: 0
  is free, 100 occupied, any other cost blocked (forestnav has no costs).
* ``raw``: the value ``round(255 s)`` is the occupancy itself; ``negate`` and alpha
  are ignored, as in nav2. 0-99 are free (nav2's costmap default lethal threshold
  is 100), 100 occupied, 101-255 unknown.

The YAML is checked where nav2 would load nonsense: ``resolution`` within
1e-9..1e9 m and the map's span within 1e9 m; ``origin`` two or three finite numbers
(yaw 0); ``negate`` 0, 1 or a bool; ``0 <= free_thresh < occupied_thresh <= 1``
(nav2's map_saver rule; its loader accepts any numbers); ``image`` a non-empty file
name; ``mode`` trinary, scale or raw (any case).

Errors
------
Every malformed file raises :class:`~forestnav.errors.MapFormatError` (or
:class:`~forestnav.errors.ResourceLimitError` for a size that does not fit in
memory) with a one-line message naming the file, and the line where there is one.

Writers create a temporary file beside the target and rename it into place, so a
failed write never leaves a half-written map.
"""

from __future__ import annotations

import io
import math
import numbers
import os
import re
import reprlib
import stat
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from forestnav.errors import (
    ForestnavError,
    InvalidParameterError,
    MapFormatError,
    ResourceLimitError,
)
from forestnav.fileio import OutputSet, atomic_write
from forestnav.limits import check_allocation, format_bytes
from forestnav.maps.grid import GridMap
from forestnav.maps.terrain import ground_files, ground_from_yaml, stage_ground

if TYPE_CHECKING:
    from forestnav.maps.voxel import VoxelMap

__all__ = [
    "Scenario",
    "is_voxel_map_file",
    "load_grid",
    "load_map",
    "read_image",
    "read_movingai",
    "read_npy",
    "read_ros_yaml",
    "read_scen",
    "ros_yaml_targets",
    "save_image",
    "save_map",
    "save_movingai",
    "save_npy",
    "save_ros_yaml",
    "stage_ros_yaml",
]

#: the YAML key ``inflation_rule`` of a map whose inflation keeps whole cells clear
INFLATION_RULE = "cells"
_PASSABLE = frozenset(".GS")
_BLOCKED = frozenset("@OTW")
#: bounds of a map's resolution in metres per cell: finite, invertible, and a map
#: that fits in any geographic frame (coordinates stay far from overflow)
_MIN_RES, _MAX_RES = 1e-9, 1e9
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
        return yaml.safe_load(raw.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError, ValueError, OverflowError) as exc:
        raise MapFormatError(f"{p}: not valid YAML ({_first_line(exc)})") from None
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
}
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
    want = "an image" if expected == "image" else _DESCRIBE[expected]
    if kind == "zip" and expected == "npy":
        hint = "save one 2D array with numpy.save"
    elif kind in _RENAME:
        hint = f"rename it to {_RENAME[kind]} or pass the right file"
    else:
        hint = "pass the right file"
    raise MapFormatError(f"{p} is {_DESCRIBE[kind]}, not {want}; {hint}")


# ------------------------------------------------------------------- Moving AI
def read_movingai(path: str | os.PathLike[str], *, resolution: float = 1.0) -> GridMap:
    """Read a Moving AI ``.map`` file (x = column, y = row from the top).

    The header is ``type octile``, then ``height H`` and ``width W`` (either
    order), then ``map``; exactly ``H`` rows of exactly ``W`` terrain characters
    follow (see the module docstring). Anything else is refused, naming the line.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.map"
    >>> _ = f.write_text("type octile\\nheight 2\\nwidth 3\\nmap\\n..@\\nT.G\\n")
    >>> read_movingai(f).occupancy.astype(int).tolist()
    [[0, 0, 1], [1, 0, 0]]
    """
    p = Path(path)
    res = _check_resolution(resolution)
    data = _read_bytes(p, factor=6)
    _refuse_other_format(p, data, "movingai")
    lines = _lines(data.decode("latin-1"))
    header: dict[str, int] = {}
    i = 0
    while True:
        if i >= len(lines):
            raise MapFormatError(f"{p}: not a Moving AI map (no 'map' line after the header)")
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        key, _, value = line.partition(" ")
        key, value = key.lower(), value.strip()
        if not header and key != "type":
            raise MapFormatError(
                f"{p}:{i}: a Moving AI map begins with 'type octile', got {_short(line)}"
            )
        if key == "map" and not value:
            break
        if key in header:
            raise MapFormatError(f"{p}:{i}: {key!r} given twice in the Moving AI header")
        if key == "type":
            if value.lower() != "octile":
                raise MapFormatError(
                    f"{p}:{i}: Moving AI map type {_short(value)} is not supported: the "
                    "format defines only 'type octile'"
                )
            header[key] = 0
        elif key in ("height", "width"):
            if not re.fullmatch(r"[0-9]{1,9}", value):
                raise MapFormatError(
                    f"{p}:{i}: Moving AI {key!r} must be a positive integer, got {_short(value)}"
                )
            header[key] = int(value)
        else:
            raise MapFormatError(
                f"{p}:{i}: unknown Moving AI header key {_short(key)} "
                "(expected type, height, width, map)"
            )
    if "height" not in header or "width" not in header:
        raise MapFormatError(f"{p}: Moving AI header needs 'height' and 'width' before 'map'")
    h, w = header["height"], header["width"]
    if h <= 0 or w <= 0:
        raise MapFormatError(f"{p}: map size must be positive, got {w}x{h}")
    body = lines[i:]
    # trailing blank lines are fine; spaces after a row are not terrain, so they go too
    while body and not body[-1].strip():
        body.pop()
    for k, row in enumerate(body[:h]):
        row = row.rstrip(" \t")
        if len(row) != w:
            raise MapFormatError(
                f"{p}:{i + k + 1}: map row {k} has {len(row)} characters, the header says width {w}"
            )
        body[k] = row
    if len(body) < h:
        raise MapFormatError(
            f"{p}: the file ends after {len(body)} row(s) of the map, the header says height {h}"
        )
    if len(body) > h:
        raise MapFormatError(
            f"{p}:{i + h + 1}: more rows than the header's height {h} (fix 'height' or "
            "remove the extra rows)"
        )
    check_allocation(8.0 * h * w, f"the {w}x{h} cells of {p}")
    grid = np.frombuffer("".join(body).encode("latin-1"), dtype=np.uint8).reshape(h, w)
    passable = np.isin(grid, np.frombuffer("".join(sorted(_PASSABLE)).encode(), np.uint8))
    blocked = np.isin(grid, np.frombuffer("".join(sorted(_BLOCKED)).encode(), np.uint8))
    unknown = ~(passable | blocked)
    if unknown.any():
        yx = np.argwhere(unknown)[0]
        ch = chr(grid[yx[0], yx[1]])
        raise MapFormatError(
            f"{p}:{i + yx[0] + 1}: unknown terrain character {ch!r} at x={yx[1]}, y={yx[0]} "
            "(passable: . G S; blocked: @ O T W)"
        )
    return GridMap(blocked, res, meta={"source": str(p), "format": "movingai"})


def save_movingai(grid: GridMap, path: str | os.PathLike[str]) -> None:
    """Write a Moving AI ``.map`` file (``.`` free, ``@`` blocked)."""
    rows = np.where(grid.occupancy, "@", ".")
    body = "\n".join("".join(r) for r in rows)
    text = f"type octile\nheight {grid.height}\nwidth {grid.width}\nmap\n{body}\n"
    with atomic_write(path, "w") as fh:
        fh.write(text)


@dataclass(frozen=True)
class Scenario:
    """One line of a Moving AI ``.scen`` file (cells are x = column, y = row)."""

    bucket: int
    map: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


_SCEN_FIELDS = (
    "bucket",
    "map name",
    "map width",
    "map height",
    "start x",
    "start y",
    "goal x",
    "goal y",
    "optimal length",
)
_UINT = re.compile(r"[0-9]{1,9}")
_UFLOAT = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def read_scen(path: str | os.PathLike[str]) -> list[Scenario]:
    """Read a Moving AI ``.scen`` file.

    The first line is ``version 1`` (or ``version 1.0``); every other non-blank
    line has nine tab-separated fields: bucket, map name, map width, map height,
    start x, start y, goal x, goal y (whole numbers, the cells inside the stated
    width and height) and the optimal length (a finite number >= 0). Lines
    without tabs may separate the fields by spaces. Anything else is refused,
    naming the line.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.map.scen"
    >>> _ = f.write_text("version 1\\n0\\tt.map\\t3\\t2\\t0\\t0\\t2\\t1\\t2.41421356\\n")
    >>> read_scen(f)[0].goal
    (2, 1)
    """
    p = Path(path)
    data = _read_bytes(p, factor=40, what="scenario file")
    _refuse_other_format(p, data, "scen")
    out: list[Scenario] = []
    version_seen = False
    for lineno, line in enumerate(_lines(data.decode("latin-1")), start=1):
        if not line.strip():
            continue
        if not version_seen:
            if not re.fullmatch(r"\s*version\s+1(?:\.0)?\s*", line, re.IGNORECASE):
                raise MapFormatError(
                    f"{p}:{lineno}: a scenario file begins with 'version 1', got {_short(line)}"
                )
            version_seen = True
            continue
        out.append(_scen_line(p, lineno, line))
    if not out:
        raise MapFormatError(f"{p}: no scenario lines found")
    return out


def _scen_line(p: Path, lineno: int, line: str) -> Scenario:
    parts = line.rstrip(" \t").split("\t")
    if len(parts) != 9 and len(line.split()) == 9:
        parts = line.split()
    if len(parts) != 9:
        raise MapFormatError(
            f"{p}:{lineno}: expected 9 tab-separated fields ({', '.join(_SCEN_FIELDS)}), "
            f"got {len(parts)}"
        )
    if not parts[1].strip():
        raise MapFormatError(f"{p}:{lineno}: the map name is empty")
    ints = []
    for k in (0, 2, 3, 4, 5, 6, 7):
        field = parts[k].strip()
        if not _UINT.fullmatch(field):
            raise MapFormatError(
                f"{p}:{lineno}: {_SCEN_FIELDS[k]} must be a whole number >= 0, got {_short(field)}"
            )
        ints.append(int(field))
    bucket, w, h, sx, sy, gx, gy = ints
    if w <= 0 or h <= 0:
        raise MapFormatError(f"{p}:{lineno}: map width and height must be positive, got {w}x{h}")
    for name, (x, y) in (("start", (sx, sy)), ("goal", (gx, gy))):
        if not (x < w and y < h):
            raise MapFormatError(
                f"{p}:{lineno}: {name} ({x}, {y}) lies outside the scenario's own {w}x{h} map"
            )
    field = parts[8].strip()
    length = float(field) if _UFLOAT.fullmatch(field) else math.nan
    if not math.isfinite(length):
        raise MapFormatError(
            f"{p}:{lineno}: optimal length must be a finite number >= 0, got {_short(field)}"
        )
    return Scenario(bucket, parts[1], w, h, (sx, sy), (gx, gy), length)


# ----------------------------------------------------------------------- pixels
@dataclass(frozen=True)
class _Pixels:
    """The samples of an image, reduced to what the map readers need.

    ``total`` is ``R + G + B`` of every pixel (``3 * grey`` for grey images, as
    uint16 for samples up to 255, else uint32),
    ``alpha`` the alpha sample (``None`` when the image has no alpha channel),
    both in units of ``maxval``, the largest sample value (255 for 8-bit, 65535
    for 16-bit, 1 for 1-bit images, the header's maxval for Netpbm).
    """

    total: NDArray[np.unsignedinteger[Any]]
    alpha: NDArray[np.unsignedinteger[Any]] | None
    maxval: int

    @property
    def shade(self) -> NDArray[np.float64]:
        """Brightness ``(R + G + B) / (3 maxval)`` in [0, 1] (alpha not included)."""
        return self.total / (3.0 * self.maxval)

    @property
    def transparent(self) -> NDArray[np.bool_]:
        """Pixels whose alpha is below full opacity (none without an alpha channel)."""
        if self.alpha is None:
            return np.zeros(self.total.shape, bool)
        return self.alpha < self.maxval


#: bytes per pixel of the readers' arrays after decoding: the sum of the samples
#: (4), the shade in float64 (8) and a few boolean masks, plus the GridMap copy
_WORK_BYTES_PER_PIXEL = 24
#: the formats Pillow may open for us (its other plugins, e.g. EPS through
#: Ghostscript, are no map formats and only widen what a hostile file can reach)
_PIL_FORMATS = ("PNG", "BMP", "GIF", "JPEG", "TIFF")  # JPEG covers MPO
_PIL_LOCK = threading.Lock()
#: deflate expands at most ~1032:1, so a PNG's file size bounds its pixel count
_DEFLATE_RATIO = 1100


def _total_dtype(maxval: int) -> type[np.unsignedinteger[Any]]:
    """Smallest dtype that holds R + G + B + A of samples up to ``maxval``."""
    return np.uint16 if maxval <= 255 else np.uint32


def _check_pixels(p: Path, w: int, h: int, decoded_bpp: float) -> None:
    """Refuse an empty image and check the decoding memory against the limit."""
    if w <= 0 or h <= 0:
        raise MapFormatError(f"{p}: image is {w}x{h} pixels; a map needs at least one pixel")
    check_allocation(
        w * h * (decoded_bpp + _WORK_BYTES_PER_PIXEL),
        f"the {w}x{h} pixels of {p}",
        hint="use a smaller image",
    )


def _read_pixels(p: Path) -> _Pixels:
    """Read a map image (Netpbm by our own parser, other formats through Pillow)."""
    data = _read_bytes(p, what="image")
    _refuse_other_format(p, data, "image")
    if _sniff(data) == "netpbm":
        return _netpbm_pixels(p, data)
    return _pillow_pixels(p, data)


# ------------------------------------------------------------------- Netpbm
_NETPBM_SKIP = re.compile(rb"(?:[ \t\n\r\v\f]+|#[^\n\r]*)*")
_NETPBM_TOKEN = re.compile(rb"[^ \t\n\r\v\f#]*")
_NETPBM_WS = b" \t\n\r\v\f"
_NETPBM_EOL = re.compile(rb"[\n\r]")
_NETPBM_KIND = {  # magic: (name, channels, plain, has maxval)
    b"P1": ("PBM", 1, True, False),
    b"P2": ("PGM", 1, True, True),
    b"P3": ("PPM", 3, True, True),
    b"P4": ("PBM", 1, False, False),
    b"P5": ("PGM", 1, False, True),
    b"P6": ("PPM", 3, False, True),
}


def _netpbm_header(p: Path, data: bytes) -> tuple[bytes, int, int, int, int]:
    """``(magic, width, height, maxval, raster offset)`` of a Netpbm file.

    The header is the magic number and two or three decimal numbers, separated
    by whitespace and ``#`` comments (to the end of the line); one whitespace
    character ends it. PBM has no maxval (it is 1).
    """
    magic = data[:2]
    name, _, _, has_max = _NETPBM_KIND[magic]
    names = ("width", "height", "maxval") if has_max else ("width", "height")
    values: list[int] = []
    pos = 2
    for field in names:
        skip = _NETPBM_SKIP.match(data, pos)
        pos = skip.end() if skip else pos
        tok = _NETPBM_TOKEN.match(data, pos)
        token = tok.group() if tok else b""
        if not token:
            raise MapFormatError(f"{p}: {name} header ends before its {field}")
        if not re.fullmatch(rb"[0-9]{1,9}", token):
            raise MapFormatError(
                f"{p}: {name} header {field} must be a positive integer, got "
                f"{_short(token.decode('latin-1'))}"
            )
        values.append(int(token))
        pos += len(token)
    w, h = values[0], values[1]
    maxval = values[2] if has_max else 1
    if w <= 0 or h <= 0:
        raise MapFormatError(f"{p}: {name} header declares {w}x{h} pixels; both must be >= 1")
    if not 1 <= maxval <= 65535:
        raise MapFormatError(f"{p}: {name} maxval must be within 1..65535, got {maxval}")
    if data[pos : pos + 1] == b"#":
        # a comment right after the last number: its line end is the one whitespace
        # character before the raster (never skip further: raster bytes may be 0x20)
        eol = _NETPBM_EOL.search(data, pos)
        pos = eol.end() if eol else len(data)
    elif pos < len(data):
        if data[pos] not in _NETPBM_WS:
            raise MapFormatError(f"{p}: {name} header must end with whitespace after the {field}")
        pos += 1
    return magic, w, h, maxval, pos


def _netpbm_pixels(p: Path, data: bytes) -> _Pixels:
    """Decode a PBM, PGM or PPM file (plain P1-P3 or raw P4-P6), first image only."""
    magic, w, h, maxval, pos = _netpbm_header(p, data)
    name, channels, plain, _ = _NETPBM_KIND[magic]
    n = w * h * channels
    have = len(data) - pos
    wide = maxval > 255
    if plain:  # at least one byte per sample (bits) or a digit and a separator
        need = n if magic == b"P1" else 2 * n - 1
    elif magic == b"P4":
        need = h * ((w + 7) // 8)
    else:
        need = n * (2 if wide else 1)
    if have < need:
        raise MapFormatError(
            f"{p}: {name} header declares {w}x{h} pixels ({format_bytes(need)} of samples at "
            f"least) but only {format_bytes(max(have, 0))} follow it; the file is truncated "
            "or the header is wrong"
        )
    _check_pixels(p, w, h, channels * (8 if plain else 2))
    if plain:
        samples = _plain_samples(p, name, data[pos:], n, bits=magic == b"P1")
    elif magic == b"P4":
        rows = np.frombuffer(data, np.uint8, h * ((w + 7) // 8), pos).reshape(h, -1)
        samples = np.unpackbits(rows, axis=1)[:, :w].astype(np.uint32)
    else:
        samples = np.frombuffer(data, ">u2" if wide else np.uint8, n, pos).astype(np.uint32)
    if magic in (b"P1", b"P4"):
        samples = 1 - samples  # PBM: 1 is black
    elif int(samples.max()) > maxval:
        raise MapFormatError(
            f"{p}: {name} sample {int(samples.max())} exceeds the header's maxval {maxval}"
        )
    if channels == 3:
        total = samples.reshape(h, w, 3).sum(axis=2, dtype=_total_dtype(maxval))
    else:
        total = (samples.reshape(h, w) * np.uint32(3)).astype(_total_dtype(maxval))
    return _Pixels(total, None, maxval)


def _plain_samples(p: Path, name: str, body: bytes, n: int, *, bits: bool) -> NDArray[np.uint32]:
    """The first ``n`` samples of a plain (ASCII) Netpbm raster, checked."""
    text = re.sub(rb"#[^\n\r]*", b" ", body)
    bad = text.translate(None, b"0123456789" + _NETPBM_WS)
    if bad:
        at = text.index(bad[:1])
        raise MapFormatError(
            f"{p}: plain {name} samples must be decimal numbers; found {chr(bad[0])!r} at "
            f"byte {at + 1} of the raster"
        )
    if bits:  # P1: every 0 or 1 is a sample, whitespace optional
        digits = text.translate(None, _NETPBM_WS)
        if digits.translate(None, b"01"):
            raise MapFormatError(f"{p}: plain PBM samples must be 0 or 1")
        tokens = np.frombuffer(digits, np.uint8)
        got = tokens.size
        if got == n:
            return (tokens - 48).astype(np.uint32)
    else:
        words = text.split()
        got = len(words)
        if got == n:
            arr = np.array(words)
            if arr.dtype.itemsize > 9:
                raise MapFormatError(f"{p}: plain {name} sample with more than 9 digits")
            return arr.astype(np.uint32)
    raise MapFormatError(
        f"{p}: plain {name} raster has {got} samples, the header declares {n}"
        + (" (a plain file holds one image)" if got > n else "")
    )


# ------------------------------------------------------------------- Pillow
def _pillow_pixels(p: Path, data: bytes) -> _Pixels:
    """Decode a PNG, BMP, GIF, JPEG or TIFF image (its first frame) with Pillow.

    Pillow's own decompression-bomb limit is lifted while we open the file:
    our checks (the declared size against the file size and the memory limit)
    run first instead, and a large map that fits in memory still loads.
    """
    Image.init()  # registers the plugins named in _PIL_FORMATS (TIFF) before open
    with _PIL_LOCK:
        saved = Image.MAX_IMAGE_PIXELS
        Image.MAX_IMAGE_PIXELS = None
        try:
            img = Image.open(io.BytesIO(data), formats=_PIL_FORMATS)
            _check_pil_size(p, img, len(data))
            img.load()
            return _pil_arrays(p, img)
        except ForestnavError:
            raise
        except MemoryError:
            raise ResourceLimitError(f"{p}: out of memory decoding the image") from None
        except UnidentifiedImageError:
            raise MapFormatError(
                f"cannot read image {p}: not a PNG, BMP, GIF, JPEG, TIFF or Netpbm image"
            ) from None
        except (
            Exception
        ) as exc:  # a third-party decoder on hostile bytes: any failure is a bad file
            raise MapFormatError(f"cannot read image {p}: {_first_line(exc)}") from None
        finally:
            Image.MAX_IMAGE_PIXELS = saved


def _check_pil_size(p: Path, img: Image.Image, file_size: int) -> None:
    """The declared size against the file size (raw and deflate tiles), then the memory limit."""
    w, h = img.size
    if w <= 0 or h <= 0:
        raise MapFormatError(f"{p}: image is {w}x{h} pixels; a map needs at least one pixel")
    need = 0
    for tile in getattr(img, "tile", None) or ():
        x0, y0, x1, y1 = tile.extents if hasattr(tile, "extents") else tile[1]
        tw, th = max(0, x1 - x0), max(0, y1 - y0)
        codec = tile.codec_name if hasattr(tile, "codec_name") else tile[0]
        offset = int(tile.offset if hasattr(tile, "offset") else tile[2])
        if codec == "raw":  # at least one bit per pixel, stored as is
            need = max(need, offset + th * ((tw + 7) // 8))
        elif codec == "zip" and img.format == "PNG":  # a filter byte and a bit per pixel
            need = max(need, (th * (1 + (tw + 7) // 8)) // _DEFLATE_RATIO)
    if need > file_size:
        raise MapFormatError(
            f"{p}: image declares {w}x{h} pixels, more than its {format_bytes(file_size)} can "
            "hold; the file is truncated or its header is wrong"
        )
    _check_pixels(p, w, h, 8)


def _pil_arrays(p: Path, img: Image.Image) -> _Pixels:
    """Samples of a loaded Pillow image in every mode a map image may have.

    Palette images take their colours (and transparency) from the palette;
    CMYK and YCbCr images are converted to RGB; 16-bit grey (``I;16``, and
    ``I`` from a 16-bit PNG) keeps its 16 bits; other modes are refused.
    """
    mode = img.mode
    if mode in ("P", "PA", "RGBa", "La") or (
        "transparency" in img.info and mode in ("1", "L", "RGB")
    ):
        keep_alpha = mode in ("PA", "RGBa", "La") or "transparency" in img.info
        img = img.convert("RGBA" if keep_alpha else "RGB")
    elif mode in ("CMYK", "YCbCr", "RGBX"):
        img = img.convert("RGB")
    mode = img.mode
    a = np.asarray(img)
    if mode == "1":
        return _Pixels(a.astype(np.uint16) * np.uint16(3), None, 1)
    if mode == "L":
        return _Pixels(a.astype(np.uint16) * np.uint16(3), None, 255)
    if mode == "LA":
        return _Pixels(a[..., 0].astype(np.uint16) * np.uint16(3), a[..., 1].astype(np.uint16), 255)
    if mode == "RGB":
        return _Pixels(a.sum(axis=2, dtype=np.uint16), None, 255)
    if mode == "RGBA":
        return _Pixels(a[..., :3].sum(axis=2, dtype=np.uint16), a[..., 3].astype(np.uint16), 255)
    if mode.startswith("I;16") or (mode == "I" and img.format == "PNG"):
        v = a.astype(np.int64)
        if v.size and (v.min() < 0 or v.max() > 65535):
            raise MapFormatError(f"{p}: 16-bit image has samples outside 0..65535")
        return _Pixels(v.astype(np.uint32) * np.uint32(3), None, 65535)
    raise MapFormatError(
        f"{p}: image mode {mode!r} has no defined grey scale; save the map as 1-, 8- or "
        "16-bit grey, palette, RGB or RGBA"
    )


# ----------------------------------------------------------------------- images
def read_image(
    path: str | os.PathLike[str],
    *,
    resolution: float = 1.0,
    origin: tuple[float, float] = (0.0, 0.0),
    threshold: float = 128.0,
) -> GridMap:
    """Read an image: a pixel darker than ``threshold`` is an obstacle.

    The grey value of a pixel is ``255 (R + G + B) / (3 maxval)`` (so 16-bit and
    Netpbm images are scaled by their maximum sample, not clipped); a pixel
    whose alpha is below full opacity is *unknown*: blocked, and kept in
    ``meta["unknown"]``. See the module docstring for every image mode.

    Parameters
    ----------
    path
        A PNG, PGM/PPM/PBM, BMP, GIF, JPEG or TIFF file.
    resolution
        Cell size in metres.
    origin
        World position of the lower-left corner, in metres.
    threshold
        Grey value (0-256) below which a pixel is an obstacle.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.pgm"
    >>> _ = f.write_bytes(b"P2 3 1 1000 0 499 1000\\n")
    >>> read_image(f).occupancy.tolist()
    [[True, True, False]]
    """
    p = Path(path)
    res = _check_resolution(resolution)
    org = _check_origin(origin)
    if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real):
        raise InvalidParameterError(f"image threshold must be a number, got {_short(threshold)}")
    if not 0 <= threshold <= 256:
        raise InvalidParameterError(f"image threshold must be within 0..256, got {threshold}")
    px = _read_pixels(p)
    unknown = px.transparent
    # grey < threshold, as total < threshold 3 maxval / 255 (no float copy of a large image)
    occ = (px.total < float(threshold) * 3.0 * px.maxval / 255.0) | unknown
    meta = {"source": str(p), "format": "image", "unknown": unknown}
    return GridMap(occ, res, org, meta=meta)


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


def save_image(
    grid: GridMap, path: str | os.PathLike[str], *, unknown: NDArray[np.bool_] | None = None
) -> None:
    """Write an 8-bit grey image: 0 obstacle, 254 free, 205 unknown (ROS colours)."""
    with atomic_write(path, "wb") as fh:
        _write_image(fh, grid.occupancy, unknown, Path(path))


def _write_image(
    fh: IO[Any], occupancy: NDArray[np.bool_], unknown: NDArray[np.bool_] | None, path: Path
) -> None:
    pix = np.where(occupancy, 0, 254).astype(np.uint8)
    if unknown is not None:
        pix[np.asarray(unknown, bool)] = 205
    ext = path.suffix.lower() if path.suffix.lower() in _SAVE_IMAGE_EXT else ".png"
    Image.fromarray(pix, mode="L").save(fh, format=Image.registered_extensions()[ext])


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


def _yaml_float(doc: dict[str, Any], key: str, default: float | None, p: Path) -> float:
    if key not in doc:
        if default is None:
            raise MapFormatError(f"{p}: ROS map YAML is missing the required key '{key}'")
        return default
    return _number(doc[key], f"'{key}'", p)


def _yaml_origin(doc: dict[str, Any], p: Path) -> tuple[float, float]:
    """``origin: [x, y, yaw]`` (``[x, y]`` accepted); yaw must be 0."""
    origin = doc.get("origin", [0.0, 0.0, 0.0])
    if not isinstance(origin, list | tuple) or len(origin) not in (2, 3):
        raise MapFormatError(f"{p}: 'origin' must be a list [x, y, yaw], got {_short(origin)}")
    try:
        vals = [_number(v, "'origin'", p) for v in origin]
    except MapFormatError as exc:
        if "finite" in str(exc):
            raise
        raise MapFormatError(
            f"{p}: 'origin' must be a list [x, y, yaw] of numbers, got {_short(origin)}"
        ) from None
    if len(vals) == 3 and vals[2] != 0.0:
        raise MapFormatError(f"{p}: rotated maps (origin yaw != 0) are not supported")
    if max(abs(vals[0]), abs(vals[1])) > _MAX_RES:
        raise MapFormatError(
            f"{p}: 'origin' must lie within +-{_MAX_RES:g} m, got {_short(origin)}"
        )
    return vals[0], vals[1]


def _yaml_negate(doc: dict[str, Any], p: Path) -> int:
    """``negate``: 0 or 1, or a YAML bool (nav2 reads an int, else a bool)."""
    v = doc.get("negate", 0)
    if isinstance(v, str) and v.strip() in ("0", "1"):
        v = int(v)
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int) and v in (0, 1):
        return v
    raise MapFormatError(f"{p}: 'negate' must be 0 or 1 (or true/false), got {_short(v)}")


def _yaml_mode(doc: dict[str, Any], p: Path) -> str:
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in {"trinary", "scale", "raw"}:
        raise MapFormatError(f"{p}: 'mode' must be trinary, scale or raw, got {_short(mode)}")
    return mode.lower()


def _yaml_thresholds(doc: dict[str, Any], p: Path) -> tuple[float, float]:
    """``(occupied_thresh, free_thresh)`` with ``0 <= free < occupied <= 1``.

    nav2's map_server loads any two numbers; its map_saver refuses thresholds
    outside this rule, and outside it a map reads as all blocked or all free.
    """
    occ_t = _yaml_float(doc, "occupied_thresh", 0.65, p)
    free_t = _yaml_float(doc, "free_thresh", 0.196, p)
    if not 0.0 <= free_t < occ_t <= 1.0:
        raise MapFormatError(
            f"{p}: 'occupied_thresh' and 'free_thresh' must satisfy "
            f"0 <= free_thresh < occupied_thresh <= 1, got occupied_thresh={occ_t:g}, "
            f"free_thresh={free_t:g}"
        )
    return occ_t, free_t


def _yaml_image(doc: dict[str, Any], key: str, p: Path) -> Path:
    """The image file a key names, relative to the YAML's folder unless absolute."""
    name = doc[key]
    if not isinstance(name, str):
        raise MapFormatError(f"{p}: '{key}' must be a file name, got {_short(name)}")
    if "\x00" in name:
        raise MapFormatError(f"{p}: '{key}' must be a file name without NUL bytes")
    if not name.strip():
        raise MapFormatError(f"{p}: '{key}' is empty; name the map image")
    return _beside(p, name)


def _check_extent(p: Path, res: float, shape: tuple[int, ...]) -> None:
    span = res * max(shape)
    if span > _MAX_RES:
        raise MapFormatError(
            f"{p}: the map spans {span:g} m ({shape[1]}x{shape[0]} cells of {res:g} m), more "
            f"than {_MAX_RES:g} m; check 'resolution'"
        )


def read_ros_yaml(path: str | os.PathLike[str]) -> GridMap:
    """Read a ROS map_server YAML file and its image (see the module docstring).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "m.pgm").write_bytes(b"P2 3 1 255 0 205 254\\n")
    >>> _ = (d / "m.yaml").write_text("image: m.pgm\\nresolution: 0.5\\norigin: [1, 2, 0]\\n")
    >>> g = read_ros_yaml(d / "m.yaml")
    >>> g.occupancy.tolist(), g.meta["unknown"].tolist(), g.origin
    ([[True, True, False]], [[False, True, False]], (1.0, 2.0))
    """
    p = Path(path)
    raw = _read_bytes(p, what="ROS map YAML")
    if len(raw) > _YAML_MAX_BYTES:
        raise MapFormatError(f"{p}: a ROS map YAML larger than 1 MiB is not a map description")
    _refuse_other_format(p, raw, "yaml")
    doc = parse_yaml(raw, p)
    if not isinstance(doc, dict):
        raise MapFormatError(
            f"{p}: a ROS map YAML is a mapping of keys (image, resolution, origin, ...), "
            f"got a {type(doc).__name__}"
        )
    if "image" not in doc:
        raise MapFormatError(f"{p}: ROS map YAML needs an 'image' key")
    res = _yaml_float(doc, "resolution", None, p)
    if not _MIN_RES <= res <= _MAX_RES:
        raise MapFormatError(
            f"{p}: 'resolution' must be between {_MIN_RES:g} and {_MAX_RES:g} metres per "
            f"cell, got {res:g}"
        )
    ox, oy = _yaml_origin(doc, p)
    negate = _yaml_negate(doc, p)
    occ_t, free_t = _yaml_thresholds(doc, p)
    mode = _yaml_mode(doc, p)
    img_path = _yaml_image(doc, "image", p)
    occ, unknown = _ros_pixels(img_path, mode, negate, occ_t, free_t)
    _check_extent(p, res, occ.shape)
    inflation = _yaml_float(doc, "inflation_m", 0.0, p)
    if inflation < 0:
        raise MapFormatError(f"{p}: 'inflation_m' must be >= 0 metres, got {inflation}")
    obstacles = None
    if "raw_image" in doc:
        raw_occ, raw_unknown = _ros_pixels(
            _yaml_image(doc, "raw_image", p), mode, negate, occ_t, free_t
        )
        if raw_occ.shape != occ.shape:
            raise MapFormatError(
                f"{p}: 'raw_image' is {raw_occ.shape[1]}x{raw_occ.shape[0]} pixels but "
                f"'image' is {occ.shape[1]}x{occ.shape[0]}; write both from one map"
            )
        obstacles = (raw_occ | raw_unknown) & (occ | unknown)
    elif inflation > 0 and doc.get("inflation_rule") != INFLATION_RULE:
        # grown from cell centres by an earlier version: a free cell's points keep
        # only inflation_m - sqrt(2) * resolution from the obstacles' points
        inflation = max(0.0, inflation - math.sqrt(2.0) * res)
    crs = doc.get("crs")
    if crs is not None and not isinstance(crs, str):
        raise MapFormatError(f"{p}: 'crs' must be a string such as EPSG:32617, got {_short(crs)}")
    ground = None
    if doc.get("ground_model") is not None:
        ground = ground_from_yaml(doc["ground_model"], p, crs)
    meta = {"source": str(p), "format": "ros", "unknown": unknown, "yaml": doc}
    return GridMap(
        occ | unknown,
        res,
        (ox, oy),
        crs,
        meta,
        inflation_m=inflation,
        obstacles=obstacles,
        ground=ground,
    )


def _beside(yaml_path: Path, name: str) -> Path:
    """An image path of a ROS YAML, relative to the YAML's folder unless absolute."""
    img = Path(name)
    return img if img.is_absolute() else yaml_path.parent / img


def _ros_pixels(
    img_path: Path, mode: str, negate: int, occ_t: float, free_t: float
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """The occupied and unknown masks of a ROS map image, read as nav2's map_io reads it."""
    px = _read_pixels(img_path)
    if mode == "trinary" and px.alpha is not None:
        # nav2 (like ROS 1 map_server) averages the alpha in with R, G, B in trinary mode
        shade = (px.total + px.alpha) / (4.0 * px.maxval)
    else:
        shade = px.shade
    if mode == "raw":
        # the value round(255 shade) is the occupancy itself (negate ignored, as in nav2)
        value = np.floor(shade * 255.0 + 0.5)
        return value == 100, value > 100
    prob = shade if negate else np.subtract(1.0, shade, out=shade)
    occ = prob > occ_t
    free = prob < free_t
    if mode == "scale":
        # nav2 grades the band between the thresholds as rint(100 (p - free) / (occ - free));
        # a grade of 0 is free and 100 occupied in its OccupancyGrid, anything else is a cost
        band = ~(occ | free)
        grade = np.rint((prob[band] - free_t) / (occ_t - free_t) * 100.0)
        free[band] = grade == 0
        occ[band] = grade == 100
    unknown = ~(occ | free)
    if mode == "scale":
        transparent = px.transparent
        unknown |= transparent
        occ &= ~transparent
    return occ, unknown


def ros_yaml_targets(grid: GridMap, path: str | os.PathLike[str]) -> list[Path]:
    """Every file :func:`save_ros_yaml` writes for ``grid`` at ``path`` (the YAML last).

    The PGM; ``<stem>.raw.pgm`` when the map records an inflation and its
    obstacles before it; the ground model's files when it has one
    (:func:`~forestnav.maps.terrain.ground_files`: ``<stem>.ground.asc``, its gap
    grid ``<stem>.ground.gap.asc`` and ``<stem>.ground.prj``); then the YAML.
    """
    yml = Path(path)
    out = [yml.with_suffix(".pgm")]
    if grid.inflation_m > 0 and grid.obstacles is not None:
        out.append(yml.with_suffix(".raw.pgm"))
    if grid.ground is not None:
        out.extend(ground_files(grid.ground, yml))
    out.append(yml)
    return out


def stage_ros_yaml(
    grid: GridMap,
    path: str | os.PathLike[str],
    out: OutputSet,
    *,
    unknown: NDArray[np.bool_] | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Stage the files of :func:`save_ros_yaml` in ``out`` (committed by the caller).

    For a caller that writes the map together with other files (a preview, an
    OctoMap) as one :class:`~forestnav.fileio.OutputSet`. Returns the image path.
    """
    yml = Path(path)
    img = yml.with_suffix(".pgm")
    doc: dict[str, Any] = {
        "image": img.name,
        "mode": "trinary",
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin[0]), float(grid.origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    if grid.crs:
        doc["crs"] = grid.crs
    if unknown is None:
        unknown = grid.meta.get("unknown")
    raw_img = None
    if grid.inflation_m > 0:
        doc["inflation_m"] = float(grid.inflation_m)
        doc["inflation_rule"] = INFLATION_RULE
        if grid.obstacles is not None:
            raw_img = yml.with_suffix(".raw.pgm")
            doc["raw_image"] = raw_img.name
    if extra:
        doc.update(extra)
    with out.open(img) as fh:
        _write_image(fh, grid.occupancy, unknown, img)
    if raw_img is not None:
        with out.open(raw_img) as fh:
            _write_image(fh, grid.raw_occupancy, unknown, raw_img)
    if grid.ground is not None:
        doc["ground_model"] = stage_ground(grid.ground, yml, out)
    with out.open(yml, "w") as fh:
        yaml.safe_dump(doc, fh, sort_keys=False)
    return img


def save_ros_yaml(
    grid: GridMap,
    path: str | os.PathLike[str],
    *,
    unknown: NDArray[np.bool_] | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write a ROS map_server YAML + PGM pair; returns the image path.

    The PGM is written beside the YAML with the same stem (0 = obstacle, 254 =
    free, 205 = unknown); ``crs`` and ``extra`` keys are added to the YAML. A map
    that records an inflation (``grid.inflation_m > 0``) also gets the key
    ``inflation_m`` and, when its obstacles before inflation are known, a second
    image ``<stem>.raw.pgm`` named by the key ``raw_image``, from which
    clearances are measured. A map with a ground model (``grid.ground``) gets
    ``<stem>.ground.asc`` (an ESRI ASCII grid, with the horizontal CRS in
    ``<stem>.ground.prj`` and the gaps in ``<stem>.ground.gap.asc``) and the key
    ``ground_model``
    (:func:`forestnav.maps.terrain.ground_yaml`). All files are written
    together or not at all (:func:`ros_yaml_targets` lists them).
    """
    with OutputSet(ros_yaml_targets(grid, path)) as out:
        img = stage_ros_yaml(grid, path, out, unknown=unknown, extra=extra)
        out.commit()
    return img


# --------------------------------------------------------------------- dispatch
_READERS: dict[str, Callable[..., GridMap]] = {
    "yaml": read_ros_yaml,
    "movingai": read_movingai,
    "npy": read_npy,
    "image": read_image,
}
_OPTIONS = {
    "yaml": (),
    "movingai": ("resolution",),
    "npy": ("resolution",),
    "image": ("resolution", "origin", "threshold"),
}
_FORMAT_NAME = {
    "yaml": "ROS map YAML",
    "movingai": "Moving AI maps",
    "npy": ".npy arrays",
    "image": "images",
}
#: image files a map can be saved as (8-bit grey): PBM cannot hold grey, so not .pbm/.pnm
_SAVE_IMAGE_EXT = _IMAGE_EXT - {".pbm", ".pnm"}
_KIND_BY_EXT = {".yaml": "yaml", ".yml": "yaml", ".map": "movingai", ".npy": "npy"}
_KIND_BY_EXT.update(dict.fromkeys(_IMAGE_EXT, "image"))


def load_map(path: str | os.PathLike[str], **options: Any) -> GridMap | VoxelMap:
    """Load a map: a 3D :class:`~forestnav.maps.voxel.VoxelMap` or a 2D grid map.

    A voxel map YAML (one with a ``voxels`` key) and an OctoMap ``.bt`` give a
    :class:`~forestnav.maps.voxel.VoxelMap` (the ``.bt`` reader takes the options
    ``offset`` and ``unknown``: :func:`~forestnav.maps.voxel.read_voxel_octomap`);
    anything else is a 2D map read by :func:`load_grid`.
    """
    ext = _suffix(path)
    if ext in {".yaml", ".yml", ".bt"}:
        from forestnav.maps import voxel

        if ext == ".bt":
            bad = sorted(set(options) - {"offset", "unknown"})
            if bad:
                raise InvalidParameterError(
                    f"option {', '.join(map(repr, bad))} does not apply to OctoMap files "
                    f"({path}); options taken: offset, unknown"
                )
            return voxel.read_voxel_octomap(Path(path), **options)
        if voxel.is_voxel_yaml(Path(path)):
            if options:
                raise InvalidParameterError(
                    f"option {', '.join(map(repr, sorted(options)))} does not apply to voxel "
                    f"map YAML ({path}); options taken: none"
                )
            return voxel.read_voxel_yaml(Path(path))
    return load_grid(path, **options)


def is_voxel_map_file(path: str | os.PathLike[str]) -> bool:
    """True when :func:`load_map` reads ``path`` as a voxel map (a ``.bt`` or a voxel YAML)."""
    ext = _suffix(path)
    if ext == ".bt":
        return True
    if ext in {".yaml", ".yml"}:
        from forestnav.maps.voxel import is_voxel_yaml

        return is_voxel_yaml(Path(path))
    return False


def _suffix(path: Any) -> str:
    try:
        return Path(path).suffix.lower()
    except TypeError:
        raise InvalidParameterError(f"a map path must be a file name, got {_short(path)}") from None


def load_grid(path: str | os.PathLike[str], **options: Any) -> GridMap:
    """Load a 2D grid map, choosing the reader by extension, else by content.

    A file whose content is recognisably another format than its extension
    says (a PNG named ``.map``, an ``.npz`` named ``.npy``) is refused with a
    message naming both.

    Parameters
    ----------
    path
        ``.yaml``/``.yml`` (ROS), ``.map`` (Moving AI), ``.npy``, or an image.
    options
        Passed to the reader: ``resolution`` (Moving AI, ``.npy``, images),
        ``origin`` and ``threshold`` (images). An option the chosen reader does
        not take raises :class:`~forestnav.errors.InvalidParameterError`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.map"
    >>> _ = f.write_text("type octile\\nheight 1\\nwidth 2\\nmap\\n.@\\n")
    >>> load_grid(f, resolution=0.5).resolution
    0.5
    """
    try:
        p = Path(path)
    except TypeError:
        raise InvalidParameterError(f"a map path must be a file name, got {_short(path)}") from None
    ext = p.suffix.lower()
    if ext == ".scen":
        kind = "scen"
    elif ext in _KIND_BY_EXT:
        kind = _KIND_BY_EXT[ext]
    else:
        head, _ = _read_head(p, 4096)
        sniffed = _sniff(head)
        kind = "image" if sniffed in _IMAGE_KINDS else str(sniffed)
    if kind == "scen":
        raise MapFormatError(
            f"{p} is a Moving AI .scen scenario file, not a map; pass the map it names "
            "(or run forestnav scen on it)"
        )
    if ext in {".yaml", ".yml", ".bt"}:
        from forestnav.maps.voxel import is_voxel_yaml

        if ext == ".bt" or is_voxel_yaml(p):
            raise MapFormatError(
                f"{p} is a 3D voxel map; this needs a 2D grid map (plan on it with forestnav "
                "plan, or project a band of its layers with VoxelMap.project)"
            )
    if kind not in _READERS:
        raise MapFormatError(
            f"cannot tell the map format of {p}: use .yaml (ROS), .map (Moving AI), .npy or "
            "an image"
        )
    bad = sorted(set(options) - set(_OPTIONS[kind]))
    if bad:
        takes = ", ".join(_OPTIONS[kind]) or "none"
        raise InvalidParameterError(
            f"option {', '.join(map(repr, bad))} does not apply to {_FORMAT_NAME[kind]} "
            f"({p}); options taken: {takes}"
        )
    return _READERS[kind](p, **options)


def save_map(grid: GridMap, path: str | os.PathLike[str]) -> None:
    """Save a map, choosing the writer by extension (.yaml, .map, .npy, image)."""
    ext = Path(path).suffix.lower()
    if ext in {".yaml", ".yml"}:
        save_ros_yaml(grid, path)
    elif ext == ".map":
        save_movingai(grid, path)
    elif ext == ".npy":
        save_npy(grid, path)
    elif ext in _SAVE_IMAGE_EXT:
        save_image(grid, path)
    else:
        raise MapFormatError(
            f"cannot save a map as {ext or 'no extension'}: use .yaml, .map, .npy or .png"
        )
