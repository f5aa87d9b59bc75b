"""The ``forestnav`` command line, one module per subcommand.

:mod:`~forestnav.cli.main` builds the parser and dispatches; ``plan``,
``scen``, ``planners``, ``ingest``, ``reproduce`` and ``batch`` each have a module with
``add_parser`` and ``run``; :mod:`~forestnav.cli.export` maps the export
options of ``plan``; :mod:`~forestnav.cli.common` holds the exit codes, the
one-line error printer and the value parsers.
"""

from forestnav.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
