"""
Frame buffers, the rendered `Frame`, and the anti-aliasing resolve. L2.
"""
from __future__ import annotations

import sys
import threading
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from . import _jitcache
from .vertex import _serial

#: Default background, linear RGBA: a dark slate (sRGB about (63, 66, 72)).
DEFAULT_BACKGROUND = (0.05, 0.055, 0.065, 1.0)


@dataclass(frozen=True)
class Frame:
    """
    A rendered image and its AOVs. Row 0 is the top of the image.

    The arrays are read-only (the renderer reuses their memory once the frame is
    dropped, clearing only what was drawn); ``np.array(frame.rgba)`` gives a copy to edit.

    Attributes
    ----------
    rgba : (h, w, 4) float32
      Linear colour, straight (not premultiplied) alpha.
    depth : (h, w) float32
      View depth: distance from the camera plane along the view direction (-Z of the
      camera), in scene units; +inf where nothing was drawn. With anti-aliasing, the
      nearest sample of the pixel.
    normal : (h, w, 3) float32 or None
      World-space unit shading normal facing the camera (None unless asked for);
      zeros where empty.
    prim_id : (h, w) int32
      ``MeshBatch.prim_id`` of the visible surface, -1 where empty.
    instance_id : (h, w) int32
      Index into the batch's instance stack, -1 where empty.
    albedo : (h, w, 3) float32 or None
      The unlit base colour (a material's diffuseColor, else displayColor), linear (None unless asked for);
      zeros where empty.
    st : (h, w, 2) float32 or None
      The texture coordinates a batch's first texture reads (before UsdTransform2d), else its ``st``
      primvar (None unless asked for); zeros where empty or where a batch has none.
    """

    rgba: np.ndarray
    depth: np.ndarray
    normal: np.ndarray | None
    prim_id: np.ndarray
    instance_id: np.ndarray
    albedo: np.ndarray | None = None
    st: np.ndarray | None = None

    @property
    def width(self) -> int:
        return int(self.rgba.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgba.shape[0])

    @property
    def coverage(self) -> np.ndarray:
        """(h, w) bool: pixels where something was drawn."""
        return self.prim_id >= 0


_POOL = threading.local()
#: frame-buffer sets kept per thread for reuse (two: the caller may still hold the last frame)
POOL_SETS = 2
#: larger sets (4K, heavy supersampling) are not kept
POOL_MAX_BYTES = 128 << 20


class _Set:
    """
    A pooled buffer set: the writable arrays the kernels fill, their read-only twins that
    frames hand out, and which tiles do not hold the clear values (the last frame drew there).
    """

    __slots__ = ("bufs", "ro", "dirty", "bg")

    def __init__(self, bufs):
        self.bufs = bufs
        self.ro = tuple(_frozen_base(b) for b in bufs)
        self.dirty = None  # (ntiles,) bool: tiles not known to be clear (None: no tile size yet)
        self.bg = None

    def free(self) -> bool:
        # frames and any views of their arrays reference the read-only bases: none alive, no one sees a reuse
        return all(sys.getrefcount(b) <= 3 for b in self.ro)


def _frozen_base(a: np.ndarray) -> np.ndarray:
    """A flat read-only alias of `a` over a read-only buffer: its views cannot be made writeable."""
    return np.frombuffer(memoryview(a.reshape(-1)).toreadonly(), a.dtype) if a.size else a.reshape(-1)


def frozen(a: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
    """`a` as a read-only view that cannot be made writeable (through `base`, its `_frozen_base`)."""
    if a.size == 0:
        v = a.view()
        v.flags.writeable = False
        return v
    return (_frozen_base(a) if base is None else base).reshape(a.shape)


def allocate(width: int, height: int, background, want_normal: bool, parallel: bool = True, tile: int = 32):
    """
    Buffers at raster (supersampled) size: zbuf, rgba, normal, prim id, instance id, and which
    `tile` x `tile` tiles still have to be cleared.

    A set that no caller references any more (its Frame was dropped) is reused instead of
    allocating, which spares a page fault per 4 KiB of fresh memory on every frame. Only
    the tiles that the last frame drew into need clearing again (the rest still hold the
    clear values: frames hand the buffers out read-only), and they are cleared late: the
    raster kernel clears a pending tile when it first draws into it (in parallel, and the
    tile is then in cache for its own drawing), and :func:`finish` clears the others.

    Returns
    -------
    zbuf, rgba, nrm, pid, iid : arrays
    pending : (ntiles,) bool
      Tiles (row-major, ``ceil(width / tile)`` per row) that hold stale values: whoever
      writes into tile t first clears it when ``pending[t]`` and resets the flag.
    ro : tuple of 5 arrays
      The read-only bases of the five buffers, for :func:`finish`.
    """
    key = (height, width, bool(want_normal))
    pool = getattr(_POOL, "sets", None)
    if pool is None or pool[0] != key:
        pool = _POOL.sets = (key, [])
    entry = None
    for cand in pool[1]:
        if cand.free():
            entry = cand
            break
    if entry is None:
        bufs = (np.empty((height, width), np.float32), np.empty((height, width, 4), np.float32),
                np.empty((height, width, 3) if want_normal else (0, 0, 3), np.float32),
                np.empty((height, width), np.int32), np.empty((height, width), np.int32))
        entry = _Set(bufs)
        if len(pool[1]) < POOL_SETS and sum(b.nbytes for b in bufs) <= POOL_MAX_BYTES:
            pool[1].append(entry)
    zbuf, rgba, nrm, pid, iid = entry.bufs
    bg = np.asarray(background, dtype=np.float32)
    ntiles = ((width + tile - 1) // tile) * ((height + tile - 1) // tile)
    if entry.dirty is None or entry.dirty.shape != (ntiles,) or entry.bg != bg.tobytes():
        entry.dirty = np.ones(ntiles, np.bool_)  # fresh memory, or cleared to another background
        entry.bg = bg.tobytes()
    return zbuf, rgba, nrm, pid, iid, entry.dirty, entry.ro


def clear_pending(pending: np.ndarray, drawn: np.ndarray, zbuf, rgba, nrm, pid, iid, background,
                  parallel: bool = True, tile: int = 32) -> None:
    """
    After the last draw of a frame: clear the tiles still `pending`, then mark the tiles it
    `drawn` as the ones the next frame must clear (`pending` is `allocate`'s array, updated in place).
    """
    tiles = pending.nonzero()[0].astype(np.int64, copy=False)
    if len(tiles):
        # float64, as the raster kernel clears with it: one compiled `clear_row` (the same float32 values)
        bg = np.asarray(background, dtype=np.float64)
        args = (tiles, tile, zbuf, rgba, nrm, pid, iid, bg)
        if parallel and len(tiles) * tile * tile > (1 << 18) and _jitcache.parallel_ready(clear_tiles, args):
            clear_tiles(*args)
        else:
            _jitcache.call(_clear_tiles_serial, *args)
    np.copyto(pending, drawn)


def release_buffers() -> None:
    """Forget this thread's reusable frame buffers."""
    _POOL.sets = None


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def clear_row(y, x0, x1, zbuf, rgba, nrm, pid, iid, bg):
    """The clear values into row `y`, columns ``x0 .. x1 - 1``."""
    want_n = nrm.shape[0] > 0
    for x in range(x0, x1):
        zbuf[y, x] = np.inf
        rgba[y, x, 0] = bg[0]
        rgba[y, x, 1] = bg[1]
        rgba[y, x, 2] = bg[2]
        rgba[y, x, 3] = bg[3]
        pid[y, x] = -1
        iid[y, x] = -1
        if want_n:
            nrm[y, x, 0] = 0.0
            nrm[y, x, 1] = 0.0
            nrm[y, x, 2] = 0.0


@njit(parallel=True, cache=True)
def clear_tiles(tiles, tile, zbuf, rgba, nrm, pid, iid, bg):
    """Depth +inf, colour `bg`, normal 0, ids -1 in the listed `tile` x `tile` tiles (row-major tile numbers)."""
    h = zbuf.shape[0]
    w = zbuf.shape[1]
    ntx = (w + tile - 1) // tile
    for k in prange(tiles.shape[0]):
        t = tiles[k]
        x0 = (t % ntx) * tile
        y0 = (t // ntx) * tile
        for y in range(y0, h if h < y0 + tile else y0 + tile):
            clear_row(y, x0, w if w < x0 + tile else x0 + tile, zbuf, rgba, nrm, pid, iid, bg)


_clear_tiles_serial = _serial(clear_tiles)


@njit(parallel=True, cache=True)
def resolve(aa, zbuf, rgba, nrm, pid, iid, o_z, o_rgba, o_n, o_pid, o_iid):
    """
    Box-filter `aa` x `aa` samples into each output pixel.

    Colour is averaged premultiplied and returned straight; depth, normal and ids come
    from the nearest sample (the first one in scan order on ties).
    """
    h = o_z.shape[0]
    w = o_z.shape[1]
    want_n = o_n.shape[0] > 0
    inv = 1.0 / (aa * aa)
    for y in prange(h):
        for x in range(w):
            r = 0.0
            g = 0.0
            b = 0.0
            a = 0.0
            best = np.inf
            by = y * aa
            bx = x * aa
            for j in range(aa):
                for i in range(aa):
                    sy = y * aa + j
                    sx = x * aa + i
                    al = np.float64(rgba[sy, sx, 3])
                    r += rgba[sy, sx, 0] * al
                    g += rgba[sy, sx, 1] * al
                    b += rgba[sy, sx, 2] * al
                    a += al
                    if zbuf[sy, sx] < best:
                        best = zbuf[sy, sx]
                        by = sy
                        bx = sx
            if a > 0.0:
                o_rgba[y, x, 0] = r / a
                o_rgba[y, x, 1] = g / a
                o_rgba[y, x, 2] = b / a
            else:
                o_rgba[y, x, 0] = 0.0
                o_rgba[y, x, 1] = 0.0
                o_rgba[y, x, 2] = 0.0
            o_rgba[y, x, 3] = a * inv
            o_z[y, x] = zbuf[by, bx]
            o_pid[y, x] = pid[by, bx]
            o_iid[y, x] = iid[by, bx]
            if want_n:
                o_n[y, x, 0] = nrm[by, bx, 0]
                o_n[y, x, 1] = nrm[by, bx, 1]
                o_n[y, x, 2] = nrm[by, bx, 2]


_resolve_serial = _serial(resolve)


def finish(aa: int, zbuf, rgba, nrm, pid, iid, parallel: bool = True, ro=None) -> Frame:
    """
    Resolve the sample buffers into a `Frame` (a no-op copy-free wrap when ``aa == 1``).

    `ro` is `allocate`'s read-only bases of the buffers: the frame's arrays are views of them.
    """
    if aa == 1:
        # the pool's buffers, handed out read-only: a reused set is cleared only where it was drawn
        ro = (None,) * 5 if ro is None else ro
        return Frame(rgba=frozen(rgba, ro[1]), depth=frozen(zbuf, ro[0]),
                     normal=frozen(nrm, ro[2]) if nrm.shape[0] else None,
                     prim_id=frozen(pid, ro[3]), instance_id=frozen(iid, ro[4]))
    H, W = zbuf.shape
    h, w = H // aa, W // aa
    o_z = np.empty((h, w), np.float32)
    o_rgba = np.empty((h, w, 4), np.float32)
    o_n = np.empty((h, w, 3) if nrm.shape[0] else (0, 0, 3), np.float32)
    o_pid = np.empty((h, w), np.int32)
    o_iid = np.empty((h, w), np.int32)
    args = (aa, zbuf, rgba, nrm, pid, iid, o_z, o_rgba, o_n, o_pid, o_iid)
    if parallel and _jitcache.parallel_ready(resolve, args):
        resolve(*args)
    else:
        _jitcache.call(_resolve_serial, *args)
    return Frame(rgba=frozen(o_rgba), depth=frozen(o_z), normal=frozen(o_n) if o_n.shape[0] else None,
                 prim_id=frozen(o_pid), instance_id=frozen(o_iid))
