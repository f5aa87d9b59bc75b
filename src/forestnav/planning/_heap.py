"""Array-backed binary min-heap of ``(key, node)`` for the compiled searches.

The searches use ``key = f + TIE * h`` with ``TIE = 2**-30``: entries are ordered
by ``f``, and ties in ``f`` go to the entry with the smaller heuristic ``h`` (the
node deeper along its path), which on grids with many equal-cost paths saves
most of the tie expansions. Exact key ties are resolved by the heap's
deterministic sift order, so a search is repeatable run to run. Duplicate
entries for a node are allowed (lazy deletion: a popped node that is already
closed is skipped).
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


# Interleaved variant: one float64 array ``h`` with ``h[2i]`` the key and ``h[2i+1]``
# the node of entry ``i`` (node ids < 2**53 are exact in float64). A sift step
# then reads one cache line instead of two.
@nb.njit(cache=True, inline="always")
def push2(h: NDArray[np.float64], size: int, key: float, node: int) -> None:
    """Insert ``(key, node)`` at position ``size`` of the interleaved heap and sift up."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        pk = h[2 * p]
        if key < pk:
            h[2 * i] = pk
            h[2 * i + 1] = h[2 * p + 1]
            i = p
        else:
            break
    h[2 * i] = key
    h[2 * i + 1] = node


@nb.njit(cache=True, inline="always")
def pop2(h: NDArray[np.float64], size: int) -> int:
    """Remove the root of the interleaved heap of ``size`` entries and return its node."""
    top = int(h[1])
    size -= 1
    if size == 0:
        return top
    key = h[2 * size]
    node = h[2 * size + 1]
    i = 0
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
            h[2 * i + 1] = h[2 * c + 1]
            i = c
        else:
            break
    h[2 * i] = key
    h[2 * i + 1] = node
    return top
