"""The settings every planner shares: its budget, cell and motion validity, post-processing.

Declared with :func:`~forestnav.config.param` (:mod:`forestnav.config`, the one
parameter mechanism of the project), so the CLI, the registry's JSON and the
page read their units, ranges and docs from the fields.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from forestnav.config import BaseConfig, param

__all__ = ["PlannerConfig", "PostConfig", "PruneMethod", "ValidityConfig", "VoxelValidityConfig"]


PruneMethod = Literal["none", "classic", "paper", "optimal"]


@dataclass(frozen=True)
class PlannerConfig(BaseConfig):
    """Base of the planners' configs: what every planner accepts.

    Attributes
    ----------
    max_time_s
        Wall-time budget of the planner's search in seconds: when it runs out the
        result is ``TIME_LIMIT`` (never an exception). ``None`` (default): no
        budget. Post-processing (pruning, smoothing) runs after a successful
        search and is not part of the budget.
    """

    max_time_s: float | None = param(
        None, "wall-time budget of the search (none = no limit)", unit="s", min=0, max=1e6
    )


@dataclass(frozen=True)
class ValidityConfig(BaseConfig):
    """What a valid cell and a valid motion are: the checker's settings, shared by every planner.

    Attributes
    ----------
    clearance_m
        Total safety margin from the raw obstacles, metres (the map's own
        ``inflation_m`` counts towards it; see :mod:`forestnav.collision.checker`).
    corner_cutting
        False (default): a diagonal move needs both orthogonal neighbours free,
        and every motion check treats obstacles as closed squares. True: only
        the target cell must be free (pyastar2d's rule), and motions may touch
        obstacle corners and edges.
    """

    clearance_m: float = param(
        0.0,
        "safety margin from the raw obstacles (the map's own inflation counts)",
        unit="m",
        min=0,
    )
    corner_cutting: bool = param(
        False, "diagonal moves and motions may touch obstacle corners (pyastar2d's rule)"
    )


@dataclass(frozen=True)
class VoxelValidityConfig(ValidityConfig):
    """What a valid voxel and a valid motion are on a voxel map.

    Attributes
    ----------
    clearance_m
        Total safety margin from the raw obstacles, metres (a ball around every
        obstacle voxel; the map's own inflation counts).
    corner_cutting
        Must stay False: 3D motions use the strict rule.
    min_height_m, max_height_m
        Vertical limits in metres above ground (``None``: the map's layers).
    max_climb_deg
        Steepest climb or descent of any motion, degrees (90: no limit). The
        searches leave out the moves steeper than this, and pruning and smoothing
        check it on every segment they make.
    """

    min_height_m: float | None = param(None, "lowest allowed height above ground", unit="m")
    max_height_m: float | None = param(None, "highest allowed height above ground", unit="m")
    max_climb_deg: float = param(
        90.0,
        "steepest climb or descent of a motion (90 = no limit)",
        unit="deg",
        min=0,
        max=90,
        min_open=True,
    )


@dataclass(frozen=True)
class PostConfig(BaseConfig):
    """Post-processing after any search: turning-point removal, then B-spline smoothing.

    Attributes
    ----------
    prune
        Turning-point removal: ``paper`` (the paper's Fig. 2b), ``classic``
        (Fig. 2a), ``optimal`` (shortest polyline over the path's nodes) or
        ``none`` (:func:`forestnav.postprocess.prune_turning_points`).
    smooth
        Quasi-uniform cubic B-spline smoothing (the paper's Optimization 3).
    radius
        Control-point radius ``R`` in cells (Eq. 7: ``R <= 0.6 r``).
    adaptive_radius
        Beyond the paper: grow each corner's radius up to ``max_radius`` cells
        where the obstacles allow it.
    max_radius
        Upper bound of the adaptive radius, cells.
    """

    prune: PruneMethod = param("none", "turning-point removal (paper = Fig. 2b)")
    smooth: bool = param(False, "quasi-uniform cubic B-spline smoothing (Eq. 7)")
    radius: float = param(0.6, "control-point radius R (Eq. 7: R <= 0.6 cell)", unit="cells", min=0)
    adaptive_radius: bool = param(False, "grow each corner's radius up to max_radius where free")
    max_radius: float = param(3.0, "upper bound of the adaptive radius", unit="cells", min=0)

    @property
    def active(self) -> bool:
        """True when any stage runs."""
        return self.prune != "none" or self.smooth
