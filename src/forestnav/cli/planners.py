"""``forestnav planners``: the registry, each planner with its parameters, units and ranges."""

from __future__ import annotations

import argparse
import json
from typing import Any

from forestnav.cli.common import EXIT_OK
from forestnav.registry import RECOMMENDED, RECOMMENDED_WHY, REGISTRY, planner_names
from forestnav.serialize import registry_json

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Add ``planners`` to an argparse ``add_subparsers()`` object."""
    p = sub.add_parser("planners", help="list the planners and their parameters")
    p.add_argument("--json", action="store_true", help="print the registry as JSON")
    p.add_argument(
        "--3d",
        dest="voxel",
        action="store_true",
        help="the planners of voxel maps (ingest --3d, OctoMap) and their parameters",
    )


def run(args: argparse.Namespace) -> int:
    """Print the registry (text, or JSON with ``--json``)."""
    voxel = bool(getattr(args, "voxel", False))
    if args.json:
        print(json.dumps(registry_json(voxel), indent=1))
        return EXIT_OK
    kind = "voxel" if voxel else "grid"
    print(f"recommended: {RECOMMENDED}: {RECOMMENDED_WHY}")
    print()
    for name in planner_names(kind):
        s = REGISTRY[name]
        print(f"{name}: {s.on(kind).summary}")
        for p in s.parameters(kind):
            unit = f" {p.unit}" if p.unit else ""
            rng = f" in {p.range_text()}" if p.range_text() else ""
            print(f"    {p.name} ({p.type}) = {p.default!r}{unit}{rng}: {p.doc}")
    return EXIT_OK
