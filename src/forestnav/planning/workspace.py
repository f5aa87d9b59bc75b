"""Reusable search workspaces: a query costs what it expands, not what the map holds.

A :class:`SearchWorkspace` holds the padded cost-to-come array ``g`` of the
best-first search for one map and validity setting: a copy of the checker's
template, made once. Each search writes it and, before it returns, puts every
cell it wrote back to the template (the kernel keeps a list of them), so after
the first query on a map no search fills anything of the map's size. The
kernel's other arrays (heap, heap positions, the touched list) are allocated
per search but never filled, so they cost only the memory pages the search
touches, and being fresh they cannot alias ``g`` (measured: keeping them in the
workspace too made the inner loop 15-30% slower).

Workspaces are pooled per checker (:func:`workspace`): a thread takes a free
one (or a new one is made), so concurrent queries never share one. Memory: 8
bytes per padded cell per workspace, plus, during a search, up to 28 bytes per
cell it reaches.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from numpy.typing import NDArray

from forestnav.collision.checker import GridChecker

__all__ = ["SearchWorkspace", "workspace"]


class SearchWorkspace:
    """The cost array of searches on one checker's map; see the module docstring."""

    def __init__(self, checker: GridChecker) -> None:
        self.g: NDArray[np.float64] = checker.padded_g().copy()

    @property
    def nbytes(self) -> int:
        """Bytes held by the workspace."""
        return int(self.g.nbytes)


_LOCK = threading.Lock()


@contextmanager
def workspace(checker: GridChecker) -> Iterator[SearchWorkspace]:
    """A free workspace of ``checker`` for the duration of one search (thread-safe).

    A workspace whose search raised is dropped, not returned to the pool, in
    case its ``g`` was left written.

    Examples
    --------
    >>> from forestnav import GridMap
    >>> ch = GridChecker(GridMap(np.zeros((4, 4), bool)))
    >>> with workspace(ch) as ws:
    ...     ws.g.shape, bool(np.isinf(ws.g).all())
    ((36,), True)
    """
    pool = checker.workspaces
    with _LOCK:
        ws = pool.pop() if pool else None
    if ws is None:
        ws = SearchWorkspace(checker)
    yield ws
    with _LOCK:
        pool.append(ws)
