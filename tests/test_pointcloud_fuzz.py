"""Fuzzing the point-cloud readers: every input loads or raises a ForestnavError.

For each reader (LAS, LAZ, PLY, PCD in its three encodings, XYZ, OctoMap ``.bt``)
hypothesis draws random bytes behind the format's magic, and mutations of small
valid files that forestnav writes: flipped, inserted and deleted bytes,
truncations, header numbers replaced by hostile values (negative, zero, huge,
NaN) and binary header fields overwritten. Any exception other than
:class:`~forestnav.errors.ForestnavError` (including a warning, which the test
configuration turns into an error) fails the test, and so does an example that
runs for more than ``DEADLINE_MS``. Mutated OctoMaps are also ingested on the
tree's own voxels (a map at the tree's resolution, or a one-line error). The
memory limit is lowered to 256 MiB, so a header that asks for a large
allocation must be refused, not served.

``FORESTNAV_FUZZ_EXAMPLES`` sets the examples per test (default 150, a run of a
few seconds per reader); ``FORESTNAV_FUZZ_RANDOM=1`` draws new examples on every
run instead of the fixed derandomised sequence. ``scripts/fuzz_pointcloud.py``
runs this file long.
"""

from __future__ import annotations

import os
import re
import struct
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from forestnav.errors import ForestnavError
from forestnav.limits import set_memory_limit
from forestnav.pointcloud import (
    IngestConfig,
    PointCloud,
    ingest,
    read_cloud,
    voxelize,
    write_las,
    write_octomap,
    write_pcd,
    write_ply,
    write_xyz,
)
from forestnav.pointcloud.formats.octomap import read_octomap_tree

EXAMPLES = int(os.environ.get("FORESTNAV_FUZZ_EXAMPLES", "150"))
RANDOM = os.environ.get("FORESTNAV_FUZZ_RANDOM", "") not in {"", "0"}
DEADLINE_MS = 5000

FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=DEADLINE_MS,
    derandomize=not RANDOM,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

HOSTILE_NUMBERS = [
    "-1", "0", "-3", "1", "2", "7", "255", "65536", "2147483647", "2147483648", "-2147483649",
    "4294967296", "99999999999999999999", "1e308", "-1e308", "1e-300", "nan", "inf", "-0",
    "1.5", "0x10", "",
]  # fmt: skip
BINARY_FIELDS = ["<B", "<H", "<I", "<i", "<Q", "<d", "<f"]
HOSTILE_VALUES = [0, 1, 2, 3, 54, 227, 375, 255, 65535, 2**31, 2**32 - 1, 2**40, 2**63 - 1]
HOSTILE_FLOATS = [0.0, -0.0, 1e-300, 1e300, 1e308, float("inf"), float("nan"), -1.0]


def cloud(n: int = 24, seed: int = 0, *, utm: bool = False) -> PointCloud:
    rng = np.random.default_rng(seed)
    xyz = np.round(rng.uniform(0, 10, (n, 3)), 2)
    if utm:
        xyz += np.array([481000.0, 3812000.0, 0.0])
    return PointCloud(
        xyz,
        rng.integers(1, 6, n).astype(np.uint8),
        rng.integers(0, 500, n).astype(np.uint16),
        crs="EPSG:32610" if utm else None,
    )


@pytest.fixture(scope="module")
def workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="fuzz-") as d:
        yield Path(d)


@pytest.fixture(scope="module", autouse=True)
def small_memory_limit() -> Iterator[None]:
    set_memory_limit("256M")
    yield
    set_memory_limit(None)


def seed_files(workdir: Path) -> dict[str, bytes]:
    """Small valid files of every format, as forestnav writes them."""
    out: dict[str, bytes] = {}
    writers: dict[str, Callable[[Path], object]] = {
        "las": lambda p: write_las(cloud(utm=True), p),
        "laz": lambda p: write_las(cloud(40, 1, utm=True), p),
        "ply_bin": lambda p: write_ply(cloud(), p),
        "ply_ascii": lambda p: write_ply(cloud(), p, binary=False),
        "ply_be": lambda p: write_ply(cloud(), p, byte_order=">"),
        "pcd_ascii": lambda p: write_pcd(cloud(utm=True), p, data="ascii"),
        "pcd_bin": lambda p: write_pcd(cloud(), p, data="binary"),
        "pcd_lzf": lambda p: write_pcd(cloud(60, 2), p, data="binary_compressed"),
        "pcd_lzf64": lambda p: write_pcd(
            cloud(60, 3), p, data="binary_compressed", precision="float64"
        ),
        "xyz": lambda p: write_xyz(cloud(), p),
        "csv": lambda p: write_xyz(cloud(), p, delimiter=","),
        "bt": lambda p: write_octomap(_voxels(), p),
    }
    ext = {"las": ".las", "laz": ".laz", "bt": ".bt", "xyz": ".xyz", "csv": ".csv"}
    for name, write in writers.items():
        p = workdir / f"seed_{name}{ext.get(name, '.' + name.split('_')[0])}"
        write(p)
        out[name] = p.read_bytes()
    return out


def _voxels() -> object:
    g = (np.arange(4) + 0.5) * 0.1
    block = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    rng = np.random.default_rng(5)
    return voxelize(np.vstack([block, rng.uniform(-2, 2, (30, 3))]), size_m=0.1, min_points=1)


_SEEDS: dict[str, bytes] = {}


def seed(workdir: Path, kind: str) -> bytes:
    """The seed file of ``kind`` (written once per run; not a test argument, so that a
    failing example prints only its own bytes)."""
    if not _SEEDS:
        _SEEDS.update(seed_files(workdir))
    return _SEEDS[kind]


_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def header_length(data: bytes) -> int:
    """Where the header ends (the part worth mutating most)."""
    for token in (b"end_header\n", b"\ndata\n"):
        k = data.find(token)
        if k >= 0:
            return k + len(token)
    m = re.search(rb"(?m)^DATA[^\n]*\n", data)
    if m is not None:
        return m.end()
    if data.startswith(b"LASF"):
        return min(len(data), 375 + 200)
    return min(len(data), 200)


@st.composite
def mutated(draw: st.DrawFn, seed: bytes) -> bytes:
    """``seed`` after one to four mutations, biased towards its header."""
    data = bytearray(seed)
    head = header_length(seed)
    for _ in range(draw(st.integers(1, 4))):
        if not data:
            break
        n = len(data)
        pos = draw(st.one_of(st.integers(0, max(0, min(head, n) - 1)), st.integers(0, n - 1)))
        op = draw(st.sampled_from(["flip", "truncate", "insert", "delete", "number", "field"]))
        if op == "flip":
            data[pos] ^= draw(st.integers(1, 255))
        elif op == "truncate":
            del data[pos:]
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=12))
        elif op == "delete":
            del data[pos : pos + draw(st.integers(1, 16))]
        elif op == "number":
            numbers = list(_NUMBER.finditer(bytes(data[: min(head, len(data))])))
            if numbers:
                m = draw(st.sampled_from(numbers))
                new = draw(st.sampled_from(HOSTILE_NUMBERS)).encode()
                data[m.start() : m.end()] = new
        else:  # overwrite a binary field with a hostile value
            fmt = draw(st.sampled_from(BINARY_FIELDS))
            size = struct.calcsize(fmt)
            if pos + size <= len(data):
                if fmt in {"<d", "<f"}:
                    value: float = draw(st.sampled_from(HOSTILE_FLOATS))
                    if fmt == "<f" and abs(value) > 3e38:
                        value = float("inf")  # float32 cannot hold 1e300
                else:
                    limit = 2 ** (8 * size) - 1 if fmt[1].isupper() else 2 ** (8 * size - 1) - 1
                    value = min(draw(st.sampled_from(HOSTILE_VALUES)), limit)
                struct.pack_into(fmt, data, pos, value)
    return bytes(data)


def load(workdir: Path, name: str, data: bytes) -> None:
    """Read ``data`` as file ``name``: a cloud, or a ForestnavError, nothing else."""
    p = workdir / name
    p.write_bytes(data)
    try:
        c = read_cloud(p)
    except ForestnavError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, f"not a one-line message: {msg!r}"
        return
    assert isinstance(c, PointCloud) and len(c) > 0
    assert np.isfinite(c.xyz).all()


CASES = {
    "las": ("cloud.las", b"LASF"),
    "laz": ("cloud.laz", b"LASF"),
    "ply_bin": ("cloud.ply", b"ply\nformat binary_little_endian 1.0\n"),
    "ply_ascii": ("cloud.ply", b"ply\nformat ascii 1.0\n"),
    "ply_be": ("cloud.ply", b"ply\nformat binary_big_endian 1.0\n"),
    "pcd_ascii": ("cloud.pcd", b"VERSION 0.7\nFIELDS x y z\n"),
    "pcd_bin": ("cloud.pcd", b"VERSION 0.7\nFIELDS x y z\nDATA binary\n"),
    "pcd_lzf": ("cloud.pcd", b"FIELDS x y z\nPOINTS 60\nDATA binary_compressed\n"),
    "pcd_lzf64": ("cloud.pcd", b"FIELDS x y z\nSIZE 8 8 8\nDATA binary_compressed\n"),
    "xyz": ("cloud.xyz", b"x y z\n"),
    "csv": ("cloud.csv", b"x,y,z\n"),
    "bt": ("cloud.bt", b"# Octomap OcTree binary file\nid OcTree\nsize 9\nres 0.1\ndata\n"),
}


@pytest.mark.parametrize("kind", sorted(CASES))
def test_seed_files_are_valid(workdir: Path, kind: str) -> None:
    name, _ = CASES[kind]
    (workdir / name).write_bytes(seed(workdir, kind))
    assert len(read_cloud(workdir / name)) > 0


@pytest.mark.parametrize("kind", sorted(CASES))
@FUZZ
@given(data=st.data())
def test_mutated_files_load_or_raise_a_forestnav_error(
    workdir: Path, kind: str, data: st.DataObject
) -> None:
    name, _ = CASES[kind]
    load(workdir, name, data.draw(mutated(seed(workdir, kind)), label="bytes"))


@pytest.mark.parametrize("kind", sorted(CASES))
@FUZZ
@given(tail=st.binary(max_size=600))
def test_random_bytes_behind_the_magic_load_or_raise(workdir: Path, kind: str, tail: bytes) -> None:
    name, magic = CASES[kind]
    load(workdir, name, magic + tail)


@FUZZ
@given(data=st.data())
def test_mutated_trees_ingest_or_raise_a_forestnav_error(
    workdir: Path, data: st.DataObject
) -> None:
    """``ingest TREE.bt`` on the tree's own voxels: a map at its resolution, or one line."""
    p = workdir / "tree.bt"
    p.write_bytes(data.draw(mutated(seed(workdir, "bt")), label="bytes"))
    try:
        r = ingest(p, IngestConfig(band_m=(-2.0, 2.0), ground="none", max_hole_m2=0.0))
    except ForestnavError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, f"not a one-line message: {msg!r}"
        return
    tree = read_octomap_tree(p)
    assert r.grid.resolution == tree.resolution
    assert not (r.unknown & ~r.grid.occupancy).any()
