"""Figures of large maps: pooled for display so obstacles never vanish, paths at full precision."""

from __future__ import annotations

import tracemalloc

import matplotlib.pyplot as plt
import numpy as np
import pytest

from forestnav import GridMap
from forestnav.plotting import MAX_DISPLAY_PIXELS, display_image, draw_map, draw_paths


def _pooled_oracle(occ: np.ndarray, unknown: np.ndarray, k: int) -> np.ndarray:
    """Block by block, by hand: black if any known obstacle, grey if any unknown, else white."""
    h, w = occ.shape
    out = np.ones((-(-h // k), -(-w // k)))
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            o = occ[i * k : (i + 1) * k, j * k : (j + 1) * k]
            u = unknown[i * k : (i + 1) * k, j * k : (j + 1) * k]
            if (o & ~u).any():
                out[i, j] = 0.0
            elif u.any():
                out[i, j] = 0.75
    return out


@pytest.mark.parametrize(("shape", "max_pixels"), [((37, 53), 10), ((40, 40), 40), ((9, 200), 7)])
def test_display_image_is_the_block_maximum(shape: tuple[int, int], max_pixels: int) -> None:
    rng = np.random.default_rng(sum(shape))
    unknown = rng.random(shape) < 0.05
    occ = (rng.random(shape) < 0.02) | unknown
    img, k = display_image(GridMap(occ), unknown, max_pixels=max_pixels)
    assert max(img.shape) <= max_pixels
    assert k == -(-max(shape) // max_pixels)
    np.testing.assert_array_equal(img, _pooled_oracle(occ, unknown, k))


def test_a_single_obstacle_cell_survives_pooling() -> None:
    occ = np.zeros((6001, 4500), bool)
    occ[6000, 4499] = True  # the last cell, in a partial block
    img, k = display_image(GridMap(occ))
    assert k == 4 and img.shape == (1501, 1125)
    assert img[-1, -1] == 0.0 and (img == 0.0).sum() == 1


def test_a_large_map_is_drawn_without_full_size_copies() -> None:
    n = 8000
    occ = np.zeros((n, n), bool)
    occ[::97, ::89] = True
    grid = GridMap(occ, resolution=0.5)
    path = np.array([[0.25, 0.75], [4000.125, 3999.875], [7999.0, 10.5]])
    fig, ax = plt.subplots()
    tracemalloc.start()
    try:
        draw_map(ax, grid, unknown=np.zeros((n, n), bool))
        draw_paths(ax, {"path": path}, path[0], path[-1])
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # a float copy of the map alone is 512 MB; the pooled image and matplotlib's copies of it
    # are a few 16 MB arrays
    assert peak < 160 << 20
    image = ax.get_images()[0].get_array()
    assert max(image.shape) <= MAX_DISPLAY_PIXELS
    line = ax.get_lines()[0]
    np.testing.assert_array_equal(np.column_stack(line.get_data()), path)
    assert ax.get_xlim() == (-0.5, n - 0.5)
    plt.close(fig)


class _Result:
    """What render_plan_png reads of a plan result."""

    def __init__(self, path: np.ndarray) -> None:
        self.path = path
        self.stages: dict[str, np.ndarray] = {}
        self.planner = "astar"
        self.status = type("S", (), {"value": "success"})()


def test_plan_figure_of_a_large_map_pools_to_the_rendered_size() -> None:
    from forestnav.plotting import render_plan_png

    n = 8000
    path = _Result(np.array([[10.0, 10.0], [7990.0, 7990.0]]))
    empty = GridMap(np.zeros((n, n), bool), resolution=0.5)
    occ = np.zeros((n, n), bool)
    occ[5000:5003, 100:103] = True  # one obstacle of 3 x 3 cells, 1/2700 of the side
    tracemalloc.start()
    try:
        png = render_plan_png(GridMap(occ, resolution=0.5), path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # a float copy of the map alone is 512 MB; matplotlib's own buffers are tens of MB
    assert peak < 128 << 20
    # the obstacle is not lost when the figure is rendered: it changes the picture
    assert _pixels(png) != _pixels(render_plan_png(empty, path))


def _pixels(png: bytes) -> bytes:
    import io

    from PIL import Image

    return Image.open(io.BytesIO(png)).convert("L").tobytes()
