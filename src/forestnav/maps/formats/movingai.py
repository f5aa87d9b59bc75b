"""Moving AI benchmark maps (``.map``) and their scenario files (``.scen``).

``.map`` (``type octile / height / width / map`` header): ``.``, ``G``, ``S``
passable; ``@``, ``O``, ``T``, ``W`` blocked. Only ``type octile`` (the one type
the format defines); exactly ``height`` rows of exactly ``width`` characters;
CRLF, trailing blank lines and spaces after a row tolerated. ``.scen`` files via
:func:`read_scen` (``version 1``, nine fields a line, cells inside the stated map
size, a finite optimal length >= 0).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forestnav.errors import (
    MapFormatError,
)
from forestnav.fileio import atomic_write
from forestnav.limits import check_allocation
from forestnav.maps.formats._read import (
    _check_resolution,
    _lines,
    _read_bytes,
    _refuse_other_format,
    _short,
)
from forestnav.maps.grid import GridMap

_PASSABLE = frozenset(".GS")


_BLOCKED = frozenset("@OTW")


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
    # a UTF-8 byte-order mark (an editor's) before "type octile" is no part of the header
    lines = _lines(data.removeprefix(b"\xef\xbb\xbf").decode("latin-1"))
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
            if re.fullmatch(r"[0-9]{10,}", value):
                raise MapFormatError(
                    f"{p}:{i}: Moving AI {key!r} of {_short(value)} cells is too large: at most "
                    "999,999,999 (and the file's own rows bound it)"
                )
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
