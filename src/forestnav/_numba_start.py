"""numba's start-up without its BLAS probe (imported first by :mod:`forestnav`).

The first compilation or cache load of any numba function initialises numba's
CPU target, which imports ``numba.np.arraymath``; that module probes for a BLAS
at import (``_HAVE_BLAS = _check_blas()``) by importing
``scipy.linalg.cython_blas``, which imports all of ``scipy.linalg`` and scipy's
array-API layer: 0.15-0.3 s of a ``forestnav plan`` that never uses them. The
probe's answer only chooses how numba's ``np.convolve``/``np.correlate`` take
inner products (numba 0.58-0.68, ``arraymath.py``); the linear algebra that
really needs BLAS (``np.dot``, ``np.linalg``) imports it itself when such a
function is compiled (``numba.np.linalg.ensure_blas``). No kernel of forestnav
calls any of them.

So :func:`start` imports ``numba.np.arraymath`` once, before numba needs it,
with ``scipy.linalg`` reported missing for the duration of that one import: the
probe answers "no BLAS" and nothing else changes. When ``numba.np.arraymath``
or ``scipy.linalg`` is already imported (a user's program did so first), it
does nothing. ``FORESTNAV_BLAS_PROBE=1`` keeps numba's probe.
"""

from __future__ import annotations

import importlib.abc
import os
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from types import ModuleType

__all__ = ["start"]


class _NoScipyLinalg(importlib.abc.MetaPathFinder):
    """Reports ``scipy.linalg`` (and what is below it) as not importable."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname == "scipy.linalg" or fullname.startswith("scipy.linalg."):
            raise ImportError("skipped: numba's BLAS probe at start-up (forestnav._numba_start)")
        return None


def start() -> bool:
    """Import ``numba.np.arraymath`` without its BLAS probe; True when it did."""
    if os.environ.get("FORESTNAV_BLAS_PROBE") == "1":
        return False
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return False
    finder = _NoScipyLinalg()
    sys.meta_path.insert(0, finder)
    try:
        import numba.np.arraymath  # noqa: F401  (the import is the point)
    finally:
        sys.meta_path.remove(finder)
    return True


start()
