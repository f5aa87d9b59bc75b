"""LZF decompression (liblzf's format), used by ``binary_compressed`` PCD files."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["lzf_decompress"]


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
