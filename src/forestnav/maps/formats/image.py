"""Maps as images (PNG, PGM/PPM/PBM, BMP, GIF, JPEG, TIFF): dark is an obstacle.

The grey value of a pixel, ``255 (R + G + B) / (3 maxval)``, below
``threshold`` is an obstacle; a pixel with alpha below full opacity is unknown
(blocked). The pixel rules of every mode are in :mod:`forestnav.maps.io`
(*Pixels*); the ROS map_server YAML reads its image through :func:`_read_pixels`.
"""

from __future__ import annotations

import io
import numbers
import os
import re
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from forestnav.errors import (
    ForestnavError,
    InvalidParameterError,
    MapFormatError,
    ResourceLimitError,
)
from forestnav.fileio import atomic_write
from forestnav.limits import check_allocation, format_bytes
from forestnav.maps.formats._read import (
    _IMAGE_EXT,
    _check_origin,
    _check_resolution,
    _first_line,
    _read_bytes,
    _refuse_other_format,
    _short,
    _sniff,
)
from forestnav.maps.grid import GridMap

#: image files a map can be saved as (8-bit grey): PBM cannot hold grey, so not .pbm/.pnm
SAVE_IMAGE_EXT = _IMAGE_EXT - {".pbm", ".pnm"}


# ----------------------------------------------------------------------- pixels
@dataclass(frozen=True)
class _Pixels:
    """The samples of an image, reduced to what the map readers need.

    ``total`` is ``R + G + B`` of every pixel (``3 * grey`` for grey images, as
    uint16 for samples up to 255, else uint32),
    ``alpha`` the alpha sample (``None`` when the image has no alpha channel),
    both in units of ``maxval``, the largest sample value (255 for 8-bit, 65535
    for 16-bit, 1 for 1-bit images, the header's maxval for Netpbm).
    """

    total: NDArray[np.unsignedinteger[Any]]
    alpha: NDArray[np.unsignedinteger[Any]] | None
    maxval: int
    #: colour images only: their 8-bit grey by :func:`_luma8` (``None`` for grey images)
    luma: NDArray[np.uint8] | None = None

    @property
    def grey8(self) -> NDArray[np.uint8]:
        """The 8-bit grey of every pixel as nav2 Jazzy reads it (its grayscale conversion).

        A grey sample ``v`` scaled to 8 bits, ``255 v // maxval`` (``v // 257`` for
        16-bit images, ``v`` itself for 8-bit ones); a colour pixel's luma
        (:func:`_luma8`). Alpha is not included.
        """
        if self.luma is not None:
            return self.luma
        v = self.total // np.uint32(3)
        if self.maxval == 255:
            return v.astype(np.uint8)
        return (v.astype(np.uint64) * 255 // self.maxval).astype(np.uint8)

    @property
    def shade(self) -> NDArray[np.float64]:
        """Brightness ``(R + G + B) / (3 maxval)`` in [0, 1] (alpha not included)."""
        return self.total / (3.0 * self.maxval)

    @property
    def transparent(self) -> NDArray[np.bool_]:
        """Pixels whose alpha is below full opacity (none without an alpha channel)."""
        if self.alpha is None:
            return np.zeros(self.total.shape, bool)
        return self.alpha < self.maxval


def _luma8(rgb: NDArray[Any], maxval: int) -> NDArray[np.uint8]:
    """The 8-bit grey of colour samples ``(..., 3)`` as GraphicsMagick's grayscale conversion.

    nav2 Jazzy converts a map image to grey with GraphicsMagick before it reads it:
    the samples are taken to 16-bit quanta, weighted by Rec. 601's
    ``(306 R + 601 G + 117 B) / 1024`` (integer, rounded down) and scaled back to
    8 bits by ``// 257``. A grey pixel (R = G = B) keeps its value exactly.
    """
    y = np.zeros(rgb.shape[:-1], dtype=np.uint32)  # at most 1024 * 65535: fits 32 bits
    for i, weight in enumerate((306, 601, 117)):  # one channel's quanta at a time
        q = rgb[..., i].astype(np.uint32) * np.uint32(65535)
        q //= np.uint32(maxval)
        q *= np.uint32(weight)
        y += q
    y >>= np.uint32(10)
    y //= np.uint32(257)
    return y.astype(np.uint8)


#: bytes per pixel of the readers' arrays after decoding: the sum of the samples
#: (4), the shade in float64 (8) and a few boolean masks, plus the GridMap copy
_WORK_BYTES_PER_PIXEL = 24


#: the formats Pillow may open for us (its other plugins, e.g. EPS through
#: Ghostscript, are no map formats and only widen what a hostile file can reach)
_PIL_FORMATS = ("PNG", "BMP", "GIF", "JPEG", "TIFF")  # JPEG covers MPO


_PIL_LOCK = threading.Lock()


#: deflate expands at most ~1032:1, so a PNG's file size bounds its pixel count
_DEFLATE_RATIO = 1100


def _total_dtype(maxval: int) -> type[np.unsignedinteger[Any]]:
    """Smallest dtype that holds R + G + B + A of samples up to ``maxval``."""
    return np.uint16 if maxval <= 255 else np.uint32


def _check_pixels(p: Path, w: int, h: int, decoded_bpp: float) -> None:
    """Refuse an empty image and check the decoding memory against the limit."""
    if w <= 0 or h <= 0:
        raise MapFormatError(f"{p}: image is {w}x{h} pixels; a map needs at least one pixel")
    check_allocation(
        w * h * (decoded_bpp + _WORK_BYTES_PER_PIXEL),
        f"the {w}x{h} pixels of {p}",
        hint="use a smaller image",
    )


def _read_pixels(p: Path) -> _Pixels:
    """Read a map image (Netpbm by our own parser, other formats through Pillow)."""
    data = _read_bytes(p, what="image")
    _refuse_other_format(p, data, "image")
    if _sniff(data) == "netpbm":
        return _netpbm_pixels(p, data)
    return _pillow_pixels(p, data)


# ------------------------------------------------------------------- Netpbm
_NETPBM_SKIP = re.compile(rb"(?:[ \t\n\r\v\f]+|#[^\n\r]*)*")


_NETPBM_TOKEN = re.compile(rb"[^ \t\n\r\v\f#]*")


_NETPBM_WS = b" \t\n\r\v\f"


_NETPBM_EOL = re.compile(rb"[\n\r]")


_NETPBM_KIND = {  # magic: (name, channels, plain, has maxval)
    b"P1": ("PBM", 1, True, False),
    b"P2": ("PGM", 1, True, True),
    b"P3": ("PPM", 3, True, True),
    b"P4": ("PBM", 1, False, False),
    b"P5": ("PGM", 1, False, True),
    b"P6": ("PPM", 3, False, True),
}


def _netpbm_header(p: Path, data: bytes) -> tuple[bytes, int, int, int, int]:
    """``(magic, width, height, maxval, raster offset)`` of a Netpbm file.

    The header is the magic number and two or three decimal numbers, separated
    by whitespace and ``#`` comments (to the end of the line); one whitespace
    character ends it. PBM has no maxval (it is 1).
    """
    magic = data[:2]
    name, _, _, has_max = _NETPBM_KIND[magic]
    names = ("width", "height", "maxval") if has_max else ("width", "height")
    values: list[int] = []
    pos = 2
    for field in names:
        skip = _NETPBM_SKIP.match(data, pos)
        pos = skip.end() if skip else pos
        tok = _NETPBM_TOKEN.match(data, pos)
        token = tok.group() if tok else b""
        if not token:
            raise MapFormatError(f"{p}: {name} header ends before its {field}")
        if not re.fullmatch(rb"[0-9]{1,9}", token):
            raise MapFormatError(
                f"{p}: {name} header {field} must be a positive integer, got "
                f"{_short(token.decode('latin-1'))}"
            )
        values.append(int(token))
        pos += len(token)
    w, h = values[0], values[1]
    maxval = values[2] if has_max else 1
    if w <= 0 or h <= 0:
        raise MapFormatError(f"{p}: {name} header declares {w}x{h} pixels; both must be >= 1")
    if not 1 <= maxval <= 65535:
        raise MapFormatError(f"{p}: {name} maxval must be within 1..65535, got {maxval}")
    if data[pos : pos + 1] == b"#":
        # a comment right after the last number: its line end is the one whitespace
        # character before the raster (never skip further: raster bytes may be 0x20)
        eol = _NETPBM_EOL.search(data, pos)
        pos = eol.end() if eol else len(data)
    elif pos < len(data):
        if data[pos] not in _NETPBM_WS:
            raise MapFormatError(f"{p}: {name} header must end with whitespace after the {field}")
        pos += 1
    return magic, w, h, maxval, pos


def _netpbm_pixels(p: Path, data: bytes) -> _Pixels:
    """Decode a PBM, PGM or PPM file (plain P1-P3 or raw P4-P6), first image only."""
    magic, w, h, maxval, pos = _netpbm_header(p, data)
    name, channels, plain, _ = _NETPBM_KIND[magic]
    n = w * h * channels
    have = len(data) - pos
    wide = maxval > 255
    if plain:  # at least one byte per sample (bits) or a digit and a separator
        need = n if magic == b"P1" else 2 * n - 1
    elif magic == b"P4":
        need = h * ((w + 7) // 8)
    else:
        need = n * (2 if wide else 1)
    if have < need:
        raise MapFormatError(
            f"{p}: {name} header declares {w}x{h} pixels ({format_bytes(need)} of samples at "
            f"least) but only {format_bytes(max(have, 0))} follow it; the file is truncated "
            "or the header is wrong"
        )
    _check_pixels(p, w, h, channels * (8 if plain else 2))
    if plain:
        samples = _plain_samples(p, name, data[pos:], n, bits=magic == b"P1")
    elif magic == b"P4":
        rows = np.frombuffer(data, np.uint8, h * ((w + 7) // 8), pos).reshape(h, -1)
        samples = np.unpackbits(rows, axis=1)[:, :w].astype(np.uint32)
    else:
        samples = np.frombuffer(data, ">u2" if wide else np.uint8, n, pos).astype(np.uint32)
    if magic in (b"P1", b"P4"):
        samples = 1 - samples  # PBM: 1 is black
    elif int(samples.max()) > maxval:
        raise MapFormatError(
            f"{p}: {name} sample {int(samples.max())} exceeds the header's maxval {maxval}"
        )
    if channels == 3:
        rgb = samples.reshape(h, w, 3)
        total = rgb.sum(axis=2, dtype=_total_dtype(maxval))
        return _Pixels(total, None, maxval, _luma8(rgb, maxval))
    total = (samples.reshape(h, w) * np.uint32(3)).astype(_total_dtype(maxval))
    return _Pixels(total, None, maxval)


def _plain_samples(p: Path, name: str, body: bytes, n: int, *, bits: bool) -> NDArray[np.uint32]:
    """The first ``n`` samples of a plain (ASCII) Netpbm raster, checked."""
    text = re.sub(rb"#[^\n\r]*", b" ", body)
    bad = text.translate(None, b"0123456789" + _NETPBM_WS)
    if bad:
        at = text.index(bad[:1])
        raise MapFormatError(
            f"{p}: plain {name} samples must be decimal numbers; found {chr(bad[0])!r} at "
            f"byte {at + 1} of the raster"
        )
    if bits:  # P1: every 0 or 1 is a sample, whitespace optional
        digits = text.translate(None, _NETPBM_WS)
        if digits.translate(None, b"01"):
            raise MapFormatError(f"{p}: plain PBM samples must be 0 or 1")
        tokens = np.frombuffer(digits, np.uint8)
        got = tokens.size
        if got == n:
            return (tokens - 48).astype(np.uint32)
    else:
        words = text.split()
        got = len(words)
        if got == n:
            arr = np.array(words)
            if arr.dtype.itemsize > 9:
                raise MapFormatError(f"{p}: plain {name} sample with more than 9 digits")
            return arr.astype(np.uint32)
    raise MapFormatError(
        f"{p}: plain {name} raster has {got} samples, the header declares {n}"
        + (" (a plain file holds one image)" if got > n else "")
    )


# ------------------------------------------------------------------- Pillow
def _pillow_pixels(p: Path, data: bytes) -> _Pixels:
    """Decode a PNG, BMP, GIF, JPEG or TIFF image (its first frame) with Pillow.

    Pillow's own decompression-bomb limit is lifted while we open the file:
    our checks (the declared size against the file size and the memory limit)
    run first instead, and a large map that fits in memory still loads.
    """
    Image.init()  # registers the plugins named in _PIL_FORMATS (TIFF) before open
    with _PIL_LOCK:
        saved = Image.MAX_IMAGE_PIXELS
        Image.MAX_IMAGE_PIXELS = None
        try:
            img = Image.open(io.BytesIO(data), formats=_PIL_FORMATS)
            _check_pil_size(p, img, len(data))
            img.load()
            return _pil_arrays(p, img)
        except ForestnavError:
            raise
        except MemoryError:
            raise ResourceLimitError(f"{p}: out of memory decoding the image") from None
        except UnidentifiedImageError:
            raise MapFormatError(
                f"cannot read image {p}: not a PNG, BMP, GIF, JPEG, TIFF or Netpbm image"
            ) from None
        except (
            Exception
        ) as exc:  # a third-party decoder on hostile bytes: any failure is a bad file
            raise MapFormatError(f"cannot read image {p}: {_first_line(exc)}") from None
        finally:
            Image.MAX_IMAGE_PIXELS = saved


def _check_pil_size(p: Path, img: Image.Image, file_size: int) -> None:
    """The declared size against the file size (raw and deflate tiles), then the memory limit."""
    w, h = img.size
    if w <= 0 or h <= 0:
        raise MapFormatError(f"{p}: image is {w}x{h} pixels; a map needs at least one pixel")
    need = 0
    for tile in getattr(img, "tile", None) or ():
        x0, y0, x1, y1 = tile.extents if hasattr(tile, "extents") else tile[1]
        tw, th = max(0, x1 - x0), max(0, y1 - y0)
        codec = tile.codec_name if hasattr(tile, "codec_name") else tile[0]
        offset = int(tile.offset if hasattr(tile, "offset") else tile[2])
        if codec == "raw":  # at least one bit per pixel, stored as is
            need = max(need, offset + th * ((tw + 7) // 8))
        elif codec == "zip" and img.format == "PNG":  # a filter byte and a bit per pixel
            need = max(need, (th * (1 + (tw + 7) // 8)) // _DEFLATE_RATIO)
    if need > file_size:
        raise MapFormatError(
            f"{p}: image declares {w}x{h} pixels, more than its {format_bytes(file_size)} can "
            "hold; the file is truncated or its header is wrong"
        )
    _check_pixels(p, w, h, 8)


def _pil_arrays(p: Path, img: Image.Image) -> _Pixels:
    """Samples of a loaded Pillow image in every mode a map image may have.

    Palette images take their colours (and transparency) from the palette;
    CMYK and YCbCr images are converted to RGB; 16-bit grey (``I;16``, and
    ``I`` from a 16-bit PNG) keeps its 16 bits; other modes are refused.
    """
    mode = img.mode
    if mode in ("P", "PA", "RGBa", "La") or (
        "transparency" in img.info and mode in ("1", "L", "RGB")
    ):
        keep_alpha = mode in ("PA", "RGBa", "La") or "transparency" in img.info
        img = img.convert("RGBA" if keep_alpha else "RGB")
    elif mode in ("CMYK", "YCbCr", "RGBX"):
        img = img.convert("RGB")
    mode = img.mode
    a = np.asarray(img)
    if mode == "1":
        return _Pixels(a.astype(np.uint16) * np.uint16(3), None, 1)
    if mode == "L":
        return _Pixels(a.astype(np.uint16) * np.uint16(3), None, 255)
    if mode == "LA":
        return _Pixels(a[..., 0].astype(np.uint16) * np.uint16(3), a[..., 1].astype(np.uint16), 255)
    if mode == "RGB":
        return _Pixels(a.sum(axis=2, dtype=np.uint16), None, 255, _luma8(a, 255))
    if mode == "RGBA":
        rgb = a[..., :3]
        total = rgb.sum(axis=2, dtype=np.uint16)
        return _Pixels(total, a[..., 3].astype(np.uint16), 255, _luma8(rgb, 255))
    if mode.startswith("I;16") or (mode == "I" and img.format == "PNG"):
        v = a.astype(np.int64)
        if v.size and (v.min() < 0 or v.max() > 65535):
            raise MapFormatError(f"{p}: 16-bit image has samples outside 0..65535")
        return _Pixels(v.astype(np.uint32) * np.uint32(3), None, 65535)
    raise MapFormatError(
        f"{p}: image mode {mode!r} has no defined grey scale; save the map as 1-, 8- or "
        "16-bit grey, palette, RGB or RGBA"
    )


# ----------------------------------------------------------------------- images
def read_image(
    path: str | os.PathLike[str],
    *,
    resolution: float = 1.0,
    origin: tuple[float, float] = (0.0, 0.0),
    threshold: float = 128.0,
) -> GridMap:
    """Read an image: a pixel darker than ``threshold`` is an obstacle.

    The grey value of a pixel is ``255 (R + G + B) / (3 maxval)`` (so 16-bit and
    Netpbm images are scaled by their maximum sample, not clipped); a pixel
    whose alpha is below full opacity is *unknown*: blocked, and kept in
    ``meta["unknown"]``. See the module docstring for every image mode.

    Parameters
    ----------
    path
        A PNG, PGM/PPM/PBM, BMP, GIF, JPEG or TIFF file.
    resolution
        Cell size in metres.
    origin
        World position of the lower-left corner, in metres.
    threshold
        Grey value (0-256) below which a pixel is an obstacle.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.pgm"
    >>> _ = f.write_bytes(b"P2 3 1 1000 0 499 1000\\n")
    >>> read_image(f).occupancy.tolist()
    [[True, True, False]]
    """
    p = Path(path)
    res = _check_resolution(resolution)
    org = _check_origin(origin)
    if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real):
        raise InvalidParameterError(f"image threshold must be a number, got {_short(threshold)}")
    if not 0 <= threshold <= 256:
        raise InvalidParameterError(f"image threshold must be within 0..256, got {threshold}")
    px = _read_pixels(p)
    unknown = px.transparent
    # grey < threshold, as total < threshold 3 maxval / 255 (no float copy of a large image)
    occ = (px.total < float(threshold) * 3.0 * px.maxval / 255.0) | unknown
    meta = {"source": str(p), "format": "image", "unknown": unknown}
    return GridMap(occ, res, org, meta=meta)


def save_image(
    grid: GridMap, path: str | os.PathLike[str], *, unknown: NDArray[np.bool_] | None = None
) -> None:
    """Write an 8-bit grey image: 0 obstacle, 254 free, 205 unknown (ROS colours)."""
    with atomic_write(path, "wb") as fh:
        _write_image(fh, grid.occupancy, unknown, Path(path))


def _write_image(
    fh: IO[Any], occupancy: NDArray[np.bool_], unknown: NDArray[np.bool_] | None, path: Path
) -> None:
    pix = np.where(occupancy, 0, 254).astype(np.uint8)
    if unknown is not None:
        pix[np.asarray(unknown, bool)] = 205
    ext = path.suffix.lower() if path.suffix.lower() in SAVE_IMAGE_EXT else ".png"
    Image.fromarray(pix, mode="L").save(fh, format=Image.registered_extensions()[ext])
