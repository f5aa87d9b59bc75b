"""Array-backed binary min-heap for the compiled searches.

Entries are ``(f, h, node)``: ordered by ``f``, ties by smaller ``h`` (the entry
closer to the goal by the heuristic), remaining ties by smaller node index. This
is a total order on entries, so the search is deterministic and independent of
the heap's internal layout. Duplicate entries for a node are allowed (lazy
deletion: the search skips a popped node that is already closed).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray


@nb.njit(cache=True, inline="always")
def less(fa: float, ha: float, na: int, fb: float, hb: float, nb_: int) -> bool:
    if fa != fb:
        return fa < fb
    if ha != hb:
        return ha < hb
    return na < nb_


@nb.njit(cache=True)
def grow(
    hf: NDArray[np.float64], hh: NDArray[np.float64], hn: NDArray[np.int32]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int32]]:
    cap = hf.shape[0] * 2
    nf = np.empty(cap, np.float64)
    nh = np.empty(cap, np.float64)
    nn = np.empty(cap, np.int32)
    nf[: hf.shape[0]] = hf
    nh[: hh.shape[0]] = hh
    nn[: hn.shape[0]] = hn
    return nf, nh, nn


@nb.njit(cache=True, inline="always")
def push(
    hf: NDArray[np.float64], hh: NDArray[np.float64], hn: NDArray[np.int32], size: int,
    f: float, h: float, n: int,
) -> None:
    """Insert at position ``size`` (capacity must allow it) and sift up."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if less(f, h, n, hf[p], hh[p], hn[p]):
            hf[i] = hf[p]
            hh[i] = hh[p]
            hn[i] = hn[p]
            i = p
        else:
            break
    hf[i] = f
    hh[i] = h
    hn[i] = n


@nb.njit(cache=True, inline="always")
def pop(hf: NDArray[np.float64], hh: NDArray[np.float64], hn: NDArray[np.int32], size: int) -> int:
    """Remove the root of a heap of ``size`` entries; returns its node (size - 1 remain)."""
    top = hn[0]
    size -= 1
    if size == 0:
        return top
    f = hf[size]
    h = hh[size]
    n = hn[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        r = c + 1
        if r < size and less(hf[r], hh[r], hn[r], hf[c], hh[c], hn[c]):
            c = r
        if less(hf[c], hh[c], hn[c], f, h, n):
            hf[i] = hf[c]
            hh[i] = hh[c]
            hn[i] = hn[c]
            i = c
        else:
            break
    hf[i] = f
    hh[i] = h
    hn[i] = n
    return top
