"""``forestnav ingest --3d``: a point cloud to a voxel map of the flight band (YAML + .npz).

The 3D branch of :mod:`forestnav.cli.ingest`: the same options parsed into the
same :class:`~forestnav.pointcloud.IngestConfig`, then
:func:`~forestnav.pointcloud.voxelmap.ingest_voxels`; the map is written by
:func:`~forestnav.maps.formats.voxel.stage_voxel_map` (the YAML, its ``.npz`` and the
ground raster) and the optional ``--preview`` (a perspective view of the
voxels and a top view of the highest obstacle per column) through one
:class:`~forestnav.fileio.OutputSet`, every target checked before the cloud is
read. The 2D morphology (``--closing``, ``--max-hole``) and ``--octomap`` do not
apply to voxel maps and are refused.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from forestnav.errors import InvalidParameterError
from forestnav.fileio import OutputSet
from forestnav.maps.terrain import horizontal_unit
from forestnav.pointcloud.ingest import IngestConfig, format_report

__all__ = ["run_ingest3d"]


def _targets(cfg: IngestConfig, out: Path) -> list[Path]:
    files = [out.with_suffix(".npz")]
    if cfg.ground != "none":
        files.extend([out.with_suffix(".ground.asc"), out.with_suffix(".ground.gap.asc")])
    return [*files, out]


def run_ingest3d(args: argparse.Namespace, cfg: IngestConfig) -> int:
    """Run ``forestnav ingest --3d`` for parsed ``args`` and their config; returns 0."""
    from forestnav.cli.ingest import EXIT_OK, _check_output, _normalised_summary, _ProgressBars
    from forestnav.maps import stage_voxel_map
    from forestnav.pointcloud.voxelmap import ingest_voxels

    for option, value in (("--octomap", args.octomap), ("--closing", args.closing)):
        if value is not None:
            raise InvalidParameterError(f"{option} does not apply to a voxel map (--3d)")
    if args.max_hole is not None:
        raise InvalidParameterError("--max-hole does not apply to a voxel map (--3d)")
    out = _check_output(args.out, (".yaml", ".yml"), "--out")
    preview = None if args.preview is None else _check_output(args.preview, (".png",), "--preview")
    targets = _targets(cfg, out) + ([preview] if preview is not None else [])
    clouds = args.cloud if isinstance(args.cloud, list) else [args.cloud]
    if getattr(args, "workers", None) is not None or getattr(args, "scheduler", None):
        raise InvalidParameterError("--workers and --scheduler do not apply to a voxel map (--3d)")
    with OutputSet(targets) as files:
        if len(clouds) > 1 or Path(clouds[0]).is_dir():  # tiles of one survey: one cloud
            from forestnav.batch.tiles import merge_clouds, read_tiles, tile_paths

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
