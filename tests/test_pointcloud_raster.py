"""Voxels, projection, re-rasterisation that never loses an obstacle, coverage, morphology."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav.errors import InvalidParameterError
from forestnav.maps import GridMap
from forestnav.pointcloud import (
    GridFrame,
    close_obstacles,
    coverage_mask,
    fill_enclosed_holes,
    fit_frame,
    octomap_available,
    project_voxels,
    rerasterize,
    voxelize,
)


def test_voxelize_counts_and_minimum() -> None:
    p = np.array([[0.01, 0.01, 0.01], [0.04, 0.02, 0.03], [0.12, 0.0, 0.0], [-0.01, 0.0, 0.0]])
    v = voxelize(p, size_m=0.05, min_points=1)
    assert sorted(map(tuple, v.indices.tolist())) == [(-1, 0, 0), (0, 0, 0), (2, 0, 0)]
    assert v.points_kept == 4
    v2 = voxelize(p, size_m=0.05, min_points=2)
    assert v2.indices.tolist() == [[0, 0, 0]] and v2.counts.tolist() == [2]
    np.testing.assert_allclose(v2.centers(), [[0.025, 0.025, 0.025]])
    with pytest.raises(InvalidParameterError):
        voxelize(p, size_m=-1.0, min_points=1)
    with pytest.raises(InvalidParameterError):
        voxelize(p, size_m=0.1, min_points=0)


def test_projection_puts_voxel_columns_at_their_world_position() -> None:
    pts = np.array([[10.02, 20.07, 1.0], [10.02, 20.07, 1.3], [10.31, 20.01, 1.1]])
    fine = project_voxels(voxelize(pts, size_m=0.05, min_points=1), crs="EPSG:32633")
    assert fine.crs == "EPSG:32633" and fine.resolution == 0.05
    for x, y, _ in pts:
        cx, cy = fine.world_to_index([[x, y]])[0]
        assert fine.occupancy[cy, cx]
    assert int(fine.occupancy.sum()) == 2


def test_fit_frame_shape_uses_the_smallest_square_cell() -> None:
    f = fit_frame((100.0, 50.0, 117.0, 61.0), shape=(246, 200))
    assert f.resolution == pytest.approx(17.0 / 246)
    assert f.width == 246 and f.height == 200
    assert f.origin[0] == pytest.approx(100.0)
    top = f.origin[1] + f.height * f.resolution
    assert f.origin[1] < 50.0 and top > 61.0
    assert (50.0 - f.origin[1]) == pytest.approx(top - 61.0)  # centred
    tall = fit_frame((0.0, 0.0, 1.0, 10.0), shape=(10, 10))
    assert tall.resolution == pytest.approx(1.0)
    with pytest.raises(InvalidParameterError):
        fit_frame((0, 0, 1, 1), shape=(10, 10), cell_m=0.1)
    with pytest.raises(InvalidParameterError):
        fit_frame((0, 0, 0, 0), shape=(10, 10))


def test_fit_frame_cell_aligns_to_the_voxel_lattice() -> None:
    f = fit_frame((481260.02, 3812921.09, 481349.99, 3813010.99), cell_m=0.5, align_m=0.5)
    assert f.origin == (481260.0, 3812921.0)
    assert f.width == 180 and f.height == 180


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    fine_res=st.sampled_from([0.02, 0.05, 0.1, 0.3]),
    ratio=st.floats(0.3, 5.0),
    shift=st.tuples(st.floats(-1.0, 0.0), st.floats(-1.0, 0.0)),
)
def test_rerasterize_never_loses_an_obstacle(
    seed: int, fine_res: float, ratio: float, shift: tuple[float, float]
) -> None:
    rng = np.random.default_rng(seed)
    occ = rng.random((23, 31)) < 0.08
    fine = GridMap(occ, fine_res, (5.0, -3.0))
    res = fine_res * ratio
    width = int(np.ceil(31 * fine_res / res)) + 2
    height = int(np.ceil(23 * fine_res / res)) + 2
    frame = GridFrame((5.0 + shift[0] * res, -3.0 + shift[1] * res), res, width, height)
    coarse = rerasterize(fine, frame)
    target = GridMap(coarse, res, frame.origin)
    # every point inside an occupied fine cell lies in an occupied coarse cell
    rows, cols = np.nonzero(occ)
    for fx, fy in [(0.02, 0.02), (0.98, 0.02), (0.5, 0.5), (0.02, 0.98), (0.98, 0.98)]:
        x = 5.0 + (cols + fx) * fine_res
        y = -3.0 + (fine.height - 1 - rows + fy) * fine_res
        idx = target.world_to_cell(np.column_stack([x, y]))
        ci = np.floor(idx + 0.5).astype(int)
        assert coarse[ci[:, 1], ci[:, 0]].all()
    # and every occupied coarse cell overlaps an occupied fine cell (no invention)
    ys, xs = np.nonzero(coarse)
    cx0 = frame.origin[0] + xs * res
    cy0 = frame.origin[1] + (frame.height - 1 - ys) * res
    fx0 = 5.0 + cols * fine_res
    fy0 = -3.0 + (fine.height - 1 - rows) * fine_res
    ov_x = (cx0[:, None] < fx0[None] + fine_res) & (fx0[None] < cx0[:, None] + res)
    ov_y = (cy0[:, None] < fy0[None] + fine_res) & (fy0[None] < cy0[:, None] + res)
    assert (ov_x & ov_y).any(axis=1).all()


def test_rerasterize_same_lattice_is_identity() -> None:
    occ = np.random.default_rng(1).random((12, 9)) < 0.3
    fine = GridMap(occ, 0.25, (2.0, 4.0))
    out = rerasterize(fine, GridFrame((2.0, 4.0), 0.25, 9, 12))
    np.testing.assert_array_equal(out, occ)
    out2 = rerasterize(fine, GridFrame((2.0, 4.0), 0.5, 5, 6))
    assert out2.sum() <= occ.sum() and out2.any()


def test_coverage_fills_interior_gaps_and_marks_the_outside() -> None:
    ang = np.linspace(0, 2 * np.pi, 400)
    ring = np.column_stack([5 + 4 * np.cos(ang), 5 + 4 * np.sin(ang)])
    frame = GridFrame((0.0, 0.0), 0.5, 24, 20)
    scanned = coverage_mask(ring, frame, cell_m=1.0)
    g = GridMap(~scanned, 0.5, (0.0, 0.0))
    cx, cy = g.world_to_index([[5.0, 5.0]])[0]
    assert scanned[cy, cx]  # the enclosed gap counts as scanned
    fx, fy = g.world_to_index([[11.5, 9.5]])[0]
    assert not scanned[fy, fx]


def test_closing_joins_fragments_and_fill_holes_fills_rings() -> None:
    occ = np.zeros((12, 12), bool)
    occ[5, 2:10:2] = True  # dotted line
    closed = close_obstacles(occ, 1)
    assert closed[5, 2:9].all() and closed[occ].all()
    assert not closed[0].any()
    ring = np.zeros((9, 9), bool)
    ring[2:7, 2:7] = True
    ring[3:6, 3:6] = False
    filled = fill_enclosed_holes(ring, 9)
    assert filled[2:7, 2:7].all()
    assert not fill_enclosed_holes(ring, 8)[4, 4]  # the pocket (9 cells) is too large
    open_ring = ring.copy()
    open_ring[4, 2] = False
    assert not fill_enclosed_holes(open_ring, 9)[4, 4]  # connected to the outside


def test_octomap_optional() -> None:
    if octomap_available():
        pytest.skip("pyoctomap installed: the missing-package path cannot be tested")
    from forestnav.pointcloud import write_octomap

    v = voxelize(np.zeros((1, 3)), size_m=0.1, min_points=1)
    with pytest.raises(InvalidParameterError, match="pyoctomap"):
        write_octomap(v, "unused.bt")
