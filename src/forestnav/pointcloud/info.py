"""What a point cloud holds, and the ingest settings it suggests (``forestnav info``).

:func:`cloud_info` reads a cloud once and describes it: its extent, its point
count and density over the area it covers, its height range, its ground (class
2 returns, or the estimated ground of :func:`~forestnav.pointcloud.ground.ground_model`),
its classes, whether it looks height-normalised
(:func:`~forestnav.pointcloud.ground.normalised_check`), and a suggested cell
and band for :func:`~forestnav.pointcloud.ingest.ingest`.

The suggested cell
------------------
An obstacle in the flight band is mapped from the returns that hit it. A cell
finer than the spacing of those returns leaves holes inside an obstacle; a
coarser one blurs the gaps a vehicle flies through. :func:`suggest_cell` takes
the band's returns and, for each cell of :data:`CELL_LADDER` in turn (finest
first), counts the returns in every cell that holds any (an *obstacle cell*):
the suggestion is the finest cell at which the median obstacle cell holds at
least :data:`FEW_RETURNS` returns. On the shared clouds (band 1-3 m above
ground): the TLS, MLS and plantation scans reach it at 0.05 m (a median of 11 to
26 returns per obstacle cell), the drone scan at 0.25 m (3).

Sparse airborne scans never reach it below a metre: their band returns are
single hits on shrubs and stems, about a pulse spacing apart (a median of one
return per obstacle cell at every cell up to 0.5 m on ``lidR_MixedConifer.laz``
and ``lidR_Topography.laz``). Cells coarser than :data:`MAX_CELL_M` would leave
no room to fly between stems a few metres apart (the default clearance is
0.55 m), so those get :data:`MAX_CELL_M` with a closing
(:func:`~forestnav.pointcloud.raster.close_obstacles`) that joins the returns
of one obstacle: ``n = round(spacing / (2 cell))`` cells (a closing of ``n``
joins fragments up to ``2 n`` cells apart), ``spacing`` the median distance from
a band return to its nearest neighbour in (x, y, height), at least 1 and at most
:data:`MAX_CLOSING`. Both sparse shared clouds get the README's ALS recipe,
``--cell 0.5 --closing 1`` (their returns 0.52 and 1.01 m apart).

``forestnav ingest`` warns when its cell is more than :data:`WARN_RATIO` times
finer or coarser than the suggestion for its own band (:func:`cell_warning`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from forestnav.errors import PointCloudError
from forestnav.maps.terrain import NormalisedCheck, horizontal_unit, split_crs
from forestnav.pointcloud.cloud import PointCloud
from forestnav.pointcloud.formats import read_cloud
from forestnav.pointcloud.formats.octomap import OctoTree, is_octomap_file, read_octomap_tree
from forestnav.pointcloud.ground import (
    GROUND_CLASSES,
    GroundModel,
    ground_model,
    normalised_check,
)
from forestnav.pointcloud.ingest import IngestConfig

__all__ = [
    "ASPRS_CLASSES",
    "CELL_LADDER",
    "FEW_RETURNS",
    "MAX_CELL_M",
    "MAX_CLOSING",
    "WARN_RATIO",
    "CellSuggestion",
    "CloudInfo",
    "cell_warning",
    "cloud_info",
    "suggest_cell",
]

#: The cells :func:`suggest_cell` tries, metres, finest first (multiples of the 5 cm voxel).
CELL_LADDER = (0.05, 0.1, 0.25, 0.5)

#: Returns the median obstacle cell needs for its cell to be suggested.
FEW_RETURNS = 3

#: The coarsest cell suggested: coarser cells leave no room between stems a few metres apart.
MAX_CELL_M = CELL_LADDER[-1]

#: The widest closing suggested for sparse returns (it joins gaps up to twice as many cells).
MAX_CLOSING = 2

#: ``ingest`` warns when its cell and the suggestion differ by more than this factor.
WARN_RATIO = 3.0

#: ASPRS LAS 1.4 standard point classes (R15 table 17); 19-63 reserved, 64-255 user defined.
ASPRS_CLASSES = {
    0: "never classified",
    1: "unassigned",
    2: "ground",
    3: "low vegetation",
    4: "medium vegetation",
    5: "high vegetation",
    6: "building",
    7: "low point (noise)",
    8: "reserved (model key-point in LAS 1.0-1.3)",
    9: "water",
    10: "rail",
    11: "road surface",
    12: "reserved (overlap in LAS 1.0-1.3)",
    13: "wire guard (shield)",
    14: "wire conductor (phase)",
    15: "transmission tower",
    16: "wire-structure connector",
    17: "bridge deck",
    18: "high noise",
}

#: Points an average footprint cell holds (the cell of the occupied area, see :func:`cloud_info`).
_FOOTPRINT_POINTS = 10.0


@dataclass(frozen=True)
class CellSuggestion:
    """A cell size (and closing) for the band's returns, and why (see the module docstring).

    Attributes
    ----------
    cell_m
        The suggested cell, in the cloud's horizontal unit.
    closing_cells
        The suggested closing radius in cells (0: none).
    reason
        One sentence: what was measured and what follows.
    returns
        Band returns looked at.
    median_per_cell
        Median returns per obstacle cell at ``cell_m`` (0 without returns).
    spacing_m
        Median distance from a band return to its nearest neighbour in (x, y,
        height); ``NaN`` with fewer than two returns.
    """

    cell_m: float
    closing_cells: int
    reason: str
    returns: int
    median_per_cell: float
    spacing_m: float

    @property
    def ingest_args(self) -> list[str]:
        """The ``forestnav ingest`` options of the suggestion (``--cell``, ``--closing``)."""
        args = ["--cell", f"{self.cell_m:g}"]
        if self.closing_cells:
            args += ["--closing", str(self.closing_cells)]
        return args


def _median_per_cell(xy: NDArray[np.float64], cell: float) -> float:
    """Median count of points in the cells of a ``cell`` lattice that hold any."""
    ij = np.floor(xy / cell).astype(np.int64)
    ij -= ij.min(axis=0)
    key = ij[:, 0] * (int(ij[:, 1].max()) + 1) + ij[:, 1]
    _, counts = np.unique(key, return_counts=True)
    return float(np.median(counts))


def suggest_cell(band_xyz: ArrayLike, *, few: int = FEW_RETURNS) -> CellSuggestion:
    """The cell at which an obstacle cell of the band holds a few returns (module docstring).

    Parameters
    ----------
    band_xyz
        ``(N, 3)`` x, y and height above ground of the band's returns.
    few
        Returns the median obstacle cell needs (>= 1).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> dense = np.column_stack([rng.uniform(0, 10, (200000, 2)), rng.uniform(1, 3, 200000)])
    >>> suggest_cell(dense).cell_m
    0.05
    >>> sparse = np.column_stack([rng.uniform(0, 90, (500, 2)), rng.uniform(1, 3, 500)])
    >>> s = suggest_cell(sparse)
    >>> s.cell_m, s.closing_cells, s.ingest_args
    (0.5, 2, ['--cell', '0.5', '--closing', '2'])
    """
    p = np.asarray(band_xyz, dtype=np.float64).reshape(-1, 3)
    n = len(p)
    if n == 0:
        return CellSuggestion(
            MAX_CELL_M, 0, "no returns in the band: nothing to size the cells by", 0, 0.0, math.nan
        )
    medians: list[float] = []
    for cell in CELL_LADDER:
        medians.append(_median_per_cell(p[:, :2], cell))
        if medians[-1] >= few:
            finer = (
                f"; at {CELL_LADDER[len(medians) - 2]:g} m only {medians[-2]:g}"
                if len(medians) > 1
                else f" ({cell:g} m is the finest cell suggested, the default voxel)"
            )
            reason = (
                f"{n:,} band returns: an obstacle cell of {cell:g} m holds {medians[-1]:g} "
                f"of them (median){finer}"
            )
            return CellSuggestion(cell, 0, reason, n, medians[-1], _spacing(p))
    spacing = _spacing(p)
    # a closing of n cells joins fragments up to 2 n cells apart: one spacing
    closing = 1 if not math.isfinite(spacing) else round(spacing / (2.0 * MAX_CELL_M))
    closing = min(max(closing, 1), MAX_CLOSING)
    reason = (
        f"{n:,} band returns, sparse: an obstacle cell holds {medians[-1]:g} (median) even at "
        f"{MAX_CELL_M:g} m, and the returns lie {spacing:.2f} m apart (median, nearest "
        f"neighbour); {MAX_CELL_M:g} m cells (coarser ones leave no room between stems) with "
        f"a closing of {closing} to join the returns of one obstacle"
    )
    if math.isfinite(spacing) and spacing > 2 * MAX_CLOSING * MAX_CELL_M:
        reason += "; the returns are too sparse to outline obstacles: check the map"
    return CellSuggestion(MAX_CELL_M, closing, reason, n, medians[-1], spacing)


def _spacing(p: NDArray[np.float64]) -> float:
    """Median distance from a point to its nearest neighbour (``NaN`` below two points)."""
    if len(p) < 2:
        return math.nan
    d, _ = cKDTree(p).query(p, k=2)
    return float(np.median(d[:, 1]))


def cell_warning(cell_m: float, suggestion: CellSuggestion) -> str | None:
    """A one-line warning when ``cell_m`` is :data:`WARN_RATIO` times off the suggestion."""
    if suggestion.returns == 0:
        return None
    ratio = float(cell_m) / suggestion.cell_m
    slack = 1.0 + 1e-9  # 0.3 / 0.1 is 3.0000000000000004
    if 1.0 / (WARN_RATIO * slack) <= ratio <= WARN_RATIO * slack:
        return None
    how = f"{ratio:.3g}x coarser" if ratio > 1 else f"{1 / ratio:.3g}x finer"
    c, m = suggestion.cell_m, suggestion.median_per_cell
    why = (
        f"sparse: a median of {m:g} per obstacle cell even at {c:g} m"
        if suggestion.closing_cells
        else f"a median of {m:g} per obstacle cell at {c:g} m"
    )
    return (
        f"the cell {cell_m:.4g} m is {how} than the {c:g} m suggested for the band's "
        f"{suggestion.returns:,} returns ({why}): consider {' '.join(suggestion.ingest_args)} "
        "(forestnav info explains)"
    )


@dataclass(frozen=True, eq=False)
class CloudInfo:
    """What :func:`cloud_info` found; :meth:`as_dict` is the JSON of ``forestnav info``.

    Lengths are in the cloud's horizontal unit (``unit``), heights in its
    vertical unit, areas in square units.
    """

    source: str
    points: int
    crs: str | None
    unit: str
    extent: tuple[float, float, float, float]
    occupied_area: float
    footprint_cell: float
    z_range: tuple[float, float]
    ground_method: str | None
    ground_range: tuple[float, float] | None
    ground_samples: int
    height_percentiles: tuple[float, float, float]
    classes: dict[int, int]
    normalised: NormalisedCheck | None
    band_m: tuple[float, float]
    band_returns: int
    band_reason: str
    suggestion: CellSuggestion

    @property
    def density(self) -> float:
        """Points per square unit over the occupied area."""
        return self.points / self.occupied_area if self.occupied_area > 0 else math.inf

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON values (``forestnav info --json``)."""
        x0, y0, x1, y1 = self.extent
        check = self.normalised
        s = self.suggestion
        return {
            "source": self.source,
            "points": self.points,
            "crs": self.crs,
            "crs_horizontal": split_crs(self.crs)[0],
            "vertical_datum": split_crs(self.crs)[1],
            "unit": self.unit,
            "extent": {
                "xmin": x0,
                "ymin": y0,
                "xmax": x1,
                "ymax": y1,
                "width": x1 - x0,
                "height": y1 - y0,
            },
            "occupied_area": self.occupied_area,
            "footprint_cell": self.footprint_cell,
            "density": self.density,
            "z": {"min": self.z_range[0], "max": self.z_range[1]},
            "ground": None
            if self.ground_method is None
            else {
                "method": self.ground_method,
                "min": None if self.ground_range is None else self.ground_range[0],
                "max": None if self.ground_range is None else self.ground_range[1],
                "samples": self.ground_samples,
            },
            "height_above_ground": dict(
                zip(("p1", "p50", "p99"), self.height_percentiles, strict=True)
            ),
            "classes": [
                {"class": c, "name": _class_name(c), "count": n}
                for c, n in sorted(self.classes.items())
            ],
            "normalised": None
            if check is None
            else {
                "normalised": check.normalised,
                "ground_p1": check.low_m,
                "ground_median": check.median_m,
                "ground_p99": check.high_m,
                "samples": check.samples,
            },
            "band": {
                "band_m": list(self.band_m),
                "returns": self.band_returns,
                "spacing": s.spacing_m,
                "median_per_cell": s.median_per_cell,
            },
            "suggested": {
                "cell_m": s.cell_m,
                "band_m": list(self.band_m),
                "closing_cells": s.closing_cells,
                "reason": f"{self.band_reason}; {s.reason}",
                "ingest_args": ["--band", _band_text(self.band_m), *s.ingest_args],
            },
        }


def _band_text(band: tuple[float, float]) -> str:
    return f"{band[0]:g}:{band[1]:g}"


def _class_name(code: int) -> str:
    if code in ASPRS_CLASSES:
        return ASPRS_CLASSES[code]
    return "reserved" if code < 64 else "user defined"


def _occupied_area(xy: NDArray[np.float64], n: int) -> tuple[float, float]:
    """``(area, cell)``: the cells holding points, enclosed gaps filled, on a coarse lattice.

    The cell is at least 1 unit and large enough for :data:`_FOOTPRINT_POINTS`
    points on average over the extent, so that a sparse cloud's gaps between
    returns do not count as unscanned.
    """
    lo = xy.min(axis=0)
    span = np.maximum(xy.max(axis=0) - lo, 1e-9)
    cell = max(1.0, math.sqrt(_FOOTPRINT_POINTS * float(span[0] * span[1]) / max(n, 1)))
    ij = np.floor((xy - lo) / cell).astype(np.int64)
    shape = ij.max(axis=0) + 1
    hit = np.zeros((int(shape[0]), int(shape[1])), dtype=bool)
    hit[ij[:, 0], ij[:, 1]] = True
    return float(ndimage.binary_fill_holes(hit).sum()) * cell * cell, cell


def _suggest_band(heights: NDArray[np.float64]) -> tuple[tuple[float, float], str]:
    """The ingest default band, lowered to the cloud's top when its returns end below it."""
    lo, hi = IngestConfig().band_m
    top = float(np.percentile(heights, 99.0))
    if top < hi:
        band = (lo, max(lo + 0.5, math.floor(top * 10) / 10))
        return band, (
            f"band {band[0]:g}..{band[1]:g} m: ingest's {lo:g}..{hi:g} m lowered to the "
            f"cloud's top ({top:.2f} m above ground, 99th percentile)"
        )
    return (lo, hi), f"band {lo:g}..{hi:g} m above ground, ingest's default"


def cloud_info(
    source: str | os.PathLike[str] | PointCloud, *, band_m: tuple[float, float] | None = None
) -> CloudInfo:
    """Describe a point cloud and suggest a cell and band for ingest (see the module docstring).

    Parameters
    ----------
    source
        A cloud file (any format :func:`~forestnav.pointcloud.formats.read_cloud`
        reads) or a :class:`~forestnav.pointcloud.cloud.PointCloud`.
    band_m
        The band to size the cell for (heights above ground); default the ingest
        default, lowered to the cloud's 99th percentile of height above ground
        when that lies below its top.

    The ground is :func:`~forestnav.pointcloud.ground.ground_model` with ingest's
    defaults (class 2 and 9 returns when there are any, else estimated). The
    occupied area is the cells of a coarse lattice that hold returns, enclosed
    gaps filled (lakes, occlusion shadows); its cell (``footprint_cell``) is the
    larger of 1 unit and the one that holds 10 returns on average over the
    extent.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> ground = np.column_stack([rng.uniform(0, 20, (4000, 2)), np.zeros(4000)])
    >>> t = np.linspace(0, 2 * np.pi, 90, endpoint=False)
    >>> z = np.repeat(np.linspace(0, 4, 81), 90)
    >>> trunk = np.column_stack([10 + 0.2 * np.cos(np.tile(t, 81)),
    ...                          10 + 0.2 * np.sin(np.tile(t, 81)), z])
    >>> info = cloud_info(PointCloud(np.vstack([ground, trunk]),
    ...                   np.r_[np.full(4000, 2), np.full(len(trunk), 5)]))
    >>> info.points, info.ground_method, sorted(info.classes), info.suggestion.cell_m
    (11290, 'classified', [2, 5], 0.05)
    """
    tree = None
    if isinstance(source, PointCloud):
        cloud = source
    elif is_octomap_file(source):  # its occupied leaves' centres, one point each
        tree = read_octomap_tree(source)
        cloud = tree.cloud()
    else:
        cloud = read_cloud(source)
    name = (
        cloud.source or "in-memory cloud"
        if isinstance(source, PointCloud)
        else str(Path(os.fspath(source)))
    )
    n = len(cloud)
    if n == 0:
        raise PointCloudError(f"the point cloud {name} has no points")
    xmin, ymin, zmin, xmax, ymax, zmax = cloud.bounds
    area, fcell = _occupied_area(cloud.xyz[:, :2], n)
    classes: dict[int, int] = {}
    if cloud.classification is not None:
        codes, counts = np.unique(cloud.classification, return_counts=True)
        classes = {int(c): int(k) for c, k in zip(codes, counts, strict=True)}
    ground = ground_model(cloud, method="auto", **IngestConfig().ground_options())
    # auto always builds a ground (classified or estimated); z itself were the heights otherwise
    heights = cloud.xyz[:, 2] if ground is None else ground.height_of(cloud.xyz)
    if band_m is None:
        band, band_reason = _suggest_band(heights)
    else:
        band = (float(band_m[0]), float(band_m[1]))
        band_reason = f"band {band[0]:g}..{band[1]:g} m above ground, as asked"
    sel = (heights >= band[0]) & (heights <= band[1])
    band_xyz = np.column_stack([cloud.xyz[sel, :2], heights[sel]])
    p1, p50, p99 = (float(v) for v in np.percentile(heights, [1.0, 50.0, 99.0]))
    to_m = split_crs(cloud.crs)[3] or 1.0
    return CloudInfo(
        source=name,
        points=n,
        crs=cloud.crs,
        unit=horizontal_unit(cloud.crs),
        extent=(xmin, ymin, xmax, ymax),
        occupied_area=area,
        footprint_cell=fcell,
        z_range=(zmin, zmax),
        ground_method=None if ground is None else ground.method,
        ground_range=_ground_range(cloud, ground),
        ground_samples=0 if ground is None else ground.seeds,
        height_percentiles=(p1, p50, p99),
        classes=classes,
        normalised=None if ground is None else normalised_check(ground, to_metres=to_m),
        band_m=band,
        band_returns=int(sel.sum()),
        band_reason=band_reason,
        suggestion=suggest_cell(band_xyz) if tree is None else _tree_cell(tree, len(band_xyz)),
    )


def _tree_cell(tree: OctoTree, returns: int) -> CellSuggestion:
    """An OctoMap's own leaves: ingest maps a tree on them (its cells are the tree's columns)."""
    r = tree.resolution
    reason = (
        f"an OctoMap of {r:g} m leaves ({len(tree.occupied):,} occupied, {len(tree.free):,} "
        f"free): ingest maps it on its own leaves, {r:g} m cells on the tree's lattice"
    )
    return CellSuggestion(r, 0, reason, returns, 1.0, r)


def _ground_range(cloud: PointCloud, ground: GroundModel | None) -> tuple[float, float] | None:
    """z range of the class 2 (and 9) returns, else of the estimated ground's samples."""
    if cloud.classification is not None:
        g = np.isin(cloud.classification, GROUND_CLASSES)
        if g.sum() >= 3:
            z = cloud.xyz[g, 2]
            return (float(z.min()), float(z.max()))
    if ground is None or ground.seeds_z is None or len(ground.seeds_z) == 0:
        return None
    return (float(np.min(ground.seeds_z)), float(np.max(ground.seeds_z)))
