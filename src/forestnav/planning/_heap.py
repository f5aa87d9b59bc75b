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


# Indexed interleaved variant, used by the best-first kernel. One float64 array
# ``h`` holds entry ``i`` as ``h[2i]`` (key) and ``h[2i+1]`` (node; node ids < 2**53
# are exact in float64), so a sift step reads one cache line. ``pos[node]`` is the
# node's heap index (-1 = not in the heap), so that a node whose key changes is
# moved in place (decrease-key) instead of being pushed again: no duplicate
# entries, no stale pops, and at most one entry per node. These two are inlined
# into the kernel's entry points and compiled (and cached) as part of them.
@nb.njit(inline="always")
def sift_up(h, pos, i, key, node):
    """Place ``(key, node)`` at index ``i`` or above."""
    while i > 0:
        p = (i - 1) >> 1
        pk = h[2 * p]
        if key < pk:
            h[2 * i] = pk
            pn = int(h[2 * p + 1])
            h[2 * i + 1] = pn
            pos[pn] = i
            i = p
        else:
            break
    h[2 * i] = key
    h[2 * i + 1] = node
    pos[node] = i


@nb.njit(inline="always")
def sift_down(h, pos, i, size, key, node):
    """Place ``(key, node)`` at index ``i`` or below, in a heap of ``size`` entries."""
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        ck = h[2 * c]
        r = c + 1
        if r < size:
            rk = h[2 * r]
            if rk < ck:
                c = r
                ck = rk
        if ck < key:
            h[2 * i] = ck
            cn = int(h[2 * c + 1])
            h[2 * i + 1] = cn
            pos[cn] = i
            i = c
        else:
            break
    h[2 * i] = key
    h[2 * i + 1] = node
    pos[node] = i
