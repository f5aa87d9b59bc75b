"""Reading and writing grid maps in the formats users already have.

Formats
-------
* ROS map_server: a YAML file (``image``, ``resolution``, ``origin``, ``negate``,
  ``occupied_thresh``, ``free_thresh``, ``mode``) beside a PGM/PNG image, read as
  nav2_map_server's ``map_io`` reads it (rules per mode below); *unknown* cells are
  treated as obstacles and kept in ``GridMap.meta["unknown"]``. Extra keys written
  by forestnav: ``crs``, ``inflation_m`` and ``raw_image`` (the obstacles before
  inflation), ``inflation_rule: cells`` (the margin keeps whole cells clear,
  :mod:`forestnav.maps.morphology`; a map written before it was grown from cell
  centres and, without its ``raw_image``, is trusted only for the margin that
  rule guaranteed, ``inflation_m - sqrt(2) * resolution``), ``ground_model``
  (the terrain under the map, an ESRI ASCII grid beside it:
  :mod:`forestnav.maps.terrain`).
* Moving AI ``.map`` (``type octile / height / width / map`` header): ``.``, ``G``,
  ``S`` passable; ``@``, ``O``, ``T``, ``W`` blocked. Only ``type octile`` (the one
  type the format defines); exactly ``height`` rows of exactly ``width`` characters;
  CRLF, trailing blank lines and spaces after a row tolerated. ``.scen`` scenario
  files via :func:`read_scen` (``version 1``, nine fields a line, cells inside the
  stated map size, a finite optimal length >= 0).
* Images (PNG, PGM/PPM/PBM, BMP, GIF, JPEG, TIFF): the grey value of a pixel,
  ``255 (R + G + B) / (3 maxval)``, below ``threshold`` is an obstacle (dark =
  obstacle); a pixel with alpha below full opacity is unknown (blocked). See
  *Pixels* below for what each image mode means.
* ``.npy``: a 2D array; ``True`` / non-zero is an obstacle.

Pixels
------
Every reader sees a pixel as its *shade* ``s = (R + G + B) / (3 maxval)`` in [0, 1]
(the plain mean of the colour samples, as ROS 1 and nav2 Humble take it; the jazzy
rule of *ROS modes* takes a luma instead) and,
when the image has one, its alpha ``a``; ``maxval`` is the largest sample value, so
16-bit images are scaled, never clipped. Per Pillow mode:

* ``1`` (1-bit): black 0, white 1; ``L``: ``v / 255``; ``I;16`` (and ``I`` from a
  16-bit PNG): ``v / 65535``; ``RGB``: the mean of R, G, B; ``LA``, ``RGBA``: the same
  plus alpha; ``P`` (palette): the palette colours, with alpha when the file marks a
  transparent entry (``PA`` likewise); ``CMYK``, ``YCbCr``: converted to RGB by
  Pillow. Other modes (``F``, 32-bit ``I``, ...) have no defined grey scale and are
  refused.
* Netpbm files are parsed here, not by Pillow: PGM (P2, P5) ``v / maxval``; PPM (P3,
  P6) the mean of R, G, B over maxval; PBM (P1, P4) 1 is black. A header that
  declares more samples than the file holds is refused before anything is
  allocated.

Pillow opens only PNG, BMP, GIF, JPEG and TIFF (its other plugins are no map
formats), the first frame of each. Its decompression-bomb limit is lifted for our
reads: the declared size is checked against the file size (raw and PNG data) and
against :func:`forestnav.limits.check_allocation` before any pixel is decoded.

ROS modes
---------
nav2's map_io turns a pixel into an OccupancyGrid value; forestnav reads 0 as free,
100 as occupied and -1 as unknown (blocked); values 1..99 are blocked as unknown in
scale mode and free in raw mode. nav2 changed the rules in Jazzy, and a map with
alpha reads differently before and after: the *alpha rule* (the YAML key
``alpha_rule``, or the argument of :func:`load_grid` / ``read_ros_yaml``, which wins)
says whose to follow, ``jazzy`` (nav2 Jazzy, Kilted and Rolling; the default; the
names ``kilted`` and ``rolling`` are taken too) or ``humble`` (Humble and Iron;
``iron`` too). The rule used is ``meta["alpha_rule"]``.

``jazzy``: nav2 converts the image to 8-bit grey ``g`` (a grey sample scaled to 8
bits; a colour pixel's Rec. 601 luma as GraphicsMagick computes it,
``(306 R + 601 G + 117 B) / 1024``) and works in single precision:

* ``trinary``: ``p = g / 255`` when ``negate`` else ``1 - g / 255``;
  ``p >= occupied_thresh`` occupied, ``p <= free_thresh`` free (the thresholds
  cast to single precision), else unknown. Every pixel with alpha below 255 is
  unknown.
* ``scale``: as trinary, and a ``p`` between the thresholds gets the cost
  ``round(100 (p - free_thresh) / (occupied_thresh - free_thresh))`` (single
  precision, half away from zero): 0 is free, 100 occupied, any other cost blocked.
  Alpha below 255 is unknown.
* ``raw``: ``g`` is the occupancy itself, 0-100, anything else unknown; ``negate``
  and alpha are ignored.

``humble``: with ``s`` the shade above and ``a`` the alpha (both over maxval), in
double precision:

* ``trinary``: ``s' = (R + G + B + A) / (4 maxval)`` when the image
  has an alpha channel (nav2 averages the alpha in "to preserve existing
  behavior"; so a transparent white pixel has ``p = 0.25``, unknown under the usual
  thresholds), else ``s' = s``. ``p = s'`` when ``negate`` else ``1 - s'``;
  ``p > occupied_thresh`` occupied, ``p < free_thresh`` free, else unknown.
* ``scale``: a pixel with ``a`` below full opacity is unknown; otherwise ``p`` from
  ``s`` (alpha not averaged in) as above, and a ``p`` between the thresholds gets
  nav2's cost ``rint(100 (p - free_thresh) / (occupied_thresh - free_thresh))``: 0
  is free, 100 occupied, any other cost blocked (forestnav has no costs).
* ``raw``: the value ``round(255 s)`` is the occupancy itself; ``negate`` and alpha
  are ignored, as in nav2. 0-99 are free (nav2's costmap default lethal threshold
  is 100), 100 occupied, 101-255 unknown.

The maps forestnav writes (grey 0, 205, 254, no alpha, the default thresholds)
read the same under both rules.

The YAML is checked where nav2 would load nonsense: ``resolution`` within
1e-9..1e9 m and the map's span within 1e9 m; ``origin`` two or three finite numbers
(yaw 0); ``negate`` 0, 1 or a bool; ``0 <= free_thresh < occupied_thresh <= 1``
(nav2's map_saver rule; its loader accepts any numbers); ``image`` a non-empty file
name; ``mode`` trinary, scale or raw (any case).

Errors
------
Every malformed file raises :class:`~forestnav.errors.MapFormatError` (or
:class:`~forestnav.errors.ResourceLimitError` for a size that does not fit in
memory) with a one-line message naming the file, and the line where there is one.

Writers create a temporary file beside the target and rename it into place, so a
failed write never leaves a half-written map.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from forestnav.errors import (
    InvalidParameterError,
    MapFormatError,
)
from forestnav.maps.formats._read import (
    _CLOUD_EXT,
    _CLOUD_KINDS,
    _IMAGE_EXT,
    _IMAGE_KINDS,
    _read_head,
    _short,
    _sniff,
    cloud_not_map,
)
from forestnav.maps.formats.image import SAVE_IMAGE_EXT, read_image, save_image
from forestnav.maps.formats.movingai import Scenario, read_movingai, read_scen, save_movingai
from forestnav.maps.formats.npy import read_npy, save_npy
from forestnav.maps.formats.octomap import read_voxel_octomap
from forestnav.maps.formats.ros import (
    read_ros_yaml,
    ros_yaml_targets,
    save_ros_yaml,
    stage_ros_yaml,
)
from forestnav.maps.formats.voxel import is_voxel_yaml, read_voxel_yaml
from forestnav.maps.grid import GridMap
from forestnav.maps.voxel import VoxelMap

__all__ = [
    "Scenario",
    "is_voxel_map_file",
    "load_grid",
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


# --------------------------------------------------------------------- dispatch
_READERS: dict[str, Callable[..., GridMap]] = {
    "yaml": read_ros_yaml,
    "movingai": read_movingai,
    "npy": read_npy,
    "image": read_image,
}
_OPTIONS = {
    "yaml": ("alpha_rule",),
    "movingai": ("resolution",),
    "npy": ("resolution",),
    "image": ("resolution", "origin", "threshold"),
}
_FORMAT_NAME = {
    "yaml": "ROS map YAML",
    "movingai": "Moving AI maps",
    "npy": ".npy arrays",
    "image": "images",
}
_KIND_BY_EXT = {".yaml": "yaml", ".yml": "yaml", ".map": "movingai", ".npy": "npy"}
_KIND_BY_EXT.update(dict.fromkeys(_IMAGE_EXT, "image"))


def load_map(path: str | os.PathLike[str], **options: Any) -> GridMap | VoxelMap:
    """Load a map: a 3D :class:`~forestnav.maps.voxel.VoxelMap` or a 2D grid map.

    A voxel map YAML (one with a ``voxels`` key) and an OctoMap ``.bt`` give a
    :class:`~forestnav.maps.voxel.VoxelMap` (the ``.bt`` reader takes the options
    ``offset`` and ``unknown``: :func:`~forestnav.maps.formats.octomap.read_voxel_octomap`);
    anything else is a 2D map read by :func:`load_grid`.
    """
    ext = _suffix(path)
    if ext in {".yaml", ".yml", ".bt"}:
        if ext == ".bt":
            bad = sorted(set(options) - {"offset", "unknown"})
            if bad:
                raise InvalidParameterError(
                    f"option {', '.join(map(repr, bad))} does not apply to OctoMap files "
                    f"({path}); options taken: offset, unknown"
                )
            return read_voxel_octomap(Path(path), **options)
        if is_voxel_yaml(Path(path)):
            if options:
                raise InvalidParameterError(
                    f"option {', '.join(map(repr, sorted(options)))} does not apply to voxel "
                    f"map YAML ({path}); options taken: none"
                )
            return read_voxel_yaml(Path(path))
    return load_grid(path, **options)


def is_voxel_map_file(path: str | os.PathLike[str]) -> bool:
    """True when :func:`load_map` reads ``path`` as a voxel map (a ``.bt`` or a voxel YAML)."""
    ext = _suffix(path)
    if ext == ".bt":
        return True
    if ext in {".yaml", ".yml"}:
        return is_voxel_yaml(Path(path))
    return False


def _suffix(path: Any) -> str:
    try:
        return Path(path).suffix.lower()
    except TypeError:
        raise InvalidParameterError(f"a map path must be a file name, got {_short(path)}") from None


def load_grid(path: str | os.PathLike[str], **options: Any) -> GridMap:
    """Load a 2D grid map, choosing the reader by extension, else by content.

    A file whose content is recognisably another format than its extension
    says (a PNG named ``.map``, an ``.npz`` named ``.npy``) is refused with a
    message naming both; a point cloud (LAS/LAZ, PLY, PCD, XYZ by extension or
    content) with one line saying to run ``forestnav ingest`` first.

    Parameters
    ----------
    path
        ``.yaml``/``.yml`` (ROS), ``.map`` (Moving AI), ``.npy``, or an image.
    options
        Passed to the reader: ``resolution`` (Moving AI, ``.npy``, images),
        ``origin`` and ``threshold`` (images), ``alpha_rule`` (ROS YAML:
        ``"jazzy"`` or ``"humble"``, see *ROS modes*). An option the chosen
        reader does not take raises :class:`~forestnav.errors.InvalidParameterError`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.map"
    >>> _ = f.write_text("type octile\\nheight 1\\nwidth 2\\nmap\\n.@\\n")
    >>> load_grid(f, resolution=0.5).resolution
    0.5
    """
    try:
        p = Path(path)
    except TypeError:
        raise InvalidParameterError(f"a map path must be a file name, got {_short(path)}") from None
    ext = p.suffix.lower()
    if ext in _CLOUD_EXT:
        raise cloud_not_map(p)
    if ext == ".scen":
        kind = "scen"
    elif ext in _KIND_BY_EXT:
        kind = _KIND_BY_EXT[ext]
    else:
        head, _ = _read_head(p, 4096)
        sniffed = _sniff(head)
        if sniffed in _CLOUD_KINDS:
            raise cloud_not_map(p)
        kind = "image" if sniffed in _IMAGE_KINDS else str(sniffed)
    if kind == "scen":
        raise MapFormatError(
            f"{p} is a Moving AI .scen scenario file, not a map; pass the map it names "
            "(or run forestnav scen on it)"
        )
    if ext in {".yaml", ".yml", ".bt"}:
        if ext == ".bt" or is_voxel_yaml(p):
            raise MapFormatError(
                f"{p} is a 3D voxel map; this needs a 2D grid map (plan on it with forestnav "
                "plan, or project a band of its layers with VoxelMap.project)"
            )
    if kind not in _READERS:
        raise MapFormatError(
            f"cannot tell the map format of {p}: use .yaml (ROS), .map (Moving AI), .npy or "
            "an image"
        )
    bad = sorted(set(options) - set(_OPTIONS[kind]))
    if bad:
        takes = ", ".join(_OPTIONS[kind]) or "none"
        raise InvalidParameterError(
            f"option {', '.join(map(repr, bad))} does not apply to {_FORMAT_NAME[kind]} "
            f"({p}); options taken: {takes}"
        )
    return _READERS[kind](p, **options)


def save_map(grid: GridMap, path: str | os.PathLike[str]) -> None:
    """Save a map, choosing the writer by extension (.yaml, .map, .npy, image)."""
    ext = Path(path).suffix.lower()
    if ext in {".yaml", ".yml"}:
        save_ros_yaml(grid, path)
    elif ext == ".map":
        save_movingai(grid, path)
    elif ext == ".npy":
        save_npy(grid, path)
    elif ext in SAVE_IMAGE_EXT:
        save_image(grid, path)
    else:
        raise MapFormatError(
            f"cannot save a map as {ext or 'no extension'}: use .yaml, .map, .npy or .png"
        )
