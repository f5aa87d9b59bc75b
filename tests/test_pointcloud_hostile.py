"""Hostile input: malformed cloud files and absurd ingest options.

Every case here was a reproduced defect (a silent misread, a traceback, a hang or
an allocation of many gigabytes). Each must now give a one-line ForestnavError
from the library and exit code 2 from ``forestnav ingest``, with no output file
written and no file that existed before touched.
"""

from __future__ import annotations

import argparse
import importlib
import struct
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from forestnav.cli.ingest import add_ingest_parser, run_ingest
from forestnav.errors import (
    ForestnavError,
    InvalidParameterError,
    PointCloudError,
    ResourceLimitError,
)
from forestnav.limits import set_memory_limit
from forestnav.maps.grid import disk
from forestnav.pointcloud import (
    IngestConfig,
    PointCloud,
    ingest,
    read_las,
    read_pcd,
    read_ply,
    read_xyz,
    write_las,
    write_pcd,
)
from forestnav.pointcloud.raster import close_obstacles


def run_cli(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="forestnav")
    sub = ap.add_subparsers(dest="command", required=True)
    add_ingest_parser(sub)
    return run_ingest(ap.parse_args(["ingest", *argv]))


def one_line_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str], match: str) -> str:
    rc = run_cli(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("forestnav ingest: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert match in err, err
    return err


# ------------------------------------------------------------------- XYZ
def test_xyz_with_cr_only_line_ends_is_read_row_by_row(tmp_path: Path) -> None:
    p = tmp_path / "mac.xyz"
    p.write_bytes(b"x y z\r1 2 3\r4 5 6\r7 8 9\r")
    c = read_xyz(p)
    assert c.xyz.tolist() == [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
    p.write_bytes(b"1 2 3\r\n4 5 6\r\n")  # CR LF still works
    assert len(read_xyz(p)) == 2


# ------------------------------------------------------------------- PCD
def pcd_bytes(over: dict[str, str], body: bytes) -> bytes:
    h = {"VERSION": "0.7", "FIELDS": "x y z", "SIZE": "4 4 4", "TYPE": "F F F",
         "COUNT": "1 1 1", "WIDTH": "2", "HEIGHT": "1", "POINTS": "2", "DATA": "ascii"}  # fmt: skip
    h.update(over)
    return ("\n".join(f"{k} {v}" for k, v in h.items() if v) + "\n").encode() + body


BODIES = {"ascii": b"1 2 3\n4 5 6\n", "binary": np.arange(6, dtype="<f4").tobytes()}


@pytest.mark.parametrize("mode", ["ascii", "binary"])
@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({"WIDTH": "-2", "POINTS": ""}, "WIDTH must be >= 0"),
        ({"POINTS": "-2"}, "POINTS must be >= 0"),
        ({"POINTS": "-1"}, "POINTS must be >= 0"),
        ({"COUNT": "1 1 0"}, "COUNT must be >= 1"),
        ({"COUNT": "1 1 -1"}, "COUNT must be >= 1"),
        ({"POINTS": "5"}, "differs from WIDTH x HEIGHT"),
    ],
)
def test_pcd_bad_counts_are_refused(
    tmp_path: Path, mode: str, over: dict[str, str], match: str
) -> None:
    p = tmp_path / "bad.pcd"
    p.write_bytes(pcd_bytes({**over, "DATA": mode}, BODIES[mode]))
    with pytest.raises(PointCloudError, match=match):
        read_pcd(p)


def test_pcd_corrupt_lzf_payloads_are_refused(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    c = PointCloud(np.round(rng.uniform(0, 10, (300, 3)), 1))
    good = tmp_path / "good.pcd"
    write_pcd(c, good, data="binary_compressed")
    data = good.read_bytes()
    body = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    bad = tmp_path / "bad.pcd"
    for k in range(body + 8, len(data), max(1, (len(data) - body) // 60)):
        for flip in (0xFF, 0x20, 0x01):
            corrupt = bytearray(data)
            corrupt[k] ^= flip
            bad.write_bytes(bytes(corrupt))
            try:
                read_pcd(bad)
            except PointCloudError:
                pass  # a one-line error, or (a literal byte changed) a different cloud
    corrupt = bytearray(data)
    corrupt[body + 8] = 0xE0  # a back-reference before the start of the output
    bad.write_bytes(bytes(corrupt))
    with pytest.raises(PointCloudError, match="corrupt"):
        read_pcd(bad)


# ------------------------------------------------------------------- PLY
def ply_bytes(lines: list[str], body: bytes = b"1 2 3\n") -> bytes:
    return ("\n".join(["ply", "format ascii 1.0", *lines, "end_header"]) + "\n").encode() + body


XYZ_PROPS = ["property float x", "property float y", "property float z"]


@pytest.mark.parametrize(
    ("lines", "match"),
    [
        (["element vertex -3", *XYZ_PROPS], "must be >= 0"),
        (["element vertex 1", "property", *XYZ_PROPS], "malformed PLY property"),
        (["property float x", "element vertex 1", *XYZ_PROPS], "malformed PLY property"),
        (["element vertex", *XYZ_PROPS], "malformed PLY element"),
        (["element vertex 99999999999", *XYZ_PROPS], "truncated"),
    ],
)
def test_ply_bad_headers_are_refused(tmp_path: Path, lines: list[str], match: str) -> None:
    p = tmp_path / "bad.ply"
    p.write_bytes(ply_bytes(lines))
    with pytest.raises(PointCloudError, match=match):
        read_ply(p)


def test_ply_blank_rows_do_not_shorten_the_cloud_silently(tmp_path: Path) -> None:
    p = tmp_path / "blank.ply"
    p.write_bytes(ply_bytes(["element vertex 2", *XYZ_PROPS], b"1 2 3\n\n"))
    with pytest.raises(PointCloudError, match="truncated"):
        read_ply(p)


# ------------------------------------------------------------------- LAS
def las_bytes(tmp_path: Path, version: str = "1.4") -> bytearray:
    import laspy

    header = laspy.LasHeader(point_format=6 if version == "1.4" else 1, version=version)
    las = laspy.LasData(header)
    las.x, las.y, las.z = np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([0.0, 1.0])
    p = tmp_path / "ok.las"
    las.write(p)
    return bytearray(p.read_bytes())


def test_las_header_claiming_2_31_vlrs_in_247_bytes_is_refused_at_once(tmp_path: Path) -> None:
    raw = las_bytes(tmp_path, "1.2")
    struct.pack_into("<I", raw, 96, 247)  # points start at byte 247
    struct.pack_into("<I", raw, 100, 2**31)  # and 2**31 VLRs come before them
    p = tmp_path / "vlrs.las"
    p.write_bytes(bytes(raw[:247]))
    with pytest.raises(PointCloudError, match="2147483648 VLRs"):
        read_las(p)


@pytest.mark.parametrize(
    ("fmt", "offset", "value", "match"),
    [
        ("<I", 96, 2**31, "past the end"),  # offset to the point data
        ("<Q", 247, 2**40, "promises 1099511627776 points"),  # LAS 1.4 point count
        ("<d", 155, 1e308, "beyond"),  # x offset: coordinates of 1e308
        ("<d", 155, 1e20, "beyond"),
        ("<d", 131, 1e300, "beyond"),  # x scale
        ("<d", 131, 0.0, "scales"),
        ("<d", 163, float("nan"), "offsets"),
        ("<H", 94, 100, "header size"),
        ("<I", 243, 5, "EVLRs"),  # five EVLRs at byte 0.. past the end
    ],
)
def test_las_header_numbers_are_bounded(
    tmp_path: Path, fmt: str, offset: int, value: float, match: str
) -> None:
    raw = las_bytes(tmp_path)
    if match == "EVLRs":
        struct.pack_into("<Q", raw, 235, len(raw) - 10)
    struct.pack_into(fmt, raw, offset, value)
    p = tmp_path / "bad.las"
    p.write_bytes(bytes(raw))
    with pytest.raises(PointCloudError, match=match):
        read_las(p)


def test_las_writes_the_crs_as_wkt1_and_reads_it_back(tmp_path: Path) -> None:
    import laspy

    for crs, head, epsg in [("EPSG:32610", "PROJCS[", "EPSG:32610"),
                            ("EPSG:6341+5703", "COMPD_CS[", None)]:  # fmt: skip
        p = tmp_path / "crs.las"
        write_las(PointCloud(np.array([[500000.0, 4e6, 10.0]]), crs=crs), p)
        with laspy.open(p) as r:
            vlr = r.header.vlrs.get("WktCoordinateSystemVlr")[0]
            assert r.header.global_encoding.wkt
        assert vlr.string.startswith(head), vlr.string[:40]
        back = read_las(p).crs
        assert back is not None
        if epsg:
            assert back == epsg
        else:
            import pyproj

            c = pyproj.CRS.from_user_input(back)
            assert [s.to_epsg() for s in c.sub_crs_list] == [6341, 5703]


# ------------------------------------------------------------- ingest options
@pytest.fixture(scope="module")
def small_laz(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 40 x 40 m plot: flat class-2 ground and a few trunks crossing 1-3 m."""
    rng = np.random.default_rng(3)
    ground = np.column_stack([rng.uniform(0, 40, (4000, 2)), np.zeros(4000)])
    t = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    trunks = [
        np.column_stack([x + 0.2 * np.cos(t), y + 0.2 * np.sin(t), np.full(30, z)])
        for x, y in [(10, 10), (30, 12), (20, 30)]
        for z in np.linspace(0, 4, 20)
    ]
    pts = np.vstack([ground, *trunks]) + np.array([481000.0, 3812000.0, 0.0])
    cls = np.r_[np.full(4000, 2), np.full(len(pts) - 4000, 5)].astype(np.uint8)
    p = tmp_path_factory.mktemp("hostile") / "plot.laz"
    write_las(PointCloud(pts, cls, crs="EPSG:32610"), p)
    return p


@pytest.fixture
def limit_1g() -> object:
    """A fixed 1 GiB budget, so that the refusals do not depend on the machine."""
    set_memory_limit("1G")
    yield None
    set_memory_limit(None)


@pytest.mark.usefixtures("limit_1g")
@pytest.mark.parametrize(
    ("option", "match"),
    [
        (["--cell", "1e-300"], "--cell"),
        (["--cell", "1e308"], "ground raster"),
        (["--voxel", "1e-300"], "--voxel"),
        (["--voxel", "1e308"], "ground raster"),
        (["--grid", "99999999999999999999x1"], "--grid"),
        (["--bounds=-1e308:-1e308:1e308:1e308"], "bounds must lie within"),
        (["--cell", "0.001"], "use --cell 0.0"),
        (["--grid", "30000x30000"], "e.g. --grid"),
        (["--grid", "100000x100000"], "e.g. --grid"),
        (["--voxel", "0.001"], "--voxel, the default cell size"),
        (["--voxel", "0.0005", "--cell", "0.5"], "use --voxel 0.00"),
        (["--cell", "0.002", "--voxel", "0.05"], "use --cell 0.0"),
        (["--closing", "100000"], "--closing"),
        (["--max-memory", "lots"], "--max-memory"),
    ],
)
def test_absurd_options_are_refused_before_allocating(
    small_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], option: list[str],
    match: str,
) -> None:  # fmt: skip
    out = tmp_path / "m.yaml"
    one_line_exit_2([str(small_laz), "--out", str(out), "--band", "1:3", *option], capsys, match)
    assert list(tmp_path.iterdir()) == []


def test_one_point_far_from_the_others_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], limit_1g: object
) -> None:
    rng = np.random.default_rng(4)
    pts = np.column_stack([rng.uniform(0, 30, (3000, 2)), rng.uniform(1, 3, 3000)])
    pts = np.vstack([pts, [[15000.0, 12000.0, 2.0]]])  # one return 19 km away
    p = tmp_path / "stray.xyz"
    np.savetxt(p, pts)
    argv = [str(p), "--out", str(tmp_path / "m.yaml"), "--ground", "none", "--band", "1:3",
            "--cell", "0.05"]  # fmt: skip
    err = one_line_exit_2(argv, capsys, "far from the others")
    assert "--bounds" in err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["stray.xyz"]


def test_max_memory_option_sets_the_limit(
    small_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        one_line_exit_2([str(small_laz), "--out", str(tmp_path / "m.yaml"), "--band", "1:3",
                         "--cell", "0.05", "--max-memory", "64K"], capsys, "64.0 KiB")  # fmt: skip
    finally:
        set_memory_limit(None)


@pytest.mark.parametrize(
    ("target", "option", "stage"),
    [
        ("forestnav.pointcloud.ingest.close_obstacles", "--closing", "closing"),
        ("forestnav.maps.grid.GridMap.inflate", "--inflate", "inflate"),
        ("forestnav.pointcloud.ingest.rerasterize", "--cell", "rasterise"),
    ],
)
def test_out_of_memory_names_the_real_cause(
    small_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch, target: str, option: str, stage: str,
) -> None:  # fmt: skip
    def no_memory(*args: object, **kwargs: object) -> None:
        raise MemoryError

    module, _, name = target.rpartition(".")
    if module.endswith("GridMap"):
        owner: object = importlib.import_module(module.rpartition(".")[0]).GridMap
    else:  # the module, not the function ``forestnav.pointcloud.ingest`` that shadows it
        owner = importlib.import_module(module)
    monkeypatch.setattr(owner, name, no_memory)
    err = one_line_exit_2([str(small_laz), "--out", str(tmp_path / "m.yaml"), "--band", "1:3",
                           "--cell", "0.2", "--closing", "2", "--inflate", "0.5"],
                          capsys, f"'{stage}'")  # fmt: skip
    assert option in err
    assert "--bounds" not in err or stage == "rasterise"


# -------------------------------------------------------------- morphology
@pytest.mark.parametrize("n", [1, 3, 9, 12])
def test_closing_equals_scipy_binary_closing_with_the_disk(n: int) -> None:
    rng = np.random.default_rng(n)
    occ = rng.random((70, 90)) < 0.03
    padded = np.pad(occ, n + 1)
    want = ndimage.binary_closing(padded, structure=disk(n + 0.5))[
        n + 1 : -(n + 1), n + 1 : -(n + 1)
    ]
    np.testing.assert_array_equal(close_obstacles(occ, n), want | occ)


def test_large_closing_and_inflation_take_the_distance_transform_path(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A radius of 60 cells must not run a 121 x 121 structuring element."""
    calls: list[int] = []

    def spy(real: object) -> object:
        def wrapped(*args: object, **kwargs: object) -> object:
            st = kwargs.get("structure")
            calls.append(0 if st is None else int(np.asarray(st).shape[0]))
            return real(*args, **kwargs)  # type: ignore[operator]

        return wrapped

    for name in ("binary_dilation", "binary_erosion", "binary_closing"):
        monkeypatch.setattr(ndimage, name, spy(getattr(ndimage, name)))
    occ = np.zeros((200, 200), bool)
    occ[:, 40] = occ[:, 160] = True  # two walls 120 cells apart
    closed = close_obstacles(occ, 60)
    assert closed[100, 100]  # joined across the gap
    cloud = PointCloud(np.array([[x, y, 1.5] for x in (0.0, 30.0) for y in (0.0, 30.0)]))
    r = ingest(cloud, IngestConfig(band_m=(1.0, 2.0), cell_m=0.1, ground="none", inflate_m=6.0,
                                   max_hole_m2=0.0))  # fmt: skip
    assert r.grid.occupancy.any()
    assert max(calls, default=0) <= 2 * 8 + 1


# ------------------------------------------------------- keep the old map
def test_failed_ingest_leaves_the_previous_map_untouched(
    small_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "keep.yaml"
    base = [str(small_laz), "--out", str(out), "--band", "1:3", "--cell", "0.2", "--inflate", "0.3"]
    assert run_cli(base) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert {"keep.yaml", "keep.pgm", "keep.raw.pgm", "keep.ground.asc"} <= set(before)
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the OctoMap's folder should be")
    before[blocker.name] = blocker.read_bytes()
    one_line_exit_2([*base, "--octomap", str(blocker / "x.bt")], capsys, "not_a_folder")
    # a folder in place of the OctoMap file: the old code wrote the map, then failed
    (tmp_path / "x.bt").mkdir()
    one_line_exit_2([*base, "--octomap", str(tmp_path / "x.bt")], capsys, "x.bt")
    # a failure after the cloud was read (a band with no points)
    one_line_exit_2([*base[:4], "50:60", *base[5:]], capsys, "no points")
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert after == before


def test_library_errors_are_forestnav_errors() -> None:
    with pytest.raises(ForestnavError):
        PointCloud(np.array([[1e10, 0.0, 0.0]]))
    with pytest.raises(InvalidParameterError, match="too small"):
        from forestnav.pointcloud import voxelize

        voxelize(np.array([[0.0, 0, 0], [1e6, 0, 0]]), size_m=1e-12, min_points=1)
    set_memory_limit("1M")
    try:
        with pytest.raises(ResourceLimitError, match="ground model"):
            from forestnav.pointcloud import ground_from_classified

            c = PointCloud(np.array([[0.0, 0, 0], [1e4, 1e4, 0], [5, 5, 0]]), np.full(3, 2))
            ground_from_classified(c, cell_m=1.0)
    finally:
        set_memory_limit(None)


# ------------------------------------------------- found by the fuzz suite
def test_pcd_huge_count_is_refused_before_building_a_dtype(tmp_path: Path) -> None:
    p = tmp_path / "count.pcd"
    p.write_bytes(pcd_bytes({"COUNT": "2147483647 1 1", "DATA": "binary"}, BODIES["binary"]))
    with pytest.raises(PointCloudError, match="does not fit"):
        read_pcd(p)


def test_pcd_lzf_size_beyond_what_lzf_can_expand_is_refused(tmp_path: Path) -> None:
    head = pcd_bytes({"POINTS": "2", "DATA": "binary_compressed"}, b"")
    p = tmp_path / "ratio.pcd"
    p.write_bytes(head + np.array([4, 4_000_000], "<u4").tobytes() + b"\x00abc")
    with pytest.raises(PointCloudError, match="more than LZF can"):
        read_pcd(p)


def test_octomap_resolution_beyond_the_coordinate_range_is_refused(tmp_path: Path) -> None:
    from forestnav.pointcloud import read_octomap, voxelize, write_octomap

    p = tmp_path / "res.bt"
    write_octomap(voxelize(np.array([[0.05, 0.05, 0.05]]), size_m=0.1, min_points=1), p)
    p.write_bytes(p.read_bytes().replace(b"res 0.1\n", b"res 1e308\n"))
    with pytest.raises(PointCloudError, match="resolution"):
        read_octomap(p)


def test_statistical_k_is_bounded_by_the_memory_limit(
    small_laz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    set_memory_limit("16M")
    try:
        one_line_exit_2([str(small_laz), "--out", str(tmp_path / "m.yaml"), "--band", "0:5",
                         "--statistical", "2000"], capsys, "--statistical")  # fmt: skip
    finally:
        set_memory_limit(None)
    assert list(tmp_path.iterdir()) == []


def test_laz_chunk_table_with_billions_of_chunks_is_refused(tmp_path: Path) -> None:
    """lazrs allocated the declared chunk table (60 GB) and aborted the process.

    Read in a child process, so that a regression shows as a failed test rather
    than as the end of the test run.
    """
    import subprocess
    import sys

    p = tmp_path / "chunks.laz"
    rng = np.random.default_rng(0)
    write_las(PointCloud(rng.uniform(0, 10, (40, 3))), p)
    raw = bytearray(p.read_bytes())
    (offset,) = struct.unpack_from("<I", raw, 96)
    (table,) = struct.unpack_from("<q", raw, offset)
    struct.pack_into("<I", raw, table + 4, 3_757_529_459)
    p.write_bytes(bytes(raw))
    code = (
        "import sys\nfrom forestnav.errors import PointCloudError\n"
        "from forestnav.pointcloud import read_las\n"
        f"try:\n    read_las({str(p)!r})\nexcept PointCloudError as e:\n"
        "    print(e)\n    sys.exit(3)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stderr[-500:]
    assert "3757529459 chunks" in done.stdout


def test_a_panic_in_the_laz_decoder_is_a_point_cloud_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """pyo3 turns a Rust panic into PanicException, a BaseException: not a traceback."""
    import laspy

    class PanicException(BaseException):  # the name pyo3 gives it
        pass

    p = tmp_path / "ok.laz"
    write_las(PointCloud(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])), p)

    def panics(*args: object, **kwargs: object) -> None:
        raise PanicException("index out of bounds")

    monkeypatch.setattr(laspy, "open", panics)
    with pytest.raises(PointCloudError, match="decompressor failed"):
        read_las(p)


def test_laz_layer_of_4_gb_is_refused_before_lazrs_allocates_it(tmp_path: Path) -> None:
    """A layer size of 2**32 - 1 in a 1.6 KB file: lazrs zeroed 4 GB (5 s) per layer."""
    p = tmp_path / "layer.laz"
    rng = np.random.default_rng(0)
    write_las(PointCloud(rng.uniform(0, 10, (40, 3))), p)  # point format 6: layered
    raw = bytearray(p.read_bytes())
    (offset,) = struct.unpack_from("<I", raw, 96)
    struct.pack_into("<I", raw, offset + 8 + 30 + 4 + 4, 2**32 - 1)  # the second layer
    p.write_bytes(bytes(raw))
    with pytest.raises(PointCloudError, match="LAZ chunk"):
        read_las(p)


def test_pcd_signalling_nan_is_a_point_cloud_error_not_a_warning(tmp_path: Path) -> None:
    body = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], "<f4").tobytes()
    snan = body[:4] + b"\x01\x00\x80\x7f" + body[8:]  # y of the first point: 0x7f800001
    p = tmp_path / "snan.pcd"
    p.write_bytes(pcd_bytes({"DATA": "binary"}, snan))
    with pytest.raises(PointCloudError, match="NaN or infinite"):
        read_pcd(p)
