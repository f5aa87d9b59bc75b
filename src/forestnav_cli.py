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
    except (KeyboardInterrupt, RuntimeError, SystemError) as exc:
        # forestnav.errors.is_interrupt, which cannot be imported here: before Python 3.12 a
        # Ctrl-C while a class is created comes out as a RuntimeError caused by it, and one
        # while a compiled kernel loads as a SystemError
        seen: BaseException | None = exc
        for _ in range(8):  # a few links deep, as is_interrupt
            if seen is None or isinstance(seen, KeyboardInterrupt):
                break
            seen = seen.__cause__ or seen.__context__
        if not isinstance(seen, KeyboardInterrupt):
            raise
        print("forestnav: interrupted", file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
