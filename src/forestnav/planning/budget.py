"""Wall-time budgets of the planners (``max_time_s``).

The compiled planning loops run without the GIL and look at a one-byte flag
every few hundred iterations; :func:`time_budget` arms a timer thread that sets
the flag when the budget runs out, so a search stops with ``TIME_LIMIT``
within a few microseconds of its deadline at no cost to the loop. A budget of 0
sets the flag at once: the loop stops at its first look (a search that ends
before it still succeeds).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext

import numpy as np
from numpy.typing import NDArray

__all__ = ["CHECK_EVERY", "time_budget"]

#: iterations between two looks at the flag (a power of two; the loops test a mask)
CHECK_EVERY = 256


#: the flag of searches without a budget: never set, only read, shared by all (kept
#: writeable: numba compiles a read-only array as another type)
_NEVER = np.zeros(1, np.uint8)


def time_budget(max_time_s: float | None) -> AbstractContextManager[NDArray[np.uint8]]:
    """A stop flag for a compiled loop, set after ``max_time_s`` seconds (never for None).

    >>> with time_budget(None) as flag:
    ...     int(flag[0])
    0
    >>> with time_budget(0.0) as flag:
    ...     int(flag[0])
    1
    """
    if max_time_s is None:
        return nullcontext(_NEVER)  # the common case: no timer, no new flag
    return _armed(max_time_s)


@contextmanager
def _armed(max_time_s: float) -> Iterator[NDArray[np.uint8]]:
    flag = np.zeros(1, np.uint8)
    timer = None
    if max_time_s <= 0:
        flag[0] = 1
    else:
        timer = threading.Timer(max_time_s, flag.fill, args=(1,))
        timer.daemon = True
        timer.start()
    try:
        yield flag
    finally:
        if timer is not None:
            timer.cancel()
