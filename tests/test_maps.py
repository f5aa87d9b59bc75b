"""GridMap frame, readers/writers, derived maps and generators."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav import GridMap, load_map, save_map
from forestnav.cli import main
from forestnav.errors import InvalidParameterError, MapFormatError
from forestnav.maps import (
    Scenario,
    forest_map,
    random_map,
    read_ros_yaml,
    read_scen,
    save_ros_yaml,
)
from forestnav.pointcloud import PointCloud, write_las, write_pcd, write_ply, write_xyz

from conftest import FIXTURES, grid_from, require_data


@settings(max_examples=50, deadline=None)
@given(
    h=st.integers(1, 30),
    w=st.integers(1, 30),
    res=st.floats(0.01, 5.0),
    ox=st.floats(-1e5, 1e5),
    oy=st.floats(-1e5, 1e5),
    x=st.floats(-0.5, 29.5),
    y=st.floats(-0.5, 29.5),
)
def test_world_cell_round_trip(h, w, res, ox, oy, x, y):
    g = GridMap(np.zeros((h, w), bool), res, (ox, oy))
    world = g.cell_to_world([[x, y]])
    back = g.world_to_cell(world)
    assert np.allclose(back, [[x, y]], atol=1e-6 * max(1.0, abs(ox) + abs(oy)) / res)


def test_frame_convention():
    g = GridMap(np.zeros((4, 6), bool), 0.5, (10.0, 20.0))
    # cell (0, 0) is the top-left: its centre is 0.25 m right of the origin and 1.75 m up
    assert g.cell_to_world([[0, 0]]).tolist() == [[10.25, 21.75]]
    # the lower-left cell (0, H-1) has its centre half a cell from the origin
    assert g.cell_to_world([[0, 3]]).tolist() == [[10.25, 20.25]]
    assert g.world_to_index([[10.26, 21.7]]).tolist() == [[0, 0]]


@pytest.mark.parametrize(
    "ext", [".yaml", ".map", ".npy", ".png", ".pgm", ".ppm", ".bmp", ".tif", ".tiff", ".gif"]
)
def test_save_load_round_trip(tmp_path, ext):
    g = grid_from(FIXTURES["maze"], resolution=0.25 if ext == ".yaml" else 1.0)
    f = tmp_path / f"m{ext}"
    save_map(g, f)
    back = load_map(f)
    assert np.array_equal(back.occupancy, g.occupancy)
    assert back.resolution == g.resolution


def test_ros_yaml_modes(tmp_path):
    from PIL import Image

    img = np.array([[0, 254, 205], [100, 250, 30]], np.uint8)
    Image.fromarray(img).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.1\norigin: [1.0, 2.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\ncrs: EPSG:32610\n"
    )
    g = read_ros_yaml(tmp_path / "m.yaml")
    # p_occ = (255 - v) / 255: 0 -> 1.0 occupied, 254 free, 205 -> 0.196 unknown? (<= free)
    assert g.occupancy[0, 0] and not g.occupancy[0, 1]
    assert g.occupancy[1, 2] and g.origin == (1.0, 2.0) and g.resolution == 0.1
    assert g.crs == "EPSG:32610"
    (tmp_path / "n.yaml").write_text(
        "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    n = read_ros_yaml(tmp_path / "n.yaml")
    assert not n.occupancy[0, 0] and n.occupancy[0, 1]


def test_save_ros_yaml_unknown_and_extra(tmp_path):
    g = grid_from(FIXTURES["wall_gap"], 0.2)
    unknown = np.zeros(g.shape, bool)
    unknown[0, 0] = True
    save_ros_yaml(g, tmp_path / "a.yaml", unknown=unknown, extra={"crs": "EPSG:4326"})
    back = load_map(tmp_path / "a.yaml")
    assert back.occupancy[0, 0] and back.meta["unknown"][0, 0]
    assert back.crs == "EPSG:4326"


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("type octile\nheight 2\nwidth 2\nmap\n..\n", "row"),
        ("type octile\nheight 1\nwidth 2\nmap\n.X\n", "unknown terrain"),
        ("garbage", "Moving AI"),
    ],
)
def test_bad_movingai(tmp_path, text, msg):
    f = tmp_path / "bad.map"
    f.write_text(text)
    with pytest.raises(MapFormatError, match=msg):
        load_map(f)


def test_movingai_crlf_and_terrain(tmp_path):
    f = tmp_path / "t.map"
    f.write_bytes(b"type octile\r\nheight 2\r\nwidth 4\r\nmap\r\n.GS@\r\nOTW.\r\n")
    g = load_map(f)
    assert g.occupancy.tolist() == [[False, False, False, True], [True, True, True, False]]


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(MapFormatError, match="not found"):
        load_map(tmp_path / "nope.map")
    (tmp_path / "x.bin").write_bytes(b"\x00\x01\x02")
    with pytest.raises(MapFormatError, match="cannot tell"):
        load_map(tmp_path / "x.bin")
    with pytest.raises(MapFormatError):
        save_map(grid_from(FIXTURES["empty"]), tmp_path / "x.txt")
    assert not (tmp_path / "x.txt").exists()


def test_inflate_and_distance_field():
    occ = np.zeros((9, 9), bool)
    occ[4, 4] = True
    g = GridMap(occ, 0.5)
    inf = g.inflate(1.0)  # 2 cells
    ys, xs = np.nonzero(inf.occupancy)
    # every cell whose square comes closer than 2 cells to the obstacle's: gap < 2
    gap = np.hypot(np.maximum(np.abs(xs - 4) - 1, 0), np.maximum(np.abs(ys - 4) - 1, 0))
    assert gap.max() < 2.0 and inf.occupancy.sum() == 25
    assert not g.occupancy[4, 5]  # the original is untouched
    df = g.distance_field()
    # to the obstacle's square (1.5 cells), and to the map's edge (half a cell)
    assert df[4, 4] == 0 and df[4, 6] == pytest.approx(0.75) and df[0, 4] == pytest.approx(0.25)


def test_components():
    g = grid_from(FIXTURES["unreachable"])
    assert not g.connected((0, 0), (6, 0))
    d = grid_from(FIXTURES["diagonal_gap"])
    assert d.connected((0, 3), (3, 0))


@pytest.mark.parametrize("n", [20, 30, 40, 50])
def test_random_map_exact_ratio_and_connected(n):
    rm = random_map(n, ratio=0.4, seed=7)
    g = rm.grid
    assert int(g.occupancy.sum()) == round(0.4 * n * n)
    assert rm.start == (0, 0) and rm.goal == (n - 1, n - 1)
    assert g.connected(rm.start, rm.goal)
    again = random_map(n, ratio=0.4, seed=7)
    assert np.array_equal(again.grid.occupancy, g.occupancy) and again.attempt == rm.attempt


def test_forest_map():
    f = forest_map(seed=1)
    assert f.shape == (200, 246) and f.resolution == 0.2
    assert 0.005 < f.obstacle_ratio < 0.2
    n = forest_map(layout="natural", seed=1)
    assert not np.array_equal(n.occupancy, f.occupancy)


def _hard_core_all_pairs(rng, width_m, height_m, density_per_ha, min_spacing_m):
    """The hard-core process as first written: every draw against every kept stem."""
    n_target = rng.poisson(density_per_ha * width_m * height_m / 10_000.0)
    pts, tries = [], 0
    while len(pts) < n_target and tries < 50 * max(n_target, 1):
        tries += 1
        px, py = rng.uniform(0, width_m), rng.uniform(0, height_m)
        if all((px - qx) ** 2 + (py - qy) ** 2 >= min_spacing_m**2 for qx, qy in pts):
            pts.append((px, py))
    return pts


@pytest.mark.parametrize(
    ("width", "height", "density", "spacing", "seed"),
    [(49.2, 40.0, 600.0, 1.5, 1), (30.0, 20.0, 3000.0, 1.5, 2), (20.0, 20.0, 5000.0, 0.7, 3),
     (30.0, 20.0, 2000.0, 0.0, 4), (40.0, 30.0, 600.0, 2.95, 5)],
)  # fmt: skip
def test_hard_core_buckets_keep_the_all_pairs_stems(width, height, density, spacing, seed):
    from forestnav.maps.generate import _hard_core

    got = _hard_core(np.random.default_rng(seed), width, height, density, spacing)
    want = _hard_core_all_pairs(np.random.default_rng(seed), width, height, density, spacing)
    assert got == want and len(got) > 10


def test_read_scen_sample():
    p = require_data("movingai", "scenarios", "dao", "arena.map.scen")
    sc = read_scen(p)
    assert len(sc) == 160 and sc[0].width == 49


def test_atomic_write_gives_plain_file_permissions(tmp_path: Path) -> None:
    import stat

    from forestnav.fileio import atomic_write

    with atomic_write(tmp_path / "a.bin") as fh:
        fh.write(b"x")
    plain = tmp_path / "plain.bin"
    plain.write_bytes(b"x")
    # the mode open() gives (0o666 less the umask), not a temporary file's 0o600
    assert stat.S_IMODE((tmp_path / "a.bin").stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)


# ------------------------------------------------------------ Moving AI, strict
def _write(tmp_path: Path, name: str, data: bytes | str) -> Path:
    f = tmp_path / name
    f.write_bytes(data.encode("latin-1") if isinstance(data, str) else data)
    return f


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("type hexagonal\nheight 1\nwidth 2\nmap\n..\n", r"bad\.map:1: .*'hexagonal'.*octile"),
        ("type tile\nheight 1\nwidth 2\nmap\n..\n", r":1: .*'tile'"),
        ("type\nheight 1\nwidth 2\nmap\n..\n", r":1: .*octile"),
        ("height 1\nwidth 2\nmap\n..\n", r"'type octile'"),
        ("type octile\nheight 1\nwidth 2\nmap\n..@@\n", r":5: .*4 characters.*width 2"),
        ("type octile\nheight 1\nwidth 2\nmap\n..\n@@\n", r":6: .*more rows than.*height 1"),
        ("type octile\nheight 2\nwidth 2\nmap\n..\n", r"1 row.*height 2"),
        ("type octile\nheight 2\nwidth 2\nmap\n..\n\n..\n", r":6: .*0 characters"),
        ("type octile\nheight 1.5\nwidth 2\nmap\n..\n", r":2: .*'height'.*integer"),
        ("type octile\nheight +1\nwidth 2\nmap\n..\n", r":2: .*integer"),
        ("type octile\nheight 1\nwidth 2\nheight 1\nmap\n..\n", r":4: .*twice"),
        ("type octile\nheight 1\nwidth 2\ncolour red\nmap\n..\n", r":4: .*'colour'"),
        ("type octile\nheight 0\nwidth 2\nmap\n", r"positive"),
        ("type octile\nheight 1\nwidth 2\nmap\n.X\n", r":5: .*'X'.*x=1, y=0"),
    ],
)
def test_movingai_strict(tmp_path, text, msg):
    with pytest.raises(MapFormatError, match=msg):
        load_map(_write(tmp_path, "bad.map", text))


def test_movingai_tolerated(tmp_path):
    # trailing blank lines, CRLF, trailing spaces after a row and blank header lines are harmless
    g = load_map(
        _write(tmp_path, "ok.map", "type octile\r\n\r\nheight 1\r\nwidth 2\r\nmap\r\n.@ \r\n\r\n\n")
    )
    assert g.occupancy.tolist() == [[False, True]]
    # width before height, and upper-case keywords
    g = load_map(_write(tmp_path, "ok2.map", "TYPE Octile\nwidth 3\nheight 1\nMAP\n@.T\n"))
    assert g.occupancy.tolist() == [[True, False, True]]


def test_all_shared_movingai_maps_load():
    root = require_data("movingai", "maps")
    maps = sorted(root.glob("*/*.map"))
    assert maps
    for m in maps:
        head = m.read_bytes().decode("latin-1").split()
        g = load_map(m)
        assert (g.height, g.width) == (int(head[3]), int(head[5])), m


# ------------------------------------------------------------------ .scen, strict
_SCEN_OK = "0\tm.map\t4\t3\t0\t0\t3\t2\t3.82842712\n"


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\tnan\n", r"bad\.scen:2: .*optimal length.*'nan'"),
        ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\tinf\n", r":2: .*optimal length"),
        ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\t-1\n", r":2: .*optimal length.*'-1'"),
        ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\tabc\n", r":2: .*optimal length"),
        ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\t1e999\n", r":2: .*optimal length"),
        ("version 1\n0\tm.map\t4\t3\t4\t0\t3\t2\t3\n", r":2: .*start \(4, 0\).*4x3"),
        ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t3\t3\n", r":2: .*goal \(3, 3\).*4x3"),
        ("version 1\n" + _SCEN_OK + "0\tm.map\t4\t3\t0\t-1\t3\t2\t3\n", r":3: .*start y"),
        ("version 1\n0\tm.map\t4\t3\t0.5\t0\t3\t2\t3\n", r":2: .*start x.*'0.5'"),
        ("version 1\n0\tm.map\t0\t3\t0\t0\t0\t0\t0\n", r":2: .*width"),
        ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\n", r":2: .*9 .*got 8"),
        ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\t3\t7\n", r":2: .*9 .*got 10"),
        ("version 1\n0\t\t4\t3\t0\t0\t3\t2\t3\n", r":2: .*map name"),
        ("version 2\n" + _SCEN_OK, r":1: .*version 2"),
        (_SCEN_OK, r":1: .*'version 1'"),
        ("version 1\n", r"no scenario"),
        ("version 1\nversion 1\n" + _SCEN_OK, r":2: .*9"),
    ],
)
def test_scen_strict(tmp_path, text, msg):
    with pytest.raises(MapFormatError, match=msg):
        read_scen(_write(tmp_path, "bad.scen", text))


def test_scen_tolerated(tmp_path):
    sc = read_scen(_write(tmp_path, "ok.scen", "version 1.0\r\n" + _SCEN_OK + "\n\n"))
    assert sc == [Scenario(0, "m.map", 4, 3, (0, 0), (3, 2), 3.82842712)]
    # space-separated lines (a map name without spaces) read the same
    sc = read_scen(_write(tmp_path, "sp.scen", "version 1\n" + _SCEN_OK.replace("\t", " ")))
    assert sc[0].goal == (3, 2)


def test_all_shared_scens_load():
    root = require_data("movingai", "scenarios")
    for s in sorted(root.glob("*/*.scen")):
        lines = read_scen(s)
        assert lines and all(0 <= sc.optimal_length < 1e5 for sc in lines), s


def test_io_docstring_examples_run():
    import doctest

    import forestnav.maps.io as mio

    res = doctest.testmod(mio, optionflags=doctest.ELLIPSIS)
    assert res.failed == 0 and res.attempted >= 2


# ---------------------------------------------------------------------- images
def _png(tmp_path: Path, name: str, img) -> Path:
    f = tmp_path / name
    img.save(f)
    return f


def test_16bit_png_is_scaled_not_clipped(tmp_path):
    from PIL import Image

    samples = np.array([[0, 30000, 205 * 257, 65535]], np.uint16)
    img = Image.fromarray(samples)
    assert img.mode == "I;16"
    f = _png(tmp_path, "m.png", img)
    # grey = 255 v / 65535: 0, 116.7, 205, 255; below 128 is an obstacle
    assert load_map(f).occupancy.tolist() == [[True, True, False, False]]
    (tmp_path / "m.yaml").write_text("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    g = load_map(tmp_path / "m.yaml")
    # p = 1 - v / 65535: 1.0 occupied, 0.54 unknown, 0.196 (ROS's unknown grey) unknown, 0 free
    assert g.meta["unknown"].tolist() == [[False, True, True, False]]
    assert g.occupancy.tolist() == [[True, True, True, False]]


@pytest.mark.parametrize(
    ("data", "occupied"),
    [
        (b"P5 4 1 65535\n" + np.array([0, 30000, 52685, 65535], ">u2").tobytes(), "TTFF"),
        (b"P5 4 1 1000\n" + np.array([0, 499, 502, 1000], ">u2").tobytes(), "TTFF"),
        (b"P5 4 1 100\n" + bytes([0, 50, 51, 100]), "TTFF"),
        (b"P2\n# a comment\n4 1\n# another\n15\n0 7\n8 15\n", "TTFF"),
        (b"P2 4 1 15#comment right after maxval\n0 7 8 15", "TTFF"),
        (b"P1\n4 1\n0011\n", "FFTT"),  # PBM: 1 is black
        (b"P1 4 1 0 0 1 1", "FFTT"),
        (b"P4 4 1\n" + bytes([0b00110000]), "FFTT"),
        (b"P3 2 1 255\n0 255 0  255 255 0\n", "TF"),  # grey = mean of R, G, B: 85, 170
        (b"P6 2 1 255\n" + bytes([0, 255, 0, 255, 255, 0]), "TF"),
    ],
)
def test_netpbm_scaled_by_maxval(tmp_path, data, occupied):
    g = load_map(_write(tmp_path, "m.pgm", data))
    assert "".join("T" if v else "F" for v in g.occupancy.ravel()) == occupied


@pytest.mark.parametrize(
    ("data", "msg"),
    [
        (b"P5 1 1 0\n\x00", r"m\.pgm: PGM maxval must be within 1\.\.65535, got 0"),
        (b"P5 1 1 65536\n\x00\x00", r"maxval"),
        (b"P2 2 1 255\n1 x\n", r"m\.pgm: plain PGM samples must be decimal.*'x'"),
        (b"P2 1e9 1 255\n1\n", r"width must be a positive integer, got '1e9'"),
        (b"P2 2.5 1 255\n1\n", r"width must be a positive integer, got '2.5'"),
        (b"P2 2 1 2.5e2\n1 1\n", r"maxval must be a positive integer"),
        (b"P5 2 0 255\n", r"2x0"),
        (b"P5 20000 20000 255\n\x00", r"20000x20000 .*truncated"),
        (b"P2 20000 20000 255\n0 1\n", r"20000x20000 .*truncated"),
        (b"P5 2 2 255\n\x00\x00\x00", r"truncated"),
        (b"P5 2 1 255\n\x00\xff\x00\x00" * 0 + b"P5 2", r"header ends before its height"),
        (b"P2 1 1 10\n11\n", r"sample 11 exceeds the header's maxval 10"),
        (b"P2 1 1 255\n1 2\n", r"2 samples, the header declares 1"),
        (b"P2 3 1 255\n1 2   \n", r"2 samples, the header declares 3"),
        (b"P2 1 1 65535\n0000000000001\n", r"more than 9 digits"),
        (b"P1 2 1 0 2\n", r"0 or 1"),
        (b"P5 1 1 255x\x00", r"maxval must be a positive integer, got '255x"),
    ],
)
def test_bad_netpbm(tmp_path, data, msg):
    with pytest.raises(MapFormatError, match=msg):
        load_map(_write(tmp_path, "m.pgm", data))


def _mode_image(mode: str):
    """A 4-pixel image of the given mode and the obstacle mask the module docstring defines."""
    from PIL import Image

    colours = [(0, 0, 0), (0, 255, 0), (255, 255, 255), (90, 200, 100)]
    # grey = mean of R, G, B: 0, 85, 255, 130 (by luma (0, 255, 0) would be 150: free)
    if mode == "1":
        return Image.fromarray(np.array([[0, 1, 1, 0]], bool)), "TFFT"
    if mode == "L":
        return Image.fromarray(np.array([[0, 127, 128, 255]], np.uint8)), "TTFF"
    if mode == "RGB":
        return Image.fromarray(np.array([colours], np.uint8)), "TTFF"
    if mode == "RGBA":
        rgba = np.array([[(*c, a) for c, a in zip(colours, [255, 255, 0, 254])]], np.uint8)
        return Image.fromarray(rgba, "RGBA"), "TTTT"  # alpha < 255: unknown
    if mode == "LA":
        la = np.array([[(0, 255), (200, 255), (200, 0), (255, 254)]], np.uint8)
        return Image.fromarray(la, "LA"), "TFTT"
    if mode in ("P", "P+transparency"):
        img = Image.fromarray(np.array([[0, 1, 2, 3]], np.uint8), "P")
        img.putpalette([v for c in colours for v in c])
        if mode == "P+transparency":
            img.info["transparency"] = 2
            return img, "TTTF"
        return img, "TTFF"
    if mode == "I;16":
        return Image.fromarray(np.array([[0, 30000, 40000, 65535]], np.uint16)), "TTFF"
    raise AssertionError(mode)


@pytest.mark.parametrize("mode", ["1", "L", "RGB", "RGBA", "LA", "P", "P+transparency", "I;16"])
@pytest.mark.parametrize("ext", [".png", ".tif", ".bmp", ".gif"])
def test_image_modes(tmp_path, mode, ext):
    img, expected = _mode_image(mode)
    f = tmp_path / f"m{ext}"
    try:
        if mode == "P+transparency":
            img.save(f, transparency=2)
        else:
            img.save(f)
    except (OSError, ValueError, KeyError):
        pytest.skip(f"Pillow cannot write mode {mode} as {ext}")
    from PIL import Image

    with Image.open(f) as back:
        had_alpha = "A" in mode or "transparency" in mode
        if had_alpha and "A" not in back.mode and "transparency" not in back.info:
            pytest.skip(f"{ext} keeps no alpha")
        if ext == ".gif" and mode in ("RGB", "RGBA", "LA", "I;16"):
            pytest.skip("GIF quantises to a palette with one transparent entry")
    g = load_map(f)
    assert "".join("T" if v else "F" for v in g.occupancy.ravel()) == expected, (mode, ext)


@pytest.mark.parametrize("mode", ["F", "I"])
def test_image_modes_without_a_grey_scale_are_refused(tmp_path, mode):
    from PIL import Image

    arr = np.array([[0, 1]], np.float32 if mode == "F" else np.int32)
    f = _png(tmp_path, "m.tif", Image.fromarray(arr, mode))
    with pytest.raises(MapFormatError, match=rf"m\.tif: image mode '{mode}' has no defined grey"):
        load_map(f)


def test_cmyk_tiff_converted_to_rgb(tmp_path):
    from PIL import Image

    img = Image.frombytes("CMYK", (2, 1), bytes([0, 0, 0, 0, 0, 0, 0, 255]))
    f = _png(tmp_path, "m.tif", img)
    assert load_map(f).occupancy.tolist() == [[False, True]]


def _png_bytes(w: int, h: int, idat: bytes) -> bytes:
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def test_png_declaring_more_pixels_than_it_can_hold(tmp_path):
    import zlib

    f = _write(tmp_path, "bomb.png", _png_bytes(20000, 20000, zlib.compress(b"\x00" * 100)))
    with pytest.raises(MapFormatError, match=r"bomb\.png: image declares 20000x20000 .*truncated"):
        load_map(f)


def test_bmp_declaring_more_pixels_than_it_holds(tmp_path):
    import struct

    from PIL import Image

    f = _png(tmp_path, "b.bmp", Image.fromarray(np.zeros((2, 2), np.uint8)))
    data = bytearray(f.read_bytes())
    data[18:26] = struct.pack("<ii", 20000, 20000)
    f.write_bytes(bytes(data))
    with pytest.raises(MapFormatError, match=r"b\.bmp: image declares 20000x20000 .*truncated"):
        load_map(f)


def test_pillow_bomb_limit_lifted_for_maps_and_restored(tmp_path, monkeypatch):
    from PIL import Image

    f = _png(tmp_path, "m.png", Image.fromarray(np.zeros((30, 40), np.uint8)))
    # a tiny Pillow limit stands in for its 179 Mpx one: our own checks replace it
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)
    assert load_map(f).shape == (30, 40)
    assert Image.MAX_IMAGE_PIXELS == 100


def test_memory_limit_checked_before_decoding(tmp_path, monkeypatch):
    from PIL import Image, ImageFile

    from forestnav.errors import ResourceLimitError
    from forestnav.limits import set_memory_limit

    png = _png(tmp_path, "m.png", Image.fromarray(np.zeros((600, 600), np.uint8)))
    pgm = _png(tmp_path, "m.pgm", Image.fromarray(np.zeros((600, 600), np.uint8)))

    def no_decode(self):
        raise AssertionError("decoded before the memory check")

    monkeypatch.setattr(ImageFile.ImageFile, "load", no_decode)
    set_memory_limit(1 << 20)
    try:
        for f in (png, pgm):
            with pytest.raises(ResourceLimitError, match=r"600x600 pixels of .*m\.p[ng]"):
                load_map(f)
    finally:
        set_memory_limit(None)


@pytest.mark.parametrize(
    ("name", "data", "msg"),
    [
        (
            "m.png",
            b"type octile\nheight 1\nwidth 1\nmap\n.\n",
            r"m\.png is a Moving AI \.map, not an image; rename it to \.map",
        ),
        (
            "m.png",
            b"%!PS-Adobe-3.0 EPSF-3.0\n%%BoundingBox: 0 0 1 1\n",
            r"not a PNG, BMP, GIF, JPEG, TIFF or Netpbm",
        ),
        ("m.png", b"\x93NUMPY\x01\x00", r"m\.png is a \.npy array, not an image"),
        ("m.png", b"\x89PNG\r\n\x1a\n\x00\x00", r"cannot read image .*m\.png"),
    ],
)
def test_image_that_is_another_format(tmp_path, name, data, msg):
    with pytest.raises(MapFormatError, match=msg):
        load_map(_write(tmp_path, name, data))


def test_ico_not_opened_as_a_map(tmp_path):
    from PIL import Image

    f = tmp_path / "m.png"
    Image.fromarray(np.zeros((16, 16), np.uint8)).save(f, format="ICO")
    with pytest.raises(MapFormatError, match=r"not a PNG, BMP, GIF, JPEG, TIFF or Netpbm"):
        load_map(f)


@pytest.mark.parametrize(
    ("options", "msg"),
    [
        ({"threshold": "abc"}, "threshold must be a number"),
        ({"threshold": float("nan")}, "0..256"),
        ({"threshold": 300}, "0..256"),
        ({"resolution": 0}, "resolution must be between"),
        ({"resolution": "1"}, "resolution must be a number"),
        ({"origin": (0, "a")}, "origin must be two numbers"),
        ({"origin": (0, float("inf"))}, "origin must be finite"),
    ],
)
def test_image_options_checked(tmp_path, options, msg):
    from forestnav.errors import InvalidParameterError

    f = _write(tmp_path, "m.pgm", b"P2 1 1 255 0\n")
    with pytest.raises(InvalidParameterError, match=msg):
        load_map(f, **options)


# ------------------------------------------------------------------ ROS YAML
_YAML = "image: m.png\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\n"


def _nav2_humble_cell(rgb, alpha, maxval, mode, negate, occ_t, free_t):
    """One pixel as nav2 Humble's (and Iron's) loadMapFromFile turns it into an OccupancyGrid value.

    Written from map_io.cpp on nav2's humble and iron branches: R, G, B (and, in
    trinary mode for an image with an alpha channel, the alpha) are averaged into a
    shade in double precision; raw mode keeps round(255 shade) when it is 0..100 and
    ignores negate.
    """
    channels = list(rgb) + ([alpha] if mode == "trinary" and alpha is not None else [])
    shade = sum(channels) / len(channels) / maxval
    occ = shade if negate else 1.0 - shade
    if mode == "raw":
        v = math.floor(shade * 255 + 0.5)
        return v if 0 <= v <= 100 else -1
    if mode == "scale" and alpha is not None and alpha != maxval:
        return -1
    if occ_t < occ:
        return 100
    if occ < free_t:
        return 0
    return -1 if mode == "trinary" else round((occ - free_t) / (occ_t - free_t) * 100)


def _nav2_jazzy_cell(rgb, alpha, maxval, mode, negate, occ_t, free_t):
    """One pixel as nav2 Jazzy's (Kilted's, Rolling's) loadMapFromFile turns it into a value.

    Written from map_io.cpp on nav2's jazzy, kilted and main branches: the image is
    converted to grey by GraphicsMagick (16-bit quanta, Rec. 601 weights 306, 601,
    117 over 1024) and written out as 8-bit "I"; trinary and scale work on Eigen
    float arrays (the double thresholds cast to float), ``>= occupied`` and
    ``<= free``, scale's in-between values ``round()``-ed; then alpha ("A", 8 bits)
    below 255 is unknown. Raw mode casts the grey to int8 and keeps 0..100.
    """
    f32 = np.float32
    quanta = [v * 65535 // maxval for v in rgb]
    gray = ((306 * quanta[0] + 601 * quanta[1] + 117 * quanta[2]) >> 10) // 257
    if mode == "raw":
        as_int8 = gray - 256 if gray > 127 else gray
        return as_int8 if 0 <= as_int8 <= 100 else -1
    normalized = f32(gray) / f32(255.0)
    if not negate:
        normalized = f32(1.0) - normalized
    cell = -1
    if normalized >= f32(occ_t):
        cell = 100
    if normalized <= f32(free_t):
        cell = 0
    if mode == "scale" and f32(free_t) < normalized < f32(occ_t):
        scaled = (normalized - f32(free_t)) / (f32(occ_t) - f32(free_t)) * f32(100.0)
        cell = int(math.floor(abs(float(scaled)) + 0.5))  # std::round of a value >= 0
    if alpha is not None and alpha * 255 // maxval < 255:
        cell = -1
    return cell


def _nav2_cell(rgb, alpha, maxval, mode, negate, occ_t, free_t, rule="jazzy"):
    """The nav2 value of one pixel under ``rule`` (jazzy, the default, or humble)."""
    cell = _nav2_jazzy_cell if rule == "jazzy" else _nav2_humble_cell
    return cell(rgb, alpha, maxval, mode, negate, occ_t, free_t)


def _forestnav_view(cell, mode):
    """forestnav's boolean reading of a nav2 cell value: (occupied, unknown)."""
    if mode == "raw":
        return cell == 100, cell == -1
    return cell == 100, cell not in (0, 100)  # scale's graded cells are blocked, as unknown


@pytest.mark.parametrize("rule", ["jazzy", "humble"])
@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [0, 1])
@pytest.mark.parametrize("kind", ["L", "LA", "RGB", "RGBA", "I;16"])
def test_ros_modes_match_nav2_map_io(tmp_path, mode, negate, kind, rule):
    from PIL import Image

    rng = np.random.default_rng(hash((mode, negate, kind)) % 2**32)
    maxval = 65535 if kind == "I;16" else 255
    bands = {"L": 1, "LA": 2, "RGB": 3, "RGBA": 4, "I;16": 1}[kind]
    # the interesting values (ROS's 0, 205, 254, 255, raw 99-101, transparent) and random ones
    special = [0, 1, 99, 100, 101, 127, 128, 205, 250, 254, 255]
    n = 64
    if kind == "I;16":
        arr = rng.integers(0, 65536, (1, n)).astype(np.uint16)
        arr[0, : len(special)] = np.array(special) * 257
    else:
        arr = rng.integers(0, 256, (1, n, bands)).astype(np.uint8)
        arr[0, : len(special), 0] = special
        if bands >= 3:
            arr[0, : len(special), 1:3] = np.array(special)[:, None]
        if bands in (2, 4):
            arr[0, ::3, -1] = 255
            arr[0, 1, -1] = 0
        arr = arr[..., 0] if bands == 1 else arr
    img = Image.fromarray(arr, None if kind in ("L", "I;16") else kind)
    img.save(tmp_path / "m.png")
    text = _YAML + f"mode: {mode}\nnegate: {negate}\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    (tmp_path / "m.yaml").write_text(text + f"alpha_rule: {rule}\n")
    g = load_map(tmp_path / "m.yaml")
    assert g.meta["alpha_rule"] == rule
    src = arr.reshape(1, n, -1)
    for x in range(n):
        px = src[0, x]
        grey = [int(px[0])] * 3
        rgb = grey if bands <= 2 else [int(v) for v in px[:3]]
        alpha = int(px[-1]) if bands in (2, 4) else None
        cell = _nav2_cell(rgb, alpha, maxval, mode, negate, 0.65, 0.196, rule)
        occ, unk = _forestnav_view(cell, mode)
        assert bool(g.meta["unknown"][0, x]) == unk, (x, px.tolist(), cell)
        assert bool(g.occupancy[0, x]) == (occ or unk), (x, px.tolist(), cell)


def test_ros_trinary_transparent_pixels_are_not_free(tmp_path):
    from PIL import Image

    # white pixels: transparent, half transparent, opaque
    rgba = np.array([[(255, 255, 255, 0), (255, 255, 255, 128), (255, 255, 255, 255)]], np.uint8)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text(_YAML + "mode: trinary\n")
    # nav2 Jazzy and later (the default): every pixel with alpha below 255 is unknown
    g = load_map(tmp_path / "m.yaml")
    assert g.meta["alpha_rule"] == "jazzy"
    assert g.meta["unknown"].tolist() == [[True, True, False]]
    assert g.occupancy.tolist() == [[True, True, False]]
    # nav2 Humble averages alpha in: shade 0.75 -> p 0.25 unknown; 0.875 -> p 0.125 free
    for h in (load_map(tmp_path / "m.yaml", alpha_rule="humble"), _with_rule(tmp_path, "iron")):
        assert h.meta["alpha_rule"] == "humble"
        assert h.meta["unknown"].tolist() == [[True, False, False]]
        assert h.occupancy.tolist() == [[True, False, False]]
    # the caller's rule wins over the YAML's
    assert load_map(tmp_path / "m.yaml", alpha_rule="rolling").meta["unknown"][0, 1]


def _with_rule(d: Path, rule: str) -> GridMap:
    """The map ``d / m.yaml`` with its YAML's ``alpha_rule`` set to ``rule``, loaded."""
    text = (d / "m.yaml").read_text()
    (d / "r.yaml").write_text(text + f"alpha_rule: {rule}\n")
    return load_map(d / "r.yaml")


def _ramp(tmp_path: Path) -> Path:
    """A 256 x 256 grey + alpha PNG: grey g = x along a row, alpha a = y down a column."""
    from PIL import Image

    g, a = np.meshgrid(np.arange(256), np.arange(256))
    Image.fromarray(np.stack([g, a], axis=-1).astype(np.uint8), "LA").save(tmp_path / "m.png")
    return tmp_path / "m.png"


# the defaults; ties of a grey with a threshold (0.6 = 1 - 102 / 255, 0.2 = 51 / 255); and
# 1 - 90 / 255 written with single precision's digits, where float and double part
@pytest.mark.parametrize("thresholds", [(0.65, 0.196), (0.6, 0.2), (0.6470588445663452, 0.2)])
@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [0, 1])
def test_every_grey_and_alpha_reads_as_nav2_reads_it(tmp_path, mode, negate, thresholds):
    """All 65536 grey/alpha pairs, cell by cell, against nav2's Humble and Jazzy map_io."""
    _ramp(tmp_path)
    occ_t, free_t = thresholds
    head = _YAML + f"mode: {mode}\nnegate: {negate}\n"
    (tmp_path / "m.yaml").write_text(head + f"occupied_thresh: {occ_t}\nfree_thresh: {free_t}\n")
    views = {}
    for rule in ("jazzy", "humble"):
        g = load_map(tmp_path / "m.yaml", alpha_rule=rule)
        want_occ = np.zeros((256, 256), bool)
        want_unk = np.zeros((256, 256), bool)
        for alpha in range(256):
            for grey in range(256):
                cell = _nav2_cell([grey] * 3, alpha, 255, mode, negate, occ_t, free_t, rule)
                want_occ[alpha, grey], want_unk[alpha, grey] = _forestnav_view(cell, mode)
        bad = np.argwhere(g.meta["unknown"] != want_unk)
        assert len(bad) == 0, f"{rule}: {len(bad)} cells differ, first (alpha, grey) {bad[0]}"
        np.testing.assert_array_equal(g.occupancy, want_occ | want_unk)
        views[rule] = g.meta["unknown"]
    if mode == "raw":  # alpha plays no part in raw mode, under either rule
        np.testing.assert_array_equal(views["jazzy"], views["humble"])
    else:
        assert views["jazzy"][:255].all()  # Jazzy: alpha below 255 is unknown
        # Humble averages the alpha into the grey in trinary mode (even an opaque one), so
        # the rules part there; in scale mode both make translucent pixels unknown
        differ = views["jazzy"] != views["humble"]
        assert differ[:255].any() == differ[255].any() == (mode == "trinary")


def test_alpha_rule_is_checked(tmp_path):
    _ramp(tmp_path)
    (tmp_path / "m.yaml").write_text(_YAML + "alpha_rule: noetic\n")
    with pytest.raises(MapFormatError, match=r"m\.yaml: 'alpha_rule' must be one of humble, iron"):
        load_map(tmp_path / "m.yaml")
    (tmp_path / "m.yaml").write_text(_YAML)
    with pytest.raises(InvalidParameterError, match="alpha_rule must be one of humble"):
        load_map(tmp_path / "m.yaml", alpha_rule=3)
    with pytest.raises(InvalidParameterError, match="'alpha_rule' does not apply to images"):
        load_map(tmp_path / "m.png", alpha_rule="humble")


def test_maps_forestnav_writes_read_the_same_under_both_rules(tmp_path):
    occ = np.zeros((4, 5), bool)
    occ[1, 2] = True
    unknown = np.zeros((4, 5), bool)
    unknown[3] = True
    save_ros_yaml(GridMap(occ | unknown, 0.5, (1.0, 2.0)), tmp_path / "w.yaml", unknown=unknown)
    for rule in ("jazzy", "humble"):
        g = load_map(tmp_path / "w.yaml", alpha_rule=rule)
        np.testing.assert_array_equal(g.meta["unknown"], unknown)
        np.testing.assert_array_equal(g.occupancy, occ | unknown)


@pytest.mark.parametrize(
    ("extra", "msg"),
    [
        ("occupied_thresh: -1\n", r"m\.yaml: 'occupied_thresh' and 'free_thresh' must satisfy"),
        ("occupied_thresh: 1.5\n", r"0 <= free_thresh < occupied_thresh <= 1"),
        ("free_thresh: -0.1\n", r"free_thresh=-0\.1"),
        ("free_thresh: 0.7\n", r"free_thresh=0\.7"),
        ("free_thresh: 0.65\n", r"free_thresh=0\.65"),
        ("occupied_thresh: abc\n", r"'occupied_thresh' must be a number, got 'abc'"),
        ("occupied_thresh: true\n", r"'occupied_thresh' must be a number, got True"),
        ("occupied_thresh: .nan\n", r"'occupied_thresh' must be finite"),
        ("negate: 2\n", r"'negate' must be 0 or 1 \(or true/false\), got 2"),
        ("negate: 0.5\n", r"'negate' must be 0 or 1"),
        ("negate: [1]\n", r"'negate' must be 0 or 1"),
        ("mode: fancy\n", r"'mode' must be trinary, scale or raw, got 'fancy'"),
        ("mode: [trinary]\n", r"'mode' must be trinary, scale or raw"),
        ("crs: [1, 2]\n", r"'crs' must be a string"),
        ("inflation_m: -1\n", r"'inflation_m' must be >= 0"),
    ],
)
def test_ros_yaml_values_checked(tmp_path, extra, msg):
    from PIL import Image

    Image.fromarray(np.full((2, 2), 254, np.uint8)).save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text(_YAML + extra)
    with pytest.raises(MapFormatError, match=msg):
        load_map(tmp_path / "m.yaml")


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, abc]\n", r"'origin' must be a list"),
        ("image: m.png\nresolution: 0.1\norigin: [.nan, 0, 0]\n", r"m\.yaml: 'origin'.*finite"),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0, 0]\n", r"'origin' must be a list"),
        ("image: m.png\nresolution: 0.1\norigin: 5\n", r"'origin' must be a list"),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0.5]\n", r"rotated"),
        ("image: m.png\nresolution: 0.1\norigin: [1e10, 0, 0]\n", r"'origin'.*1e\+09"),
        ("image: m.png\nresolution: 0.1\ncrs: EPSG:32632\n", r"names a CRS .* no 'origin'"),
        ("image: m.png\nresolution: 0.1\nimage: n.png\n", r"the key 'image' is given twice"),
        ("image: m.png\nresolution: 1" + "0" * 400 + "\n", r"'resolution' must be finite"),
        ("image: m.png\nresolution: 1e300\n", r"'resolution' must be between"),
        ("image: m.png\nresolution: 1e-300\n", r"'resolution' must be between"),
        ("image: m.png\nresolution: 0\n", r"'resolution' must be between"),
        ("image: m.png\nresolution: 1e9\n", r"spans 2e\+09 m"),
        ("image: m.png\n", r"missing the required key 'resolution'"),
        ('image: "m\\0.png"\nresolution: 0.1\n', r"'image' must be a file name without NUL"),
        ("image: [1]\nresolution: 0.1\n", r"'image' must be a file name, got \[1\]"),
        ("image: 12\nresolution: 0.1\n", r"'image' must be a file name, got 12"),
        ("image: ''\nresolution: 0.1\n", r"'image' is empty"),
        ("image: m.yaml\nresolution: 0.1\n", r"m\.yaml is a ROS map YAML, not an image"),
        ("image: nope.png\nresolution: 0.1\n", r"image not found: .*nope\.png"),
        ("image: .\nresolution: 0.1\n", r"image is a folder"),
        ("- 1\n- 2\n", r"m\.yaml: a ROS map YAML is a mapping of keys .*got a list"),
        ("just text\n", r"got a str"),
        ("resolution: 0.1\n", r"needs an 'image' key"),
        (
            "image: m.png\nresolution: " + "[" * 3000 + "\n",
            # libyaml's scanner: at once (the Python one recursed for 2 s to a RecursionError)
            r"not valid YAML \((exceeded maximum nesting depth at line 2|nested too deeply)",
        ),
        # an escape beyond Unicode: libyaml's scanner refuses it; PyYAML's own raises
        # ValueError from chr(), not YAMLError
        (
            'image: "\\U10010000"\nresolution: 0.1\n',
            r"not valid YAML \((found invalid Unicode character escape code|chr\(\) arg)",
        ),
        (
            "a: &a [1, 2]\nb: &b [*a, *a]\nc: &c [*b, *b]\n"
            "resolution: [*c, *c, *c]\nimage: m.png\n",
            r"'resolution' must be a number, got \[\[\[",
        ),
    ],
)
def test_ros_yaml_malformed(tmp_path, text, msg):
    from PIL import Image

    Image.fromarray(np.full((2, 2), 254, np.uint8)).save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(MapFormatError, match=msg):
        load_map(tmp_path / "m.yaml")


def test_ros_yaml_accepted_forms(tmp_path):
    from PIL import Image

    Image.fromarray(np.array([[0, 254]], np.uint8)).save(tmp_path / "m.png")
    # numbers as PyYAML strings (5e-2 has no dot), negate as a bool, two-element origin, upper case
    (tmp_path / "m.yaml").write_text(
        "image: m.png\nresolution: 5e-2\norigin: [1, 2]\nnegate: false\nmode: Trinary\n"
        "occupied_thresh: '0.65'\nfree_thresh: 0.196\n"
    )
    g = load_map(tmp_path / "m.yaml")
    assert g.resolution == 0.05 and g.origin == (1.0, 2.0)
    assert g.occupancy.tolist() == [[True, False]]


def test_ros_yaml_that_is_binary(tmp_path):
    from PIL import Image

    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "m.yaml", format="PNG")
    with pytest.raises(MapFormatError, match=r"m\.yaml is a PNG image, not a ROS map YAML"):
        load_map(tmp_path / "m.yaml")


def test_ros_yaml_too_large(tmp_path):
    (tmp_path / "m.yaml").write_text(_YAML + "# " + "x" * (2 << 20) + "\n")
    with pytest.raises(MapFormatError, match=r"larger than 1 MiB"):
        load_map(tmp_path / "m.yaml")


# ------------------------------------------------------------------------ .npy
def _npy_header(shape, descr="<f8", fortran=False, version=(1, 0)) -> bytes:
    """A .npy header written by hand (magic, version, length, padded dict)."""
    d = f"{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': {shape!r}, }}"
    nlen = 2 if version == (1, 0) else 4
    pad = -(10 + nlen - 2 + len(d) + 1) % 64
    body = (d + " " * pad + "\n").encode("latin-1")
    return b"\x93NUMPY" + bytes(version) + len(body).to_bytes(nlen, "little") + body


@pytest.mark.parametrize(
    ("make", "msg"),
    [
        (lambda f: np.savez(f, a=np.zeros((2, 2))), r"m\.npy is a zip archive \(an \.npz\?\)"),
        (
            lambda f: f.write_bytes(_npy_header((200000, 200000))),
            r"m\.npy: header declares a 200000x200000 float64 array \(298\.0 GiB\).*truncated",
        ),
        (lambda f: f.write_bytes(_npy_header((2, 2)) + b"\x00" * 31), r"truncated"),
        (lambda f: np.save(f, np.array([[None, 1]], object)), r"dtype object.*pickle"),
        (lambda f: np.save(f, np.zeros(())), r"expected a 2D array, got shape \(\)"),
        (lambda f: np.save(f, np.zeros(5)), r"expected a 2D array, got shape \(5,\)"),
        (lambda f: np.save(f, np.zeros((2, 2, 2))), r"expected a 2D array, got shape \(2, 2, 2\)"),
        (lambda f: np.save(f, np.zeros((0, 5))), r"empty.*\(0, 5\)"),
        (lambda f: f.write_bytes(_npy_header((-1, 2)) + b"\0" * 16), r"negative size.*\(-1, 2\)"),
        (
            lambda f: f.write_bytes(_npy_header((1, 1)).replace(b"(1, 1)", b")1, 1)") + b"\1"),
            r"malformed \.npy header",
        ),
        (lambda f: np.save(f, np.zeros((2, 2), complex)), r"dtype complex128"),
        (lambda f: np.save(f, np.zeros((2, 2), "U3")), r"dtype <U3"),
        (lambda f: np.save(f, np.zeros((2, 2), [("a", "<i4")])), r"structured"),
        (lambda f: np.save(f, np.array([[0.0, np.nan]])), r"NaN or infinite"),
        (lambda f: f.write_bytes(b"\x93NUMPY\x01\x00\x10\x00{'descr': 'x'}\n"), r"\.npy header"),
        (lambda f: f.write_bytes(b"\x93NUMPY\x09\x00\x10\x00"), r"version"),
        (lambda f: f.write_bytes(_npy_header((2, 2), version=(3, 0)) + b"\0" * 32), r"3\.0"),
        (lambda f: f.write_bytes(b"\x93NUMPY\x02\x00\xff\xff\xff\x7f{"), r"\.npy header"),
        (lambda f: f.write_bytes(b"\x93NUM"), r"\.npy"),
        (lambda f: f.write_bytes(b"P5 1 1 255\n\x00"), r"m\.npy is a Netpbm .*not a \.npy array"),
    ],
)
def test_bad_npy(tmp_path, make, msg):
    f = tmp_path / "m.npy"
    f.touch()
    make(f)
    if not f.exists() or f.stat().st_size == 0:  # np.savez appends .npz
        (tmp_path / "m.npy.npz").rename(f)
    with pytest.raises(MapFormatError, match=msg):
        load_map(f)


def test_npy_memory_limit_from_the_header(tmp_path):
    from forestnav.errors import ResourceLimitError
    from forestnav.limits import set_memory_limit

    f = tmp_path / "m.npy"
    np.save(f, np.zeros((1000, 1000)))
    set_memory_limit(1 << 20)
    try:
        with pytest.raises(ResourceLimitError, match=r"1000x1000 float64 array of .*m\.npy"):
            load_map(f)
    finally:
        set_memory_limit(None)


@pytest.mark.parametrize(
    "arr",
    [
        np.array([[0, 1], [2, 0]], ">i4"),
        np.asfortranarray(np.arange(12, dtype=np.uint8).reshape(3, 4) % 3),
        np.array([[True, False, True]]),
        np.array([[0.0, -0.0, 0.5]], "<f4"),
    ],
)
def test_npy_matches_numpy(tmp_path, arr):
    f = tmp_path / "m.npy"
    np.save(f, arr)
    assert np.array_equal(load_map(f).occupancy, np.load(f) != 0)


# -------------------------------------------------------------------- load_map
@pytest.mark.parametrize("name", ["m.map", "m.yaml", "m.npy", "m.png", "m.pgm", "m"])
def test_load_map_unreadable_paths(tmp_path, name):
    with pytest.raises(MapFormatError, match=r"not found: .*"):
        load_map(tmp_path / name)
    (tmp_path / name).mkdir()
    with pytest.raises(MapFormatError, match=r"is a folder, not a file"):
        load_map(tmp_path / name)
    (tmp_path / name).rmdir()
    (tmp_path / name).touch()
    with pytest.raises(MapFormatError, match=r"is empty: .*"):
        load_map(tmp_path / name)


@pytest.mark.parametrize("name", ["fifo.map", "fifo.png", "fifo"])
def test_load_map_fifo_does_not_block(tmp_path, name):
    if not hasattr(os, "mkfifo"):
        pytest.skip("this platform has no named pipes (os.mkfifo)")
    f = tmp_path / name
    os.mkfifo(f)  # no writer: opening it for a blocking read would hang
    with pytest.raises(MapFormatError, match=r"not a regular file \(a FIFO or device\?\)"):
        load_map(f)


def test_load_map_device_and_odd_names(tmp_path):
    with pytest.raises(MapFormatError, match=r"not a regular file"):
        load_map("/dev/zero")  # would never end
    with pytest.raises(MapFormatError, match=r"NUL byte"):
        load_map(str(tmp_path / "a\0b.map"))
    with pytest.raises(MapFormatError, match=r"cannot read map file .*File name too long"):
        load_map(tmp_path / ("x" * 300 + ".map"))


def test_load_map_unreadable_file(tmp_path):
    import os

    if os.geteuid() == 0:
        pytest.skip("root reads files without read permission")
    f = _write(tmp_path, "m.map", "type octile\nheight 1\nwidth 1\nmap\n.\n")
    f.chmod(0)
    with pytest.raises(MapFormatError, match=r"cannot read map file .*Permission denied"):
        load_map(f)


@pytest.mark.parametrize(
    ("name", "data", "msg"),
    [
        ("m.map", b"\x89PNG\r\n\x1a\n....", r"m\.map is a PNG image, not a Moving AI \.map"),
        ("m.map", b"\x93NUMPY\x01\x00", r"m\.map is a \.npy array, not a Moving AI \.map"),
        ("m.map", b"version 1\n0\tm.map\t1\t1\t0\t0\t0\t0\t0\n", r":1: .*'type octile'"),
        ("m.yaml", b"\x93NUMPY\x01\x00", r"m\.yaml is a \.npy array, not a ROS map YAML"),
        ("m.yaml", b"P5 1 1 255\n\x00", r"m\.yaml is a Netpbm .* rename it to \.pgm"),
        ("m.npy", b"image: m.png\nresolution: 1\n", r"m\.npy is a ROS map YAML, not a \.npy"),
        ("m.scen", b"version 1\n", r"m\.scen is a Moving AI \.scen scenario file, not a map"),
        ("m", b"version 1\n", r"m is a Moving AI \.scen scenario file, not a map"),
        ("m.bin", b"\x00\x01garbage", r"cannot tell the map format of .*m\.bin"),
        ("m.txt", b"hello\n", r"cannot tell the map format"),
    ],
)
def test_load_map_content_disagrees_with_name(tmp_path, name, data, msg):
    with pytest.raises(MapFormatError, match=msg):
        load_map(_write(tmp_path, name, data))


def test_load_map_by_content(tmp_path):
    from PIL import Image

    g = grid_from(FIXTURES["maze"])
    for ext in (".map", ".npy", ".png", ".pgm", ".yaml"):
        save_map(g, tmp_path / f"m{ext}")
        (tmp_path / f"m{ext}").rename(tmp_path / f"noext{ext[1:]}")
        back = load_map(tmp_path / f"noext{ext[1:]}")
        assert np.array_equal(back.occupancy, g.occupancy), ext
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "p.dat", format="BMP")
    assert load_map(tmp_path / "p.dat").occupancy.all()


@pytest.mark.parametrize(
    ("name", "options", "msg"),
    [
        ("m.map", {"threshold": 3}, r"'threshold' does not apply to Moving AI maps"),
        ("m.yaml", {"resolution": 1.0}, r"'resolution' does not apply to ROS map YAML"),
        ("m.npy", {"origin": (0, 0)}, r"'origin' does not apply"),
        ("m.map", {"resolution": -1}, r"resolution must be between"),
    ],
)
def test_load_map_options_checked(tmp_path, name, options, msg):
    from forestnav.errors import InvalidParameterError

    save_map(grid_from(FIXTURES["empty"]), tmp_path / name)
    with pytest.raises(InvalidParameterError, match=msg):
        load_map(tmp_path / name, **options)


def test_netpbm_comment_after_maxval_keeps_whitespace_samples(tmp_path):
    # raster bytes 0x20 (space) and 0x0a (newline) right after the comment's line end
    g = load_map(_write(tmp_path, "m.pgm", b"P5 3 1 255#c\n\x20\x0a\xff"))
    assert g.occupancy.tolist() == [[True, True, False]]


# ------------------------------------------------------------- a cloud as a map
@pytest.mark.parametrize("name", ["c.laz", "c.las", "c.ply", "c.pcd", "c.xyz", "c.png", "c.bin"])
def test_a_point_cloud_given_as_a_map_says_to_ingest_it(tmp_path, capsys, name):
    cloud = PointCloud(np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]))
    writers = {".laz": write_las, ".las": write_las, ".ply": write_ply, ".pcd": write_pcd}
    ext = Path(name).suffix
    if ext == ".xyz":
        write_xyz(cloud, tmp_path / name)
    else:  # a LAZ file named like an image or without a known extension: by content
        write = writers.get(ext, write_las)
        write(cloud, tmp_path / ("c.laz" if write is write_las else name))
        if ext not in writers:
            (tmp_path / "c.laz").rename(tmp_path / name)
    with pytest.raises(MapFormatError, match="is a point cloud, not a map: run forestnav ingest"):
        load_map(tmp_path / name)
    assert main(["plan", str(tmp_path / name), "--start", "0,0", "--goal", "1,1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "run forestnav ingest first" in err
