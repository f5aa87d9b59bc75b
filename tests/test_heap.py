"""The indexed heap of the best-first kernel, against a plain dictionary of keys."""

from __future__ import annotations

import numba as nb
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav.planning._heap import sift_down, sift_up


@nb.njit(cache=False, boundscheck=True)
def _run_ops(ops: np.ndarray, n: int) -> np.ndarray:
    """Apply ``(kind, node, key)`` operations the way the kernel does; return the pops.

    kind 0: insert ``node`` or change its key (decrease or increase); kind 1: pop.
    Returns one row ``(node, key)`` per pop (``-1`` when the heap was empty).
    """
    # slots past the end hold stale entries with small keys, as np.empty may give
    h = np.full(2 * n + 2, -1.0, np.float64)
    hi = h.view(np.int64)
    h[0] = np.inf
    pos = np.full(n, -1, np.int32)
    size = 0
    out = np.empty((ops.shape[0], 2), np.float64)
    m = 0
    for r in range(ops.shape[0]):
        kind = int(ops[r, 0])
        node = int(ops[r, 1])
        key = ops[r, 2]
        if kind == 0:
            p = pos[node]
            if p >= 0:
                if key <= h[2 * p]:
                    sift_up(h, hi, pos, p, key, node)
                else:
                    sift_down(h, hi, pos, p, size, key, node)
            else:
                sift_up(h, hi, pos, size, key, node)
                size += 1
                h[2 * size] = np.inf
        else:
            if size == 0:
                out[m, 0] = -1.0
                out[m, 1] = np.inf
                m += 1
                continue
            top = hi[1]
            out[m, 0] = top
            out[m, 1] = h[0]
            m += 1
            pos[top] = -1
            size -= 1
            last_key = h[2 * size]
            last_node = hi[2 * size + 1]
            h[2 * size] = np.inf
            if size > 0:
                sift_down(h, hi, pos, 0, size, last_key, last_node)
    return out[:m]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        # three inserts or key changes per pop, so that the heap grows and keys move both ways
        st.tuples(st.sampled_from([0, 0, 0, 1]), st.integers(0, 15), st.integers(0, 9)),
        min_size=1,
        max_size=120,
    )
)
def test_indexed_heap_pops_minimum_keys(raw):
    ops = np.array([(k, node, float(key)) for k, node, key in raw], dtype=np.float64)
    got = _run_ops(ops, 16)
    keys: dict[int, float] = {}
    i = 0
    for kind, node, key in raw:
        if kind == 0:
            keys[node] = float(key)
            continue
        g_node, g_key = int(got[i, 0]), got[i, 1]
        i += 1
        if not keys:
            assert g_node == -1
            continue
        # the popped entry holds its node's current key, and no key is smaller
        assert keys[g_node] == g_key == min(keys.values())
        del keys[g_node]
    assert i == len(got)
