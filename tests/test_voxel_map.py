"""VoxelMap: its frame, derived maps, files (YAML + .npz), OctoMap .bt and load_map."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap, load_map
from forestnav.errors import ForestnavError, MapFormatError
from forestnav.maps import VoxelMap, read_voxel_octomap, save_voxel_map
from forestnav.maps.io import is_voxel_map_file, load_grid
from forestnav.maps.terrain import GroundRaster


def test_frame_matches_the_contract():
    occ = np.zeros((4, 3, 5), bool)  # nz, ny, nx
    vm = VoxelMap(occ, resolution=0.25, origin=(100.0, 200.0, 0.5))
    assert (vm.nx, vm.ny, vm.nz) == (5, 3, 4)
    # centre of voxel (x, y, z) = (ox + (x + .5) r, oy + (ny - .5 - y) r, oz + (z + .5) r)
    rng = np.random.default_rng(0)
    v = rng.integers(0, [5, 3, 4], (20, 3))
    want = np.column_stack(
        [
            100 + (v[:, 0] + 0.5) * 0.25,
            200 + (3 - 0.5 - v[:, 1]) * 0.25,
            0.5 + (v[:, 2] + 0.5) * 0.25,
        ]
    )
    assert np.allclose(vm.voxel_to_world(v), want)
    assert np.array_equal(vm.world_to_index(want), v)
    assert vm.layer_heights().tolist() == [0.625, 0.875, 1.125, 1.375]
    assert vm.layer_of(0.9) == 1 and vm.layer_of(1.0) == 2 and vm.band_m == (0.5, 1.5)


@settings(max_examples=50, deadline=None)
@given(
    pts=st.lists(st.tuples(*[st.floats(-1, 20, allow_nan=False)] * 3), min_size=1, max_size=10),
    res=st.floats(0.01, 3),
)
def test_world_and_voxel_coordinates_round_trip(pts, res):
    vm = VoxelMap(np.zeros((3, 4, 5), bool), resolution=res, origin=(-3.0, 7.0, 0.2))
    p = np.asarray(pts)
    assert np.allclose(
        vm.voxel_to_world(vm.world_to_voxel(vm.voxel_to_world(p))), vm.voxel_to_world(p)
    )


def test_layers_and_projection_are_grid_maps_on_the_same_cells():
    occ = np.zeros((3, 4, 5), bool)
    occ[0, 1, 2] = True
    occ[2, 3, 4] = True
    vm = VoxelMap(occ, 0.5, (1.0, 2.0, 0.0))
    lay = vm.layer(0)
    assert isinstance(lay, GridMap) and lay.origin == (1.0, 2.0) and lay.occupancy[1, 2]
    both = vm.project(0, 2)
    assert both.occupancy.sum() == 2 and both.occupancy[3, 4]
    assert np.allclose(lay.cell_to_world([[2, 1]]), vm.voxel_to_world([[2, 1, 0]])[:, :2])
    grown = vm.inflate(0.5)
    assert grown.inflation_m == 0.5 and int(grown.raw_occupancy.sum()) == 2
    # every voxel whose cube comes closer than one voxel: the 3x3x3 boxes, clipped by the map
    assert int(grown.occupancy.sum()) == 2 * 3 * 3 + 2 * 2 * 2 - 1  # the boxes share one


def test_files_round_trip_with_raw_unknown_and_ground(tmp_path):
    rng = np.random.default_rng(1)
    raw = rng.random((4, 6, 7)) < 0.1
    unknown = np.zeros_like(raw)
    unknown[:, 0, :] = True
    ground = GroundRaster(rng.random((6, 7)), 0.5, (10.0, 20.0), crs="EPSG:32610")
    vm = VoxelMap(
        raw | unknown, 0.5, (10.0, 20.0, 0.25), "EPSG:32610",
        {"unknown": unknown, "height_band_m": (0.25, 2.25)}, ground=ground,
    ).inflate(0.5)  # fmt: skip
    save_voxel_map(vm, tmp_path / "v.yaml")
    assert is_voxel_map_file(tmp_path / "v.yaml")
    back = load_map(tmp_path / "v.yaml")
    assert isinstance(back, VoxelMap)
    assert np.array_equal(back.occupancy, vm.occupancy)
    assert np.array_equal(back.raw_occupancy, vm.raw_occupancy)
    assert np.array_equal(back.meta["unknown"], unknown)
    assert back.origin == vm.origin and back.resolution == 0.5 and back.crs == "EPSG:32610"
    assert back.inflation_m == 0.5 and back.meta["height_band_m"] == (0.25, 2.25)
    assert back.ground is not None and np.allclose(
        back.ground.elevation, ground.elevation, atol=1e-4
    )
    with pytest.raises(MapFormatError, match="3D voxel map"):
        load_grid(tmp_path / "v.yaml")


def _write_npz(path, **arrays):
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    path.write_bytes(buf.getvalue())


@pytest.mark.parametrize(
    "arrays, match",
    [
        ({"occupancy": np.zeros((2, 3, 3), bool)}, "shape"),
        ({"occupancy": np.zeros((2, 3, 4), np.uint8)}, "boolean"),
        ({"obstacles": np.zeros((2, 3, 4), bool)}, "no 'occupancy'"),
        ({"occupancy": np.zeros((2, 3, 4), bool), "extra": np.zeros(2, bool)}, "unexpected"),
    ],
)
def test_hostile_archives_are_refused_in_one_line(tmp_path, arrays, match):
    save_voxel_map(VoxelMap(np.zeros((2, 3, 4), bool)), tmp_path / "v.yaml")
    _write_npz(tmp_path / "v.npz", **arrays)
    with pytest.raises(MapFormatError, match=match) as exc:
        load_map(tmp_path / "v.yaml")
    assert "\n" not in str(exc.value)


def test_truncated_and_lying_files_are_refused(tmp_path):
    save_voxel_map(VoxelMap(np.ones((2, 3, 4), bool)), tmp_path / "v.yaml")
    data = (tmp_path / "v.npz").read_bytes()
    (tmp_path / "v.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(MapFormatError):
        load_map(tmp_path / "v.yaml")
    text = (tmp_path / "v.yaml").read_text().replace("- 4\n", "- 40000\n", 1)
    (tmp_path / "w.yaml").write_text(text.replace("v.npz", "nothing.npz"))
    with pytest.raises(ForestnavError):
        load_map(tmp_path / "w.yaml")
    (tmp_path / "z.npz").write_bytes(b"PK\x03\x04 not a zip")
    (tmp_path / "z.yaml").write_text(text.replace("v.npz", "z.npz"))
    with pytest.raises(MapFormatError, match=r"npz|archive"):
        load_map(tmp_path / "z.yaml")
    # a byte above 1 in a bool array is True, never an odd boolean
    occ = np.frombuffer(bytes([0, 2] * 12), np.bool_).reshape(2, 3, 4)
    with zipfile.ZipFile(tmp_path / "v.npz", "w") as zf:
        buf = io.BytesIO()
        np.lib.format.write_array(buf, occ)
        zf.writestr("occupancy.npy", buf.getvalue())
    save_text = (tmp_path / "v.yaml").read_text()
    (tmp_path / "v.yaml").write_text(save_text)
    back = load_map(tmp_path / "v.yaml")
    assert back.occupancy.sum() == 12 and (~back.occupancy).sum() == 12


def test_octomap_occupied_only_and_with_free_space(tmp_path):
    pyoctomap = pytest.importorskip("pyoctomap")
    # an OctoMap written by OctoMap itself, with free leaves: unknown space is blocked
    tree = pyoctomap.OcTree(0.5)
    for x in np.arange(0.25, 2.0, 0.5):
        for y in np.arange(0.25, 1.5, 0.5):
            tree.updateNode(np.array([x, y, 0.25]), False)
    tree.updateNode(np.array([0.75, 0.75, 0.25]), True)
    tree.updateNode(np.array([0.25, 0.25, 0.75]), True)
    f = tmp_path / "t.bt"
    tree.writeBinary(str(f))
    vm = load_map(f)
    assert isinstance(vm, VoxelMap) and vm.meta["unknown_policy"] == "blocked"
    assert vm.size == (4, 3, 2) and vm.origin == (0.0, 0.0, 0.0) and vm.resolution == 0.5
    assert int((~vm.occupancy).sum()) == 11  # the 12 free leaves less the occupied one
    assert vm.occupancy[0, 1, 1] and vm.occupancy[1, 2, 0]  # (0.75, 0.75, .25), (.25, .25, .75)
    assert vm.occupancy[1].sum() == 12  # the upper layer: one occupied voxel, the rest unknown
    free = read_voxel_octomap(f, unknown="free")
    assert int(free.occupancy.sum()) == 2
    with pytest.raises(ForestnavError, match="option"):
        load_map(f, resolution=2.0)
