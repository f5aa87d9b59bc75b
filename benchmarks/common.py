"""Shared helpers of the forestnav benchmarks: maps, path checks, timing, tables, JSON.

Nothing here imports forestnav, so the helpers also serve benchmarks of the peers alone.
Cells are ``(x, y)`` = (column, row from the top); ``occ[y, x]`` is True on obstacles.
"""

from __future__ import annotations

import gc
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "SQRT2",
    "Case",
    "environment",
    "fmt",
    "geomean",
    "markdown_table",
    "maze_map",
    "median",
    "octile_cost",
    "path_problem",
    "room_map",
    "time_once",
    "write_json",
]

SQRT2 = math.sqrt(2.0)


@dataclass
class Case:
    """One benchmark query: a map and a start/goal pair (cells ``(x, y)``)."""

    name: str
    family: str
    occ: NDArray[np.bool_]
    start: tuple[int, int]
    goal: tuple[int, int]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def size(self) -> str:
        h, w = self.occ.shape
        return f"{w}x{h}"


# ---------------------------------------------------------------------- maps
def maze_map(size: int, corridor: int = 1, seed: int = 0) -> Case:
    """A perfect maze (randomised depth-first search) on a ``size x size`` grid.

    The maze has ``n = (size + 1) // (corridor + 1)`` cells per axis; cell ``i``
    covers ``corridor`` grid cells followed by a one-cell wall, and the last cell
    also takes the remainder so that the free space reaches the map's last row and
    column. A passage between two maze cells opens the whole shared wall segment
    (``corridor`` cells wide). Start ``(0, 0)`` and goal ``(size-1, size-1)`` lie in
    opposite corners and are joined by exactly one corridor route.

    Randomness: ``numpy.random.default_rng(seed)``, drawn up front.
    """
    if corridor < 1:
        raise ValueError(f"corridor width must be >= 1, got {corridor}")
    pitch = corridor + 1
    n = (size + 1) // pitch
    if n < 2:
        raise ValueError(f"a {size}x{size} map is too small for corridors of width {corridor}")
    lo = np.arange(n) * pitch  # first grid cell of each maze cell
    hi = lo + corridor  # one past its last grid cell (= the wall after it)
    hi[-1] = size
    occ = np.ones((size, size), dtype=bool)
    inside = np.concatenate([np.arange(a, b) for a, b in zip(lo, hi, strict=True)])
    occ[np.ix_(inside, inside)] = False  # cell interiors; walls and pillars stay blocked

    visited = np.zeros(n * n, dtype=bool)
    rng = np.random.default_rng(seed)
    draws = rng.random(2 * n * n).tolist()
    k = 0
    stack = [0]
    visited[0] = True
    steps = ((1, 0), (-1, 0), (0, 1), (0, -1))
    while stack:
        cur = stack[-1]
        cy, cx = divmod(cur, n)
        options = []
        for dx, dy in steps:
            nx, ny = cx + dx, cy + dy
            if 0 <= nx < n and 0 <= ny < n and not visited[ny * n + nx]:
                options.append((nx, ny, dx, dy))
        if not options:
            stack.pop()
            continue
        nx, ny, dx, dy = options[int(draws[k] * len(options))]
        k += 1
        if dx:  # open the vertical wall between columns cx and nx along row cy
            wall_x = hi[min(cx, nx)]
            occ[lo[cy] : hi[cy], wall_x] = False
        else:
            wall_y = hi[min(cy, ny)]
            occ[wall_y, lo[cx] : hi[cx]] = False
        visited[ny * n + nx] = True
        stack.append(ny * n + nx)
    return Case(
        name=f"maze{size}-w{corridor}-s{seed}",
        family=f"maze w{corridor}",
        occ=occ,
        start=(0, 0),
        goal=(size - 1, size - 1),
        meta={
            "generator": "dfs_maze",
            "corridor": corridor,
            "seed": seed,
            "blocked": float(occ.mean()),
        },
    )


def room_map(size: int, room: int = 31, door: int = 4, extra: float = 0.3, seed: int = 0) -> Case:
    """Square rooms of ``room`` cells behind 1-cell walls, joined by doors ``door`` cells wide.

    The doors of a random spanning tree of the rooms keep every room reachable; each
    other wall between two rooms gets a door too with probability ``extra``. Start
    ``(0, 0)`` and goal ``(size-1, size-1)`` lie in opposite corner rooms (the last
    row and column of rooms take the remainder of the map).

    Randomness: ``numpy.random.default_rng(seed)``.
    """
    pitch = room + 1
    n = (size + 1) // pitch
    if n < 2 or door > room:
        raise ValueError(f"a {size}x{size} map is too small for rooms of {room} cells")
    lo = np.arange(n) * pitch
    hi = lo + room
    hi[-1] = size
    occ = np.ones((size, size), dtype=bool)
    for a, b in zip(lo, hi, strict=True):
        for c, d in zip(lo, hi, strict=True):
            occ[a:b, c:d] = False
    rng = np.random.default_rng(seed)
    # walls: (cell, neighbour) pairs; a random spanning tree by randomised Kruskal
    walls = [(y * n + x, y * n + x + 1) for y in range(n) for x in range(n - 1)]
    walls += [(y * n + x, (y + 1) * n + x) for y in range(n - 1) for x in range(n)]
    order = rng.permutation(len(walls))
    parent = list(range(n * n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for k in order:
        a, b = walls[k]
        ra, rb = find(a), find(b)
        if ra != rb or rng.random() < extra:
            parent[ra] = rb
            ay, ax = divmod(a, n)
            by = b // n
            if ay == by:  # vertical wall after column ax
                x = hi[ax]
                y0 = lo[ay] + int(rng.integers(0, hi[ay] - lo[ay] - door + 1))
                occ[y0 : y0 + door, x] = False
            else:  # horizontal wall after row ay
                y = hi[ay]
                x0 = lo[ax] + int(rng.integers(0, hi[ax] - lo[ax] - door + 1))
                occ[y, x0 : x0 + door] = False
    return Case(
        name=f"rooms{size}-r{room}-s{seed}",
        family="rooms",
        occ=occ,
        start=(0, 0),
        goal=(size - 1, size - 1),
        meta={"generator": "room_grid", "room": room, "door": door, "extra": extra, "seed": seed},
    )


# ---------------------------------------------------------------- path checks
def octile_cost(path: NDArray[Any] | None) -> float:
    """Octile cost of a grid path given as ``(N, 2)`` cells (inf for no path)."""
    if path is None or len(path) == 0:
        return math.inf
    p = np.asarray(path, dtype=np.int64)
    d = np.abs(np.diff(p, axis=0))
    diag = (d[:, 0] == 1) & (d[:, 1] == 1)
    return float((~diag).sum() + SQRT2 * diag.sum())


def path_problem(
    occ: NDArray[np.bool_],
    path: NDArray[Any],
    start: tuple[int, int],
    goal: tuple[int, int],
    *,
    corner_cutting: bool,
) -> str:
    """Return ``""`` if ``path`` is a valid 8-connected path under the corner rule, else why not."""
    p = np.asarray(path, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
        return "malformed path"
    if tuple(p[0]) != tuple(start) or tuple(p[-1]) != tuple(goal):
        return "wrong endpoints"
    h, w = occ.shape
    if (p[:, 0] < 0).any() or (p[:, 0] >= w).any() or (p[:, 1] < 0).any() or (p[:, 1] >= h).any():
        return "leaves the map"
    if occ[p[:, 1], p[:, 0]].any():
        return "enters an obstacle"
    d = np.diff(p, axis=0)
    if (np.abs(d) > 1).any() or (np.abs(d).sum(axis=1) == 0).any():
        return "non-adjacent step"
    if not corner_cutting:
        diag = (d[:, 0] != 0) & (d[:, 1] != 0)
        a = p[:-1][diag]
        b = p[1:][diag]
        if occ[a[:, 1], b[:, 0]].any() or occ[b[:, 1], a[:, 0]].any():
            return "cuts a corner"
    return ""


# -------------------------------------------------------------------- timing
def time_once(fn: Callable[[], Any]) -> tuple[float, Any]:
    """Wall time in seconds of one call (garbage collected first) and its return value."""
    gc.collect()
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def median(values: Sequence[float]) -> float:
    """Median of the repeats (nan for none)."""
    return float(statistics.median(values)) if values else math.nan


def geomean(values: Sequence[float]) -> float:
    """Geometric mean of positive finite values (nan for none)."""
    v = [x for x in values if x > 0 and math.isfinite(x)]
    return float(math.exp(sum(math.log(x) for x in v) / len(v))) if v else math.nan


# -------------------------------------------------------------------- output
def fmt(value: Any, digits: int = 3) -> str:
    """Compact cell text: ``-`` for missing values, fixed decimals for floats."""
    if value is None:
        return "-"
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        if math.isinf(value):
            return "inf"
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub Markdown table with padded columns (numbers right-aligned)."""
    cells = [[str(c) for c in r] for r in rows]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]
    numeric = [all(_is_number(r[i]) for r in cells) and bool(cells) for i in range(len(headers))]

    def line(vals: Sequence[str]) -> str:
        out = [
            v.rjust(w) if num else v.ljust(w)
            for v, w, num in zip(vals, widths, numeric, strict=True)
        ]
        return "| " + " | ".join(out) + " |"

    sep = (
        "|"
        + "|".join(
            ("-" * (w + 1) + ":") if num else ("-" * (w + 2))
            for w, num in zip(widths, numeric, strict=True)
        )
        + "|"
    )
    return "\n".join([line(list(headers)), sep, *(line(r) for r in cells)])


def _is_number(text: str) -> bool:
    if text in {"-", "inf"}:
        return True
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented JSON via a temporary file and a rename."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=target.name + ".", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(obj, fh, indent=2, default=_json_default, allow_nan=True)
            fh.write("\n")
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def environment(packages: Sequence[str]) -> dict[str, Any]:
    """Python, platform, CPU and the installed versions of ``packages`` (None if missing)."""
    versions: dict[str, str | None] = {}
    for name in packages:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    cpu = platform.processor() or platform.machine()
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.startswith("model name"):
                cpu = ln.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "packages": versions,
    }
