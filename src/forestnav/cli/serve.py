"""``forestnav serve MAP``: the interactive planning page for one map, on loopback by default.

MAP is any map :func:`~forestnav.maps.io.load_map` reads, or a point cloud,
ingested first with the options of ``forestnav ingest`` (``--band``,
``--cell``, ``--inflate``, ...). The server (Starlette on uvicorn, the
``serve`` extra) prints its URL and runs until interrupted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from forestnav.cli.common import EXIT_OK, UsageError
from forestnav.cli.ingest import _config, add_ingest_parser
from forestnav.maps.io import load_grid
from forestnav.pointcloud import ingest
from forestnav.pointcloud.formats import CLOUD_EXTENSIONS
from forestnav.serve.session import MapSession

__all__ = ["INGEST_OPTIONS", "add_parser", "run"]

#: ``forestnav ingest`` options that ``serve`` takes for a point cloud (by argparse dest)
INGEST_OPTIONS = (
    "band",
    "cell",
    "grid",
    "voxel",
    "voxel_min",
    "outlier_radius",
    "outlier_min",
    "statistical",
    "ground",
    "ground_cell",
    "ground_window",
    "ground_percentile",
    "ground_tolerance",
    "bounds",
    "inflate",
    "closing",
    "max_hole",
)


def _ingest_actions() -> list[argparse.Action]:
    """The pipeline options of ``forestnav ingest``, read from its own parser.

    Built from that parser rather than copied, so the two never drift apart
    (its outputs, ``--out``, ``--preview``, ``--octomap``, are left out).
    """

    holder = argparse.ArgumentParser(add_help=False)
    add_ingest_parser(holder.add_subparsers())
    sub = next(a for a in holder._actions if isinstance(a, argparse._SubParsersAction))
    ingest = sub.choices["ingest"]
    return [a for a in ingest._actions if a.dest in INGEST_OPTIONS]


def add_parser(sub: Any) -> None:
    """Add ``serve`` to an argparse ``add_subparsers()`` object."""
    p = sub.add_parser(
        "serve",
        help="interactive planning page for one map (click start and goal, compare planners)",
        description=(
            "Serve an interactive planning page for one map on loopback: click a start and a "
            "goal, compare planners, toggle layers, download the mission. MAP is a map file or "
            "a point cloud, ingested with the options of `forestnav ingest`."
        ),
    )
    p.add_argument(
        "map", metavar="MAP", help="map file (YAML+PGM, .map, image, .npy) or a point cloud"
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0: a free one)")
    g = p.add_argument_group("point clouds", "as for `forestnav ingest`")
    for a in _ingest_actions():
        kw: dict[str, Any] = {"dest": a.dest, "help": a.help, "metavar": a.metavar}
        if a.choices is not None:
            kw["choices"] = a.choices
        if a.type is not None:
            kw["type"] = a.type
        g.add_argument(*a.option_strings, **kw)


def load(args: argparse.Namespace) -> Any:
    """The map of ``args.map``: read, or ingested from a point cloud with the ingest options."""

    path = Path(args.map)
    given = [d for d in INGEST_OPTIONS if getattr(args, d, None) is not None]
    if path.suffix.lower() in CLOUD_EXTENSIONS:
        for d in INGEST_OPTIONS:  # _config reads every option; absent ones are None
            setattr(args, d, getattr(args, d, None))
        return ingest(path, _config(args)).grid
    if given:
        flag = "--" + given[0].replace("_", "-")
        raise UsageError(f"{flag} is an option for point clouds; {path.name} is a map file")
    return load_grid(path)


def run(args: argparse.Namespace) -> int:
    """Run ``forestnav serve`` for parsed ``args``; returns the exit code."""
    try:  # starlette and uvicorn: the serve extra
        from forestnav.serve.app import bind, create_app, make_server
    except ImportError as exc:
        raise UsageError(
            f"forestnav serve needs the serve extra ({exc.name} is missing): "
            "pip install 'forestnav[serve]'"
        ) from None
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be 0..65535, got {args.port}")
    grid = load(args)
    session = MapSession(grid, name=Path(args.map).stem)
    sock = bind(args.host, args.port)
    port = sock.getsockname()[1]
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(
        f"forestnav serve: {grid.width}x{grid.height} cells of {grid.resolution:g} m "
        f"on http://{host}:{port}/  (Ctrl-C stops)",
        flush=True,
    )
    server = make_server(create_app(session))
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:  # uvicorn re-raises Ctrl-C after a clean shutdown: the way to stop
        pass
    finally:
        sock.close()
    print("forestnav serve: stopped", file=sys.stderr)
    return EXIT_OK
