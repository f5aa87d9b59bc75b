"""Helpers shared by the point-cloud readers: file checks, one-line errors, attribute columns."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from forestnav.errors import PointCloudError
from forestnav.limits import check_allocation
from forestnav.pointcloud.cloud import PointCloud

_INTENSITY_NAMES = ("intensity", "scalar_intensity", "i")
_CLASS_NAMES = ("classification", "class", "scalar_classification", "label", "classes")


def _open_error(path: Path, exc: OSError) -> PointCloudError:
    if isinstance(exc, FileNotFoundError):
        return PointCloudError(f"point cloud file not found: {path}")
    if isinstance(exc, IsADirectoryError):
        return PointCloudError(f"point cloud path is a folder, not a file: {path}")
    return PointCloudError(f"cannot read point cloud {path}: {exc.strerror or exc}")


def _check_file(path: Path) -> None:
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise _open_error(path, exc) from None
    if path.is_dir():
        raise PointCloudError(f"point cloud path is a folder, not a file: {path}")
    if size == 0:
        raise PointCloudError(f"point cloud file is empty (0 bytes): {path}")


def _check_count(value: str, what: str, path: Path, *, minimum: int = 0) -> int:
    """A header count as an int ``>= minimum``, or a one-line error naming it."""
    try:
        n = int(value)
    except ValueError:
        raise PointCloudError(f"{path}: {what} must be an integer, got {value!r}") from None
    if n < minimum:
        raise PointCloudError(
            f"{path}: {what} must be >= {minimum}, got {n}; the header is corrupt"
        )
    return n


def _read_bytes(path: Path) -> bytes:
    _check_file(path)

    check_allocation(
        float(path.stat().st_size) * 3,
        f"reading the {path.stat().st_size}-byte cloud {path.name} (and decoding it)",
        hint="crop or subsample the cloud first",
    )
    try:
        return path.read_bytes()
    except OSError as exc:
        raise _open_error(path, exc) from None


def _no_points(path: Path) -> PointCloudError:
    return PointCloudError(f"point cloud has no points: {path}")


def _from_columns(cols: dict[str, NDArray[Any]], p: Path, crs: str | None = None) -> PointCloud:
    # a signalling NaN in a float32 file raises the "invalid" flag when widened; the
    # cloud refuses non-finite coordinates anyway, with a one-line error
    with np.errstate(invalid="ignore", over="ignore"):
        xyz = np.column_stack([np.asarray(cols[k], dtype=np.float64) for k in ("x", "y", "z")])
    inten = next((cols[k] for k in _INTENSITY_NAMES if k in cols), None)
    cls_col = next((cols[k] for k in _CLASS_NAMES if k in cols), None)
    cls = None
    if cls_col is not None:
        c = np.asarray(cls_col)
        with np.errstate(invalid="ignore", over="ignore"):
            if c.dtype.kind == "f":
                c = np.where(np.isfinite(c), c, 0)
            cls = np.clip(c, 0, 255).astype(np.uint8)
    return PointCloud(xyz, cls, None if inten is None else np.asarray(inten), crs, str(p))
