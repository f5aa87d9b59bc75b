"""The ``forestnav`` command's entry point, outside the package.

Importing :mod:`forestnav` loads numba and the compiled kernels (about half a
second); a Ctrl-C in that time would end in a ``KeyboardInterrupt`` traceback
printed by the console script's wrapper, before :func:`forestnav.cli.main`
(which reports an interrupted command in one line) is reached. This module
imports nothing of the package until it is inside its own handler.
"""

from __future__ import annotations

import sys


def main() -> int:
    """Load the command line and run it; Ctrl-C while it loads is one line, exit 130."""
    try:
        from forestnav.cli import main as run
    except KeyboardInterrupt:
        print("forestnav: interrupted", file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
