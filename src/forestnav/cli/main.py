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
from forestnav.cli import plan, planners, scen, serve
from forestnav.cli.common import Parser, join_negative_values, report_error
from forestnav.errors import ForestnavError

__all__ = ["build_parser", "main"]

#: options whose values may start with a minus sign (coordinates, bounds, origins)
_NUMERIC_OPTIONS = frozenset(
    {"--start", "--goal", "--geo-origin", "--bounds", "--band", "--origin", "--height-band"}
)


def build_parser() -> Parser:
    """The parser of every subcommand."""
    from forestnav.cli import ingest, reproduce

    ap = Parser(prog="forestnav", description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--version", action="version", version=f"forestnav {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    plan.add_parser(sub)
    scen.add_parser(sub)
    planners.add_parser(sub)
    ingest.add_ingest_parser(sub)
    reproduce.add_reproduce_parser(sub)
    serve.add_parser(sub)
    return ap


def _flags() -> dict[str, str]:
    from forestnav.cli.export import FLAGS as EXPORT_FLAGS

    return {**plan.FLAGS, **EXPORT_FLAGS}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(join_negative_values(args_in, _NUMERIC_OPTIONS))
    handlers: dict[str, Any] = {
        "plan": plan.run,
        "scen": scen.run,
        "planners": planners.run,
        "serve": serve.run,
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
