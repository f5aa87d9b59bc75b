"""The LAS writer read back by laspy: returns 1-15, GPS time, RGB, classes, intensity, CRS.

laspy is the independent reader here; the shared clouds give real return
structures (up to 6 returns a pulse on lidR_Topography.laz, GPS times on the
ALS and drone clouds) that must survive read -> subset (what ingest does) -> write.
"""

from __future__ import annotations

from pathlib import Path

import laspy
import numpy as np
import pytest

from forestnav.errors import PointCloudError
from forestnav.pointcloud import PointCloud, read_las, write_las, write_ply
from forestnav.pointcloud.formats import read_cloud
from forestnav.pointcloud.formats.las import las_returns

from conftest import require_data


def _cloud(n: int = 200, seed: int = 0, **extra: object) -> PointCloud:
    rng = np.random.default_rng(seed)
    xyz = np.round(np.column_stack([rng.uniform(0, 20, (n, 2)), rng.uniform(0, 30, n)]), 3)
    return PointCloud(xyz, rng.integers(1, 6, n), rng.integers(0, 4000, n), **extra)  # type: ignore[arg-type]


@pytest.mark.parametrize("ext", [".las", ".laz"])
def test_a_cloud_without_returns_is_written_as_single_returns(tmp_path: Path, ext: str) -> None:
    c = _cloud()
    write_las(c, tmp_path / f"c{ext}")
    las = laspy.read(tmp_path / f"c{ext}")
    assert las.header.version == "1.4" and las.header.point_format.id == 6
    assert (np.asarray(las.return_number) == 1).all()
    assert (np.asarray(las.number_of_returns) == 1).all()
    np.testing.assert_array_equal(np.asarray(las.classification), c.classification)
    np.testing.assert_array_equal(np.asarray(las.intensity), c.intensity)
    np.testing.assert_allclose(np.column_stack([las.x, las.y, las.z]), c.xyz, atol=5e-4)


def test_returns_gps_time_and_rgb_are_kept(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    n = 300
    count = rng.integers(1, 16, n).astype(np.uint8)
    number = np.minimum(rng.integers(1, 16, n), count).astype(np.uint8)
    gps = rng.uniform(2.0e8, 3.0e8, n)
    rgb = rng.integers(0, 65536, (n, 3)).astype(np.uint16)
    c = _cloud(n, return_number=number, number_of_returns=count, gps_time=gps, rgb=rgb)
    write_las(c, tmp_path / "c.laz")
    las = laspy.read(tmp_path / "c.laz")
    assert las.header.point_format.id == 7  # format 6 with RGB
    np.testing.assert_array_equal(np.asarray(las.return_number), number)
    np.testing.assert_array_equal(np.asarray(las.number_of_returns), count)
    np.testing.assert_array_equal(np.asarray(las.gps_time), gps)
    got = np.column_stack([las.red, las.green, las.blue])
    np.testing.assert_array_equal(got, rgb)
    # and our own reader gives the same back
    back = read_las(tmp_path / "c.laz")
    for name in ("return_number", "number_of_returns", "gps_time", "rgb"):
        np.testing.assert_array_equal(getattr(back, name), getattr(c, name))


def test_invalid_returns_become_valid_las_14_returns() -> None:
    number = np.array([0, 0, 3, 20, 2, 1], np.uint8)
    count = np.array([0, 2, 1, 20, 5, 0], np.uint8)
    ret, cnt = las_returns(_cloud(6, return_number=number, number_of_returns=count))
    assert ret.tolist() == [1, 1, 3, 15, 2, 1]
    assert cnt.tolist() == [1, 2, 3, 15, 5, 1]
    assert ((ret >= 1) & (ret <= cnt) & (cnt <= 15)).all()


@pytest.mark.parametrize("name", ["lidR_Topography.laz", "spanner_UAS_Clip.laz"])
def test_a_real_cloud_survives_read_subset_write(tmp_path: Path, name: str) -> None:
    src = require_data("forest", name)
    orig = laspy.read(src)
    cloud = read_las(src)
    keep = np.flatnonzero(np.asarray(orig.z) > np.percentile(np.asarray(orig.z), 30))
    sub = cloud.subset(keep)  # what ingest's passes do to a cloud
    write_las(sub, tmp_path / "sub.laz")
    back = laspy.read(tmp_path / "sub.laz")
    assert len(back.points) == len(keep)
    for field in ("return_number", "number_of_returns", "classification", "intensity"):
        want = np.asarray(getattr(orig, field))[keep]
        if field in ("return_number", "number_of_returns"):
            want = np.clip(want, 1, 15)
        np.testing.assert_array_equal(np.asarray(getattr(back, field)), want, err_msg=field)
    assert (np.asarray(back.return_number) <= np.asarray(back.number_of_returns)).all()
    assert int(np.asarray(back.number_of_returns).max()) >= 3  # real multi-return pulses
    np.testing.assert_array_equal(np.asarray(back.gps_time), np.asarray(orig.gps_time)[keep])
    np.testing.assert_allclose(np.asarray(back.z), np.asarray(orig.z)[keep], atol=5e-4)


def test_subset_and_with_xyz_keep_every_attribute() -> None:
    rng = np.random.default_rng(2)
    n = 50
    c = _cloud(
        n,
        return_number=np.ones(n, np.uint8),
        number_of_returns=np.full(n, 2, np.uint8),
        gps_time=np.arange(n, dtype=np.float64),
        rgb=rng.integers(0, 65536, (n, 3)),
    )
    keep = c.xyz[:, 2] > 15
    sub = c.subset(keep)
    moved = c.with_xyz(c.xyz + 1.0)
    assert (
        set(sub.attributes())
        == set(moved.attributes())
        == {
            "classification",
            "intensity",
            "return_number",
            "number_of_returns",
            "gps_time",
            "rgb",
        }
    )
    for name, a in c.attributes().items():
        np.testing.assert_array_equal(sub.attributes()[name], a[keep])
        np.testing.assert_array_equal(moved.attributes()[name], a)
    with pytest.raises(PointCloudError, match=r"rgb must have shape \(50, 3\)"):
        PointCloud(c.xyz, rgb=np.zeros((50, 4)))


def test_ply_cloud_written_as_las_has_valid_returns(tmp_path: Path) -> None:
    write_ply(PointCloud(_cloud().xyz), tmp_path / "c.ply")
    write_las(read_cloud(tmp_path / "c.ply"), tmp_path / "c.las")
    las = laspy.read(tmp_path / "c.las")
    assert (np.asarray(las.return_number) == 1).all()
    assert (np.asarray(las.number_of_returns) == 1).all()
