"""The pipeline on the real forest clouds of the shared data folder (skipped when absent).

* TLS pine plot (treeiso LPine1): at breast height the trunks are separate
  obstacles of about 0.2-0.4 m across, one per trunk of the cloud.
* ALS MixedConifer (height-normalised, UTM): a crown band gives crown obstacles
  where the canopy reaches the band, and the CRS is carried.
* ALS Topography (raw elevations, hilly): the band is cut in heights above ground,
  not in elevations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from forestnav.fileio import data_path
from forestnav.pointcloud import (
    IngestConfig,
    IngestResult,
    PointCloud,
    build_forest_grid,
    ground_model,
    ingest,
    read_cloud,
    save_ingest,
)


def real(name: str) -> Path:
    p = data_path("forest", name)
    if not p.is_file():
        pytest.skip(f"real cloud not found: {p} (set FORESTNAV_DATA to the shared data folder)")
    return p


@pytest.fixture(scope="module")
def tls() -> IngestResult:
    return build_forest_grid(real("treeiso_LPine1_demo.laz"))


def test_tls_trunks_are_separate_obstacles_of_trunk_size(tls: IngestResult) -> None:
    g = tls.grid
    assert g.shape == (200, 246)
    band = tls.band_xyz
    # square cells fitted to the whole scan (all returns), not to the band's returns
    xy = read_cloud(real("treeiso_LPine1_demo.laz")).xyz[:, :2]
    assert g.resolution == pytest.approx(max(np.ptp(xy[:, 0]) / 246, np.ptp(xy[:, 1]) / 200))
    assert np.ptp(xy[:, 0]) > np.ptp(band[:, 0]) + 2.0  # the band's trunks span 2.5 m less
    labels, _ = ndimage.label(tls.obstacles, structure=np.ones((3, 3), bool))
    area = np.bincount(labels.ravel())[1:] * g.resolution**2
    trunks = area >= 0.01  # m2: drops single-cell specks
    diam = np.sqrt(4 * area[trunks] / np.pi)
    assert 10 <= int(trunks.sum()) <= 20
    assert 0.2 <= float(np.median(diam)) <= 0.4
    assert diam.min() >= 0.15 and diam.max() <= 0.5
    # one obstacle per trunk: as many as clusters of the band's points (5 cm links)
    pairs = cKDTree(band[:, :2]).query_pairs(0.05, output_type="ndarray")
    adj = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(band),) * 2)
    _, lab = connected_components(adj, directed=False)
    clusters = int((np.bincount(lab) >= 100).sum())
    assert int(trunks.sum()) == clusters
    assert tls.obstacles.mean() < 0.02  # a few trunks in open understorey


def test_tls_heights_come_from_an_estimated_ground(tls: IngestResult) -> None:
    assert tls.ground is not None and tls.ground.method == "estimated"
    hag = tls.band_xyz[:, 2]
    assert hag.min() >= 1.0 and hag.max() <= 1.6
    # ground mostly removed: the DTM sits at the trunk bases, about 1 m below z = 0
    assert -1.5 < float(tls.ground.elevation.min()) and float(tls.ground.elevation.max()) < 0.5
    names = [s.name for s in tls.report]
    assert names[:4] == ["read", "ground", "band", "radius outliers"]


def test_tls_map_round_trips(tls: IngestResult, tmp_path: Path) -> None:
    from forestnav.maps import load_map

    save_ingest(tls, tmp_path / "tls.yaml")
    m = load_map(tmp_path / "tls.yaml")
    assert m.crs is None and m.shape == (200, 246)
    assert m.resolution == pytest.approx(tls.grid.resolution)
    np.testing.assert_array_equal(m.occupancy, tls.grid.occupancy)


def test_als_crown_band_gives_crown_obstacles_and_keeps_the_crs() -> None:
    path = real("lidR_MixedConifer.laz")
    cfg = IngestConfig(band_m=(10.0, 20.0), cell_m=0.5, voxel_m=0.5, closing_cells=1)
    r = ingest(path, cfg)
    assert r.grid.crs == "EPSG:26912"
    assert r.ground is not None and r.ground.method == "classified"
    assert 0.2 < float(r.obstacles.mean()) < 0.8
    # canopy height model: highest return per grid cell (z is already height above ground)
    cloud = read_cloud(path)
    # the cell holding each return, half-open [edge, edge + cell) like the voxels (the
    # returns are quantised to 1 cm, so many lie exactly on a cell edge)
    g = r.grid
    col = np.floor((cloud.xyz[:, 0] - g.origin[0]) / g.resolution).astype(int)
    row = g.height - 1 - np.floor((cloud.xyz[:, 1] - g.origin[1]) / g.resolution).astype(int)
    cells = np.column_stack([col, row])
    ok = (cells[:, 0] >= 0) & (cells[:, 0] < r.grid.width) & (cells[:, 1] >= 0)
    ok &= cells[:, 1] < r.grid.height
    cells, z = cells[ok], cloud.xyz[ok, 2]
    chm = np.full(r.grid.shape, -np.inf)
    np.maximum.at(chm, (cells[:, 1], cells[:, 0]), z)
    near = ndimage.maximum_filter(chm, size=3)  # the closing reaches one cell
    assert (near[r.obstacles] >= 10.0).all()  # every obstacle is a crown reaching the band
    crown = (z >= 10.4) & (z <= 19.9)
    assert r.obstacles[cells[crown, 1], cells[crown, 0]].all()  # every crown return is blocked
    low = np.isfinite(near) & (near < 8.0)  # canopy gaps and low vegetation stay free
    assert low.sum() > 500 and not r.obstacles[low].any()


def test_sloped_als_gives_heights_above_ground_not_elevations() -> None:
    path = real("lidR_Topography.laz")
    r = ingest(path, IngestConfig(band_m=(2.0, 10.0), cell_m=1.0, voxel_m=1.0))
    assert r.ground is not None and r.ground.method == "classified"
    assert r.grid.crs == "EPSG:2949"
    hag = r.band_xyz[:, 2]
    assert hag.min() >= 2.0 and hag.max() <= 10.0
    elevation = r.ground.elevation_at(r.band_xyz[:, :2]) + hag
    assert np.ptp(elevation) > 20.0  # the band's points span tens of metres of elevation
    assert 0.05 < float(r.obstacles.mean()) < 0.9


def test_estimated_ground_matches_the_classified_ground_on_hilly_als() -> None:
    cloud = read_cloud(real("lidR_Topography.laz"))
    ground = ground_model(PointCloud(cloud.xyz), method="auto", cell_m=1.0, percentile=5.0,
                          rank=3, window_m=8.0, tolerance_m=0.5, wide_tolerance_m=3.0)  # fmt: skip
    assert ground is not None and ground.method == "estimated"
    assert cloud.classification is not None
    h = ground.height_of(cloud.xyz[cloud.classification == 2])
    assert float(np.median(np.abs(h))) < 0.15
    assert float(np.percentile(np.abs(h), 95)) < 0.5
