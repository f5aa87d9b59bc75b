"""The paper's published figures (Appl. Sci. 2023, 13(7), 4290), transcribed once.

Times are the paper's MATLAB R2022a wall times on an Intel i5-7500 in seconds.
Coordinates are the paper's: 1-based, x = column from the left, y = row counted
from the *bottom* (its random maps put the start at (1, N), the top-left corner).
"""

from __future__ import annotations

from typing import Any

# Table 1: a = 2, b in [1, 3] -> (search time s, nodes traversed)
TABLE1: dict[float, tuple[float, int]] = {
    1.0: (0.714, 144),
    1.5: (0.709, 144),
    2.0: (0.713, 142),
    2.5: (0.732, 141),
    3.0: (0.775, 141),
}
TABLE1_SELECTED = {"a": 2.0, "b": 1.0}

# Table 2: size -> stage -> (time s, nodes, turning points, length, total turning angle deg)
TABLE2: dict[int, dict[str, tuple[float, int, int, float, float]]] = {
    20: {
        "traditional": (1.52, 161, 14, 36.49, 810.0),
        "opt1": (0.49, 75, 14, 36.49, 810.0),
        "opt1+2": (0.53, 75, 8, 31.62, 190.50),
        "opt1+2+3": (0.54, 75, 0, 30.58, 187.84),
    },
    30: {
        "traditional": (3.20, 456, 35, 62.38, 2070.0),
        "opt1": (1.06, 195, 35, 62.38, 2070.0),
        "opt1+2": (1.42, 195, 20, 55.55, 975.95),
        "opt1+2+3": (1.43, 195, 0, 54.01, 895.78),
    },
    40: {
        "traditional": (4.77, 719, 33, 84.38, 2250.0),
        "opt1": (1.01, 218, 44, 86.48, 2870.0),
        "opt1+2": (2.97, 218, 29, 79.18, 1475.90),
        "opt1+2+3": (2.99, 218, 0, 75.13, 1424.28),
    },
    50: {
        "traditional": (7.77, 1166, 48, 100.70, 2925.0),
        "opt1": (1.43, 243, 50, 102.18, 2925.0),
        "opt1+2": (4.53, 243, 33, 97.25, 1755.03),
        "opt1+2+3": (4.55, 243, 0, 91.14, 1525.22),
    },
}
TABLE2_COLUMNS = ("time", "nodes", "turning_points", "length", "total_turning_angle")
# the headline average reductions of Optimizations 1+2+3 versus traditional A* (percent)
TABLE2_HEADLINE = {"nodes": 64.87, "time": 49.64, "length": 12.52, "total_turning_angle": 54.53}

# Table 3: the four start/goal pairs on the 246 x 200 forest map (paper coordinates)
TABLE3_PAIRS: list[tuple[tuple[int, int], tuple[int, int]]] = [
    ((10, 182), (240, 8)),
    ((38, 35), (220, 162)),
    ((8, 112), (206, 138)),
    ((72, 194), (125, 8)),
]
TABLE3_SHAPE = (246, 200)  # (W, H)
# pair index -> algorithm -> (search time s, path length cells, total turning angle deg)
TABLE3: list[dict[str, tuple[float, float, float]]] = [
    {
        "astar": (4.36, 312.10, 495.00),
        "rrt": (47.92, 370.82, 3816.09),
        "apf": (78.64, 299.26, 1025.95),
        "weighted_astar": (4.09, 304.32, 482.46),
        "improved": (3.49, 294.50, 44.61),
    },
    {
        "astar": (2.24, 239.36, 315.00),
        "rrt": (52.20, 339.00, 3636.93),
        "apf": (56.19, 228.88, 397.07),
        "weighted_astar": (1.98, 237.43, 157.93),
        "improved": (1.35, 225.64, 15.40),
    },
    {
        "astar": (0.48, 210.60, 405.00),
        "rrt": (35.80, 360.00, 4571.42),
        "apf": (47.89, 204.23, 635.60),
        "weighted_astar": (0.42, 206.32, 508.93),
        "improved": (0.31, 200.53, 41.85),
    },
    {
        "astar": (3.23, 211.54, 765.00),
        "rrt": (24.92, 258.00, 3181.67),
        "apf": (46.60, 197.87, 601.88),
        "weighted_astar": (2.21, 204.99, 589.46),
        "improved": (1.97, 194.95, 54.13),
    },
]
# the text's average reductions of improved A* versus each algorithm (percent)
TABLE3_HEADLINE: dict[str, dict[str, float]] = {
    "astar": {"time": 33.53, "length": 6.00, "total_turning_angle": 92.17},
    "weighted_astar": {"time": 20.89, "length": 3.98, "total_turning_angle": 90.90},
    "rrt": {"time": 95.34, "length": 30.69, "total_turning_angle": 98.95},
    "apf": {"time": 97.07, "length": 1.58, "total_turning_angle": 94.05},
}


def paper_to_cell(xy: tuple[int, int], height: int) -> tuple[int, int]:
    """Paper coordinates (1-based, y from the bottom) to our cell (x, y from the top, 0-based)."""
    return (int(xy[0]) - 1, height - int(xy[1]))


def cell_to_paper(xy: tuple[int, int], height: int) -> tuple[int, int]:
    """Inverse of :func:`paper_to_cell`."""
    return (int(xy[0]) + 1, height - int(xy[1]))


def as_dict() -> dict[str, Any]:
    """All the paper's figures as one JSON-able dict."""
    return {
        "table1": {str(b): {"time_s": t, "nodes": n} for b, (t, n) in TABLE1.items()},
        "table2": {
            str(s): {k: dict(zip(TABLE2_COLUMNS, v, strict=True)) for k, v in st.items()}
            for s, st in TABLE2.items()
        },
        "table2_headline_pct": TABLE2_HEADLINE,
        "table3": TABLE3,
    }
