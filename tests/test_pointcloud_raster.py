"""Voxels, projection, re-rasterisation that never loses an obstacle, coverage, morphology."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav.errors import InvalidParameterError, PointCloudError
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


def test_octomap_bt_bytes_of_one_voxel_and_of_a_pruned_block(tmp_path: Path) -> None:
    from forestnav.pointcloud import read_octomap, write_octomap

    assert octomap_available()
    # one voxel at the origin corner: keys 32768 (only bit 15 set) on every axis, so the
    # root's child 7 is inner, then child 0 for 14 levels, then child 0 an occupied leaf
    one = voxelize(np.array([[0.05, 0.05, 0.05]]), size_m=0.1, min_points=1)
    write_octomap(one, tmp_path / "one.bt")
    head, body = (tmp_path / "one.bt").read_bytes().split(b"data\n", 1)
    assert head.startswith(b"# Octomap OcTree binary file\n")
    assert b"\nid OcTree\n" in head and b"\nsize 17\n" in head and b"\nres 0.1\n" in head
    assert body == b"\x00\xc0" + b"\x03\x00" * 14 + b"\x02\x00"
    # a full, aligned 2x2x2 block is pruned into one occupied leaf a level up
    cube = (np.indices((2, 2, 2)).reshape(3, -1).T + 0.5) * 0.1
    block = voxelize(cube, size_m=0.1, min_points=1)
    write_octomap(block, tmp_path / "block.bt")
    head, body = (tmp_path / "block.bt").read_bytes().split(b"data\n", 1)
    assert b"\nsize 16\n" in head
    assert body == b"\x00\xc0" + b"\x03\x00" * 13 + b"\x02\x00"
    back = read_octomap(tmp_path / "block.bt")
    np.testing.assert_allclose(np.sort(back.xyz, axis=0), np.sort(cube, axis=0), atol=1e-12)


def test_octomap_round_trip_with_offset(tmp_path: Path) -> None:
    from forestnav.pointcloud import read_octomap, write_octomap

    rng = np.random.default_rng(4)
    offset = (552300.0, 4182100.0, 0.0)
    pts = rng.uniform((552300.0, 4182100.0, 0.0), (552330.0, 4182120.0, 4.0), (4000, 3))
    # a solid 8x8x8 block at voxel indices 96..103 (keys 32864..: a multiple of 8)
    solid = (np.indices((8, 8, 8)).reshape(3, -1).T + 0.5) * 0.1 + (552309.6, 4182109.6, 1.6)
    alone = voxelize(solid, size_m=0.1, min_points=1)
    assert len(alone) == 512
    write_octomap(alone, tmp_path / "solid.bt", offset=offset)
    # ... is a single leaf at depth 13, below the root and 12 more inner nodes
    assert b"\nsize 14\n" in (tmp_path / "solid.bt").read_bytes()
    assert len(read_octomap(tmp_path / "solid.bt", offset=offset)) == 512
    v = voxelize(np.vstack([pts, solid]), size_m=0.1, min_points=1)
    write_octomap(v, tmp_path / "t.bt", offset=offset)
    data = (tmp_path / "t.bt").read_bytes()
    back = read_octomap(tmp_path / "t.bt", offset=offset)
    got = np.unique(np.floor((back.xyz - offset) / 0.1).astype(np.int64), axis=0)
    want = np.unique(np.floor((v.centers() - offset) / 0.1).astype(np.int64), axis=0)
    np.testing.assert_array_equal(got, want)
    with pytest.raises(InvalidParameterError, match="key range"):
        write_octomap(v, tmp_path / "far.bt")  # UTM metres without an offset
    assert not (tmp_path / "far.bt").exists()
    (tmp_path / "bad.bt").write_bytes(data[: len(data) // 2])
    with pytest.raises(PointCloudError, match=r"truncated|nodes"):
        read_octomap(tmp_path / "bad.bt")
    (tmp_path / "text.bt").write_text("not an octomap\n")
    with pytest.raises(PointCloudError, match="not an OctoMap"):
        read_octomap(tmp_path / "text.bt")
