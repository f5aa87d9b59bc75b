"""Maps written by forestnav, then damaged or made hostile: one line, never a traceback.

* a voxel map's ``.npz`` with a damaged deflate stream, compression method or flags;
* a grid or voxel YAML whose ``image``, ``raw_image``, ``voxels``, ``ground_model``
  ``file`` or ``gap_file`` names ``/dev/zero``, an absolute path, a path that climbs
  out of the YAML's folder or a link that leads out of it (files below the folder
  are fine);
* a ground raster (``.asc``, its gaps, its ``.prj``) changed after the map was
  written: the YAML records their SHA-256 and the change is refused.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from forestnav.cli import main
from forestnav.errors import MapFormatError
from forestnav.maps import GridMap, load_map
from forestnav.maps.formats.voxel import save_voxel_map
from forestnav.maps.io import save_ros_yaml
from forestnav.maps.terrain import GroundRaster
from forestnav.maps.voxel import VoxelMap


def _ground(shape: tuple[int, int] = (6, 7)) -> GroundRaster:
    rows, cols = shape
    e = 100.0 + np.add.outer(np.arange(rows), 0.5 * np.arange(cols))
    return GroundRaster(e, 1.0, (-1.0, -1.0), "EPSG:32610", gap=np.full(shape, 0.25))


def _grid_map(d: Path) -> Path:
    occ = np.zeros((4, 5), bool)
    occ[1, 2] = True
    save_ros_yaml(GridMap(occ, 1.0, (0.0, 0.0), "EPSG:32610", ground=_ground()), d / "g.yaml")
    return d / "g.yaml"


def _voxel_map(d: Path) -> Path:
    occ = np.zeros((3, 4, 5), bool)
    occ[1, 2, 3] = True
    occ[:, :2, :2] = True
    vm = VoxelMap(occ, 1.0, (0.0, 0.0, 1.0), "EPSG:32610", ground=_ground())
    save_voxel_map(vm, d / "v.yaml")
    return d / "v.yaml"


def _one_line_refusal(argv: list[str], capsys: pytest.CaptureFixture[str], needle: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


# --------------------------------------------------------------- damaged .npz
def _first_member(path: Path) -> tuple[int, int]:
    """``(data offset, compressed size)`` of the first member of a zip archive."""
    with zipfile.ZipFile(path) as zf:
        info = zf.infolist()[0]
    data = path.read_bytes()
    n, m = struct.unpack_from("<HH", data, info.header_offset + 26)
    return info.header_offset + 30 + n + m, info.compress_size


def test_a_damaged_archive_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    yml = _voxel_map(tmp_path)
    npz = yml.with_suffix(".npz")
    good = npz.read_bytes()
    start, size = _first_member(npz)
    assert size > 8
    seen: set[str] = set()
    for i in range(start, start + size):  # every byte of the first member's deflate stream
        bad = bytearray(good)
        bad[i] ^= 0x5A
        npz.write_bytes(bytes(bad))
        try:
            load_map(yml)
        except MapFormatError as exc:
            assert "\n" not in str(exc)
            seen.add("damaged" if "is damaged" in str(exc) else "other")
    assert "damaged" in seen  # deflate errors (zlib.error before) are ours now
    cd = good.rfind(b"PK\x01\x02")  # the central directory's compression method: 99
    for offset, value in ((10, 99), (8, 0x41)):  # method; flags: encrypted, strong encryption
        bad = bytearray(good)
        struct.pack_into("<H", bad, cd + offset, value)
        npz.write_bytes(bytes(bad))
        with pytest.raises(MapFormatError, match=r"v\.npz"):
            load_map(yml)
    npz.write_bytes(bytes(bad))
    _one_line_refusal(["plan", str(yml), "--start", "4,3,0", "--goal", "4,3,0"], capsys, "v.npz")


# --------------------------------------------------------- files outside the folder
@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("image", "/dev/zero"),
        ("image", "0\n"),  # found by the fuzz suite: the message was two lines
        ("image", "../g.pgm"),
        ("image", "sub/../../g.pgm"),
        ("raw_image", "/etc/passwd"),
        ("ground_model.file", "/dev/zero"),
        ("ground_model.file", "../outside.ground.asc"),
        ("ground_model.gap_file", "/dev/zero"),
    ],
)
def test_a_grid_yaml_names_only_files_beside_or_below_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], key: str, value: str
) -> None:
    d = tmp_path / "map"
    d.mkdir()
    yml = _grid_map(d)
    shutil.copy(d / "g.ground.asc", tmp_path / "outside.ground.asc")
    doc = yaml.safe_load(yml.read_text())
    if key.startswith("ground_model."):
        doc["ground_model"][key.split(".")[1]] = value
    else:
        doc[key] = value
    yml.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapFormatError, match=r"beside its YAML or below|no control characters"):
        load_map(yml)
    _one_line_refusal(["plan", str(yml), "--start", "0,0", "--goal", "4,3"], capsys, "names")


def test_a_link_out_of_the_folder_is_refused_a_file_below_it_is_read(tmp_path: Path) -> None:
    d = tmp_path / "map"
    d.mkdir()
    yml = _grid_map(d)
    doc = yaml.safe_load(yml.read_text())
    (d / "zero.pgm").symlink_to("/dev/zero")
    yml.write_text(yaml.safe_dump({**doc, "image": "zero.pgm"}))
    with pytest.raises(MapFormatError, match="outside the YAML's folder"):
        load_map(yml)
    # the ground raster's .prj is a link out of the folder
    yml.write_text(yaml.safe_dump(doc))
    prj = d / "g.ground.prj"
    shutil.move(prj, tmp_path / "g.ground.prj")
    prj.symlink_to(tmp_path / "g.ground.prj")
    with pytest.raises(MapFormatError, match="outside the YAML's folder"):
        load_map(yml)
    os.unlink(prj)
    shutil.move(tmp_path / "g.ground.prj", prj)
    # files in a folder below the YAML, and a link that stays inside, are fine
    (d / "img").mkdir()
    shutil.move(d / "g.pgm", d / "img" / "g.pgm")
    (d / "raw.pgm").symlink_to(d / "img" / "g.pgm")
    yml.write_text(yaml.safe_dump({**doc, "image": "img/g.pgm", "raw_image": "raw.pgm"}))
    g = load_map(yml)
    assert isinstance(g, GridMap) and g.ground is not None and g.ground.crs == "EPSG:32610"


@pytest.mark.parametrize("key", ["voxels", "ground_model.file"])
def test_a_voxel_yaml_names_only_files_beside_or_below_it(tmp_path: Path, key: str) -> None:
    yml = _voxel_map(tmp_path)
    doc = yaml.safe_load(yml.read_text())
    for value in ("/dev/zero", "../v.npz", str(yml.with_suffix(".npz"))):
        if key == "voxels":
            doc["voxels"] = value
        else:
            doc["ground_model"]["file"] = value
        yml.write_text(yaml.safe_dump(doc))
        with pytest.raises(MapFormatError, match="beside its YAML or below"):
            load_map(yml)


def test_a_fifo_beside_the_yaml_is_not_read(tmp_path: Path) -> None:
    yml = _grid_map(tmp_path)
    os.mkfifo(tmp_path / "fifo.asc")
    doc = yaml.safe_load(yml.read_text())
    doc["ground_model"]["gap_file"] = "fifo.asc"
    yml.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapFormatError, match="not a regular file"):
        load_map(yml)


# ------------------------------------------------------------ ground digests
@pytest.mark.parametrize("which", ["g.ground.asc", "g.ground.gap.asc", "g.ground.prj"])
def test_a_changed_ground_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], which: str
) -> None:
    yml = _grid_map(tmp_path)
    doc = yaml.safe_load(yml.read_text())
    assert set(doc["ground_model"]["sha256"]) == {"file", "gap_file", "prj"}
    before = load_map(yml)
    f = tmp_path / which
    data = f.read_bytes()
    old, new = {  # one byte of a value (the last cell; the central meridian), still parsing
        "g.ground.asc": (b"103.0000\n", b"103.0001\n"),
        "g.ground.gap.asc": (b"0.2500\n", b"0.2501\n"),
        "g.ground.prj": (b"-123]", b"-124]"),
    }[which]
    assert data.count(old) >= 1
    i = data.rindex(old)
    f.write_bytes(data[:i] + new + data[i + len(old) :])
    with pytest.raises(MapFormatError, match=f"the ground model file {re.escape(which)} is not"):
        load_map(yml)
    _one_line_refusal(
        ["plan", str(yml), "--start", "0,0", "--goal", "4,3"], capsys, "write the map again"
    )
    # without the record (a map written before digests) the change goes unnoticed: the
    # digest, not the parser, is what caught it
    del doc["ground_model"]["sha256"]
    yml.write_text(yaml.safe_dump(doc))
    after = load_map(yml)
    assert after.ground is not None and before.ground is not None
    changed = (
        after.ground.crs != before.ground.crs
        or not np.array_equal(after.ground.elevation, before.ground.elevation)
        or not np.array_equal(after.ground.gap, before.ground.gap)
    )
    assert changed


def test_a_voxel_maps_ground_is_checked_too(tmp_path: Path) -> None:
    yml = _voxel_map(tmp_path)
    asc = tmp_path / "v.ground.asc"
    asc.write_bytes(asc.read_bytes().replace(b"101.0", b"109.0", 1))
    with pytest.raises(MapFormatError, match=r"v\.ground\.asc is not the one this map was"):
        load_map(yml)


def test_a_malformed_digest_record_is_refused(tmp_path: Path) -> None:
    yml = _grid_map(tmp_path)
    doc = yaml.safe_load(yml.read_text())
    doc["ground_model"]["sha256"] = {"file": "abc"}
    yml.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapFormatError, match="sha256 must map file, gap_file and prj"):
        load_map(yml)
