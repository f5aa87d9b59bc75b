"""Validity: the one line walker and the checker that every planner and post-processor shares.

* :mod:`~forestnav.collision.segment`: exact segment traversal on the grid
  (the strict and the touching corner rule);
* :mod:`~forestnav.collision.checker`: :class:`GridChecker`, built once from a
  map, a clearance margin and a move rule.
"""

from forestnav.collision.checker import CLEARANCE_SPACING, CellState, GridChecker, as_checker
from forestnav.collision.segment import (
    path_is_free,
    segment_blocker,
    segment_free_core,
    segment_free_rule,
    segment_is_free,
    segments_are_free,
    segments_free_kernel,
)

__all__ = [
    "CLEARANCE_SPACING",
    "CellState",
    "GridChecker",
    "as_checker",
    "path_is_free",
    "segment_blocker",
    "segment_free_core",
    "segment_free_rule",
    "segment_is_free",
    "segments_are_free",
    "segments_free_kernel",
]
