"""``forestnav ingest``: a point cloud to a ROS map_server occupancy grid at flight height.

A thin layer over :func:`forestnav.pointcloud.ingest`: parse the options into an
:class:`~forestnav.pointcloud.IngestConfig`, run the pipeline (with a progress bar
on the long stages when stderr is a terminal), write the map (YAML + PGM), the
optional preview PNG and OctoMap, and print the stage report. Every output
(YAML, PGM, raw PGM, ground raster, preview, OctoMap) is checked before the
cloud is read and written through one :class:`~forestnav.fileio.OutputSet`.

Exit codes: 0 success, 2 bad input or usage. Errors are one line on stderr,
``forestnav ingest: error: <message>``, never a traceback; a failed run leaves
no output file behind and every file that existed before it untouched.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.batch.tiles import ingest_tiles, merge_clouds, read_tiles, tile_paths
from forestnav.cli.common import add_max_memory, apply_max_memory, check_output
from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.fileio import OutputSet
from forestnav.maps import stage_voxel_map
from forestnav.maps.terrain import horizontal_unit
from forestnav.pointcloud.formats.octomap import is_octomap_file, octomap_bytes
from forestnav.pointcloud.info import cell_warning, suggest_cell
from forestnav.pointcloud.ingest import (
    IngestConfig,
    IngestResult,
    format_report,
    ingest,
    ingest_targets,
    stage_ingest,
)
from forestnav.pointcloud.preview import preview_png
from forestnav.pointcloud.voxelmap import ingest_voxels

__all__ = ["add_ingest_parser", "run_ingest"]

EXIT_OK, EXIT_BAD_INPUT = 0, 2

_DEFAULTS = {f.name: f.default for f in fields(IngestConfig)}


def _default(name: str) -> str:
    value = _DEFAULTS[name]
    if isinstance(value, tuple):
        return ":".join(str(float(v)) for v in value)
    return "off" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


def add_ingest_parser(subparsers: Any) -> None:
    """Add the ``ingest`` subcommand to an argparse ``add_subparsers()`` object."""
    p = subparsers.add_parser(
        "ingest",
        help="point cloud -> occupancy grid at flight height (ROS YAML + PGM)",
        description=(
            "Slice a LiDAR point cloud at the flight band above ground, voxelise it and "
            "rasterise the slice into a ROS map_server occupancy grid (YAML + PGM) in the "
            "cloud's coordinates. Cells outside the scan are unknown (grey) and blocked."
        ),
    )
    p.add_argument(
        "cloud",
        metavar="CLOUD",
        nargs="+",
        help="LAS/LAZ, PLY, PCD, XYZ/CSV or OctoMap .bt; several files or a folder are the "
        "tiles of one survey, read in parallel and ingested as one cloud",
    )
    engine = p.add_mutually_exclusive_group()
    engine.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="tiles: read them on a local Dask cluster of N processes (default: the cores "
        "when Dask is installed; 0: in this process)",
    )
    engine.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT", help="tiles: read them on this Dask cluster"
    )
    p.add_argument("--out", required=True, metavar="MAP.yaml", help="output ROS map YAML")
    p.add_argument(
        "--band",
        metavar="LO:HI",
        help=f"flight band in metres above ground (default {_default('band_m')})",
    )
    size = p.add_mutually_exclusive_group()
    size.add_argument(
        "--cell", type=float, metavar="M", help="cell size in metres (default: the voxel size)"
    )
    size.add_argument(
        "--grid",
        metavar="WxH",
        help="grid shape in cells, e.g. 246x200: square cells, the smallest that fit the band",
    )
    p.add_argument(
        "--voxel", type=float, metavar="M", help=f"voxel size in metres ({_default('voxel_m')})"
    )
    p.add_argument(
        "--voxel-min",
        type=int,
        metavar="N",
        help=f"points a voxel needs to be occupied ({_default('voxel_min_points')})",
    )
    p.add_argument(
        "--outlier-radius",
        type=float,
        metavar="M",
        help="radius outlier removal: search radius in metres (default off)",
    )
    p.add_argument(
        "--outlier-min",
        type=int,
        metavar="N",
        help=f"radius outlier removal: neighbours needed ({_default('outlier_min_neighbors')})",
    )
    p.add_argument(
        "--statistical",
        metavar="K[:STD]",
        help="statistical outlier removal with K neighbours and STD deviations "
        f"(default off; STD {_default('statistical_std_ratio')})",
    )
    p.add_argument(
        "--ground",
        choices=("auto", "classified", "estimate", "none"),
        help="heights above ground from class-2 points (classified), an estimated ground "
        "(estimate), either (auto), or z as is (none); default " + _default("ground"),
    )
    p.add_argument(
        "--ground-cell",
        type=float,
        metavar="M",
        help=f"ground model (DTM) cell size in metres ({_default('ground_cell_m')})",
    )
    p.add_argument(
        "--ground-window",
        type=float,
        metavar="M",
        help="how far past the ground returns' hull the ground model is extrapolated, and "
        "the estimated ground's opening window, metres (" + _default("ground_window_m") + ")",
    )
    p.add_argument(
        "--ground-percentile",
        type=float,
        metavar="P",
        help="estimated ground: percentile of z taken per ground cell "
        f"({_default('ground_percentile')})",
    )
    p.add_argument(
        "--ground-tolerance",
        metavar="M[:WIDE]",
        help="estimated ground: metres a cell's low point may lie above the opened surface, "
        f"and above the one of twice the window ({_default('ground_tolerance_m')}:"
        f"{_default('ground_wide_tolerance_m')})",
    )
    p.add_argument("--bounds", metavar="XMIN:YMIN:XMAX:YMAX", help="x/y pass-through in metres")
    p.add_argument(
        "--inflate",
        type=float,
        metavar="M",
        help="inflate obstacles by the UAV radius plus safety margin, metres "
        f"(default {_default('inflate_m')})",
    )
    p.add_argument(
        "--closing",
        type=int,
        metavar="N",
        help="morphological closing radius in cells, for sparse ALS returns "
        f"(default {_default('closing_cells')})",
    )
    p.add_argument(
        "--max-hole",
        type=float,
        metavar="M2",
        help=f"fill enclosed free pockets up to this area in m2 ({_default('max_hole_m2')})",
    )
    p.add_argument("--preview", metavar="FILE.png", help="also write a top-view preview PNG")
    p.add_argument(
        "--octomap",
        metavar="FILE.bt",
        help="also write the band's voxels as an OctoMap binary tree (.bt)",
    )
    add_max_memory(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar and no report")
    p.add_argument(
        "--3d",
        dest="three_d",
        action="store_true",
        help="write a 3D voxel map of the band instead (a YAML beside an .npz; voxels of --cell, "
        "layers from the band's bottom); --preview draws it in perspective",
    )


# ------------------------------------------------------------------- parsing
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _floats(text: str, n: int, option: str, example: str) -> tuple[float, ...]:
    parts = text.split(":")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise InvalidParameterError(f"{option} must be {example}, got {text!r}")
    return values


def _grid_shape(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX,]\s*(\d+)\s*", text)
    if m is None or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise InvalidParameterError(f"--grid must be WxH cells, e.g. 246x200, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _config(args: argparse.Namespace) -> IngestConfig:
    kw: dict[str, Any] = {}
    if args.band is not None:
        lo, hi = _floats(args.band, 2, "--band", "LO:HI metres, e.g. 1.0:3.0")
        if lo >= hi:
            raise InvalidParameterError(f"--band needs LO < HI, got {args.band!r}")
        kw["band_m"] = (lo, hi)
    if args.bounds is not None:
        b = _floats(args.bounds, 4, "--bounds", "XMIN:YMIN:XMAX:YMAX metres")
        kw["bounds"] = (b[0], b[1], b[2], b[3])
    if args.grid is not None:
        kw["grid_shape"] = _grid_shape(args.grid)
    if args.outlier_min is not None and args.outlier_radius is None:
        raise InvalidParameterError("--outlier-min needs --outlier-radius M")
    if args.ground_tolerance is not None:
        tol_text, _, wide_text = args.ground_tolerance.partition(":")
        if not re.fullmatch(_NUM, tol_text) or (wide_text and not re.fullmatch(_NUM, wide_text)):
            raise InvalidParameterError(
                f"--ground-tolerance must be M or M:WIDE metres, e.g. 0.5:3, "
                f"got {args.ground_tolerance!r}"
            )
        kw["ground_tolerance_m"] = float(tol_text)
        if wide_text:
            kw["ground_wide_tolerance_m"] = float(wide_text)
    if args.statistical is not None:
        k_text, _, std_text = args.statistical.partition(":")
        if not re.fullmatch(r"\d+", k_text) or (std_text and not re.fullmatch(_NUM, std_text)):
            raise InvalidParameterError(
                f"--statistical must be K or K:STD, e.g. 8:2.0, got {args.statistical!r}"
            )
        kw["statistical_k"] = int(k_text)
        if std_text:
            kw["statistical_std_ratio"] = float(std_text)
    simple = {
        "cell": "cell_m",
        "voxel": "voxel_m",
        "voxel_min": "voxel_min_points",
        "outlier_radius": "outlier_radius_m",
        "outlier_min": "outlier_min_neighbors",
        "ground": "ground",
        "ground_cell": "ground_cell_m",
        "ground_window": "ground_window_m",
        "ground_percentile": "ground_percentile",
        "inflate": "inflate_m",
        "closing": "closing_cells",
        "max_hole": "max_hole_m2",
    }
    for option, name in simple.items():
        value = getattr(args, option)
        if value is not None:
            kw[name] = value
    return IngestConfig(**kw)


# ------------------------------------------------------------------ progress
class _ProgressBars:
    """One tqdm bar per long stage, on stderr; the bar closes when its stage is done."""

    def __init__(self) -> None:
        self._bar: Any = None
        self._stage = ""

    def __call__(self, stage: str, done: int, total: int) -> None:
        from tqdm import tqdm

        if stage != self._stage or self._bar is None:
            self.close()
            self._bar = tqdm(
                total=total, desc=stage, unit="pt", unit_scale=True, leave=False, file=sys.stderr
            )
            self._stage = stage
        self._bar.update(done - self._bar.n)
        if done >= total:
            self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self._stage = ""


# ----------------------------------------------------------------------- run
def _map_files(out: Path, written: list[Path]) -> str:
    """The YAML and every image it names (the PGM, the raw PGM), as the report lists them."""
    images = [p.name for p in written if p.suffix == ".pgm"]
    return " + ".join([str(out), *images])


def _summary(result: IngestResult, out: Path, written: list[Path]) -> str:
    g = result.grid
    crs = g.crs if g.crs else "none (local frame)"
    if len(crs) > 60:
        crs = crs[:57] + "..."
    return (
        f"wrote {_map_files(out, written)}: {g.width}x{g.height} cells of "
        f"{g.resolution:.4g} m ({g.width * g.resolution:.1f} x {g.height * g.resolution:.1f} m), "
        f"origin ({g.origin[0]:.3f}, {g.origin[1]:.3f}) m, CRS {crs}; "
        f"obstacles {100 * float(result.obstacles.mean()):.2f}%, "
        f"unknown {100 * float(result.unknown.mean()):.2f}%, "
        f"blocked {100 * g.obstacle_ratio:.2f}%"
    )


def _ground_summary(result: IngestResult, written: list[Path]) -> str:
    """What the report says of the ground model: the raster written, or why there is none."""
    g = result.grid.ground
    if g is None:
        return (
            "no ground model written: --ground none takes z as height above ground, so "
            "the map has no terrain elevation (plan --export needs --ground-model DTM or "
            "--flat-ground)"
        )
    names = [p.name for p in written if p.suffix in {".asc", ".prj"} and ".gap" not in p.name]
    gaps = [p.name for p in written if p.name.endswith(".gap.asc")]
    rows, cols = g.shape
    datum = g.vertical_datum or "unknown vertical datum (heights as in the cloud)"
    unit = horizontal_unit(g.crs)
    gap = ""
    if g.gap is not None and gaps:
        known = g.gap[np.isfinite(g.elevation) & np.isfinite(g.gap)]
        top = f", at most {float(known.max()):.2f} {unit}" if known.size else ""
        extrapolated = float((np.isfinite(g.elevation) & np.isnan(g.gap)).mean())
        gap = (
            f"; gaps to the nearest ground sample in {gaps[0]}{top}, "
            f"{100 * extrapolated:.1f}% extrapolated past the ground returns"
        )
    return (
        f"wrote ground model {' + '.join(names)}: {cols}x{rows} cells of {g.resolution:g} "
        f"{unit}, {100 * g.coverage:.1f}% with data, elevations in {g.vertical_unit}, {datum}"
        f"{gap}"
    )


def _normalised_summary(result: Any) -> str | None:
    """The report's line on a height-normalised cloud (``None`` when it is not one).

    ``result`` is an ingest result, 2D or 3D (anything with ``normalised``).
    """
    check = result.normalised
    if check is None or not check.normalised:
        return None
    return (
        f"{check.describe()}; the map records height_normalised: true, and plan --export "
        "follows no terrain from it without --ground-model DTM or --flat-ground"
    )


def _octomap_offset(result: IngestResult) -> tuple[float, float, float]:
    """A voxel-aligned corner near the band, so OctoMap's 16-bit keys reach the cloud."""
    v = result.voxels
    lo = v.indices.min(axis=0)
    return (v.origin[0] + int(lo[0]) * v.size, v.origin[1] + int(lo[1]) * v.size, 0.0)


def _run(args: argparse.Namespace) -> int:
    apply_max_memory(args)
    if getattr(args, "three_d", False):  # a voxel map
        return run_ingest3d(args, _config(args))
    out = check_output(args.out, (".yaml", ".yml"), "--out")
    preview = None if args.preview is None else check_output(args.preview, (".png",), "--preview")
    octomap = None if args.octomap is None else check_output(args.octomap, (".bt",), "--octomap")
    cfg = _config(args)
    trees = [c for c in args.cloud if is_octomap_file(c)]
    if trees and (len(args.cloud) > 1 or Path(args.cloud[0]).is_dir()):
        raise InvalidParameterError(
            f"{trees[0]} is an OctoMap: ingest it alone, not as a tile of a survey"
        )
    if trees and (args.voxel is not None or args.voxel_min is not None):
        raise InvalidParameterError(
            "--voxel and --voxel-min do not apply to an OctoMap .bt: its own leaves are the voxels"
        )
    # Every target is checked before any work, and everything is written through one
    # OutputSet: a run that fails at any point leaves every existing file as it was.
    targets = ingest_targets(cfg, out) + [p for p in (preview, octomap) if p is not None]
    with OutputSet(targets) as files:
        if len(args.cloud) > 1 or Path(args.cloud[0]).is_dir():
            result = _ingest_tiles(args, cfg)
        else:
            if args.workers is not None or args.scheduler:
                raise InvalidParameterError("--workers and --scheduler apply to several tiles")
            bars = None if args.quiet or not sys.stderr.isatty() else _ProgressBars()
            try:
                result = ingest(args.cloud[0], cfg, progress=bars)
            finally:
                if bars is not None:
                    bars.close()
        offset = _octomap_offset(result)
        extra = None if octomap is None else {"octomap_offset_m": list(offset)}
        files.check()  # the run may have been long: the folders may have changed
        stage_ingest(result, out, files, extra=extra)
        if preview is not None:
            files.write_bytes(preview, preview_png(result))
        if octomap is not None:
            files.write_bytes(octomap, octomap_bytes(result.voxels, offset=offset))
        written = files.commit()
    # a tree's cells are its own leaves; a cloud's are checked against its band's returns
    warning = None if trees else cell_warning(result.grid.resolution, suggest_cell(result.band_xyz))
    if warning is not None:
        print(f"forestnav ingest: warning: {warning}", file=sys.stderr)
    if not args.quiet:
        print(format_report(result.report))
        print(_summary(result, out, written))
        print(_ground_summary(result, written))
        normalised = _normalised_summary(result)
        if normalised is not None:
            print(normalised)
        if preview is not None:
            print(f"wrote {preview}")
        if octomap is not None:
            print(
                f"wrote {octomap}: band voxels in x, y and height above ground, "
                f"minus the offset ({offset[0]:g}, {offset[1]:g}, 0) m"
            )
    return EXIT_OK


def _ingest_tiles(args: argparse.Namespace, cfg: IngestConfig) -> IngestResult:
    """The tiles read on the engine (:mod:`forestnav.batch.tiles`), ingested as one cloud."""

    if args.workers is not None and args.workers < 0:
        raise InvalidParameterError(f"--workers must be >= 0, got {args.workers}")
    paths = tile_paths(args.cloud)  # every tile checked before a cluster starts
    if args.workers == 0 or len(paths) == 1:
        return ingest_tiles(paths, cfg)
    # Dask: an optional extra (forestnav[dask])
    from forestnav.batch.dask_engine import DaskExecutor, quiet_logs, require_dask

    if args.workers is None and not args.scheduler:
        try:
            require_dask()
        except ForestnavError:  # no engine installed: read the tiles here
            return ingest_tiles(paths, cfg)
    workers = None if args.workers is None else min(args.workers, len(paths))
    quiet_logs()
    with DaskExecutor(workers, scheduler=args.scheduler) as executor:
        return ingest_tiles(paths, cfg, executor=executor)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def run_ingest(args: argparse.Namespace) -> int:
    """Run ``forestnav ingest`` for parsed ``args``; returns the exit code (0 ok, 2 bad input)."""
    try:
        return _run(args)
    except ForestnavError as exc:
        print(f"forestnav ingest: error: {_one_line(exc)}", file=sys.stderr)
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        print(f"forestnav ingest: error: {exc.strerror or exc}{where}", file=sys.stderr)
    except MemoryError:
        # the ingest stages name their own cause (ResourceLimitError); this is what is
        # left: the outputs (images, OctoMap, preview) after every stage succeeded
        print(
            "forestnav ingest: error: out of memory while writing the outputs; drop --preview "
            "or --octomap, or use a coarser grid (--cell, --grid)",
            file=sys.stderr,
        )
    return EXIT_BAD_INPUT


def _voxel_targets(cfg: IngestConfig, out: Path) -> list[Path]:
    files = [out.with_suffix(".npz")]
    if cfg.ground != "none":
        files.extend([out.with_suffix(".ground.asc"), out.with_suffix(".ground.gap.asc")])
    return [*files, out]


def run_ingest3d(args: argparse.Namespace, cfg: IngestConfig) -> int:
    """Run ``forestnav ingest --3d``: the cloud to a voxel map of the flight band (YAML + .npz).

    The same options parsed into the same config, then
    :func:`~forestnav.pointcloud.voxelmap.ingest_voxels`; the map is written by
    :func:`~forestnav.maps.formats.voxel.stage_voxel_map` (the YAML, its ``.npz``
    and the ground raster) and the optional ``--preview`` (a perspective view of
    the voxels) through one :class:`~forestnav.fileio.OutputSet`, every target
    checked before the cloud is read. The 2D morphology (``--closing``,
    ``--max-hole``) and ``--octomap`` do not apply to voxel maps and are refused.
    """
    for option, value in (("--octomap", args.octomap), ("--closing", args.closing)):
        if value is not None:
            raise InvalidParameterError(f"{option} does not apply to a voxel map (--3d)")
    if args.max_hole is not None:
        raise InvalidParameterError("--max-hole does not apply to a voxel map (--3d)")
    out = check_output(args.out, (".yaml", ".yml"), "--out")
    preview = None if args.preview is None else check_output(args.preview, (".png",), "--preview")
    targets = _voxel_targets(cfg, out) + ([preview] if preview is not None else [])
    clouds = args.cloud if isinstance(args.cloud, list) else [args.cloud]
    if getattr(args, "workers", None) is not None or getattr(args, "scheduler", None):
        raise InvalidParameterError("--workers and --scheduler do not apply to a voxel map (--3d)")
    with OutputSet(targets) as files:
        if len(clouds) > 1 or Path(clouds[0]).is_dir():  # tiles of one survey: one cloud
            paths = tile_paths(clouds)
            source: Any = merge_clouds(read_tiles(paths, None), f"{len(paths)} tiles")
        else:
            source = clouds[0]
        bars = None if args.quiet or not sys.stderr.isatty() else _ProgressBars()
        try:
            result = ingest_voxels(source, cfg, progress=bars)
        finally:
            if bars is not None:
                bars.close()
        files.check()
        vm = result.vmap
        check = result.normalised
        normalised = bool(check is not None and check.normalised)
        extra = {"source": result.source, "height_normalised": normalised}
        stage_voxel_map(vm, out, files, extra=extra)
        if preview is not None:
            # matplotlib: loaded only when a figure is drawn
            from forestnav.plotting3d import render_map3d_png

            files.write_bytes(preview, render_map3d_png(vm, title=Path(clouds[0]).name))
        written = files.commit()
    if not args.quiet:
        print(format_report(result.report))
        unknown = vm.meta.get("unknown")
        share = 0.0 if unknown is None else 100 * float(unknown.mean())
        lo, hi = vm.band_m
        print(
            f"wrote {out} + {out.with_suffix('.npz').name}: {vm.nx}x{vm.ny}x{vm.nz} voxels of "
            f"{vm.resolution:.4g} m, origin ({vm.origin[0]:.3f}, {vm.origin[1]:.3f}) m, layers "
            f"{lo:g}..{hi:g} m above ground, CRS {vm.crs or 'none (local frame)'}; "
            f"obstacles {100 * float(vm.raw_occupancy.mean() - share / 100):.2f}%, unknown "
            f"{share:.2f}%, blocked {100 * vm.obstacle_ratio:.2f}%"
        )
        g = vm.ground
        if g is not None:
            names = " + ".join(p.name for p in written if p.suffix in {".asc", ".prj"})
            print(
                f"wrote ground model {names}: {g.shape[1]}x{g.shape[0]} cells of "
                f"{g.resolution:g} {horizontal_unit(g.crs)}, {100 * g.coverage:.1f}% with data"
            )
        note = _normalised_summary(result)
        if note is not None:
            print(note)
        if preview is not None:
            print(f"wrote {preview}")
    return EXIT_OK
