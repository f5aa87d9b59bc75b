"""Post-processing of any planner's path: turning-point removal, then B-spline smoothing.

Both stages take the problem's :class:`~forestnav.collision.GridChecker`, so
they judge a path by the rule and clearance the planner used, and both keep a
path valid: pruning checks every segment it keeps; the smoother checks its
samples and falls back to its input (and says so) when it cannot make a valid
curve. :func:`forestnav.pipelines.run_pipeline` chains them after a search.
"""

from forestnav.postprocess.bspline import MAX_SAMPLE_TURN, SmoothResult, smooth_bspline
from forestnav.postprocess.pruning import TURN_EPS, corner_points, prune_turning_points

__all__ = [
    "MAX_SAMPLE_TURN",
    "TURN_EPS",
    "SmoothResult",
    "corner_points",
    "prune_turning_points",
    "smooth_bspline",
]
