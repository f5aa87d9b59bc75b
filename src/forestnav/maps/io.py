"""Reading and writing grid maps in the formats users already have.

Formats
-------
* ROS map_server: a YAML file (``image``, ``resolution``, ``origin``, ``negate``,
  ``occupied_thresh``, ``free_thresh``, ``mode``) beside a PGM/PNG image.
  Occupancy probability of a pixel is ``p = (255 - v) / 255`` (``v / 255`` when
  ``negate: 1``); ``p > occupied_thresh`` is an obstacle, ``p < free_thresh`` is
  free, anything between is *unknown* and is treated as an obstacle (the mask is
  kept in ``GridMap.meta["unknown"]``). ``trinary`` and ``scale`` modes read the
  same way for a boolean grid; in ``scale`` mode a transparent pixel is unknown;
  ``raw`` mode treats ``v >= 100`` (occupied in ROS ``OccupancyGrid``) as an obstacle.
  Extra keys written by forestnav: ``crs``, ``inflation_m`` and ``raw_image``
  (the obstacles before inflation), ``ground_model`` (the terrain under the map,
  an ESRI ASCII grid beside it: :mod:`forestnav.maps.terrain`).
* Moving AI ``.map`` (``type octile / height / width / map`` header): ``.``, ``G``,
  ``S`` passable; ``@``, ``O``, ``T``, ``W`` blocked; CRLF tolerated. ``.scen``
  scenario files via :func:`read_scen`.
* Images (PNG, PGM, BMP, JPEG, TIFF): grey value below ``threshold`` (0-255) is an
  obstacle (dark = obstacle).
* ``.npy``: a 2D array; ``True`` / non-zero is an obstacle.

Writers create a temporary file beside the target and rename it into place, so a
failed write never leaves a half-written map.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from forestnav.errors import MapFormatError
from forestnav.fileio import OutputSet, atomic_write
from forestnav.maps.grid import GridMap
from forestnav.maps.terrain import ground_from_yaml, ground_yaml, prj_text, write_esri_ascii

__all__ = [
    "Scenario",
    "load_map",
    "read_image",
    "read_movingai",
    "read_npy",
    "read_ros_yaml",
    "read_scen",
    "ros_yaml_targets",
    "save_image",
    "save_map",
    "save_movingai",
    "save_npy",
    "save_ros_yaml",
    "stage_ros_yaml",
]

_PASSABLE = frozenset(".GS")
_BLOCKED = frozenset("@OTW")
_IMAGE_EXT = {".png", ".pgm", ".ppm", ".bmp", ".jpg", ".jpeg", ".tif", ".tiff", ".gif"}


# --------------------------------------------------------------------- helpers
def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise MapFormatError(f"map file not found: {path}") from None
    except IsADirectoryError:
        raise MapFormatError(f"map path is a folder, not a file: {path}") from None
    except OSError as exc:
        raise MapFormatError(f"cannot read map file {path}: {exc.strerror}") from None


# ------------------------------------------------------------------- Moving AI
def read_movingai(path: str | os.PathLike[str], *, resolution: float = 1.0) -> GridMap:
    """Read a Moving AI ``.map`` file (x = column, y = row from the top)."""
    p = Path(path)
    text = _read_bytes(p).decode("latin-1")
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    header: dict[str, str] = {}
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        if line.lower() == "map":
            break
        key, _, value = line.partition(" ")
        header[key.lower()] = value.strip()
    else:
        raise MapFormatError(f"{p}: not a Moving AI map (no 'map' line after the header)")
    try:
        h = int(header["height"])
        w = int(header["width"])
    except (KeyError, ValueError):
        raise MapFormatError(f"{p}: Moving AI header needs integer 'height' and 'width'") from None
    if h <= 0 or w <= 0:
        raise MapFormatError(f"{p}: map size must be positive, got {w}x{h}")
    rows = [ln.rstrip() for ln in lines[i : i + h]]
    if len(rows) < h or any(len(r) < w for r in rows):
        raise MapFormatError(f"{p}: expected {h} rows of {w} characters after 'map'")
    grid = np.frombuffer("".join(r[:w] for r in rows).encode("latin-1"), dtype=np.uint8)
    grid = grid.reshape(h, w)
    passable = np.isin(grid, np.frombuffer("".join(sorted(_PASSABLE)).encode(), np.uint8))
    blocked = np.isin(grid, np.frombuffer("".join(sorted(_BLOCKED)).encode(), np.uint8))
    unknown = ~(passable | blocked)
    if unknown.any():
        yx = np.argwhere(unknown)[0]
        ch = chr(grid[yx[0], yx[1]])
        raise MapFormatError(
            f"{p}: unknown terrain character {ch!r} at x={yx[1]}, y={yx[0]} "
            "(passable: . G S; blocked: @ O T W)"
        )
    return GridMap(blocked, resolution, meta={"source": str(p), "format": "movingai"})


def save_movingai(grid: GridMap, path: str | os.PathLike[str]) -> None:
    """Write a Moving AI ``.map`` file (``.`` free, ``@`` blocked)."""
    rows = np.where(grid.occupancy, "@", ".")
    body = "\n".join("".join(r) for r in rows)
    text = f"type octile\nheight {grid.height}\nwidth {grid.width}\nmap\n{body}\n"
    with atomic_write(path, "w") as fh:
        fh.write(text)


@dataclass(frozen=True)
class Scenario:
    """One line of a Moving AI ``.scen`` file (cells are x = column, y = row)."""

    bucket: int
    map: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def read_scen(path: str | os.PathLike[str]) -> list[Scenario]:
    """Read a Moving AI ``.scen`` file (``version 1`` header, tab-separated rows)."""
    p = Path(path)
    text = _read_bytes(p).decode("latin-1").replace("\r\n", "\n")
    out: list[Scenario] = []
    for lineno, line in enumerate(text.split("\n"), start=1):
        if not line.strip() or line.lower().startswith("version"):
            continue
        parts = line.split("\t")
        if len(parts) < 9:
            parts = line.split()
        if len(parts) < 9:
            raise MapFormatError(
                f"{p}:{lineno}: expected 9 fields in a scenario line, got {len(parts)}"
            )
        try:
            sc = Scenario(
                bucket=int(parts[0]),
                map=parts[1],
                width=int(parts[2]),
                height=int(parts[3]),
                start=(int(parts[4]), int(parts[5])),
                goal=(int(parts[6]), int(parts[7])),
                optimal_length=float(parts[8]),
            )
        except ValueError:
            raise MapFormatError(f"{p}:{lineno}: malformed number in scenario line") from None
        out.append(sc)
    if not out:
        raise MapFormatError(f"{p}: no scenario lines found")
    return out


# ----------------------------------------------------------------------- images
def _open_image(path: Path) -> Image.Image:
    try:
        img = Image.open(path)
        img.load()
    except FileNotFoundError:
        raise MapFormatError(f"image not found: {path}") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise MapFormatError(f"cannot read image {path}: {exc}") from None
    return img


def read_image(
    path: str | os.PathLike[str],
    *,
    resolution: float = 1.0,
    origin: tuple[float, float] = (0.0, 0.0),
    threshold: float = 128.0,
) -> GridMap:
    """Read an image: a pixel whose grey value is below ``threshold`` is an obstacle."""
    p = Path(path)
    img = _open_image(p)
    grey = np.asarray(img.convert("L"), dtype=np.float64)
    if not 0 <= threshold <= 256:
        raise MapFormatError(f"image threshold must be within 0..256, got {threshold}")
    return GridMap(grey < threshold, resolution, origin, meta={"source": str(p), "format": "image"})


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
    ext = path.suffix.lower().lstrip(".") or "png"
    fmt = "PPM" if ext in {"pgm", "ppm"} else ext.upper().replace("JPG", "JPEG")
    Image.fromarray(pix, mode="L").save(fh, format=fmt)


# ------------------------------------------------------------------------- npy
def read_npy(path: str | os.PathLike[str], *, resolution: float = 1.0) -> GridMap:
    """Read a 2D ``.npy`` array; non-zero is an obstacle."""
    p = Path(path)
    try:
        arr = np.load(p, allow_pickle=False)
    except FileNotFoundError:
        raise MapFormatError(f"map file not found: {p}") from None
    except (ValueError, OSError, EOFError) as exc:
        raise MapFormatError(f"cannot read {p} as a .npy array: {exc}") from None
    if arr.ndim != 2:
        raise MapFormatError(f"{p}: expected a 2D array, got shape {arr.shape}")
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise MapFormatError(f"{p}: array contains NaN or infinite values")
    if arr.dtype.kind not in "biuf":
        raise MapFormatError(f"{p}: expected a boolean or numeric array, got dtype {arr.dtype}")
    return GridMap(arr != 0, resolution, meta={"source": str(p), "format": "npy"})


def save_npy(grid: GridMap, path: str | os.PathLike[str]) -> None:
    """Write the occupancy as a boolean ``.npy`` array."""
    with atomic_write(path, "wb") as fh:
        np.save(fh, grid.occupancy)


# ------------------------------------------------------------------------- ROS
def _yaml_float(doc: dict[str, Any], key: str, default: float | None, p: Path) -> float:
    if key not in doc:
        if default is None:
            raise MapFormatError(f"{p}: ROS map YAML is missing the required key '{key}'")
        return default
    try:
        v = float(doc[key])
    except (TypeError, ValueError):
        raise MapFormatError(f"{p}: '{key}' must be a number, got {doc[key]!r}") from None
    if not math.isfinite(v):
        raise MapFormatError(f"{p}: '{key}' must be finite, got {v}")
    return v


def read_ros_yaml(path: str | os.PathLike[str]) -> GridMap:
    """Read a ROS map_server YAML file and its image (see the module docstring)."""
    p = Path(path)
    raw = _read_bytes(p)
    try:
        doc = yaml.safe_load(raw.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MapFormatError(f"{p}: not valid YAML ({first})") from None
    if not isinstance(doc, dict) or "image" not in doc:
        raise MapFormatError(f"{p}: ROS map YAML needs an 'image' key")
    res = _yaml_float(doc, "resolution", None, p)
    if res <= 0:
        raise MapFormatError(f"{p}: 'resolution' must be > 0, got {res}")
    origin = doc.get("origin", [0.0, 0.0, 0.0])
    try:
        ox, oy = float(origin[0]), float(origin[1])
    except (TypeError, ValueError, IndexError, KeyError):
        raise MapFormatError(f"{p}: 'origin' must be a list [x, y, yaw], got {origin!r}") from None
    if len(origin) > 2 and float(origin[2]) != 0.0:
        raise MapFormatError(f"{p}: rotated maps (origin yaw != 0) are not supported")
    negate = int(_yaml_float(doc, "negate", 0.0, p))
    occ_t = _yaml_float(doc, "occupied_thresh", 0.65, p)
    free_t = _yaml_float(doc, "free_thresh", 0.196, p)
    mode = str(doc.get("mode", "trinary")).lower()
    if mode not in {"trinary", "scale", "raw"}:
        raise MapFormatError(f"{p}: 'mode' must be trinary, scale or raw, got {mode!r}")
    img_path = _beside(p, doc["image"])
    occ, unknown = _ros_pixels(img_path, mode, negate, occ_t, free_t)
    inflation = _yaml_float(doc, "inflation_m", 0.0, p)
    if inflation < 0:
        raise MapFormatError(f"{p}: 'inflation_m' must be >= 0 metres, got {inflation}")
    obstacles = None
    if "raw_image" in doc:
        raw_occ, raw_unknown = _ros_pixels(
            _beside(p, doc["raw_image"]), mode, negate, occ_t, free_t
        )
        if raw_occ.shape != occ.shape:
            raise MapFormatError(
                f"{p}: 'raw_image' is {raw_occ.shape[1]}x{raw_occ.shape[0]} pixels but "
                f"'image' is {occ.shape[1]}x{occ.shape[0]}; write both from one map"
            )
        obstacles = (raw_occ | raw_unknown) & (occ | unknown)
    crs = None if doc.get("crs") is None else str(doc["crs"])
    ground = None
    if doc.get("ground_model") is not None:
        ground = ground_from_yaml(doc["ground_model"], p, crs)
    meta = {"source": str(p), "format": "ros", "unknown": unknown, "yaml": doc}
    return GridMap(
        occ | unknown,
        res,
        (ox, oy),
        crs,
        meta,
        inflation_m=inflation,
        obstacles=obstacles,
        ground=ground,
    )


def _beside(yaml_path: Path, name: Any) -> Path:
    """An image path of a ROS YAML, relative to the YAML's folder unless absolute."""
    img = Path(str(name))
    return img if img.is_absolute() else yaml_path.parent / img


def _ros_pixels(
    img_path: Path, mode: str, negate: int, occ_t: float, free_t: float
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """The occupied and unknown masks of a ROS map image under the YAML's thresholds."""
    img = _open_image(img_path)
    alpha = None
    if mode == "scale" and img.mode in {"RGBA", "LA"}:
        alpha = np.asarray(img.getchannel("A"))
    grey = np.asarray(img.convert("L"), dtype=np.float64)
    if mode == "raw":
        occ = grey >= 100
        return occ, np.zeros_like(occ)
    prob = grey / 255.0 if negate else (255.0 - grey) / 255.0
    occ = prob > occ_t
    free = prob < free_t
    unknown = ~(occ | free)
    if alpha is not None:
        unknown |= alpha < 255
        occ &= alpha == 255
    return occ, unknown


def ros_yaml_targets(grid: GridMap, path: str | os.PathLike[str]) -> list[Path]:
    """Every file :func:`save_ros_yaml` writes for ``grid`` at ``path`` (the YAML last).

    The PGM; ``<stem>.raw.pgm`` when the map records an inflation and its
    obstacles before it; ``<stem>.ground.asc`` and ``<stem>.ground.prj`` when it
    has a ground model; then the YAML.
    """
    yml = Path(path)
    out = [yml.with_suffix(".pgm")]
    if grid.inflation_m > 0 and grid.obstacles is not None:
        out.append(yml.with_suffix(".raw.pgm"))
    if grid.ground is not None:
        out.append(yml.with_suffix(".ground.asc"))
        if prj_text(grid.ground.crs) is not None:
            out.append(yml.with_suffix(".ground.prj"))
    out.append(yml)
    return out


def stage_ros_yaml(
    grid: GridMap,
    path: str | os.PathLike[str],
    out: OutputSet,
    *,
    unknown: NDArray[np.bool_] | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Stage the files of :func:`save_ros_yaml` in ``out`` (committed by the caller).

    For a caller that writes the map together with other files (a preview, an
    OctoMap) as one :class:`~forestnav.fileio.OutputSet`. Returns the image path.
    """
    yml = Path(path)
    img = yml.with_suffix(".pgm")
    doc: dict[str, Any] = {
        "image": img.name,
        "mode": "trinary",
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin[0]), float(grid.origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    if grid.crs:
        doc["crs"] = grid.crs
    if unknown is None:
        unknown = grid.meta.get("unknown")
    raw_img = None
    if grid.inflation_m > 0:
        doc["inflation_m"] = float(grid.inflation_m)
        if grid.obstacles is not None:
            raw_img = yml.with_suffix(".raw.pgm")
            doc["raw_image"] = raw_img.name
    if extra:
        doc.update(extra)
    if grid.ground is not None:
        asc = yml.with_suffix(".ground.asc")
        doc["ground_model"] = ground_yaml(grid.ground, asc.name)
    with out.open(img) as fh:
        _write_image(fh, grid.occupancy, unknown, img)
    if raw_img is not None:
        with out.open(raw_img) as fh:
            _write_image(fh, grid.raw_occupancy, unknown, raw_img)
    if grid.ground is not None:
        with out.open(asc, "w") as fh:
            write_esri_ascii(grid.ground, fh)
        prj = prj_text(grid.ground.crs)
        if prj is not None:
            with out.open(yml.with_suffix(".ground.prj"), "w") as fh:
                fh.write(prj + "\n")
    with out.open(yml, "w") as fh:
        yaml.safe_dump(doc, fh, sort_keys=False)
    return img


def save_ros_yaml(
    grid: GridMap,
    path: str | os.PathLike[str],
    *,
    unknown: NDArray[np.bool_] | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write a ROS map_server YAML + PGM pair; returns the image path.

    The PGM is written beside the YAML with the same stem (0 = obstacle, 254 =
    free, 205 = unknown); ``crs`` and ``extra`` keys are added to the YAML. A map
    that records an inflation (``grid.inflation_m > 0``) also gets the key
    ``inflation_m`` and, when its obstacles before inflation are known, a second
    image ``<stem>.raw.pgm`` named by the key ``raw_image``, from which
    clearances are measured. A map with a ground model (``grid.ground``) gets
    ``<stem>.ground.asc`` (an ESRI ASCII grid, with the horizontal CRS in
    ``<stem>.ground.prj``) and the key ``ground_model``
    (:func:`forestnav.maps.terrain.ground_yaml`). All files are written
    together or not at all (:func:`ros_yaml_targets` lists them).
    """
    with OutputSet(ros_yaml_targets(grid, path)) as out:
        img = stage_ros_yaml(grid, path, out, unknown=unknown, extra=extra)
        out.commit()
    return img


# --------------------------------------------------------------------- dispatch
_READERS: dict[str, Callable[..., GridMap]] = {
    ".yaml": read_ros_yaml,
    ".yml": read_ros_yaml,
    ".map": read_movingai,
    ".npy": read_npy,
}


def load_map(path: str | os.PathLike[str], **options: Any) -> GridMap:
    """Load a grid map, choosing the reader by extension, else by content.

    Parameters
    ----------
    path
        ``.yaml``/``.yml`` (ROS), ``.map`` (Moving AI), ``.npy``, or an image.
    options
        Passed to the reader (e.g. ``resolution=0.1`` or ``threshold=100`` for images).
    """
    p = Path(path)
    if not p.exists():
        raise MapFormatError(f"map file not found: {p}")
    if p.is_dir():
        raise MapFormatError(f"map path is a folder, not a file: {p}")
    ext = p.suffix.lower()
    if ext in _READERS:
        return _READERS[ext](p, **options)
    if ext in _IMAGE_EXT:
        return read_image(p, **options)
    head = _read_bytes(p)[:16]
    if head.startswith(b"\x93NUMPY"):
        return read_npy(p, **options)
    if head.lower().startswith(b"type "):
        return read_movingai(p, **options)
    if head.startswith((b"\x89PNG", b"P5", b"P2", b"BM", b"\xff\xd8")):
        return read_image(p, **options)
    if head.startswith((b"image:", b"resolution:")):
        return read_ros_yaml(p)
    raise MapFormatError(
        f"cannot tell the map format of {p}: use .yaml (ROS), .map (Moving AI), .npy or an image"
    )


def save_map(grid: GridMap, path: str | os.PathLike[str]) -> None:
    """Save a map, choosing the writer by extension (.yaml, .map, .npy, image)."""
    ext = Path(path).suffix.lower()
    if ext in {".yaml", ".yml"}:
        save_ros_yaml(grid, path)
    elif ext == ".map":
        save_movingai(grid, path)
    elif ext == ".npy":
        save_npy(grid, path)
    elif ext in _IMAGE_EXT:
        save_image(grid, path)
    else:
        raise MapFormatError(
            f"cannot save a map as {ext or 'no extension'}: use .yaml, .map, .npy or .png"
        )
