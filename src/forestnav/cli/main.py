"""The ``forestnav`` command line: a thin layer over the library.

Exit codes: 0 success, 1 no path found (the planner ran and failed), 2 bad
input or usage. Errors are one line on stderr (``forestnav <cmd>: error: ...``),
never a traceback; a failed run writes no file and removes none.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from forestnav import __version__
from forestnav.cli import batch, plan, planners, scen, serve, verify
from forestnav.cli.common import Parser, join_negative_values, report_error
from forestnav.errors import ForestnavError

__all__ = ["build_parser", "main"]

#: options whose values may start with a minus sign (coordinates, bounds, origins)
_NUMERIC_OPTIONS = frozenset(
    {"--start", "--goal", "--geo-origin", "--bounds", "--band", "--origin", "--height-band"}
)


#: subcommand -> (one-line help, the function that adds its full parser)
def _ingest(sub: Any) -> None:
    from forestnav.cli.ingest import add_ingest_parser

    add_ingest_parser(sub)


def _reproduce(sub: Any) -> None:
    from forestnav.cli.reproduce import add_reproduce_parser

    add_reproduce_parser(sub)


_COMMANDS: dict[str, tuple[str, Any]] = {
    "plan": ("plan a path on a map", plan.add_parser),
    "scen": ("run a Moving AI scenario file", scen.add_parser),
    "planners": ("list the planners and their parameters", planners.add_parser),
    "ingest": ("point cloud -> occupancy grid at flight height (ROS YAML + PGM)", _ingest),
    "reproduce": ("reproduce the paper's experiments (Tables 1-3)", _reproduce),
    "serve": ("serve a map on an interactive planning page", serve.add_parser),
    "batch": ("run a campaign of plans into a resumable store (Dask)", batch.add_parser),
    "verify": (
        "fly a mission file over a map and its cloud: clearance and band",
        verify.add_parser,
    ),
}


def build_parser(only: str | None = None) -> Parser:
    """The parser of every subcommand, or, with ``only``, the full parser of that one.

    The other subcommands then get a stub that only names them, so that
    ``forestnav plan`` does not import the point-cloud stack that ``ingest``'s
    options come from (about half a second of start-up).
    """
    ap = Parser(prog="forestnav", description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--version", action="version", version=f"forestnav {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name, (summary, add) in _COMMANDS.items():
        if only is None or name == only:
            add(sub)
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
    from forestnav.cli.export import FLAGS as EXPORT_FLAGS

    return {**plan.FLAGS, **EXPORT_FLAGS}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(_command(args_in))
    args = parser.parse_args(join_negative_values(args_in, _NUMERIC_OPTIONS))
    handlers: dict[str, Any] = {
        "plan": plan.run,
        "scen": scen.run,
        "planners": planners.run,
        "serve": serve.run,
        "batch": batch.run,
        "verify": verify.run,
    }
    try:
        if args.command == "ingest":
            from forestnav.cli.ingest import run_ingest

            return int(run_ingest(args))
        if args.command == "reproduce":
            from forestnav.cli.reproduce import run_reproduce

            return int(run_reproduce(args))
        return int(handlers[args.command](args))
    except (ForestnavError, OSError) as exc:
        return report_error(args.command, exc, _flags())
    except KeyboardInterrupt:
        print(f"forestnav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
