"""``forestnav info CLOUD [--json]``: what a point cloud holds, and the ingest settings it suggests.

A thin layer over :func:`forestnav.pointcloud.info.cloud_info`: the extent, point
count and density, height and ground ranges, classes, whether the cloud looks
height-normalised, and a suggested ``--cell`` and ``--band`` with the reason
(``suggested`` in the JSON: ``cell_m``, ``band_m``, ``closing_cells``,
``reason``, ``ingest_args``).

Exit codes: 0 success, 2 bad input. Errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from forestnav.cli.common import EXIT_OK, UsageError, add_max_memory, apply_max_memory
from forestnav.errors import ResourceLimitError
from forestnav.fileio import jsonable
from forestnav.pointcloud.info import CloudInfo, cloud_info

__all__ = ["add_parser", "format_info", "run"]


def add_parser(sub: Any) -> None:
    """Add ``info`` to an argparse ``add_subparsers()`` object."""
    p = sub.add_parser(
        "info",
        help="describe a point cloud and suggest ingest settings (--cell, --band)",
        description="Describe a point cloud (extent, points and density, heights, ground, "
        "classes, height-normalised or not) and suggest the --cell and --band of forestnav "
        "ingest for it, with the reason.",
    )
    p.add_argument("cloud", metavar="CLOUD", help="LAS/LAZ, PLY, PCD, XYZ/CSV or OctoMap .bt")
    p.add_argument(
        "--band",
        metavar="LO:HI",
        help="size the cell for this flight band, metres above ground (default: ingest's "
        "1:3, lowered to the cloud's top when it ends below 3 m)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_max_memory(p)


def _band(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise UsageError(f"--band must be LO:HI metres, e.g. 1:3, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise UsageError(f"--band needs finite LO < HI, got {text!r}")
    return lo, hi


def _range(lo: float, hi: float) -> str:
    return f"{lo:.2f}..{hi:.2f}"


def _crs(d: dict[str, Any]) -> str:
    """The CRS in one short line: its horizontal code, its vertical datum, the unit."""
    if d["crs"] is None:
        return f"none (local frame), unit {d['unit']}"
    h = d["crs_horizontal"] or d["crs"]
    h = h if len(h) <= 60 else h[:57] + "..."
    datum = f", vertical {d['vertical_datum']}" if d["vertical_datum"] else ", no vertical datum"
    return f"{h}{datum}, horizontal unit {d['unit']}"


def format_info(info: CloudInfo, cloud: str) -> str:
    """The text report of ``forestnav info`` (one line per item)."""
    d = info.as_dict()
    u = info.unit
    ext = d["extent"]
    lines = [
        ("cloud", info.source),
        ("points", f"{info.points:,}"),
        ("crs", _crs(d)),
        (
            "extent",
            f"x {_range(ext['xmin'], ext['xmax'])}, y {_range(ext['ymin'], ext['ymax'])} "
            f"({ext['width']:.2f} x {ext['height']:.2f} {u})",
        ),
        (
            "density",
            f"{info.density:,.4g} points/{u}2 over the occupied {info.occupied_area:,.0f} {u}2 "
            f"(cells of {info.footprint_cell:.3g} {u} holding returns, enclosed gaps filled)",
        ),
        ("z", _range(*info.z_range)),
    ]
    if d["ground"] is not None:
        g = d["ground"]
        how = "class 2/9 returns" if g["method"] == "classified" else "estimated ground"
        span = "no samples" if g["min"] is None else f"z {_range(g['min'], g['max'])}"
        lines.append(("ground", f"{how}: {span} ({g['samples']:,} ground model samples)"))
    p = d["height_above_ground"]
    lines.append(
        (
            "heights",
            f"above ground {p['p1']:.2f} (1%), {p['p50']:.2f} (median), {p['p99']:.2f} (99%)",
        )
    )
    classes = d["classes"]
    lines.append(
        (
            "classes",
            "; ".join(f"{c['class']} {c['name']}: {c['count']:,}" for c in classes)
            if classes
            else "none recorded",
        )
    )
    if info.normalised is not None:
        lines.append(("normalised", info.normalised.describe()))
    lo, hi = info.band_m
    lines.append(("band", f"{lo:g}..{hi:g} m above ground: {info.band_returns:,} returns"))
    s = d["suggested"]
    args = " ".join(s["ingest_args"])
    lines.append(("suggested", f"{args}: {s['reason']}"))
    lines.append(("", f"forestnav ingest {cloud} --out MAP.yaml {args}"))
    return "\n".join(f"{k:11s} {v}".rstrip() for k, v in lines)


def run(args: argparse.Namespace) -> int:
    """Run ``forestnav info`` for parsed ``args``; returns the exit code."""
    apply_max_memory(args)
    band = None if args.band is None else _band(args.band)
    try:
        info = cloud_info(Path(args.cloud), band_m=band)
    except MemoryError:
        raise ResourceLimitError(
            f"out of memory describing {args.cloud}: crop or thin the cloud first"
        ) from None
    if args.json:
        print(json.dumps(jsonable(info.as_dict())))
    else:
        print(format_info(info, args.cloud))
    return EXIT_OK
