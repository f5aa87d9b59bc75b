"""The ``forestnav`` command line: a thin layer over the library.

Exit codes: 0 success, 1 no path found (the planner ran and failed), 2 bad
input or usage. Errors are one line on stderr (``forestnav <cmd>: error: ...``),
never a traceback; a failed run writes no file and removes none.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from collections.abc import Sequence
from typing import Any

from forestnav import __version__
from forestnav.cli.common import Parser, join_negative_values, report_error
from forestnav.errors import ForestnavError, is_interrupt

__all__ = ["build_parser", "main"]

#: options whose values may start with a minus sign (coordinates, bounds, origins)
_NUMERIC_OPTIONS = frozenset(
    {"--start", "--goal", "--geo-origin", "--bounds", "--band", "--origin", "--height-band"}
)


#: subcommand -> (one-line help, its module, the module's parser and run functions)
_COMMANDS: dict[str, tuple[str, str, str, str]] = {
    "plan": ("plan a path on a map", "plan", "add_parser", "run"),
    "scen": ("run a Moving AI scenario file", "scen", "add_parser", "run"),
    "planners": ("list the planners and their parameters", "planners", "add_parser", "run"),
    "ingest": (
        "point cloud -> occupancy grid at flight height (ROS YAML + PGM)",
        "ingest",
        "add_ingest_parser",
        "run_ingest",
    ),
    "info": ("describe a point cloud and suggest ingest settings", "info", "add_parser", "run"),
    "reproduce": (
        "reproduce the paper's experiments (Tables 1-3)",
        "reproduce",
        "add_reproduce_parser",
        "run_reproduce",
    ),
    "serve": ("serve a map on an interactive planning page", "serve", "add_parser", "run"),
    "batch": (
        "run a campaign of plans into a resumable store (Dask)",
        "batch",
        "add_parser",
        "run",
    ),
    "verify": (
        "fly a mission file over a map and its cloud: clearance and band",
        "verify",
        "add_parser",
        "run",
    ),
}


def _load(name: str, which: int) -> Any:
    """A subcommand's parser (``which`` 2) or run function (3), its module imported now.

    Each subcommand's module is imported only when its parser is built or it
    runs, so that ``forestnav plan`` does not load the point-cloud stack or the
    batch engine (about half a second of start-up each).
    """
    entry = _COMMANDS[name]
    module = importlib.import_module(f"forestnav.cli.{entry[1]}")
    return getattr(module, entry[which])


def build_parser(only: str | None = None) -> Parser:
    """The parser of every subcommand, or, with ``only``, the full parser of that one.

    The other subcommands then get a stub that only names them (see :func:`_load`).
    """
    ap = Parser(prog="forestnav", description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--version", action="version", version=f"forestnav {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name, (summary, *_) in _COMMANDS.items():
        if only is None or name == only:
            _load(name, 2)(sub)
        else:
            sub.add_parser(name, help=summary)
    return ap


def _command(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (the first word that is not an option), if any."""
    for a in argv:
        if not a.startswith("-"):
            return a if a in _COMMANDS else None
    return None


def _flags() -> dict[str, str]:
    """Parameter name -> option (``altitude_m`` -> ``--altitude``), for error messages."""
    plan = importlib.import_module("forestnav.cli.plan")
    export = importlib.import_module("forestnav.cli.export")
    return {**plan.FLAGS, **export.FLAGS}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    try:  # (the subcommand's module loads here)
        parser = build_parser(_command(args_in))
        args = parser.parse_args(join_negative_values(args_in, _NUMERIC_OPTIONS))
    except (KeyboardInterrupt, RuntimeError, SystemError) as exc:
        if not is_interrupt(exc):
            raise
        print("forestnav: interrupted", file=sys.stderr)
        return 130
    try:
        return int(_load(args.command, 3)(args))
    except BrokenPipeError:
        # the reader went away (``| head``): nothing is wrong with the command, and
        # nothing is said; stdout is pointed at /dev/null so that its final flush,
        # at exit, does not fail a second time
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + int(signal.SIGPIPE)
    except (ForestnavError, OSError) as exc:
        return report_error(args.command, exc, _flags())
    except (KeyboardInterrupt, RuntimeError, SystemError) as exc:
        if not is_interrupt(exc):
            raise
        print(f"forestnav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
