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
    except (KeyboardInterrupt, RuntimeError) as exc:
        # before Python 3.12, a Ctrl-C while a class is created (in a dataclass field's
        # __set_name__) comes out as a RuntimeError caused by it
        if not isinstance(exc, KeyboardInterrupt) and not isinstance(
            exc.__cause__, KeyboardInterrupt
        ):
            raise
        print("forestnav: interrupted", file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
