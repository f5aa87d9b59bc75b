"""Point cloud readers and writers: round trips for every format, and bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from forestnav.errors import PointCloudError
from forestnav.pointcloud import (
    PointCloud,
    read_cloud,
    read_las,
    read_pcd,
    read_ply,
    read_xyz,
    write_las,
    write_pcd,
    write_ply,
    write_xyz,
)
from forestnav.pointcloud.formats._lzf import lzf_compress, lzf_decompress


def small_cloud(n: int = 50, seed: int = 0) -> PointCloud:
    rng = np.random.default_rng(seed)
    xyz = np.column_stack(
        [rng.uniform(481000, 481100, n), rng.uniform(3812900, 3813000, n), rng.uniform(0, 30, n)]
    )
    return PointCloud(
        np.round(xyz, 3), rng.integers(1, 6, n).astype(np.uint8), rng.integers(0, 900, n)
    )


# ---------------------------------------------------------------- PointCloud
def test_pointcloud_validates_shape_and_finiteness() -> None:
    with pytest.raises(PointCloudError, match="shape"):
        PointCloud(np.zeros((4, 2)))
    with pytest.raises(PointCloudError, match="NaN or infinite"):
        PointCloud(np.array([[0.0, 0.0, np.nan], [1.0, 1.0, 1.0]]))
    with pytest.raises(PointCloudError, match="NaN or infinite"):
        PointCloud(np.array([[0.0, np.inf, 0.0]]))
    with pytest.raises(PointCloudError, match="classification"):
        PointCloud(np.zeros((3, 3)), classification=np.zeros(2))


def test_pointcloud_is_read_only_and_subsets() -> None:
    c = small_cloud(10)
    with pytest.raises(ValueError):
        c.xyz[0, 0] = 1.0
    sub = c.subset(c.xyz[:, 2] > 15)
    assert len(sub) == int((c.xyz[:, 2] > 15).sum())
    assert sub.classification is not None and len(sub.classification) == len(sub)
    with pytest.raises(PointCloudError, match="no points"):
        _ = c.subset(np.zeros(10, bool)).bounds


# ---------------------------------------------------------------------- LAS
@pytest.mark.parametrize("ext", [".las", ".laz"])
def test_las_round_trip_keeps_crs_and_classes(tmp_path: Path, ext: str) -> None:
    c = small_cloud()
    c = PointCloud(c.xyz, c.classification, c.intensity, crs="EPSG:32610")
    path = tmp_path / f"cloud{ext}"
    write_las(c, path)
    back = read_cloud(path)
    np.testing.assert_allclose(back.xyz, c.xyz, atol=1e-3)
    assert back.classification is not None and c.classification is not None
    np.testing.assert_array_equal(back.classification, c.classification)
    assert back.crs == "EPSG:32610"
    assert back.source == str(path)


def test_las_written_by_laspy_is_read_in_chunks(tmp_path: Path) -> None:
    import laspy

    header = laspy.LasHeader(point_format=1, version="1.2")
    header.scales = np.array([0.01, 0.01, 0.01])
    header.offsets = np.zeros(3)
    las = laspy.LasData(header)
    n = 1234
    las.x = np.arange(n) * 0.01
    las.y = np.arange(n) * 0.02
    las.z = np.full(n, 1.5)
    las.classification = np.where(np.arange(n) % 2 == 0, 2, 1).astype(np.uint8)
    path = tmp_path / "plain.las"
    las.write(str(path))
    calls: list[tuple[int, int]] = []
    c = read_las(path, chunk_size=100, progress=lambda d, t: calls.append((d, t)))
    assert len(c) == n and c.crs is None
    np.testing.assert_allclose(c.xyz[:, 1], np.arange(n) * 0.02, atol=1e-6)
    assert c.classification is not None and int((c.classification == 2).sum()) == 617
    assert calls[-1] == (n, n) and len(calls) == 13


def test_truncated_laz_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "cut.laz"
    write_las(small_cloud(5000), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(PointCloudError) as err:
        read_cloud(path)
    assert "\n" not in str(err.value) and "cut.laz" in str(err.value)


def test_garbage_las_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.las"
    path.write_bytes(b"LASF" + b"\x00" * 50)
    with pytest.raises(PointCloudError, match=r"bad\.las"):
        read_cloud(path)


# ---------------------------------------------------------------------- PLY
@pytest.mark.parametrize(("binary", "order"), [(False, "<"), (True, "<"), (True, ">")])
def test_ply_round_trip(tmp_path: Path, binary: bool, order: str) -> None:
    c = small_cloud()
    path = tmp_path / "c.ply"
    write_ply(c, path, binary=binary, byte_order=order)
    back = read_ply(path)
    np.testing.assert_array_equal(back.xyz, c.xyz)
    assert back.classification is not None and c.classification is not None
    np.testing.assert_array_equal(back.classification, c.classification)


def test_ply_with_face_element_and_float_vertices(tmp_path: Path) -> None:
    body = (
        b"ply\nformat binary_little_endian 1.0\ncomment made by hand\n"
        b"element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        b"property uchar red\nelement face 1\nproperty list uchar int vertex_indices\n"
        b"end_header\n"
    )
    rec = np.zeros(3, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("r", "u1")])
    rec["x"], rec["y"], rec["z"] = [0, 1, 2], [3, 4, 5], [6, 7, 8]
    face = np.array([3], np.uint8).tobytes() + np.array([0, 1, 2], "<i4").tobytes()
    path = tmp_path / "mesh.ply"
    path.write_bytes(body + rec.tobytes() + face)
    c = read_cloud(path)
    np.testing.assert_array_equal(c.xyz, [[0, 3, 6], [1, 4, 7], [2, 5, 8]])


def test_ply_errors(tmp_path: Path) -> None:
    trunc = tmp_path / "trunc.ply"
    write_ply(small_cloud(100), trunc, binary=True)
    trunc.write_bytes(trunc.read_bytes()[:-10])
    with pytest.raises(PointCloudError, match="truncated"):
        read_cloud(trunc)
    novert = tmp_path / "empty.ply"
    novert.write_text("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n"
                      "property float y\nproperty float z\nend_header\n")  # fmt: skip
    with pytest.raises(PointCloudError, match="no points"):
        read_cloud(novert)
    nan = tmp_path / "nan.ply"
    nan.write_text("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                   "property float z\nend_header\n0 0 0\n1 nan 1\n")  # fmt: skip
    with pytest.raises(PointCloudError, match="NaN"):
        read_cloud(nan)


# ---------------------------------------------------------------------- PCD
@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_round_trip(tmp_path: Path, mode: str) -> None:
    c = small_cloud()
    path = tmp_path / "c.pcd"
    # float64: exact
    assert write_pcd(c, path, data=mode, precision="float64") == (0.0, 0.0, 0.0)  # type: ignore[arg-type]
    back = read_pcd(path)
    np.testing.assert_array_equal(back.xyz, c.xyz)
    # float32 (the default): relative to an offset near the UTM cloud, to float32 steps
    offset = write_pcd(c, path, data=mode)  # type: ignore[arg-type]
    assert offset == (481000.0, 3813000.0, 0.0)
    head = path.read_bytes()[:400]
    assert b"SIZE 4 4 4" in head and b"# forestnav offset 481000.0 3813000.0 0.0" in head
    back = read_pcd(path)
    np.testing.assert_allclose(back.xyz, c.xyz, rtol=0, atol=1e-5)
    assert back.classification is not None and c.classification is not None
    np.testing.assert_array_equal(back.classification, c.classification)


def _lzf_compress(data: bytes) -> bytes:
    """A minimal greedy LZF compressor (liblzf format) to test real back-references."""
    out = bytearray()
    lit = bytearray()
    i = 0

    def flush() -> None:
        for k in range(0, len(lit), 32):
            part = lit[k : k + 32]
            out.append(len(part) - 1)
            out.extend(part)
        lit.clear()

    while i < len(data):
        best_len, best_off = 0, 0
        for off in range(1, min(i, 8191) + 1):
            n = 0
            while i + n < len(data) and n < 264 and data[i + n - off] == data[i + n]:
                n += 1
            if n > best_len:
                best_len, best_off = n, off
        if best_len >= 3:
            flush()
            ln, off = best_len - 2, best_off - 1
            if ln < 7:
                out.append((ln << 5) | (off >> 8))
            else:
                out.append((7 << 5) | (off >> 8))
                out.append(ln - 7)
            out.append(off & 0xFF)
            i += best_len
        else:
            lit.append(data[i])
            i += 1
    flush()
    return bytes(out)


def test_lzf_decompressor_handles_back_references() -> None:
    data = b"abcabcabcabc" * 20 + b"xyz" + bytes(range(40)) * 3
    comp = _lzf_compress(data)
    assert len(comp) < len(data)
    out = np.empty(len(data), np.uint8)
    assert lzf_decompress(np.frombuffer(comp, np.uint8), out) == len(data)
    assert out.tobytes() == data
    short = np.empty(len(data) - 1, np.uint8)
    assert lzf_decompress(np.frombuffer(comp, np.uint8), short) == -1


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"a",
        b"ab",
        b"abc" * 200,
        bytes(range(256)) * 40,  # repeats 256 bytes back
        b"x" * 5000,  # overlapping runs, longest matches
        np.random.default_rng(0).integers(0, 256, 3000, dtype=np.uint8).tobytes(),
        np.round(np.random.default_rng(1).normal(0, 10, 4000), 2).astype("<f8").tobytes(),
    ],
    ids=["empty", "1", "2", "abc", "range", "run", "random", "floats"],
)
def test_lzf_compressor_round_trips(data: bytes) -> None:
    comp = lzf_compress(np.frombuffer(data, np.uint8))
    assert len(comp) <= len(data) + len(data) // 32 + 1
    out = np.empty(len(data), np.uint8)
    assert lzf_decompress(comp, out) == len(data)
    assert out.tobytes() == data
    if data[:3] == b"abc" or data[:1] == b"x":
        assert len(comp) < len(data) // 10


def test_pcd_binary_compressed_is_smaller(tmp_path: Path) -> None:
    # a scan-like cloud: coordinates on a 1 cm grid, few distinct labels
    rng = np.random.default_rng(2)
    xyz = np.round(rng.uniform(0, 20, (5000, 3)), 2)
    c = PointCloud(xyz, classification=rng.integers(1, 3, 5000).astype(np.uint8))
    write_pcd(c, tmp_path / "b.pcd", data="binary")
    write_pcd(c, tmp_path / "c.pcd", data="binary_compressed")
    assert (tmp_path / "c.pcd").stat().st_size < 0.8 * (tmp_path / "b.pcd").stat().st_size
    back = read_pcd(tmp_path / "c.pcd")
    np.testing.assert_array_equal(back.xyz, xyz.astype(np.float32).astype(np.float64))


def test_pcd_binary_compressed_from_pcl_layout(tmp_path: Path) -> None:
    xyz = np.tile(np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], np.float32), (30, 1))
    soa = b"".join(np.ascontiguousarray(xyz[:, k]).tobytes() for k in range(3))
    comp = _lzf_compress(soa)
    head = (
        b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 60\nHEIGHT 1\n"
        b"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 60\nDATA binary_compressed\n"
    )
    path = tmp_path / "pcl.pcd"
    path.write_bytes(head + np.array([len(comp), len(soa)], "<u4").tobytes() + comp)
    np.testing.assert_array_equal(read_cloud(path).xyz, xyz.astype(np.float64))
    path.write_bytes(head + np.array([len(comp), len(soa)], "<u4").tobytes() + comp[:-5])
    with pytest.raises(PointCloudError, match="truncated"):
        read_cloud(path)


def test_pcd_errors(tmp_path: Path) -> None:
    path = tmp_path / "bad.pcd"
    path.write_text(
        "VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nPOINTS 1\nDATA ascii\n1 2\n"
    )
    with pytest.raises(PointCloudError, match="x, y and z"):
        read_cloud(path)
    trunc = tmp_path / "trunc.pcd"
    write_pcd(small_cloud(20), trunc, data="binary")
    trunc.write_bytes(trunc.read_bytes()[:-3])
    with pytest.raises(PointCloudError, match="truncated"):
        read_cloud(trunc)


# --------------------------------------------------------------------- text
def test_xyz_round_trip_and_dialects(tmp_path: Path) -> None:
    c = small_cloud()
    for delim in (" ", ","):
        path = tmp_path / ("c.csv" if delim == "," else "c.xyz")
        write_xyz(c, path, delimiter=delim)
        back = read_cloud(path)
        np.testing.assert_allclose(back.xyz, c.xyz, atol=1e-6)
        assert back.classification is not None and c.classification is not None
        np.testing.assert_array_equal(back.classification, c.classification)
    cc = tmp_path / "cc.txt"
    cc.write_text("//X,Y,Z,Intensity\n1,2,3,10\n4,5,6,20\n")
    np.testing.assert_array_equal(read_cloud(cc).xyz, [[1, 2, 3], [4, 5, 6]])
    pts = tmp_path / "leica.pts"
    pts.write_text("2\n1 2 3 -100 255 0 0\n4 5 6 -90 0 255 0\n")
    np.testing.assert_array_equal(read_xyz(pts).xyz, [[1, 2, 3], [4, 5, 6]])


def test_text_errors(tmp_path: Path) -> None:
    nan = tmp_path / "nan.xyz"
    nan.write_text("0 0 0\n1 1 nan\n")
    with pytest.raises(PointCloudError, match="NaN"):
        read_cloud(nan)
    bad = tmp_path / "bad.xyz"
    bad.write_text("0 0 0\n1 one 1\n")
    with pytest.raises(PointCloudError, match="malformed"):
        read_cloud(bad)
    comments = tmp_path / "only_comments.xyz"
    comments.write_text("# nothing here\n")
    with pytest.raises(PointCloudError, match="no points"):
        read_cloud(comments)


# ------------------------------------------------------------------ dispatch
@pytest.mark.parametrize("ext", [".las", ".laz", ".ply", ".pcd", ".xyz", ".csv"])
def test_empty_file_is_an_error(tmp_path: Path, ext: str) -> None:
    path = tmp_path / f"empty{ext}"
    path.write_bytes(b"")
    with pytest.raises(PointCloudError, match="empty"):
        read_cloud(path)


def test_missing_folder_and_unknown_format(tmp_path: Path) -> None:
    with pytest.raises(PointCloudError, match="not found"):
        read_cloud(tmp_path / "nope.laz")
    with pytest.raises(PointCloudError, match="folder"):
        read_cloud(tmp_path)
    odd = tmp_path / "cloud.bin"
    odd.write_bytes(b"\x01\x02\x03 not a cloud")
    with pytest.raises(PointCloudError, match="format"):
        read_cloud(odd)


def test_format_detected_from_content_without_extension(tmp_path: Path) -> None:
    c = small_cloud(20)
    for name, writer in (("a", write_las), ("b", write_ply), ("c", write_pcd)):
        tmp = tmp_path / f"{name}.tmpfmt"
        if writer is write_las:
            write_las(c, tmp_path / f"{name}.las")
            (tmp_path / f"{name}.las").rename(tmp)
        else:
            writer(c, tmp)  # type: ignore[operator]
        np.testing.assert_allclose(read_cloud(tmp).xyz, c.xyz, atol=1e-3)


@settings(max_examples=25, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 40), st.just(3)),
              elements=st.floats(-1e6, 1e6, allow_nan=False)))  # fmt: skip
def test_binary_round_trips_are_exact(
    tmp_path_factory: pytest.TempPathFactory, xyz: np.ndarray
) -> None:
    d = tmp_path_factory.mktemp("rt")
    c = PointCloud(xyz)
    write_ply(c, d / "a.ply")
    write_pcd(c, d / "a.pcd", data="binary", precision="float64")
    np.testing.assert_array_equal(read_cloud(d / "a.ply").xyz, xyz)
    np.testing.assert_array_equal(read_cloud(d / "a.pcd").xyz, xyz)
