"""The search's own state beside a checker: the padded cost template and reusable workspaces.

A query costs what it expands, not what the map holds. The best-first search
runs on a padded cost-to-come array ``g`` (:mod:`forestnav.planning._kernel`)
whose *template* (``+inf`` on free cells, ``-inf`` on blocked ones and on the
border) is built once per checker
(:func:`template`). A :class:`SearchWorkspace` holds a copy of it, made once.
Each search writes it and, before it returns, puts every cell it wrote back
to the template (the kernel keeps a list of them), so after the first query on
a map no search fills anything of the map's size. The kernel's other arrays
(heap, heap positions, the touched list) are allocated per search but never
filled, so they cost only the memory pages the search touches, and being
fresh they cannot alias ``g`` (measured: keeping them in the workspace too made
the inner loop 15-30% slower).

Both live here, beside the checker and not in it: the checker says what is
valid and knows nothing of the search. They are kept per checker object, for
as long as it lives. Workspaces are pooled (:func:`workspace`): a thread takes
a free one (or a new one is made), so concurrent queries never share one.
Memory: 8 bytes per padded cell for the template and per workspace, plus,
during a search, up to 28 bytes per cell it reaches.
"""

from __future__ import annotations

import threading
import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from forestnav.planning._kernel import padded_g

__all__ = ["SearchWorkspace", "held_bytes", "template", "workspace"]

_LOCK = threading.Lock()
_TEMPLATES: weakref.WeakKeyDictionary[Any, NDArray[np.float64]] = weakref.WeakKeyDictionary()
_POOLS: weakref.WeakKeyDictionary[Any, list[SearchWorkspace]] = weakref.WeakKeyDictionary()


def template(checker: Any) -> NDArray[np.float64]:
    """The padded cost template of ``checker``'s occupancy (built once, read-only; copy it).

    ``+inf`` on free cells, ``-inf`` on blocked cells and on the border, row-major
    on the padded grid of the checker's dimension (``checker.dim``: 2 or 3).

    Examples
    --------
    >>> from forestnav import GridChecker, GridMap
    >>> ch = GridChecker(GridMap(np.zeros((2, 3), bool)))
    >>> t = template(ch)
    >>> t.shape, int(np.isinf(t).sum()), int((t > 0).sum()), t is template(ch)
    ((20,), 20, 6, True)
    """
    g0 = _TEMPLATES.get(checker)
    if g0 is None:
        g0 = padded_g(checker.occupancy)
        g0.setflags(write=False)
        with _LOCK:
            g0 = _TEMPLATES.setdefault(checker, g0)
    return g0


class SearchWorkspace:
    """The cost array of searches on one checker's map; see the module docstring."""

    def __init__(self, checker: Any) -> None:
        self.g: NDArray[np.float64] = template(checker).copy()

    @property
    def nbytes(self) -> int:
        """Bytes held by the workspace."""
        return int(self.g.nbytes)


class workspace:  # lower case: used as a function, ``with workspace(checker) as ws``
    """A free workspace of ``checker`` for the duration of one search (thread-safe).

    A workspace whose search raised is dropped, not returned to the pool, in
    case its ``g`` was left written. (A class rather than a generator-based
    context manager: it is entered once per query, and this costs a third.)

    Examples
    --------
    >>> from forestnav import GridChecker, GridMap
    >>> ch = GridChecker(GridMap(np.zeros((4, 4), bool)))
    >>> with workspace(ch) as ws:
    ...     ws.g.shape, bool(np.isinf(ws.g).all())
    ((36,), True)
    """

    __slots__ = ("_checker", "_pool", "_ws")

    def __init__(self, checker: Any) -> None:
        self._checker = checker

    def __enter__(self) -> SearchWorkspace:
        checker = self._checker
        pool = _POOLS.get(checker)
        if pool is None:
            with _LOCK:  # one pool per checker, whichever thread makes it first
                pool = _POOLS.setdefault(checker, [])
        try:
            ws = pool.pop()  # atomic (as is append): two threads never get the same one
        except IndexError:
            ws = SearchWorkspace(checker)
        self._pool = pool
        self._ws = ws
        return ws

    def __exit__(self, kind: object, *_: object) -> None:
        if kind is None:
            self._pool.append(self._ws)


def held_bytes(checker: Any) -> int:
    """Bytes the search keeps for ``checker``: its template and its pooled workspaces."""
    with _LOCK:
        t = _TEMPLATES.get(checker)
        pool = list(_POOLS.get(checker, []))
    return (0 if t is None else int(t.nbytes)) + sum(w.nbytes for w in pool)
