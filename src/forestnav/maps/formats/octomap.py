"""OctoMap binary tree files (``.bt``): the codec, and the tree read as a voxel map.

Written and read without liboctomap (the paper's 3D map).

The format is OctoMap's ``AbstractOccupancyOcTree::writeBinary`` output, as its
readers (``octomap_server``, ``octovis``, ``readBinary``) expect it:

* a text header: the line ``# Octomap OcTree binary file``, comment lines, then
  ``id OcTree``, ``size N`` (every node of the tree, the root included),
  ``res R`` (the leaf edge in metres) and ``data``, one per line;
* the nodes in depth-first order, children in index order, each inner node as two
  bytes that hold two bits per child: children 0-3 in the first byte, 4-7 in the
  second, child ``i`` at bits ``2i`` (low) and ``2i + 1`` (high) of its byte, with
  ``00`` no child (unknown), ``01`` (low bit set) a free leaf, ``10`` (high bit
  set) an occupied leaf and ``11`` an inner node, whose own two bytes follow in the
  depth-first order.

The tree is 16 levels deep. A leaf voxel has the integer key
``floor(coordinate / res) + 32768`` per axis, and the child index of a key at
depth ``d`` (the root's children are at depth 0) is ``bx + 2 by + 4 bz`` with
``b`` the key bits at position ``15 - d``. Like OctoMap's ``writeBinary`` (which
prunes the tree first), eight occupied siblings are written as one occupied leaf
of the parent's size. Only occupied voxels are written; free space stays unknown.

OctoMap addresses voxels with 16-bit keys, so a tree spans only
``+-32768 * size`` metres around its origin: clouds in projected coordinates
(UTM) are exported relative to an ``offset`` that the caller keeps (``.bt``
files cannot store it).

:func:`read_voxel_octomap` reads a tree as a :class:`~forestnav.maps.voxel.VoxelMap`;
:mod:`forestnav.pointcloud.formats.octomap` writes voxels as one and reads its
occupied centres as a point cloud, with this codec.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from forestnav.errors import InvalidParameterError, MapFormatError
from forestnav.limits import MAX_COORDINATE, check_allocation
from forestnav.maps.formats._read import _MIN_RES, _read_bytes
from forestnav.maps.voxel import MAP_BYTES_PER_VOXEL, VoxelMap

__all__ = [
    "DEPTH",
    "HEADER",
    "KEY_OFFSET",
    "decode_bt",
    "decode_bt_leaves",
    "encode_bt",
    "read_voxel_octomap",
]

_OCCUPIED, _FREE, _INNER = 2, 1, 3  # two-bit child codes (high bit, low bit)


DEPTH = 16


KEY_OFFSET = 1 << (DEPTH - 1)  # 32768: the key of coordinate 0


HEADER = "# Octomap OcTree binary file"


_MAX_LEAVES = 50_000_000  # refuse to expand a file into more voxels than this


def _morton(keys: NDArray[np.int64]) -> NDArray[np.int64]:
    """Interleave the 16-bit keys: the 3-bit child index of depth 0 is the top triple."""
    m = np.zeros(len(keys), dtype=np.int64)
    for bit in range(DEPTH - 1, -1, -1):
        idx = ((keys[:, 0] >> bit) & 1) | (((keys[:, 1] >> bit) & 1) << 1)
        idx |= ((keys[:, 2] >> bit) & 1) << 2
        m = (m << 3) | idx
    return m


def encode_bt(keys: NDArray[np.int64], resolution: float) -> bytes:
    """The ``.bt`` bytes of a tree whose occupied leaves are ``keys`` (``(M, 3)``, 0..65535)."""
    k = np.asarray(keys, dtype=np.int64).reshape(-1, 3)
    if len(k) and (k.min() < 0 or k.max() >= 1 << DEPTH):
        raise MapFormatError("OctoMap keys must lie in 0..65535 (16-bit) on every axis")
    codes = np.unique(_morton(k))
    nodes = []  # (first leaf code, depth, byte0, byte1) of every inner node
    size = 1 if len(codes) else 0
    # Level by level: the nodes at `depth` still holding codes are exactly the inner
    # nodes there (the root, and children that were not full a level up), so each is
    # written with the two bytes of its children's codes.
    for depth in range(DEPTH):
        shift = 3 * (DEPTH - depth)
        parents = np.unique(codes >> shift)
        children, cfirst = np.unique(codes >> (shift - 3), return_index=True)
        ccount = np.diff(np.append(cfirst, len(codes)))
        child_full = ccount == 8 ** (DEPTH - depth - 1)  # a leaf (at depth 15: every child)
        size += len(children)
        field = np.where(child_full, _OCCUPIED, _INNER).astype(np.int64) << (2 * (children & 3))
        high = (children & 7) >= 4
        pos = np.searchsorted(parents, children >> 3)
        lo = np.zeros(len(parents), dtype=np.int64)
        hi = np.zeros(len(parents), dtype=np.int64)
        np.bitwise_or.at(lo, pos[~high], field[~high])
        np.bitwise_or.at(hi, pos[high], field[high])
        nodes.append((parents << shift, np.full(len(parents), depth), lo, hi))
        # a full child is a leaf: nothing below it is written
        if child_full.any():
            codes = codes[~np.isin(codes >> (shift - 3), children[child_full])]
        if not len(codes):
            break
    res = float(resolution)
    if not (math.isfinite(res) and res > 0):
        raise MapFormatError(f"OctoMap resolution must be > 0 metres, got {resolution}")
    head = f"{HEADER}\n# written by forestnav\n#\nid OcTree\nsize {size}\nres {res!r}\ndata\n"
    if size == 0:
        return head.encode("ascii")
    start = np.concatenate([n[0] for n in nodes])
    depth_all = np.concatenate([n[1] for n in nodes])
    lo_all = np.concatenate([n[2] for n in nodes])
    hi_all = np.concatenate([n[3] for n in nodes])
    order = np.lexsort((depth_all, start))  # depth-first: by first leaf, ancestors first
    body = np.empty(2 * len(order), dtype=np.uint8)
    body[0::2] = lo_all[order]
    body[1::2] = hi_all[order]
    return head.encode("ascii") + body.tobytes()


def _read_header(data: bytes, path: Path) -> tuple[int, float, int]:
    """``(size, resolution, offset of the node data)``."""
    nl = data.find(b"\n")
    if nl < 0 or not data[:nl].startswith(HEADER.encode()):
        raise MapFormatError(f"{path}: not an OctoMap binary file (first line is not {HEADER!r})")
    pos = nl + 1
    tree_id, size, res = "", -1, math.nan
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise MapFormatError(f"{path}: the OctoMap header has no 'data' line")
        line = data[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if line.startswith("#") or not line:
            continue
        word, _, value = line.partition(" ")
        if word == "data":
            break
        try:
            if word == "id":
                tree_id = value.strip()
            elif word == "size":
                size = int(value)
            elif word == "res":
                res = float(value)
        except ValueError:
            raise MapFormatError(f"{path}: bad OctoMap header line {line!r}") from None
    if tree_id not in {"OcTree", "1"}:
        raise MapFormatError(f"{path}: OctoMap tree type {tree_id!r} is not an OcTree")
    if size < 0 or not (math.isfinite(res) and res > 0):
        raise MapFormatError(f"{path}: the OctoMap header lacks a valid size or resolution")
    if res < _MIN_RES:
        raise MapFormatError(
            f"{path}: OctoMap resolution {res:g} m is below {_MIN_RES:g} m; the header is corrupt"
        )
    if res * KEY_OFFSET > MAX_COORDINATE:
        raise MapFormatError(
            f"{path}: OctoMap resolution {res:g} m puts its voxels beyond +-{MAX_COORDINATE:g} m;"
            " the header is corrupt"
        )
    return size, res, pos


@numba.njit(cache=True, nogil=True)
def _walk(body: NDArray[np.uint8], leaves: NDArray[np.int64]) -> tuple[int, int, int]:
    """Walk the depth-first node stream; return ``(status, nodes, occupied leaves)``.

    ``status`` is 0, or -1 for a truncated stream, -2 for a tree deeper than 16
    levels. When ``leaves`` has room (``(M, 4)``: key x, y, z and depth) the
    occupied leaves are written there; a first call with an empty array counts them.
    """
    stack = np.empty((DEPTH * 8 + 1, 4), np.int64)  # at most 8 pending children per level
    stack[0, 0] = 0
    stack[0, 1] = 0
    stack[0, 2] = 0
    stack[0, 3] = 0
    top = 1
    read = 0
    nodes = 1
    found = 0
    room = leaves.shape[0]
    n_bytes = body.shape[0]
    while top > 0:
        top -= 1
        kx = stack[top, 0]
        ky = stack[top, 1]
        kz = stack[top, 2]
        depth = stack[top, 3]
        if 2 * read + 1 >= n_bytes:
            return -1, nodes, found
        lo = np.int64(body[2 * read])
        hi = np.int64(body[2 * read + 1])
        read += 1
        bit = DEPTH - 1 - depth
        # children in index order; the inner ones are pushed last-first, so that the
        # first is read next (depth-first, children in index order)
        first_inner = top
        for i in range(8):
            code = ((lo if i < 4 else hi) >> (2 * (i & 3))) & 3
            if code == 0:
                continue
            nodes += 1
            cx = kx | ((i & 1) << bit)
            cy = ky | (((i >> 1) & 1) << bit)
            cz = kz | ((i >> 2) << bit)
            if code == 3:
                if depth + 1 >= DEPTH:
                    return -2, nodes, found
                stack[top, 0] = cx
                stack[top, 1] = cy
                stack[top, 2] = cz
                stack[top, 3] = depth + 1
                top += 1
            elif code == 2:
                if found < room:
                    leaves[found, 0] = cx
                    leaves[found, 1] = cy
                    leaves[found, 2] = cz
                    leaves[found, 3] = depth + 1
                found += 1
        # reverse the children just pushed
        a = first_inner
        b = top - 1
        while a < b:
            for k in range(4):
                t = stack[a, k]
                stack[a, k] = stack[b, k]
                stack[b, k] = t
            a += 1
            b -= 1
    return 0, nodes, found


@numba.njit(cache=True, nogil=True)
def _expand(leaves: NDArray[np.int64], total: int) -> NDArray[np.int64]:
    """Every finest voxel of the occupied leaves, block by block (x, then y, then z)."""
    out = np.empty((total, 3), np.int64)
    j = 0
    for m in range(leaves.shape[0]):
        side = np.int64(1) << (DEPTH - leaves[m, 3])
        for a in range(side):
            for b in range(side):
                for c in range(side):
                    out[j, 0] = leaves[m, 0] + a
                    out[j, 1] = leaves[m, 1] + b
                    out[j, 2] = leaves[m, 2] + c
                    j += 1
    return out


def decode_bt(data: bytes, path: Path) -> tuple[NDArray[np.int64], float]:
    """Occupied leaf voxels of a ``.bt`` file: ``(M, 3)`` finest-level keys and the resolution.

    An occupied leaf above the finest level (a pruned block) expands to all its
    voxels. Free leaves are skipped. The node stream is walked by a compiled
    depth-first decoder (:func:`_walk`), twice: once to count and check the tree,
    once to collect its leaves.
    """
    size, res, pos = _read_header(data, path)
    if size == 0:
        return np.zeros((0, 3), dtype=np.int64), res
    body = np.frombuffer(data, dtype=np.uint8, offset=pos)
    status, nodes, found = _walk(body, np.empty((0, 4), np.int64))
    if status == -1:
        raise MapFormatError(f"{path}: the OctoMap data is truncated")
    if status == -2:
        raise MapFormatError(f"{path}: the OctoMap tree is deeper than 16 levels")
    if nodes != size:
        raise MapFormatError(f"{path}: the OctoMap holds {nodes} nodes, its header says {size}")
    leaves = np.empty((found, 4), np.int64)
    _walk(body, leaves)
    total = float((8.0 ** (DEPTH - leaves[:, 3].astype(np.float64))).sum()) if found else 0.0
    if total > _MAX_LEAVES:
        raise MapFormatError(
            f"{path}: the OctoMap expands to {total:.3g} voxels at its resolution, more than "
            f"{_MAX_LEAVES}; coarsen it (octomap's pruning at a larger resolution) first"
        )
    check_allocation(
        total * 48.0, f"the {total:.3g} voxels of {path.name}", hint="coarsen the OctoMap first"
    )
    return _expand(leaves, int(total)), res


def decode_bt_leaves(data: bytes, path: Path) -> tuple[NDArray[np.int64], NDArray[np.int64], float]:
    """``(occupied keys, free keys, resolution)`` of a ``.bt`` file, every leaf at the finest level.

    Pruned blocks (occupied or free) expand to all their voxels, as in :func:`decode_bt`.
    """
    occ_keys, res = decode_bt(data, path)
    # the same stream with the free (01) and occupied (10) child codes swapped: its
    # "occupied" leaves are the free ones, walked by the same decoder
    nl = data.find(b"\ndata\n")
    free_keys = np.zeros((0, 3), np.int64)
    if nl >= 0:
        cut = nl + len(b"\ndata\n")
        body = np.frombuffer(data, np.uint8, offset=cut)
        free_keys, _ = decode_bt(data[:cut] + _SWAP[body].tobytes(), path)
    return occ_keys, free_keys, res


def read_voxel_octomap(
    path: str | os.PathLike[str],
    *,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    unknown: str = "auto",
) -> VoxelMap:
    """Read an OctoMap binary tree (``.bt``) as a voxel map over its leaves' bounding box.

    Occupied leaves are blocked. Voxels without a leaf are unknown: with
    ``unknown="blocked"`` they are blocked, with ``"free"`` free; ``"auto"`` (the
    default) blocks them when the tree records free space (free leaves), and
    otherwise frees them, because a tree of occupied leaves only (what
    ``forestnav ingest --octomap`` and most exporters write) cannot tell unknown
    space from free space, and blocking it would leave nothing to plan in
    (``meta["unknown_policy"]`` says which was used). ``offset`` is added to the
    tree's coordinates (the ``octomap_offset_m`` of the ingest YAML). z is the
    tree's z: height above ground for a tree written by ``forestnav ingest``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.bt"
    >>> keys = np.array([[0, 0, 0], [3, 1, 2]]) + KEY_OFFSET
    >>> _ = f.write_bytes(encode_bt(keys, 0.5))
    >>> vm = read_voxel_octomap(f)
    >>> vm.size, vm.origin, int(vm.occupancy.sum()), vm.meta["unknown_policy"]
    ((4, 2, 3), (0.0, 0.0, 0.0), 2, 'free')
    """
    p = Path(path)
    if unknown not in ("auto", "blocked", "free"):
        raise InvalidParameterError(f"unknown must be auto, blocked or free, got {unknown!r}")
    o = tuple(float(v) for v in offset)
    if len(o) != 3 or not all(math.isfinite(v) for v in o):
        raise InvalidParameterError(f"offset must be three finite numbers, got {offset!r}")
    data = _read_bytes(p, what="OctoMap file")
    occ_keys, free_keys, res = decode_bt_leaves(data, p)
    if len(occ_keys) == 0 and len(free_keys) == 0:
        raise MapFormatError(f"{p}: the OctoMap has no leaves")
    both = np.vstack([occ_keys, free_keys])
    lo = both.min(axis=0)
    hi = both.max(axis=0)
    nx, ny, nz = (int(v) for v in hi - lo + 1)
    check_allocation(
        float(nx) * ny * nz * (MAP_BYTES_PER_VOXEL + 1.0),
        f"the {nx}x{ny}x{nz} voxels of {p.name}",
        hint="coarsen the OctoMap first",
    )
    policy = unknown if unknown != "auto" else ("blocked" if len(free_keys) else "free")
    fill = policy == "blocked"
    occ = np.full((nz, ny, nx), fill, dtype=bool)
    if len(free_keys):
        k = free_keys - lo
        occ[k[:, 2], ny - 1 - k[:, 1], k[:, 0]] = False
    unknown_mask = occ.copy() if fill else None
    k = occ_keys - lo
    occ[k[:, 2], ny - 1 - k[:, 1], k[:, 0]] = True
    if unknown_mask is not None:
        unknown_mask[k[:, 2], ny - 1 - k[:, 1], k[:, 0]] = False
    origin = tuple(float((lo[i] - KEY_OFFSET) * res + o[i]) for i in range(3))
    meta: dict[str, Any] = {
        "source": str(p),
        "format": "octomap",
        "unknown_policy": policy,
        "z_frame": "octomap",
    }
    if unknown_mask is not None:
        meta["unknown"] = unknown_mask
    return VoxelMap(occ, float(res), (origin[0], origin[1], origin[2]), None, meta)


def _swap_table() -> NDArray[np.uint8]:
    """Byte table swapping the two-bit child codes 01 (free) and 10 (occupied)."""
    table = np.empty(256, np.uint8)
    for b in range(256):
        out = 0
        for i in range(4):
            c = (b >> (2 * i)) & 3
            c = {1: 2, 2: 1}.get(c, c)
            out |= c << (2 * i)
        table[b] = out
    return table


_SWAP = _swap_table()
