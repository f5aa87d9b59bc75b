"""LZF compression and decompression (liblzf's format), for ``binary_compressed`` PCD files.

The format: a control byte ``c < 32`` starts a literal run of ``c + 1`` bytes;
otherwise ``c >> 5`` is the match length minus 2 (7: one more length byte
follows) and ``((c & 31) << 8) + next byte`` the distance minus 1 of a copy from
the output already written (at most 8192 bytes back, runs may overlap).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["lzf_compress", "lzf_decompress"]

_HASH_BITS = 14
_MAX_OFF = 1 << 13  # largest distance of a back-reference
_MAX_REF = (1 << 8) + (1 << 3)  # longest match: 7 + 255 + 2 = 264 bytes
_MAX_LIT = 1 << 5  # longest literal run


@numba.njit(cache=True, nogil=True)
def lzf_decompress(src: NDArray[np.uint8], out: NDArray[np.uint8]) -> int:
    """Decompress ``src`` into ``out``; return the bytes written, or -1 on corrupt input.

    A control byte ``c < 32`` starts a literal run of ``c + 1`` bytes; otherwise
    ``c >> 5`` (7 means "read one more length byte") plus 2 bytes are copied from
    ``((c & 31) << 8) + next + 1`` bytes back in the output (runs may overlap).
    """
    n_in = src.shape[0]
    n_out = out.shape[0]
    ip = 0
    op = 0
    while ip < n_in:
        ctrl = int(src[ip])
        ip += 1
        if ctrl < 32:
            run = ctrl + 1
            if op + run > n_out or ip + run > n_in:
                return -1
            for k in range(run):
                out[op + k] = src[ip + k]
            op += run
            ip += run
        else:
            length = ctrl >> 5
            ref = op - ((ctrl & 31) << 8) - 1
            if ip >= n_in:
                return -1
            if length == 7:
                length += int(src[ip])
                ip += 1
                if ip >= n_in:
                    return -1
            ref -= int(src[ip])
            ip += 1
            length += 2
            if op + length > n_out or ref < 0:
                return -1
            for k in range(length):
                out[op + k] = out[ref + k]
            op += length
    return op


@numba.njit(cache=True, nogil=True)
def _flush_literals(src, start, count, out, op):
    """Write ``src[start : start + count]`` as literal runs of at most 32 bytes."""
    while count > 0:
        run = min(count, _MAX_LIT)
        out[op] = run - 1
        op += 1
        for k in range(run):
            out[op + k] = src[start + k]
        op += run
        start += run
        count -= run
    return op


@numba.njit(cache=True, nogil=True)
def lzf_compress(src: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Compress ``src`` to LZF (greedy matching through a hash of the next 3 bytes).

    The output decodes with :func:`lzf_decompress` (and liblzf, and so PCL). It is
    never longer than ``len(src) + len(src) // 32 + 1`` bytes: incompressible data
    costs one control byte per 32.
    """
    n = src.shape[0]
    out = np.empty(n + n // _MAX_LIT + 1, np.uint8)
    table = np.full(1 << _HASH_BITS, -1, np.int64)
    op = 0
    ip = 0
    lit = 0  # start of the pending literal bytes
    while ip + 2 < n:
        h = ((int(src[ip]) << 16) | (int(src[ip + 1]) << 8) | int(src[ip + 2])) * 2654435761
        h = (h >> (32 - _HASH_BITS)) & ((1 << _HASH_BITS) - 1)
        ref = table[h]
        table[h] = ip
        off = ip - ref - 1
        if (
            ref >= 0
            and off < _MAX_OFF
            and src[ref] == src[ip]
            and src[ref + 1] == src[ip + 1]
            and src[ref + 2] == src[ip + 2]
        ):
            length = 3
            limit = min(_MAX_REF, n - ip)
            while length < limit and src[ref + length] == src[ip + length]:
                length += 1
            op = _flush_literals(src, lit, ip - lit, out, op)
            code = length - 2
            if code < 7:
                out[op] = (code << 5) | (off >> 8)
                op += 1
            else:
                out[op] = (7 << 5) | (off >> 8)
                out[op + 1] = code - 7
                op += 2
            out[op] = off & 255
            op += 1
            ip += length
            lit = ip
        else:
            ip += 1
    op = _flush_literals(src, lit, n - lit, out, op)
    return out[:op].copy()
