"""Independent oracles for the file formats: the real OctoMap library, pypcd4 and plyfile.

Every ``.bt`` forestnav writes is read back by OctoMap (``pyoctomap``, the C++
library's bindings) with the same occupied voxels, and trees built and written
by OctoMap are read by forestnav; every PCD forestnav writes is read by pypcd4
with the same points, and pypcd4's files are read by forestnav; every PLY
encoding forestnav writes is read by plyfile, and plyfile's files (float
vertices, extra properties, a face element) by forestnav. The oracles are
dev-only dependencies; the tests skip when they are absent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from forestnav.pointcloud import (
    PointCloud,
    read_octomap,
    read_pcd,
    read_ply,
    voxelize,
    write_octomap,
    write_ply,
)
from forestnav.pointcloud import write_pcd as fn_write_pcd
from forestnav.pointcloud.formats.octomap import KEY_OFFSET


@pytest.fixture
def octomap() -> Any:
    """The OctoMap bindings, or a skip when they are not installed."""
    return pytest.importorskip("pyoctomap", reason="OctoMap oracle (pip install pyoctomap)")


@pytest.fixture
def pypcd4() -> Any:
    """pypcd4, or a skip when it is not installed."""
    return pytest.importorskip("pypcd4", reason="PCD oracle (pip install pypcd4)")


# ------------------------------------------------------------------- OctoMap
def library_keys(octomap: Any, path: Path) -> tuple[set[tuple[int, int, int]], float]:
    """Finest-level keys of the occupied leaves as OctoMap itself reads ``path``."""
    tree = octomap.OcTree(0.1)
    assert tree.readBinary(str(path))
    res = float(tree.getResolution())
    keys: set[tuple[int, int, int]] = set()
    for leaf in tree.begin_leafs():
        if not tree.isNodeOccupied(leaf):
            continue
        c = np.asarray(leaf.getCoordinate(), dtype=np.float64)
        side = round(float(leaf.getSize()) / res)  # a pruned block: side**3 voxels
        lo = np.floor((c - 0.5 * side * res) / res + 0.5).astype(np.int64) + KEY_OFFSET
        r = np.arange(side)
        for i in r:
            for j in r:
                for k in r:
                    keys.add((int(lo[0] + i), int(lo[1] + j), int(lo[2] + k)))
    return keys, res


def our_keys(points: np.ndarray, res: float) -> set[tuple[int, int, int]]:
    k = np.floor(points / res).astype(np.int64) + KEY_OFFSET
    return {tuple(int(v) for v in row) for row in k}


def scene(seed: int) -> np.ndarray:
    """Scattered points, a full 2x2x2 block and a full 4x4x4 block (pruned by OctoMap)."""
    rng = np.random.default_rng(seed)
    res = 0.1
    scattered = rng.uniform(-3, 3, (300, 3))
    g = (np.arange(4) + 0.5) * res
    block4 = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + 1.6
    block2 = block4[(block4 < 1.6 + 2 * res).all(axis=1)] - 3.2
    return np.vstack([scattered, block4, block2])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bt_written_by_forestnav_is_read_by_octomap(
    octomap: Any, tmp_path: Path, seed: int
) -> None:
    vox = voxelize(scene(seed), size_m=0.1, min_points=1)
    path = tmp_path / "ours.bt"
    write_octomap(vox, path)
    keys, res = library_keys(octomap, path)
    assert res == pytest.approx(0.1)
    assert keys == our_keys(vox.centers(), 0.1)


def test_bt_written_with_offset_is_read_by_octomap(octomap: Any, tmp_path: Path) -> None:
    pts = scene(3) + np.array([481200.0, 3812900.0, 0.0])  # UTM-sized coordinates
    vox = voxelize(pts, size_m=0.1, min_points=1)
    offset = (481200.0, 3812900.0, 0.0)
    path = tmp_path / "utm.bt"
    write_octomap(vox, path, offset=offset)
    keys, _ = library_keys(octomap, path)
    assert keys == our_keys(vox.centers() - np.asarray(offset), 0.1)


@pytest.mark.parametrize("seed", [0, 1])
def test_bt_written_by_octomap_is_read_by_forestnav(
    octomap: Any, tmp_path: Path, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    tree = octomap.OcTree(0.2)
    occupied = np.vstack([rng.uniform(-5, 5, (400, 3)), scene(seed) * 2])
    free = rng.uniform(-5, 5, (200, 3))
    for p in free:
        tree.updateNode(p, False)
    for p in occupied:
        tree.updateNode(p, True)
    path = tmp_path / "lib.bt"
    assert tree.writeBinary(str(path))
    want, res = library_keys(octomap, path)
    cloud = read_octomap(path)
    assert our_keys(cloud.xyz, res) == want
    assert len(cloud) == len(want)  # every finest voxel once


# ----------------------------------------------------------------------- PCD
def cloud_for_pcd(n: int = 500, seed: int = 0) -> PointCloud:
    rng = np.random.default_rng(seed)
    xyz = np.column_stack(
        [rng.uniform(0, 40, n), rng.uniform(-20, 20, n), rng.uniform(0, 30, n)]
    ).round(2)
    return PointCloud(xyz, rng.integers(1, 6, n).astype(np.uint8), rng.integers(0, 900, n))


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_written_by_forestnav_is_read_by_pypcd4(pypcd4: Any, tmp_path: Path, mode: str) -> None:
    c = cloud_for_pcd()
    path = tmp_path / f"{mode}.pcd"
    fn_write_pcd(c, path, data=mode)  # type: ignore[arg-type]
    pc = pypcd4.PointCloud.from_path(path)
    assert pc.fields[:3] == ("x", "y", "z")
    assert pc.types[:3] == (np.float32,) * 3  # PCL's PointXYZ layout
    np.testing.assert_allclose(pc.numpy(("x", "y", "z")), c.xyz, rtol=0, atol=1e-5)
    assert pc.numpy(("label",))[:, 0].astype(int).tolist() == c.classification.tolist()


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_georeferenced_pcd_is_read_by_pypcd4_relative_to_its_offset(
    pypcd4: Any, tmp_path: Path, mode: str, precision: str
) -> None:
    c = cloud_for_pcd()
    utm = PointCloud(c.xyz + np.array([481260.0, 3812921.0, 2300.0]), c.classification)
    path = tmp_path / f"utm_{mode}.pcd"
    offset = fn_write_pcd(utm, path, data=mode, precision=precision)  # type: ignore[arg-type]
    assert offset == ((481000.0, 3813000.0, 0.0) if precision == "float32" else (0.0, 0.0, 0.0))
    pc = pypcd4.PointCloud.from_path(path)
    want_type = np.float32 if precision == "float32" else np.float64
    assert pc.types[:3] == (want_type,) * 3
    np.testing.assert_allclose(
        pc.numpy(("x", "y", "z")).astype(np.float64) + np.asarray(offset), utm.xyz, atol=1e-3
    )
    # forestnav adds the offset back
    np.testing.assert_allclose(read_pcd(path).xyz, utm.xyz, rtol=0, atol=1e-3)


def test_the_pcd_offset_through_another_writer_and_back(pypcd4: Any, tmp_path: Path) -> None:
    """The README's round-trip note: another writer (pypcd4 here, PCL alike) writes its
    own header and drops the offset line; putting the line back restores the frame."""
    c = cloud_for_pcd()
    utm = PointCloud(c.xyz + np.array([481260.0, 3812921.0, 2300.0]), c.classification)
    offset = fn_write_pcd(utm, tmp_path / "ours.pcd")
    resaved = tmp_path / "resaved.pcd"
    pypcd4.PointCloud.from_path(tmp_path / "ours.pcd").save(resaved)
    data = resaved.read_bytes()
    assert b"forestnav offset" not in data
    np.testing.assert_allclose(read_pcd(resaved).xyz, utm.xyz - offset, rtol=0, atol=1e-3)
    first, rest = data.split(b"\n", 1)  # sed '1a # forestnav offset X Y Z'
    line = f"# forestnav offset {offset[0]!r} {offset[1]!r} {offset[2]!r}".encode()
    resaved.write_bytes(first + b"\n" + line + b"\n" + rest)
    np.testing.assert_allclose(read_pcd(resaved).xyz, utm.xyz, rtol=0, atol=1e-3)


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_written_by_pypcd4_is_read_by_forestnav(pypcd4: Any, tmp_path: Path, mode: str) -> None:
    rng = np.random.default_rng(5)
    # a lattice compresses, so pypcd4 really writes binary_compressed (it falls back
    # to binary for incompressible data)
    xyz = (rng.integers(0, 50, (2000, 3)) * 0.25).astype(np.float32)
    inten = rng.integers(0, 4, 2000).astype(np.float32)
    pc = pypcd4.PointCloud.from_xyzi_points(np.column_stack([xyz, inten]))
    path = tmp_path / f"lib_{mode}.pcd"
    pc.save(path, encoding=pypcd4.Encoding(mode))
    assert f"DATA {mode}".encode() in path.read_bytes()[:400]
    c = read_pcd(path)
    np.testing.assert_allclose(c.xyz, xyz.astype(np.float64), rtol=0, atol=1e-6)
    assert c.intensity is not None
    np.testing.assert_array_equal(np.asarray(c.intensity, np.float32), inten)


# -------------------------------------------------------------------- Open3D
@pytest.fixture
def open3d() -> Any:
    """Open3D if it installs and imports here (it is large and optional), else a skip."""
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import open3d as o3d
    except Exception as exc:  # absent, or a shared library it needs is missing
        pytest.skip(f"Open3D oracle not available ({type(exc).__name__}: {exc})")
    return o3d


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_written_by_forestnav_is_read_by_open3d(open3d: Any, tmp_path: Path, mode: str) -> None:
    """Open3D's default reader (float32 x/y/z) sees the cloud relative to the offset.

    A float64 binary PCD, as forestnav wrote before, reads as all zeros there.
    """
    c = cloud_for_pcd()
    utm = PointCloud(c.xyz + np.array([481260.0, 3812921.0, 2300.0]), c.classification)
    path = tmp_path / f"o3d_{mode}.pcd"
    offset = fn_write_pcd(utm, path, data=mode)  # type: ignore[arg-type]
    pts = np.asarray(open3d.io.read_point_cloud(str(path)).points)
    np.testing.assert_allclose(pts + np.asarray(offset), utm.xyz, rtol=0, atol=1e-3)


# ----------------------------------------------------------------------- PLY
@pytest.fixture
def plyfile() -> Any:
    """plyfile, or a skip when it is not installed."""
    return pytest.importorskip("plyfile", reason="PLY oracle (pip install plyfile)")


def _cloud_with_attributes(n: int, seed: int = 3) -> PointCloud:
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(-50.0, 50.0, (n, 3)) + np.array([512000.0, 4.1e6, 300.0])
    return PointCloud(
        xyz,
        intensity=rng.uniform(0, 4000, n).astype(np.float32),
        classification=rng.integers(0, 20, n).astype(np.uint8),
    )


@pytest.mark.parametrize(("binary", "order"), [(True, "<"), (True, ">"), (False, "<")])
def test_ply_written_by_forestnav_read_by_plyfile(
    plyfile: Any, tmp_path: Path, binary: bool, order: str
) -> None:
    cloud = _cloud_with_attributes(257)
    path = tmp_path / "c.ply"
    write_ply(cloud, path, binary=binary, byte_order=order)
    vert = plyfile.PlyData.read(str(path))["vertex"]
    assert vert.count == len(cloud)
    got = np.column_stack([vert["x"], vert["y"], vert["z"]])
    np.testing.assert_array_equal(got, cloud.xyz)  # doubles, exact in every encoding
    assert cloud.intensity is not None and cloud.classification is not None
    np.testing.assert_array_equal(np.asarray(vert["intensity"], np.float32), cloud.intensity)
    np.testing.assert_array_equal(vert["classification"], cloud.classification)


@pytest.mark.parametrize("text", [False, True])
@pytest.mark.parametrize("order", ["<", ">"])
def test_ply_written_by_plyfile_read_by_forestnav(
    plyfile: Any, tmp_path: Path, text: bool, order: str
) -> None:
    """plyfile's own files (float32 vertices, extra properties, a face element) read back."""
    rng = np.random.default_rng(7)
    n = 300
    vertex = np.empty(
        n, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("intensity", "f4")]
    )
    xyz = rng.uniform(0.0, 30.0, (n, 3)).astype(np.float32)
    vertex["x"], vertex["y"], vertex["z"] = xyz.T
    vertex["red"] = rng.integers(0, 255, n)
    vertex["intensity"] = rng.uniform(0, 1, n).astype(np.float32)
    faces = np.array([([0, 1, 2],), ([2, 3, 4],)], dtype=[("vertex_indices", "i4", (3,))])
    data = plyfile.PlyData(
        [
            plyfile.PlyElement.describe(vertex, "vertex"),
            plyfile.PlyElement.describe(faces, "face"),
        ],
        text=text,
        byte_order=order,
    )
    path = tmp_path / "p.ply"
    data.write(str(path))
    back = read_ply(path)
    np.testing.assert_array_equal(back.xyz, xyz.astype(np.float64))
    assert back.intensity is not None
    np.testing.assert_allclose(back.intensity, vertex["intensity"], rtol=1e-7)
