"""
Frame buffers, the rendered `Frame`, and the anti-aliasing resolve. L2.
"""
from __future__ import annotations

import sys
import threading
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .vertex import _serial

#: Default background, linear RGBA: a dark slate (sRGB about (63, 66, 72)).
DEFAULT_BACKGROUND = (0.05, 0.055, 0.065, 1.0)


@dataclass(frozen=True)
class Frame:
    """
    A rendered image and its AOVs. Row 0 is the top of the image.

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
    """

    rgba: np.ndarray
    depth: np.ndarray
    normal: np.ndarray | None
    prim_id: np.ndarray
    instance_id: np.ndarray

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


def _free(bufs) -> bool:
    # referenced only by the pool's tuple (and getrefcount's argument): nobody can see a reuse
    return all(sys.getrefcount(b) <= 3 for b in bufs)


def allocate(width: int, height: int, background, want_normal: bool, parallel: bool = True):
    """
    Cleared buffers at raster (supersampled) size: zbuf, rgba, normal, prim id, instance id.

    A set that no caller references any more (its Frame was dropped) is reused instead of
    allocating, which spares a page fault per 4 KiB of fresh memory on every frame.
    """
    key = (height, width, bool(want_normal))
    pool = getattr(_POOL, "sets", None)
    if pool is None or pool[0] != key:
        pool = _POOL.sets = (key, [])
    bufs = None
    for cand in pool[1]:
        if _free(cand):
            bufs = cand
            break
    if bufs is None:
        bufs = (np.empty((height, width), np.float32), np.empty((height, width, 4), np.float32),
                np.empty((height, width, 3) if want_normal else (0, 0, 3), np.float32),
                np.empty((height, width), np.int32), np.empty((height, width), np.int32))
        if len(pool[1]) < POOL_SETS and sum(b.nbytes for b in bufs) <= POOL_MAX_BYTES:
            pool[1].append(bufs)
    zbuf, rgba, nrm, pid, iid = bufs
    (clear if parallel and width * height > (1 << 18) else _clear_serial)(zbuf, rgba, nrm, pid, iid,
                                                           np.asarray(background, dtype=np.float32))
    return zbuf, rgba, nrm, pid, iid


def release_buffers() -> None:
    """Forget this thread's reusable frame buffers."""
    _POOL.sets = None


@njit(parallel=True, cache=True)
def clear(zbuf, rgba, nrm, pid, iid, bg):
    """Depth +inf, colour `bg`, normal 0, ids -1 (row-parallel: first touch of big buffers is the cost)."""
    h = zbuf.shape[0]
    w = zbuf.shape[1]
    want_n = nrm.shape[0] > 0
    for y in prange(h):
        for x in range(w):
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


_clear_serial = _serial(clear)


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


def finish(aa: int, zbuf, rgba, nrm, pid, iid, parallel: bool = True) -> Frame:
    """Resolve the sample buffers into a `Frame` (a no-op copy-free wrap when ``aa == 1``)."""
    if aa == 1:
        return Frame(rgba=rgba, depth=zbuf, normal=nrm if nrm.shape[0] else None, prim_id=pid, instance_id=iid)
    H, W = zbuf.shape
    h, w = H // aa, W // aa
    o_z = np.empty((h, w), np.float32)
    o_rgba = np.empty((h, w, 4), np.float32)
    o_n = np.empty((h, w, 3) if nrm.shape[0] else (0, 0, 3), np.float32)
    o_pid = np.empty((h, w), np.int32)
    o_iid = np.empty((h, w), np.int32)
    (resolve if parallel else _resolve_serial)(aa, zbuf, rgba, nrm, pid, iid, o_z, o_rgba, o_n, o_pid, o_iid)
    return Frame(rgba=o_rgba, depth=o_z, normal=o_n if o_n.shape[0] else None, prim_id=o_pid, instance_id=o_iid)
