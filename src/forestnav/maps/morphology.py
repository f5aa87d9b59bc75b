"""Growing obstacles on grids of any dimension: the clearance margin, and the centre disk.

Two rules, for two jobs:

* :func:`grow` is the **clearance margin** of the project (the planners'
  ``clearance_m``, ``forestnav ingest --inflate``): every point of an
  obstacle cell (its closed square in 2D, its cube in 3D) may be a trunk, and a
  vehicle anywhere in a free cell must keep the margin from all of them. So a
  cell is blocked when its closed square comes *closer* than the radius to the
  closed square of an obstacle cell. For cells whose centres differ by the
  integer offset ``d``, that distance is ``sqrt(sum(max(|d_i| - 1, 0)^2))``:
  every point of a free cell then keeps the margin from every point of every
  obstacle cell, and every motion the line walker passes (it touches only free
  cells) keeps it too::

      obstacle      margin, r = 1.2 cells
      . . . . . . .        . . . . . . .
      . . . . . . .        . . # # # . .
      . . . . . . .        . # # # # # .
      . . . # . . .        . # # # # # .
      . . . . . . .        . # # # # # .
      . . . . . . .        . . # # # . .

  A distance of exactly the radius is allowed (rounding within a relative
  ``1e-9``). The set is the dilation by the 3x3 (3x3x3) box followed by the
  dilation by the open disk (ball) of the radius on cell centres, because
  ``max(|d| - 1, 0)`` is the distance from ``d`` to the nearest of ``-1, 0, 1``:
  so above a few cells it costs one Euclidean distance transform of the
  box-dilated obstacles, whatever the radius.

* :func:`dilate` is the plain morphological dilation by the disk (ball) of
  cell *centres* within the radius, for the closing of sparse returns in
  :mod:`forestnav.pointcloud.raster`, which joins fragments and keeps no margin.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forestnav.limits import check_allocation

__all__ = ["ball", "dilate", "grow", "grow_element"]

#: largest radius (cells) dilated with a structuring element; above it a distance
#: transform is cheaper (2D; in 3D a third of it)
_ELEMENT_MAX_CELLS = 8.0
#: peak bytes per cell of scipy's distance transform (float64 distances, int features)
EDT_BYTES_PER_CELL = 32.0
#: relative slack of the strict test ``distance < radius``: a distance equal to the
#: radius up to rounding is allowed
_REL = 1e-9


def ball(radius_cells: float, ndim: int = 2) -> NDArray[np.bool_]:
    """Offsets whose length is at most ``radius_cells`` (a disk in 2D, a ball in 3D).

    >>> ball(1.0).astype(int).tolist()
    [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    """
    r = int(np.floor(radius_cells + 1e-9))
    grids = np.mgrid[tuple(slice(-r, r + 1) for _ in range(ndim))]
    return np.asarray((grids**2).sum(axis=0) <= radius_cells * radius_cells + 1e-9)


def grow_element(radius_cells: float, ndim: int = 2) -> NDArray[np.bool_]:
    """The structuring element of :func:`grow`: offsets ``d`` whose cells come closer than r.

    ``sum(max(|d_i| - 1, 0)^2) < r^2``: the closed cells at offset ``d`` are
    nearer than ``radius_cells`` to each other. Empty (all False) for ``r <= 0``.

    >>> int(grow_element(1.0).sum()), grow_element(1.2).astype(int).tolist()
    (9, [[0, 1, 1, 1, 0], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [0, 1, 1, 1, 0]])
    """
    r = float(radius_cells)
    n = int(np.ceil(r)) if r > 0 else 0  # |d_i| - 1 < r
    grids = np.mgrid[tuple(slice(-n, n + 1) for _ in range(ndim))]
    gap = np.maximum(np.abs(grids) - 1, 0)
    return np.asarray((gap**2).sum(axis=0) < r * r * (1.0 - _REL))


def grow(occupancy: ArrayLike, radius_cells: float, *, what: str = "") -> NDArray[np.bool_]:
    """Cells whose closed square (cube) comes closer than ``radius_cells`` to a ``True`` cell's.

    The clearance margin (module docstring): the result holds the ``True`` cells
    and every cell within the margin; a new read-only array. ``radius_cells <= 0``
    adds nothing.

    Parameters
    ----------
    occupancy
        Boolean grid, 2D or 3D.
    radius_cells
        The margin in cells (metres divided by the cell size).
    what
        What is being grown, for the memory check's message.

    Examples
    --------
    >>> occ = np.zeros((7, 7), bool); occ[3, 3] = True
    >>> int(grow(occ, 0.01).sum()), int(grow(occ, 1.0).sum()), int(grow(occ, 1.2).sum())
    (9, 9, 21)
    >>> from scipy import ndimage
    >>> big = np.zeros((40, 40), bool); big[20, 20] = True
    >>> bool((grow(big, 9.5) == ndimage.binary_dilation(big, grow_element(9.5))).all())
    True
    """
    occ = np.asarray(occupancy, dtype=bool)
    r = float(radius_cells)
    if not r > 0 or not occ.any():
        out = occ.copy()
    elif r <= _ELEMENT_MAX_CELLS / (1.0 if occ.ndim <= 2 else 3.0):
        from scipy import ndimage  # scipy.ndimage costs 0.2 s to import: only when used

        out = ndimage.binary_dilation(occ, structure=grow_element(r, occ.ndim))
    else:
        from scipy import ndimage

        shape = "x".join(str(s) for s in occ.shape[::-1])
        check_allocation(
            EDT_BYTES_PER_CELL * occ.size,
            what or f"growing the obstacles of the {shape} map by {r:g} cells",
            hint="use a smaller clearance or a coarser map",
        )
        box = ndimage.binary_dilation(occ, structure=np.ones((3,) * occ.ndim, bool))
        # squared distance between centres is an integer: compare it exactly
        d2 = np.rint(np.square(ndimage.distance_transform_edt(~box)))
        out = d2 < r * r * (1.0 - _REL)
    out = np.ascontiguousarray(out, dtype=bool)
    out.setflags(write=False)
    return out


def dilate(occupancy: ArrayLike, radius_cells: float) -> NDArray[np.bool_]:
    """Cells whose centre lies within ``radius_cells`` of the centre of a ``True`` cell.

    The binary dilation with :func:`ball` (any dimension); above a radius of a
    few cells it is computed from a Euclidean distance transform, whose cost does
    not grow with the radius. Not a clearance (see :func:`grow`): the closing of
    sparse returns uses it. The result is a new read-only array.

    Examples
    --------
    >>> occ = np.zeros((7, 7), bool); occ[3, 3] = True
    >>> from scipy import ndimage
    >>> bool((dilate(occ, 2.5) == ndimage.binary_dilation(occ, structure=ball(2.5))).all())
    True
    """
    from scipy import ndimage

    occ = np.asarray(occupancy, dtype=bool)
    r = float(radius_cells)
    if r < 1.0 or not occ.any():
        out = occ.copy()
    elif r <= _ELEMENT_MAX_CELLS / (1.0 if occ.ndim <= 2 else 2.67):
        out = ndimage.binary_dilation(occ, structure=ball(r, occ.ndim))
    else:
        shape = "x".join(str(s) for s in occ.shape[::-1])
        check_allocation(
            EDT_BYTES_PER_CELL * occ.size,
            f"dilating the {shape} map by {r:g} cells",
            hint="use a smaller radius or a coarser map",
        )
        # squared distance to the nearest True centre is an integer
        d = ndimage.distance_transform_edt(~occ)
        out = np.rint(np.square(d)) <= r * r + 1e-9
    out = np.ascontiguousarray(out, dtype=bool)
    out.setflags(write=False)
    return out
