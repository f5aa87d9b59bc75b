"""Array-backed binary min-heap of ``(key, node)`` for the compiled searches.

The searches use ``key = f + TIE * h`` with ``TIE = 2**-30``: entries are ordered
by ``f``, and ties in ``f`` go to the entry with the smaller heuristic ``h`` (the
node deeper along its path), which on grids with many equal-cost paths saves
most of the tie expansions. Exact key ties are resolved by the heap's
deterministic sift order, so a search is repeatable run to run.

Two forms: :func:`push`/:func:`pop` (separate key and node arrays, duplicate
entries allowed with lazy deletion; used by Theta*), and the indexed form
:func:`sift_up`/:func:`sift_down` used by the best-first kernel, where a node
whose key changes is moved in place, so no entry is ever stale.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

TIE = 2.0**-30


@nb.njit(cache=True)
def grow(
    hk: NDArray[np.float64], hn: NDArray[np.int32]
) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """Return copies of the heap arrays with twice the capacity."""
    cap = hk.shape[0] * 2
    nk = np.empty(cap, np.float64)
    nn = np.empty(cap, np.int32)
    nk[: hk.shape[0]] = hk
    nn[: hn.shape[0]] = hn
    return nk, nn


@nb.njit(cache=True, inline="always")
def push(hk: NDArray[np.float64], hn: NDArray[np.int32], size: int, key: float, node: int) -> None:
    """Insert at position ``size`` (the caller ensures capacity) and sift up."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if key < hk[p]:
            hk[i] = hk[p]
            hn[i] = hn[p]
            i = p
        else:
            break
    hk[i] = key
    hn[i] = node


@nb.njit(cache=True, inline="always")
def pop(hk: NDArray[np.float64], hn: NDArray[np.int32], size: int) -> int:
    """Remove the root of a heap of ``size`` entries and return its node."""
    top = hn[0]
    size -= 1
    if size == 0:
        return top
    key = hk[size]
    node = hn[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        r = c + 1
        if r < size and hk[r] < hk[c]:
            c = r
        if hk[c] < key:
            hk[i] = hk[c]
            hn[i] = hn[c]
            i = c
        else:
            break
    hk[i] = key
    hn[i] = node
    return top


# Indexed interleaved variant, used by the best-first kernel. One array holds
# entry ``i`` as a float64 key at ``2i`` and an int64 node at ``2i + 1``: the
# caller passes the same buffer twice, as ``h`` (float64) and ``hi`` (its int64
# view), so a sift step reads one cache line and converts nothing. ``pos[node]``
# is the node's heap index, so that a node whose key changes is moved in place
# (decrease-key) instead of being pushed again: no duplicate entries, no stale
# pops, and at most one entry per node. The caller keeps a sentinel ``h[2 * size]
# = +inf`` just past the last entry (the buffer has room for ``size + 1``
# entries), so that :func:`sift_down` picks the smaller child without testing
# whether the right child exists, and picks it with a select instead of an
# unpredictable branch. These two are inlined into the kernel's entry points and
# compiled (and cached) as part of them.
@nb.njit(inline="always")
def sift_up(h, hi, pos, i, key, node):
    """Place ``(key, node)`` at index ``i`` or above."""
    while i > 0:
        p = (i - 1) >> 1
        pk = h[2 * p]
        if key < pk:
            h[2 * i] = pk
            pn = hi[2 * p + 1]
            hi[2 * i + 1] = pn
            pos[pn] = i
            i = p
        else:
            break
    h[2 * i] = key
    hi[2 * i + 1] = node
    pos[node] = i


@nb.njit(inline="always")
def sift_down(h, hi, pos, i, size, key, node):
    """Place ``(key, node)`` at index ``i`` or below, in a heap of ``size`` entries.

    Needs the sentinel ``h[2 * size] = +inf`` (see above). On equal child keys the
    left child is taken.
    """
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        ck = h[2 * c]
        rk = h[2 * c + 2]  # the sentinel when c + 1 == size
        right = rk < ck
        c = c + 1 if right else c
        ck = rk if right else ck
        if ck < key:
            h[2 * i] = ck
            cn = hi[2 * c + 1]
            hi[2 * i + 1] = cn
            pos[cn] = i
            i = c
        else:
            break
    h[2 * i] = key
    hi[2 * i + 1] = node
    pos[node] = i
