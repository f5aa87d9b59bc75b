"""ROS map_server maps: a YAML file beside a PGM/PNG image (nav2's ``map_io`` rules).

The YAML (``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
``free_thresh``, ``mode``) is read as nav2_map_server reads it; the rules per mode
are in :mod:`forestnav.maps.io` (*ROS modes*). nav2 changed them in Jazzy: the
``alpha_rule`` (:data:`ALPHA_RULES`, the YAML key or the reader's argument) says
whose to follow, ``jazzy`` (Jazzy, Kilted, Rolling: any pixel with alpha below
255 is unknown; the default) or ``humble`` (Humble, Iron: alpha averaged into
the grey in trinary mode). forestnav also writes and reads ``crs``,
``inflation_m``, ``raw_image``, ``inflation_rule`` and ``ground_model``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from forestnav.errors import (
    InvalidParameterError,
    MapFormatError,
)
from forestnav.fileio import OutputSet
from forestnav.maps.formats._read import (
    _MAX_RES,
    _MIN_RES,
    _YAML_MAX_BYTES,
    _beside,
    _check_extent,
    _number,
    _read_bytes,
    _refuse_other_format,
    _short,
    parse_yaml,
)
from forestnav.maps.formats.image import _Pixels, _read_pixels, _write_image
from forestnav.maps.grid import GridMap
from forestnav.maps.terrain import ground_files, ground_from_yaml, stage_ground

#: the YAML key ``inflation_rule`` of a map whose inflation keeps whole cells clear
INFLATION_RULE = "cells"

#: nav2 release -> the pixel rules of its map_io that forestnav follows (``alpha_rule``)
ALPHA_RULES = {
    "humble": "humble",
    "iron": "humble",
    "jazzy": "jazzy",
    "kilted": "jazzy",
    "rolling": "jazzy",
}

#: the rule of current nav2 (Jazzy and later), taken when neither the YAML nor the caller names one
DEFAULT_ALPHA_RULE = "jazzy"


def check_alpha_rule(value: Any, where: str = "alpha_rule") -> str:
    """``value`` as a rule name of :data:`ALPHA_RULES` (``humble`` or ``jazzy``), else raise.

    Raises :class:`~forestnav.errors.InvalidParameterError` naming ``where``.
    """
    name = value.strip().lower() if isinstance(value, str) else None
    if name not in ALPHA_RULES:
        raise InvalidParameterError(
            f"{where} must be one of {', '.join(ALPHA_RULES)} (the nav2 release whose map "
            f"loader to follow), got {_short(value)}"
        )
    return ALPHA_RULES[name]


def _yaml_float(doc: dict[str, Any], key: str, default: float | None, p: Path) -> float:
    if key not in doc:
        if default is None:
            raise MapFormatError(f"{p}: ROS map YAML is missing the required key '{key}'")
        return default
    return _number(doc[key], f"'{key}'", p)


def _yaml_origin(doc: dict[str, Any], p: Path) -> tuple[float, float]:
    """``origin: [x, y, yaw]`` (``[x, y]`` accepted); yaw must be 0. Without it a map in
    its own frame starts at 0, 0; a map that names a CRS is refused: 0, 0 of a projected
    CRS is a real place, and its missions would fly there."""
    if "origin" not in doc and doc.get("crs") is not None:
        raise MapFormatError(
            f"{p}: the map names a CRS ({_short(doc.get('crs'))}) but has no 'origin', so it "
            "cannot be placed on the globe; add origin: [x, y, 0], the lower-left corner in "
            "that CRS"
        )
    origin = doc.get("origin", [0.0, 0.0, 0.0])
    if not isinstance(origin, list | tuple) or len(origin) not in (2, 3):
        raise MapFormatError(f"{p}: 'origin' must be a list [x, y, yaw], got {_short(origin)}")
    try:
        vals = [_number(v, "'origin'", p) for v in origin]
    except MapFormatError as exc:
        if "finite" in str(exc):
            raise
        raise MapFormatError(
            f"{p}: 'origin' must be a list [x, y, yaw] of numbers, got {_short(origin)}"
        ) from None
    if len(vals) == 3 and vals[2] != 0.0:
        raise MapFormatError(f"{p}: rotated maps (origin yaw != 0) are not supported")
    if max(abs(vals[0]), abs(vals[1])) > _MAX_RES:
        raise MapFormatError(
            f"{p}: 'origin' must lie within +-{_MAX_RES:g} m, got {_short(origin)}"
        )
    return vals[0], vals[1]


def _yaml_negate(doc: dict[str, Any], p: Path) -> int:
    """``negate``: 0 or 1, or a YAML bool (nav2 reads an int, else a bool)."""
    v = doc.get("negate", 0)
    if isinstance(v, str) and v.strip() in ("0", "1"):
        v = int(v)
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int) and v in (0, 1):
        return v
    raise MapFormatError(f"{p}: 'negate' must be 0 or 1 (or true/false), got {_short(v)}")


def _yaml_mode(doc: dict[str, Any], p: Path) -> str:
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in {"trinary", "scale", "raw"}:
        raise MapFormatError(f"{p}: 'mode' must be trinary, scale or raw, got {_short(mode)}")
    return mode.lower()


def _yaml_thresholds(doc: dict[str, Any], p: Path) -> tuple[float, float]:
    """``(occupied_thresh, free_thresh)`` with ``0 <= free < occupied <= 1``.

    nav2's map_server loads any two numbers; its map_saver refuses thresholds
    outside this rule, and outside it a map reads as all blocked or all free.
    """
    occ_t = _yaml_float(doc, "occupied_thresh", 0.65, p)
    free_t = _yaml_float(doc, "free_thresh", 0.196, p)
    if not 0.0 <= free_t < occ_t <= 1.0:
        raise MapFormatError(
            f"{p}: 'occupied_thresh' and 'free_thresh' must satisfy "
            f"0 <= free_thresh < occupied_thresh <= 1, got occupied_thresh={occ_t:g}, "
            f"free_thresh={free_t:g}"
        )
    return occ_t, free_t


def _yaml_image(doc: dict[str, Any], key: str, p: Path) -> Path:
    """The image file a key names, relative to the YAML's folder unless absolute."""
    name = doc[key]
    if not isinstance(name, str):
        raise MapFormatError(f"{p}: '{key}' must be a file name, got {_short(name)}")
    if "\x00" in name:
        raise MapFormatError(f"{p}: '{key}' must be a file name without NUL bytes")
    if not name.strip():
        raise MapFormatError(f"{p}: '{key}' is empty; name the map image")
    return _beside(p, name, key)


def read_ros_yaml(path: str | os.PathLike[str], *, alpha_rule: str | None = None) -> GridMap:
    """Read a ROS map_server YAML file and its image (see the module docstring).

    ``alpha_rule`` (``"jazzy"`` or ``"humble"``, or a release of :data:`ALPHA_RULES`)
    reads the image as that nav2 release does; without it the YAML's key
    ``alpha_rule`` decides, else :data:`DEFAULT_ALPHA_RULE`. The rule used is
    ``meta["alpha_rule"]``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "m.pgm").write_bytes(b"P2 3 1 255 0 205 254\\n")
    >>> _ = (d / "m.yaml").write_text("image: m.pgm\\nresolution: 0.5\\norigin: [1, 2, 0]\\n")
    >>> g = read_ros_yaml(d / "m.yaml")
    >>> g.occupancy.tolist(), g.meta["unknown"].tolist(), g.origin
    ([[True, True, False]], [[False, True, False]], (1.0, 2.0))
    """
    p = Path(path)
    raw = _read_bytes(p, what="ROS map YAML")
    if len(raw) > _YAML_MAX_BYTES:
        raise MapFormatError(f"{p}: a ROS map YAML larger than 1 MiB is not a map description")
    _refuse_other_format(p, raw, "yaml")
    doc = parse_yaml(raw, p)
    if not isinstance(doc, dict):
        raise MapFormatError(
            f"{p}: a ROS map YAML is a mapping of keys (image, resolution, origin, ...), "
            f"got a {type(doc).__name__}"
        )
    if "image" not in doc:
        raise MapFormatError(f"{p}: ROS map YAML needs an 'image' key")
    res = _yaml_float(doc, "resolution", None, p)
    if not _MIN_RES <= res <= _MAX_RES:
        raise MapFormatError(
            f"{p}: 'resolution' must be between {_MIN_RES:g} and {_MAX_RES:g} metres per "
            f"cell, got {res:g}"
        )
    ox, oy = _yaml_origin(doc, p)
    negate = _yaml_negate(doc, p)
    occ_t, free_t = _yaml_thresholds(doc, p)
    mode = _yaml_mode(doc, p)
    rule = _yaml_alpha_rule(doc, p, alpha_rule)
    img_path = _yaml_image(doc, "image", p)
    occ, unknown = _ros_pixels(img_path, mode, negate, occ_t, free_t, rule)
    _check_extent(p, res, occ.shape)
    inflation = _yaml_float(doc, "inflation_m", 0.0, p)
    if inflation < 0:
        raise MapFormatError(f"{p}: 'inflation_m' must be >= 0 metres, got {inflation}")
    obstacles = None
    if "raw_image" in doc:
        raw_occ, raw_unknown = _ros_pixels(
            _yaml_image(doc, "raw_image", p), mode, negate, occ_t, free_t, rule
        )
        if raw_occ.shape != occ.shape:
            raise MapFormatError(
                f"{p}: 'raw_image' is {raw_occ.shape[1]}x{raw_occ.shape[0]} pixels but "
                f"'image' is {occ.shape[1]}x{occ.shape[0]}; write both from one map"
            )
        obstacles = (raw_occ | raw_unknown) & (occ | unknown)
    elif inflation > 0 and doc.get("inflation_rule") != INFLATION_RULE:
        # grown from cell centres by an earlier version: a free cell's points keep
        # only inflation_m - sqrt(2) * resolution from the obstacles' points
        inflation = max(0.0, inflation - math.sqrt(2.0) * res)
    crs = doc.get("crs")
    if crs is not None and not isinstance(crs, str):
        raise MapFormatError(f"{p}: 'crs' must be a string such as EPSG:32617, got {_short(crs)}")
    ground = None
    if doc.get("ground_model") is not None:
        ground = ground_from_yaml(doc["ground_model"], p, crs)
    meta = {"source": str(p), "format": "ros", "unknown": unknown, "yaml": doc, "alpha_rule": rule}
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


def _yaml_alpha_rule(doc: dict[str, Any], p: Path, given: str | None) -> str:
    """The caller's rule, else the YAML's ``alpha_rule``, else :data:`DEFAULT_ALPHA_RULE`."""
    if given is not None:
        return check_alpha_rule(given)
    if "alpha_rule" not in doc:
        return DEFAULT_ALPHA_RULE
    try:
        return check_alpha_rule(doc["alpha_rule"], "'alpha_rule'")
    except InvalidParameterError as exc:
        raise MapFormatError(f"{p}: {exc}") from None


def _ros_pixels(
    img_path: Path, mode: str, negate: int, occ_t: float, free_t: float, rule: str
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """The occupied and unknown masks of a ROS map image, read as nav2's map_io reads it."""
    px = _read_pixels(img_path)
    if rule == "jazzy":
        return _jazzy_cells(px, mode, negate, occ_t, free_t)
    return _humble_cells(px, mode, negate, occ_t, free_t)


def _humble_cells(
    px: _Pixels, mode: str, negate: int, occ_t: float, free_t: float
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """nav2 Humble and Iron: a double shade, strict thresholds, alpha averaged in (trinary)."""
    if mode == "trinary" and px.alpha is not None:
        # Humble (like ROS 1 map_server) averages the alpha in with R, G, B in trinary mode
        shade = (px.total + px.alpha) / (4.0 * px.maxval)
    else:
        shade = px.shade
    if mode == "raw":
        # the value round(255 shade) is the occupancy itself (negate ignored, as in nav2)
        value = np.floor(shade * 255.0 + 0.5)
        return value == 100, value > 100
    prob = shade if negate else np.subtract(1.0, shade, out=shade)
    occ = prob > occ_t
    free = prob < free_t
    if mode == "scale":
        # nav2 grades the band between the thresholds as rint(100 (p - free) / (occ - free));
        # a grade of 0 is free and 100 occupied in its OccupancyGrid, anything else is a cost
        band = ~(occ | free)
        grade = np.rint((prob[band] - free_t) / (occ_t - free_t) * 100.0)
        free[band] = grade == 0
        occ[band] = grade == 100
    unknown = ~(occ | free)
    if mode == "scale":
        transparent = px.transparent
        unknown |= transparent
        occ &= ~transparent
    return occ, unknown


def _jazzy_cells(
    px: _Pixels, mode: str, negate: int, occ_t: float, free_t: float
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """nav2 Jazzy, Kilted, Rolling: 8-bit grey in float32, closed thresholds, alpha < 255 unknown.

    nav2 converts the image to 8-bit grey (:attr:`_Pixels.grey8`), divides by 255
    in single precision and compares with the thresholds cast to single
    precision: ``p >= occupied_thresh`` occupied, ``p <= free_thresh`` free. Scale
    mode grades the rest as ``round(100 (p - free) / (occ - free))`` in single
    precision, rounded half away from zero. In trinary and scale mode every pixel
    with alpha below 255 is unknown; raw mode takes the grey as the value (0..100,
    anything else unknown) and ignores negate and alpha.
    """
    grey = px.grey8
    if mode == "raw":  # nav2 casts the grey to int8: 128..255 wrap below 0, unknown too
        return grey == 100, grey > 100
    f32 = np.float32
    prob = grey.astype(f32) / f32(255.0)
    if not negate:
        prob = f32(1.0) - prob
    occ_f, free_f = f32(occ_t), f32(free_t)
    free = prob <= free_f
    occ = (prob >= occ_f) & ~free  # nav2 applies the free cells last
    if mode == "scale":
        band = (prob > free_f) & (prob < occ_f)
        scaled = (prob[band] - free_f) / (occ_f - free_f) * f32(100.0)
        whole = np.trunc(scaled)
        grade = whole + (scaled - whole >= f32(0.5))  # std::round: half away from zero
        free[band] = grade == 0
        occ[band] = grade == 100
    unknown = ~(occ | free)
    if px.alpha is not None:
        transparent = px.transparent
        unknown |= transparent
        occ &= ~transparent
    return occ, unknown


def ros_yaml_targets(grid: GridMap, path: str | os.PathLike[str]) -> list[Path]:
    """Every file :func:`save_ros_yaml` writes for ``grid`` at ``path`` (the YAML last).

    The PGM; ``<stem>.raw.pgm`` when the map records an inflation and its
    obstacles before it; the ground model's files when it has one
    (:func:`~forestnav.maps.terrain.ground_files`: ``<stem>.ground.asc``, its gap
    grid ``<stem>.ground.gap.asc`` and ``<stem>.ground.prj``); then the YAML.
    """
    yml = Path(path)
    out = [yml.with_suffix(".pgm")]
    if grid.inflation_m > 0 and grid.obstacles is not None:
        out.append(yml.with_suffix(".raw.pgm"))
    if grid.ground is not None:
        out.extend(ground_files(grid.ground, yml))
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
        doc["inflation_rule"] = INFLATION_RULE
        if grid.obstacles is not None:
            raw_img = yml.with_suffix(".raw.pgm")
            doc["raw_image"] = raw_img.name
    if extra:
        doc.update(extra)
    with out.open(img) as fh:
        _write_image(fh, grid.occupancy, unknown, img)
    if raw_img is not None:
        with out.open(raw_img) as fh:
            _write_image(fh, grid.raw_occupancy, unknown, raw_img)
    if grid.ground is not None:
        doc["ground_model"] = stage_ground(grid.ground, yml, out)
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
    ``<stem>.ground.prj`` and the gaps in ``<stem>.ground.gap.asc``) and the key
    ``ground_model``
    (:func:`forestnav.maps.terrain.ground_yaml`). All files are written
    together or not at all (:func:`ros_yaml_targets` lists them).
    """
    with OutputSet(ros_yaml_targets(grid, path)) as out:
        img = stage_ros_yaml(grid, path, out, unknown=unknown, extra=extra)
        out.commit()
    return img
