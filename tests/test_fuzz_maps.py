"""Fuzzing every grid-map reader: valid files, then mutated ones.

Each test draws a valid file (Moving AI ``.map`` and ``.scen``, Netpbm, Pillow
images in every mode, ROS YAML with its image, ``.npy``, the grid and voxel maps
forestnav writes with their ground rasters, scen files naming several maps),
checks the reader
against an independent oracle (the generated content itself, a hand-written
Netpbm parser, Pillow, ``numpy.load``, nav2's pixel rule), then mutates it
(bit flips, truncation, inserted and deleted bytes, header numbers and YAML
values swapped for hostile ones) and checks the contract: the reader returns a
sane :class:`GridMap` (boolean occupancy of the declared shape) or raises a
one-line :class:`ForestnavError`; never another exception, never a hang.

``FORESTNAV_FUZZ_EXAMPLES`` sets the examples per test (default 300);
``FORESTNAV_FUZZ_RANDOM=1`` draws new examples each run instead of the fixed,
derandomised ones (``scripts/fuzz_maps.py`` runs it long that way).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import struct
import tempfile
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from forestnav.cli.scen import scen_maps
from forestnav.errors import ForestnavError
from forestnav.limits import set_memory_limit
from forestnav.maps import GridMap, Scenario, load_map, read_scen, save_map
from forestnav.maps.formats.voxel import save_voxel_map
from forestnav.maps.io import save_ros_yaml
from forestnav.maps.terrain import GroundRaster
from forestnav.maps.voxel import VoxelMap
from test_maps import _forestnav_view, _nav2_cell

EXAMPLES = int(os.environ.get("FORESTNAV_FUZZ_EXAMPLES", "300"))
RANDOM = os.environ.get("FORESTNAV_FUZZ_RANDOM") == "1"
#: a reader that takes this long on a file of a few KiB is hung (a guard, not a timing test)
HANG_SECONDS = 60

FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=not RANDOM,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.fixture(autouse=True)
def _small_memory_limit() -> Iterator[None]:
    """Mutated headers may declare huge sizes: they must be refused, not allocated."""
    set_memory_limit(256 << 20)
    yield
    set_memory_limit(None)


@contextlib.contextmanager
def _no_hang() -> Iterator[None]:
    def alarm(signum: int, frame: Any) -> None:
        raise AssertionError(f"reader still running after {HANG_SECONDS} s: hung")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, HANG_SECONDS)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _load(read: Callable[[], GridMap]) -> GridMap | None:
    """Run a reader under the contract: a sane GridMap, or None after a one-line error."""
    with _no_hang():
        try:
            g = read()
        except ForestnavError as exc:
            msg = str(exc)
            assert msg.strip() and "\n" not in msg, repr(msg)
            event(f"refused: {type(exc).__name__}")
            return None
    event("loaded")
    assert isinstance(g, GridMap)
    occ = g.occupancy
    assert occ.dtype == np.bool_ and occ.ndim == 2 and min(occ.shape) >= 1
    unknown = g.meta.get("unknown")
    if unknown is not None:
        assert unknown.dtype == np.bool_ and unknown.shape == occ.shape
        assert not (unknown & ~occ).any(), "unknown cells must be blocked"
    assert math.isfinite(g.resolution) and g.resolution > 0
    assert all(math.isfinite(v) for v in g.origin)
    return g


# ------------------------------------------------------------------- mutations
_HOSTILE_NUMBERS = [
    b"0",
    b"-1",
    b"1e9",
    b"2.5",
    b"nan",
    b"",
    b"65536",
    b"99999999",
    b"4294967297",
    b"1" + b"0" * 40,
    b"0x10",
    b"+3",
]


@st.composite
def mutated(draw: st.DrawFn, data: bytes, *, numbers: bool = True) -> bytes:
    """``data`` after zero to four random edits (the first example is unmutated)."""
    out = bytearray(data)
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.sampled_from(["flip", "set", "truncate", "insert", "delete", "dup", "num"]))
        n = len(out)
        if op == "num" and numbers:
            runs = [m.span() for m in re.finditer(rb"[0-9]+", bytes(out[:4096]))]
            if runs:
                a, b = draw(st.sampled_from(runs))
                new = draw(st.sampled_from(_HOSTILE_NUMBERS) | st.binary(max_size=4))
                out[a:b] = new
        elif n == 0:
            out += draw(st.binary(min_size=1, max_size=8))
        elif op == "flip":
            i = draw(st.integers(0, n - 1))
            out[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "set":
            out[draw(st.integers(0, n - 1))] = draw(st.sampled_from([0, 9, 10, 13, 32, 35, 255]))
        elif op == "truncate":
            del out[draw(st.integers(0, n - 1)) :]
        elif op == "insert":
            i = draw(st.integers(0, n))
            out[i:i] = draw(st.binary(min_size=1, max_size=16))
        elif op == "delete":
            i = draw(st.integers(0, n - 1))
            del out[i : i + draw(st.integers(1, 16))]
        elif op == "dup":
            i = draw(st.integers(0, n - 1))
            out[i:i] = out[i : i + draw(st.integers(1, 64))]
    return bytes(out)


def _write(d: Path, name: str, data: bytes) -> Path:
    f = d / name
    f.write_bytes(data)
    return f


# ------------------------------------------------------------------- Moving AI
@st.composite
def movingai_maps(draw: st.DrawFn) -> tuple[bytes, list[str]]:
    h, w = draw(st.integers(1, 10)), draw(st.integers(1, 10))
    rows = [
        "".join(draw(st.lists(st.sampled_from(".GS@OTW"), min_size=w, max_size=w)))
        for _ in range(h)
    ]
    eol = draw(st.sampled_from(["\n", "\r\n"]))
    head = ["type octile", f"height {h}", f"width {w}"]
    if draw(st.booleans()):
        head[1], head[2] = head[2], head[1]
    text = eol.join([*head, "map", *rows]) + draw(st.sampled_from(["", eol, eol * 3]))
    return text.encode(), rows


@FUZZ
@given(st.data())
def test_fuzz_movingai(data: st.DataObject) -> None:
    valid, rows = data.draw(movingai_maps())
    blob = data.draw(mutated(valid))
    with tempfile.TemporaryDirectory() as d:
        g = _load(lambda: load_map(_write(Path(d), "m.map", blob)))
    if blob == valid:
        assert g is not None
        assert g.occupancy.tolist() == [[c in "@OTW" for c in r] for r in rows]
    elif g is not None:  # accepted: the shape is the header's
        text = blob.decode("latin-1").replace("\r\n", "\n").replace("\r", "\n")
        h = int(re.search(r"(?im)^\s*height\s+([0-9]+)\s*$", text).group(1))  # type: ignore[union-attr]
        w = int(re.search(r"(?im)^\s*width\s+([0-9]+)\s*$", text).group(1))  # type: ignore[union-attr]
        assert g.shape == (h, w)


@st.composite
def scen_files(draw: st.DrawFn) -> tuple[bytes, list[Scenario]]:
    out = []
    for _ in range(draw(st.integers(1, 6))):
        w, h = draw(st.integers(1, 600)), draw(st.integers(1, 600))
        cells = [draw(st.integers(0, n - 1)) for n in (w, h, w, h)]
        length = draw(st.floats(0, 1e4, allow_nan=False))
        out.append(
            Scenario(
                draw(st.integers(0, 99)),
                draw(st.sampled_from(["maps/a.map", "b.map", "x y.map"])),
                w,
                h,
                (cells[0], cells[1]),
                (cells[2], cells[3]),
                float(f"{length:.8f}"),
            )
        )
    lines = ["version 1"] + [
        f"{s.bucket}\t{s.map}\t{s.width}\t{s.height}\t{s.start[0]}\t{s.start[1]}\t"
        f"{s.goal[0]}\t{s.goal[1]}\t{s.optimal_length:.8f}"
        for s in out
    ]
    return ("\n".join(lines) + "\n").encode(), out


@FUZZ
@given(st.data())
def test_fuzz_scen(data: st.DataObject) -> None:
    valid, scens = data.draw(scen_files())
    blob = data.draw(mutated(valid))
    with tempfile.TemporaryDirectory() as d:
        f = _write(Path(d), "m.scen", blob)
        with _no_hang():
            try:
                got = read_scen(f)
            except ForestnavError as exc:
                assert "\n" not in str(exc)
                got = None
    if blob == valid:
        assert got == scens
    for sc in got or ():
        assert 0 <= sc.start[0] < sc.width and 0 <= sc.start[1] < sc.height
        assert 0 <= sc.goal[0] < sc.width and 0 <= sc.goal[1] < sc.height
        assert math.isfinite(sc.optimal_length) and sc.optimal_length >= 0


# ---------------------------------------------------------------------- Netpbm
_WS = b" \t\n\r\x0b\x0c"


def _ref_netpbm(data: bytes) -> tuple[np.ndarray, int] | None:
    """A hand-written PGM/PPM/PBM reader, char by char (None: not a valid file).

    The same rules as the module docstring states, written independently: the
    header's numbers are decimal (at most 9 digits), separated by whitespace and
    ``#`` comments; one whitespace character (or a comment's line end) ends it;
    a plain raster holds exactly the declared samples, a raw one at least them.
    Returns the grey shade in [0, 1] per pixel (mean of R, G, B over maxval).
    """
    if len(data) < 2 or data[:1] != b"P" or data[1:2] not in b"123456":
        return None
    kind = data[1] - 48
    i = 2

    def number() -> int | None:
        nonlocal i
        while i < len(data):
            if data[i] in _WS:
                i += 1
            elif data[i] == 35:  # '#'
                while i < len(data) and data[i] not in b"\n\r":
                    i += 1
            else:
                break
        j = i
        while j < len(data) and data[j] not in _WS and data[j] != 35:
            j += 1
        tok = data[i:j]
        i = j
        if not tok or len(tok) > 9 or not all(48 <= c <= 57 for c in tok):
            return None
        return int(tok)

    if i < len(data) and data[i] not in _WS and data[i] != 35:
        return None
    w, h = number(), number()
    maxval = number() if kind not in (1, 4) else 1
    if w is None or h is None or maxval is None or w < 1 or h < 1 or not 1 <= maxval <= 65535:
        return None
    if i < len(data):
        if data[i] == 35:
            while i < len(data) and data[i] not in b"\n\r":
                i += 1
            i += 1
        elif data[i] in _WS:
            i += 1
        else:
            return None
    channels = 3 if kind in (3, 6) else 1
    n = w * h * channels
    body = data[i:]
    if kind in (1, 2, 3):
        vals: list[int] = []
        k = 0
        while k < len(body):
            c = body[k]
            if c == 35:
                while k < len(body) and body[k] not in b"\n\r":
                    k += 1
            elif c in _WS:
                k += 1
            elif 48 <= c <= 57:
                if kind == 1:
                    vals.append(c - 48)
                    k += 1
                    continue
                m = k
                while m < len(body) and 48 <= body[m] <= 57:
                    m += 1
                if m - k > 9:
                    return None
                vals.append(int(body[k:m]))
                k = m
            else:
                return None
        if len(vals) != n:
            return None
        samples = np.array(vals, np.int64)
    elif kind == 4:
        stride = (w + 7) // 8
        if len(body) < stride * h:
            return None
        bits = [(body[r * stride + x // 8] >> (7 - x % 8)) & 1 for r in range(h) for x in range(w)]
        samples = np.array(bits, np.int64)
    else:
        size = 2 if maxval > 255 else 1
        if len(body) < n * size:
            return None
        samples = np.array(
            [int.from_bytes(body[k * size : (k + 1) * size], "big") for k in range(n)], np.int64
        )
    if kind in (1, 4):
        if samples.size and samples.max() > 1:
            return None
        samples = 1 - samples
    elif samples.size and samples.max() > maxval:
        return None
    shade = samples.reshape(h, w, channels).sum(axis=2) / (channels * maxval)
    return shade, maxval


@st.composite
def netpbm_files(draw: st.DrawFn) -> tuple[bytes, np.ndarray]:
    kind = draw(st.integers(1, 6))
    w, h = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    channels = 3 if kind in (3, 6) else 1
    maxval = 1 if kind in (1, 4) else draw(st.sampled_from([1, 7, 100, 255, 256, 1000, 65535]))
    samples = np.array(
        draw(
            st.lists(st.integers(0, maxval), min_size=w * h * channels, max_size=w * h * channels)
        ),
        np.int64,
    ).reshape(h, w, channels)
    sep = draw(st.sampled_from([b" ", b"\n", b"\t", b"\n# a comment\n", b"  \r\n"]))
    header = b"P%d" % kind + sep + b"%d" % w + sep + b"%d" % h
    if kind not in (1, 4):
        header += sep + b"%d" % maxval
    header += draw(st.sampled_from([b"\n", b" ", b"#c\n"]))
    flat = samples.ravel()
    if kind in (1, 2, 3):
        gap = draw(st.sampled_from([b" ", b"\n", b"  "]))
        body = gap.join(b"%d" % v for v in flat) + b"\n"
    elif kind == 4:
        body = np.packbits(samples.reshape(h, w).astype(np.uint8), axis=1).tobytes()
    else:
        body = flat.astype(">u2" if maxval > 255 else np.uint8).tobytes()
    if kind in (1, 4):
        shade = 1.0 - samples[..., 0].astype(float)
    else:
        shade = samples.sum(axis=2) / (channels * maxval)
    return header + body, shade


@FUZZ
@given(st.data())
def test_fuzz_netpbm_against_reference_parser(data: st.DataObject) -> None:
    valid, shade = data.draw(netpbm_files())
    blob = data.draw(mutated(valid))
    with tempfile.TemporaryDirectory() as d:
        f = _write(Path(d), "m.pgm", blob)
        g = _load(lambda: load_map(f))
        plain_header = re.match(rb"P[25]\s+[0-9]+\s+[0-9]+\s+255\s", valid)
        if blob == valid and plain_header:
            from PIL import Image  # a second reader for 8-bit PGM (no comment after maxval)

            with Image.open(f) as im:
                assert np.array_equal(np.asarray(im) < 128, g.occupancy if g else None)
    ref = _ref_netpbm(blob)
    if blob == valid:
        assert ref is not None and np.allclose(ref[0], shade)
        assert g is not None and np.array_equal(g.occupancy, shade * 255 < 128)
    if ref is None:
        assert g is None, "accepted a file the reference parser refuses"
    else:
        assert g is not None, "refused a file the reference parser reads"
        assert np.array_equal(g.occupancy, ref[0] * 255 < 128)


# ---------------------------------------------------------------- Pillow images
_MODES = ["1", "L", "LA", "RGB", "RGBA", "P", "I;16"]


@st.composite
def pillow_images(draw: st.DrawFn) -> tuple[bytes, str, np.ndarray | None]:
    """An image file and, for PNG, the obstacle mask the documented rule gives."""
    from PIL import Image

    mode = draw(st.sampled_from(_MODES))
    fmt = draw(st.sampled_from(["PNG", "BMP", "TIFF", "GIF"]))
    w, h = draw(st.integers(1, 8)), draw(st.integers(1, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if mode == "1":
        arr = rng.integers(0, 2, (h, w)).astype(bool)
        grey, alpha = arr * 255.0, None
        img = Image.fromarray(arr)
    elif mode == "I;16":
        arr16 = rng.integers(0, 65536, (h, w)).astype(np.uint16)
        grey, alpha = arr16 * 255.0 / 65535, None
        img = Image.fromarray(arr16)
    elif mode == "P":
        palette = rng.integers(0, 256, (256, 3)).astype(np.uint8)
        idx = rng.integers(0, 256, (h, w)).astype(np.uint8)
        grey, alpha = palette[idx].astype(float).mean(axis=2), None
        img = Image.fromarray(idx, "P")
        img.putpalette(palette.ravel().tolist())
    else:
        bands = len(mode)
        arr8 = rng.integers(0, 256, (h, w, bands)).astype(np.uint8)
        arr8[..., -1][rng.random((h, w)) < 0.5] = 255  # half the alphas opaque
        colour = arr8[..., :1] if mode.startswith("L") else arr8[..., :3]
        grey = colour.astype(float).mean(axis=2)
        alpha = arr8[..., -1] if "A" in mode else None
        img = Image.fromarray(arr8 if bands > 1 else arr8[..., 0], mode)
    buf = _BytesIO()
    try:
        img.save(buf, format=fmt)
    except (OSError, ValueError, KeyError):
        img.save(buf, format="PNG")
        fmt = "PNG"
    expected = None
    if fmt == "PNG":
        expected = grey < 128
        if alpha is not None:
            expected |= alpha < 255
    return buf.getvalue(), fmt, expected


def _BytesIO() -> Any:
    import io

    return io.BytesIO()


@st.composite
def image_mutations(draw: st.DrawFn, blob: bytes, fmt: str) -> bytes:
    """Byte edits, or a rewritten size field (PNG IHDR with a fresh CRC, BMP header)."""
    if draw(st.integers(0, 3)) == 0 and len(blob) > 30:
        w, h = draw(st.integers(0, 2**31 - 1)), draw(st.integers(0, 2**31 - 1))
        out = bytearray(blob)
        if fmt == "PNG":
            out[16:24] = struct.pack(">II", w, h)
            out[29:33] = struct.pack(">I", zlib.crc32(bytes(out[12:29])))
        elif fmt == "BMP":
            out[18:26] = struct.pack("<ii", w, h - 2**30)
        return bytes(out)
    return draw(mutated(blob, numbers=False))


@FUZZ
@given(st.data())
def test_fuzz_images(data: st.DataObject) -> None:
    from PIL import Image

    valid, fmt, expected = data.draw(pillow_images())
    blob = data.draw(image_mutations(valid, fmt))
    with tempfile.TemporaryDirectory() as d:
        f = _write(Path(d), "m." + fmt.lower(), blob)
        g = _load(lambda: load_map(f))
        if blob == valid:
            assert g is not None
            if expected is not None:
                assert np.array_equal(g.occupancy, expected)
        if g is not None:  # accepted: the shape is the one the file declares
            with Image.open(f) as im:
                assert g.shape == (im.size[1], im.size[0])


# -------------------------------------------------------------------- ROS YAML
_WEIRD = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.just(10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.integers(-5, 5), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.sampled_from(
        ["m\x00.pgm", "/dev/zero", "/etc/passwd", ".", "..", "", "1e400", "5e-2", "nope.png"]
    ),
)


@st.composite
def ros_maps(draw: st.DrawFn) -> tuple[dict[str, Any], bytes, str, np.ndarray, np.ndarray]:
    """A ROS YAML document, its image file and the nav2 reading (occupied, unknown)."""
    from PIL import Image

    w, h = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    kind = draw(st.sampled_from(["L", "LA", "RGBA", "pgm16"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    buf = _BytesIO()
    if kind == "pgm16":
        arr = rng.integers(0, 65536, (h, w)).astype(np.uint16)
        buf.write(b"P5 %d %d 65535\n" % (w, h) + arr.astype(">u2").tobytes())
        name, px = "m.pgm", arr[..., None].astype(np.int64)
    else:
        bands = len(kind)
        arr8 = rng.choice([0, 1, 99, 100, 101, 205, 254, 255], (h, w, bands)).astype(np.uint8)
        if bands > 1:
            arr8[..., -1][rng.random((h, w)) < 0.5] = 255
        Image.fromarray(arr8 if bands > 1 else arr8[..., 0], kind).save(buf, format="PNG")
        name, px = "m.png", arr8.astype(np.int64)
    occ_t = draw(st.floats(0.05, 1.0))
    free_t = draw(st.floats(0.0, occ_t, exclude_max=True))
    doc: dict[str, Any] = {
        "image": name,
        "mode": draw(st.sampled_from(["trinary", "scale", "raw"])),
        "resolution": draw(st.floats(0.01, 10.0)),
        "origin": [draw(st.floats(-1e4, 1e4)), draw(st.floats(-1e4, 1e4)), 0.0],
        "negate": draw(st.sampled_from([0, 1, True, False])),
        "occupied_thresh": occ_t,
        "free_thresh": free_t,
    }
    rule = draw(st.sampled_from([None, "jazzy", "humble", "iron", "kilted", "rolling"]))
    if rule is not None:
        doc["alpha_rule"] = rule
    nav2 = "humble" if rule in ("humble", "iron") else "jazzy"  # jazzy when the YAML says none
    maxval = 65535 if kind == "pgm16" else 255
    occ = np.zeros((h, w), bool)
    unk = np.zeros((h, w), bool)
    for y in range(h):
        for x in range(w):
            p = px[y, x]
            rgb = [int(p[0])] * 3 if kind != "RGBA" else [int(v) for v in p[:3]]
            alpha = int(p[-1]) if kind in ("LA", "RGBA") else None
            cell = _nav2_cell(
                rgb, alpha, maxval, doc["mode"], int(doc["negate"]), occ_t, free_t, nav2
            )
            occ[y, x], unk[y, x] = _forestnav_view(cell, doc["mode"])
    return doc, buf.getvalue(), name, occ, unk


@FUZZ
@given(st.data())
def test_fuzz_ros_yaml(data: st.DataObject) -> None:
    doc, image, name, occ, unk = data.draw(ros_maps())
    valid_text = yaml.safe_dump(doc, sort_keys=False).encode()
    for _ in range(data.draw(st.integers(0, 3))):
        key = data.draw(st.sampled_from([*doc, "inflation_m", "raw_image", "crs"]))
        action = data.draw(st.sampled_from(["weird", "drop", "nest"]))
        if action == "drop":
            doc.pop(key, None)
        elif action == "nest":
            doc[key] = [doc.get(key)] * data.draw(st.integers(0, 3))
        else:
            doc[key] = data.draw(_WEIRD)
    text = yaml.safe_dump(doc, sort_keys=False).encode()
    blob = data.draw(mutated(text))
    img_blob = data.draw(mutated(image, numbers=False)) if data.draw(st.booleans()) else image
    with tempfile.TemporaryDirectory() as d:
        _write(Path(d), name, img_blob)
        f = _write(Path(d), "m.yaml", blob)
        g = _load(lambda: load_map(f))
    if blob == valid_text and img_blob == image:
        assert g is not None
        assert np.array_equal(g.meta["unknown"], unk)
        assert np.array_equal(g.occupancy, occ | unk)
    elif g is not None:
        assert g.shape == occ.shape or img_blob != image


# ------------------------------------------------------------------------ .npy
_NPY_DTYPES = ["|b1", "|i1", "|u1", "<i2", ">u2", "<i4", ">i8", "<f4", ">f8", "<f8"]


@st.composite
def npy_files(draw: st.DrawFn) -> bytes:
    h, w = draw(st.integers(1, 7)), draw(st.integers(1, 7))
    dtype = np.dtype(draw(st.sampled_from(_NPY_DTYPES)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    arr = (rng.integers(0, 3, (h, w)) * rng.integers(0, 2, (h, w))).astype(dtype)
    if draw(st.booleans()):
        arr = np.asfortranarray(arr)
    buf = _BytesIO()
    np.lib.format.write_array(buf, arr, version=draw(st.sampled_from([(1, 0), (2, 0)])))
    return buf.getvalue()


@st.composite
def npy_header_mutations(draw: st.DrawFn, blob: bytes) -> bytes:
    """Byte edits, or the header's dict rewritten with hostile shapes and dtypes."""
    if draw(st.integers(0, 2)) == 0:
        shape = draw(
            st.sampled_from(["()", "(3,)", "(2, 2, 2)", "(0, 4)", "(200000, 200000)", "(-1, 2)"])
            | st.tuples(st.integers(0, 10**6), st.integers(0, 10**6)).map(str)
        )
        descr = draw(st.sampled_from(["'|O'", "'<c16'", "'<U3'", "[('a', '<i4')]", "'<f8'", "'x'"]))
        text = f"{{'descr': {descr}, 'fortran_order': False, 'shape': {shape}, }}"
        head = text.encode().ljust(118) + b"\n"
        return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(head)) + head + blob[128:]
    return draw(mutated(blob))


def _numpy_view(f: Path) -> np.ndarray | None:
    """What ``numpy.load`` makes of a file, when it is a map we accept (else None)."""
    fmt = np.lib.format
    with open(f, "rb") as fh:
        try:
            version = fmt.read_magic(fh)
            read = {(1, 0): fmt.read_array_header_1_0, (2, 0): fmt.read_array_header_2_0}
            shape, _, dtype = read[version](fh)  # the header only
        except Exception:
            return None
        offset = fh.tell()
    nbytes = math.prod(shape) * dtype.itemsize
    if f.stat().st_size < offset + nbytes:
        return None  # never let numpy allocate what the file cannot hold
    try:
        arr = np.load(f, allow_pickle=False)
    except Exception:
        return None
    ok = (
        isinstance(arr, np.ndarray)
        and arr.ndim == 2
        and arr.size > 0
        and arr.dtype.kind in "biuf"
        and arr.dtype.fields is None
        and (arr.dtype.kind != "f" or bool(np.isfinite(arr).all()))
    )
    return arr if ok else None


@FUZZ
@given(st.data())
def test_fuzz_npy_against_numpy(data: st.DataObject) -> None:
    valid = data.draw(npy_files())
    blob = data.draw(npy_header_mutations(valid))
    with tempfile.TemporaryDirectory() as d:
        f = _write(Path(d), "m.npy", blob)
        g = _load(lambda: load_map(f))
        ref = _numpy_view(f)
    if blob == valid:
        assert ref is not None
    if ref is None:
        assert g is None, "accepted a file numpy does not read as a 2D map"
    else:
        assert g is not None, "refused a 2D array numpy reads"
        assert np.array_equal(g.occupancy, ref != 0)


# -------------------------------------------------------------- the dispatcher
@FUZZ
@given(st.data())
def test_fuzz_load_map_any_name_any_content(data: st.DataObject) -> None:
    """Any generated file under any name: load_map keeps the contract."""
    source = data.draw(st.sampled_from(["movingai", "netpbm", "npy", "png", "scen", "random"]))
    if source == "movingai":
        blob = data.draw(movingai_maps())[0]
    elif source == "netpbm":
        blob = data.draw(netpbm_files())[0]
    elif source == "npy":
        blob = data.draw(npy_files())
    elif source == "png":
        blob = data.draw(pillow_images())[0]
    elif source == "scen":
        blob = data.draw(scen_files())[0]
    else:
        blob = data.draw(st.binary(max_size=64))
    blob = data.draw(mutated(blob))
    name = "m" + data.draw(st.sampled_from(["", ".map", ".npy", ".yaml", ".png", ".pgm", ".txt"]))
    with tempfile.TemporaryDirectory() as d:
        _load(lambda: load_map(_write(Path(d), name, blob)))


# ------------------------------------------------- maps forestnav wrote, damaged
_WRITTEN: dict[str, bytes] = {}


def _written_maps(d: Path) -> dict[str, bytes]:
    """A grid map and a voxel map with ground rasters, as forestnav writes them, in ``d``.

    Written once; later calls copy the same bytes into ``d``.
    """
    if not _WRITTEN:
        with tempfile.TemporaryDirectory() as tmp:
            _WRITTEN.update(_write_maps(Path(tmp)))
    for name, blob in _WRITTEN.items():
        (d / name).write_bytes(blob)
    return dict(_WRITTEN)


def _write_maps(d: Path) -> dict[str, bytes]:
    ground = GroundRaster(
        100.0 + np.add.outer(np.arange(5.0), 0.5 * np.arange(6.0)),
        1.0,
        (-1.0, -1.0),
        "EPSG:32610",
        gap=np.full((5, 6), 0.25),
    )
    occ = np.zeros((3, 4), bool)
    occ[1, 2] = True
    grid = GridMap(occ, 1.0, (0.0, 0.0), "EPSG:32610", ground=ground)
    save_ros_yaml(grid.inflate(1.0), d / "g.yaml")
    vox = np.zeros((2, 3, 4), bool)
    vox[1, 1, 2] = True
    save_voxel_map(VoxelMap(vox, 1.0, (0.0, 0.0, 1.0), "EPSG:32610", ground=ground), d / "v.yaml")
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


_PATH_KEYS = {
    "g.yaml": ["image", "raw_image", "ground_model.file", "ground_model.gap_file"],
    "v.yaml": ["voxels", "ground_model.file", "ground_model.gap_file"],
}
_HOSTILE_NAMES = ["/dev/zero", "../g.pgm", "sub/../../v.npz", "/etc/passwd", "zero", "link"]


@FUZZ
@given(st.data())
def test_fuzz_maps_forestnav_wrote(data: st.DataObject) -> None:
    """A grid or voxel map with its ground: one file damaged, or a path key made hostile.

    The map loads (sane) or is refused in one line; a ground raster file changed
    by even one byte is always refused (its digest is in the YAML).
    """
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "map"
        d.mkdir()
        files = _written_maps(d)
        (d / "zero").symlink_to("/dev/zero")
        (d / "link").symlink_to(Path(tmp))
        which = data.draw(st.sampled_from(["g.yaml", "v.yaml"]))
        how = data.draw(st.sampled_from(["bytes", "path"]))
        victim = which
        if how == "path":
            doc = yaml.safe_load(files[which])
            key = data.draw(st.sampled_from(_PATH_KEYS[which]))
            value = data.draw(st.sampled_from(_HOSTILE_NAMES) | st.text(max_size=12))
            if key.startswith("ground_model."):
                doc["ground_model"][key.split(".")[1]] = value
            else:
                doc[key] = value
            (d / which).write_text(yaml.safe_dump(doc))
        else:
            stem = which.removesuffix(".yaml")
            victim = data.draw(st.sampled_from(sorted(n for n in files if n.startswith(stem))))
            blob = data.draw(mutated(files[victim]))
            (d / victim).write_bytes(blob)
        with _no_hang():
            try:
                m = load_map(d / which)
            except ForestnavError as exc:
                assert str(exc).strip() and "\n" not in str(exc), repr(str(exc))
                event(f"refused: {how}")
                return
        event(f"loaded: {how}")
        assert isinstance(m, GridMap | VoxelMap)
        ground_file = ".ground." in victim and (d / victim).read_bytes() != files[victim]
        assert not ground_file, f"a changed {victim} was accepted"


@FUZZ
@given(st.data())
def test_fuzz_scen_lines_on_several_maps(data: st.DataObject) -> None:
    """Lines naming two maps (and missing ones): each group on its own map, or refused."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        save_map(GridMap(np.zeros((5, 7), bool)), d / "a.map")
        save_map(GridMap(np.zeros((5, 7), bool)), d / "b.map")
        choices = st.sampled_from(["a.map", "b.map", "gone.map", "/x/a.map", "../b.map"])
        names = data.draw(st.lists(choices, min_size=1, max_size=6))
        lines = "".join(f"0\t{n}\t7\t5\t0\t0\t6\t4\t7.65685425\n" for n in names)
        scen = _write(d, "s.scen", b"version 1\n" + lines.encode())
        given_maps = data.draw(st.lists(st.sampled_from(["a.map", "b.map"]), max_size=2))
        try:
            groups = scen_maps(scen, read_scen(scen), [str(d / g) for g in given_maps] or None)
        except ForestnavError as exc:
            assert "\n" not in str(exc)
            event("refused")
            return
        event("grouped")
        assert sum(len(group) for _, group in groups) == len(names)
        one_for_all = len(given_maps) == 1 and len(groups) == 1
        for path, group in groups:
            assert path.is_file()
            assert one_for_all or len({Path(sc.map).name for sc in group}) == 1
