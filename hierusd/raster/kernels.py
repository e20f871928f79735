"""
Tile binning and the per-tile rasteriser. L2: numba kernels over plain arrays.

A chunk (one batch, a range of its instances) is drawn in three passes:

1. `setup_and_count` (parallel over fixed blocks of triangles): near test, cull and pixel
   bounding box of each triangle, once, and how many pieces land in each tile;
2. `bin_write`  (same blocks): the piece ids, per tile in submission order
   (tile-major, then block, then triangle: identical for any thread count);
3. `raster_tiles` (parallel over tiles): each tile draws its pieces in order with a
   z-test against the shared depth buffer (no two threads touch the same pixel),
   then shades the pixels this chunk won.

How the kernels are built, so that a cold cache compiles fast (the rules for whoever adds one):

- Each parallel kernel is a thin ``prange`` loop calling its serial twin on one block or tile
  (`setup_range`, `bin_write_range`, `raster_range`, ``vertex.transform_range``); the twin called
  with ``(0, ALL)`` runs them all on the calling thread. The block code is compiled once, numba's
  parallel passes only see a loop of one call, and a frame whose parallel kernels are not compiled
  yet runs the twins (``_jitcache.parallel_ready``): a still image never compiles a parallel kernel.
- A tile is its visibility pass (coverage and z-test, in `raster_range`) and then its shading
  pass, :func:`hierusd.raster.shading.shade_tile`, with a small interface between them: per
  pixel of the tile the piece that won it, two barycentrics, back-facing, distance to the
  nearest edge (``tid, ob0, ob1, bk, ed``), and per piece what shading needs of its triangle
  (``pd``, filled by :func:`hierusd.raster.shading.shade_setup`). `tile_kernels` builds the raster
  kernels around another shading pass, compiled only when a frame calls them.
- Every call has fewer than 30 arguments (CPython passes more as one ``*args`` tuple, which numba
  builds per call, counting references to every array in it), so the raster kernels take four
  tuples; helpers are called with int64 values, never literal constants (numba compiles a helper
  once per distinct literal); small helpers are ``forceinline`` (LLVM inlining) rather than
  numba's ``inline='always'`` (which types the callee again at every call site); helpers called
  only from other kernels have no CPython or C wrapper, and those called per pixel no
  reference counting (``_nrt=False``).

A piece id is ``2 * slot + piece``; a slot holds the triangle, its pixel box, the
instance in the chunk (kept, not recomputed: an integer division per pixel run costs more
than the column) and, for a small box, the pixels `tight_box` found covered (the raster
pass then visits just those, instead of testing every pixel of the box again). Pieces of near-clipped triangles are recomputed where needed (cheap)
instead of being stored.
"""
from __future__ import annotations

import math

import numpy as np
from numba import config, njit, prange

try:
    from numba.cpython.unsafe.numbers import trailing_zeros as _trailing_zeros
except ImportError:  # pragma: no cover - a numba without it: the table below
    _trailing_zeros = None

from .shading import keep, shade_setup, shade_tile
from .vertex import CD, CW, PB0, PQ, PX, PY, PZQ, SX, SY, cull6, cull_bbox, edge4, signed_area, tight_box, \
    triangle_piece, variant, _0, _1, _2, _4


#: ``slots[s, 1]`` of a triangle crossing the near plane (its pieces are recomputed where needed)
CLIPPED = -2

#: columns of a slot: ``t, px0, px1, py0, py1, i, cov`` (`cov`: the covered pixels of a small box, see `tight_box`)
SLOT_COLS = 7

_7, _8, _16 = np.int64(7), np.int64(8), np.int64(16)

# lowest set bit -> its index (de Bruijn; without the JIT), and bit index -> (row, column) in a box of width 1..16
_DEBRUIJN = np.array([0, 1, 28, 2, 29, 14, 24, 3, 30, 22, 20, 15, 25, 17, 4, 8,
                      31, 27, 13, 23, 21, 19, 16, 7, 26, 12, 18, 6, 11, 5, 10, 9], np.int64)
_BIT_ROW = np.array([[b // w if w > 0 else 0 for b in range(16)] for w in range(17)], np.int64)
_BIT_COL = np.array([[b % w if w > 0 else 0 for b in range(16)] for w in range(17)], np.int64)


if config.DISABLE_JIT or _trailing_zeros is None:
    @njit(cache=True)
    def _lowest_bit(bits):
        """Index of the lowest set bit of `bits` (> 0, at most 32 bits), by a de Bruijn table."""
        low = bits & -bits
        return _DEBRUIJN[((low * 0x077CB531) & 0xFFFFFFFF) >> 27]
else:
    _lowest_bit = _trailing_zeros  # one tzcnt instruction


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _shift(tile):
    """log2 of the tile edge (a power of two): pixel -> tile is a shift, not an integer division."""
    sh = 0
    while (1 << sh) < tile:
        sh += 1
    return sh


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _item(vs, vc, tris, n, i, t, piece, near, far, width, height, flips, double_sided, poly, out):
    base = i * n
    if not triangle_piece(vs, vc, base + tris[t, 0], base + tris[t, 1], base + tris[t, 2], piece,
                          near, far, width, height, poly, out):
        return False, False, 0, -1, 0, -1
    return cull_bbox(out, flips[i] != 0, double_sided, width, height)


@njit(parallel=True, cache=True)
def setup_and_count(vs, vc, tris, n, nitems, near, far, width, height, flips, double_sided, tile, ntx,
                    slots, nslots, counts):
    """
    Per triangle, once: near test, cull, pixel bounding box; and the pieces per (block, tile).

    Only the triangles that can draw something get a slot, packed at the start of their
    block's range, so the later passes never see the culled majority of a dense mesh.

    Parameters
    ----------
    slots : (nitems, SLOT_COLS) int32
      Uninitialised on entry; slot ``s`` in ``[f0, f0 + nslots[b])`` of block b gets
      ``t, px0, px1, py0, py1, i, cov`` for triangle t of instance i (``f = i * m + t``;
      ``px0 = CLIPPED`` for a triangle crossing the near plane, and then `cov` is not written;
      `cov` from `tight_box`: the covered pixels of a small box, 0 when not known).
    nslots : (nblocks,) int64
      Slots used per block.
    counts : (nblocks, ntiles) int64
      Zeroed on entry; block b covers items ``[b * nitems // nblocks, (b + 1) * nitems // nblocks)``
      (a fixed split, so the bins do not depend on the thread count).
    """
    for blk in prange(counts.shape[0]):
        # (the loop index is unsigned here: as int64, the type of the serial calls, one compiled body)
        setup_range(np.int64(blk), np.int64(blk) + 1, vs, vc, tris, n, nitems, near, far, width, height, flips,
                    double_sided, tile, ntx, slots, nslots, counts)


@njit(cache=True)
def setup_range(b0, b1, vs, vc, tris, n, nitems, near, far, width, height, flips, double_sided, tile, ntx,
                slots, nslots, counts):
    """Blocks ``b0 <= b < min(b1, nblocks)`` of `setup_and_count`, on the calling thread (``(0, ALL)``: its twin)."""
    m = tris.shape[0]
    nblocks = counts.shape[0]
    tsh = _shift(tile)
    for blk in range(b0, nblocks if nblocks < b1 else b1):
        poly = np.empty((4, 7))
        out = np.empty((3, 7))
        f0 = blk * nitems // nblocks
        f1 = (blk + 1) * nitems // nblocks
        i = f0 // m
        t = f0 - i * m
        base = i * n
        k = f0
        for f in range(f0, f1):
            # unsigned indices (all >= 0: MeshBatch checks the triangles): numba emits no
            # negative-index wraparound code for them on the hot loads and stores
            tu = np.uint64(t)
            a = np.uint64(base + tris[tu, 0])
            b = np.uint64(base + tris[tu, 1])
            c = np.uint64(base + tris[tu, 2])
            da = np.float64(vs[a, CD])
            db = np.float64(vs[b, CD])
            dc = np.float64(vs[c, CD])
            if da >= near and db >= near and dc >= near:
                if not (da > far and db > far and dc > far):
                    ax = np.float64(vs[a, SX])
                    ay = np.float64(vs[a, SY])
                    bx = np.float64(vs[b, SX])
                    by = np.float64(vs[b, SY])
                    cx = np.float64(vs[c, SX])
                    cy = np.float64(vs[c, SY])
                    ok, back, x0, x1, y0, y1 = cull6(ax, ay, bx, by, cx, cy, flips[np.uint64(i)] != 0, double_sided,
                                                     width, height)
                    if ok:
                        x0, x1, y0, y1, cov = tight_box(ax, ay, bx, by, cx, cy, x0, x1, y0, y1)
                        ok = x1 >= x0
                    if ok:
                        ku = np.uint64(k)
                        slots[ku, 0] = t
                        slots[ku, 1] = x0
                        slots[ku, 2] = x1
                        slots[ku, 3] = y0
                        slots[ku, 4] = y1
                        slots[ku, 5] = i
                        slots[ku, 6] = cov
                        k += 1
                        tx0 = x0 >> tsh
                        ty0 = y0 >> tsh
                        tx1 = x1 >> tsh
                        ty1 = y1 >> tsh
                        if tx0 == tx1 and ty0 == ty1:
                            # most boxes: inside one tile
                            counts[blk, np.uint64(ty0 * ntx + tx0)] += 1
                        else:
                            for ty in range(ty0, ty1 + 1):
                                for tx in range(tx0, tx1 + 1):
                                    counts[blk, np.uint64(ty * ntx + tx)] += 1
            elif da >= near or db >= near or dc >= near:
                any_piece = False
                for piece in range(2):
                    ok, back, x0, x1, y0, y1 = _item(vs, vc, tris, n, i, t, piece, near, far, width, height,
                                                     flips, double_sided, poly, out)
                    if ok:
                        any_piece = True
                        for ty in range((y0 >> tsh), (y1 >> tsh) + 1):
                            for tx in range((x0 >> tsh), (x1 >> tsh) + 1):
                                counts[blk, ty * ntx + tx] += 1
                if any_piece:
                    slots[k, 0] = t
                    slots[k, 1] = CLIPPED
                    slots[k, 5] = i
                    k += 1
            t += 1
            if t == m:
                t = 0
                i += 1
                base += n
        nslots[blk] = k - f0


@njit(cache=True)
def bin_cursors(counts, tile_start, pos, drawn):
    """
    Where each (block, tile) writes its piece ids: the bins laid out tile-major, then block.

    Parameters
    ----------
    counts : (nblocks, ntiles) int64
      From `setup_and_count`.
    tile_start : (ntiles + 1,) int64
      Filled: tile t's pieces are ``items[tile_start[t]:tile_start[t + 1]]``.
    pos : (nblocks, ntiles) int64
      Filled: the first slot of block b's pieces in tile t (`bin_write`'s cursors).
    drawn : (ntiles,) bool
      Set where a tile gets any piece (left as is elsewhere).

    Returns
    -------
    total : int
      Pieces in all.
    """
    nb, nt = counts.shape
    acc = 0
    for t in range(nt):
        tile_start[t] = acc
        for b in range(nb):
            pos[b, t] = acc
            acc += counts[b, t]
        if acc > tile_start[t]:
            drawn[t] = True
    tile_start[nt] = acc
    return acc


@njit(parallel=True, cache=True)
def bin_write(slots, nslots, nitems, vs, vc, tris, n, near, far, width, height, flips, double_sided, tile, ntx,
              pos, items):
    """
    Write piece ids (``2 * slot + piece``) into `items` at the per-(block, tile) cursors `pos` (advanced in place).
    """
    for blk in prange(pos.shape[0]):
        bin_write_range(np.int64(blk), np.int64(blk) + 1, slots, nslots, nitems, vs, vc, tris, n, near, far, width,
                        height, flips, double_sided, tile, ntx, pos, items)


@njit(cache=True)
def bin_write_range(b0, b1, slots, nslots, nitems, vs, vc, tris, n, near, far, width, height, flips, double_sided,
                    tile, ntx, pos, items):
    """Blocks ``b0 <= b < min(b1, nblocks)`` of `bin_write`, on the calling thread (``(0, ALL)``: its twin)."""
    nblocks = pos.shape[0]
    tsh = _shift(tile)
    for blk in range(b0, nblocks if nblocks < b1 else b1):
        poly = np.empty((4, 7))
        out = np.empty((3, 7))
        f0 = blk * nitems // nblocks
        for sl in range(f0, f0 + nslots[blk]):
            code = slots[sl, 1]
            if code >= 0:
                for ty in range((slots[sl, 3] >> tsh), (slots[sl, 4] >> tsh) + 1):
                    for tx in range((code >> tsh), (slots[sl, 2] >> tsh) + 1):
                        t = ty * ntx + tx
                        items[pos[blk, t]] = 2 * sl
                        pos[blk, t] += 1
                continue
            for piece in range(2):
                ok, back, x0, x1, y0, y1 = _item(vs, vc, tris, n, np.int64(slots[sl, 5]), np.int64(slots[sl, 0]), piece,
                                                 near, far, width, height, flips, double_sided, poly, out)
                if not ok:
                    continue
                for ty in range((y0 >> tsh), (y1 >> tsh) + 1):
                    for tx in range((x0 >> tsh), (x1 >> tsh) + 1):
                        t = ty * ntx + tx
                        items[pos[blk, t]] = 2 * sl + piece
                        pos[blk, t] += 1


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _is_orig_edge(out, i, j):
    for c in range(3):
        if out[i, PB0 + c] == 0.0 and out[j, PB0 + c] == 0.0:
            return True
    return False


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _edge_distance(l0, l1, l2, area, il0, il1, il2):
    """Pixels from a point with barycentrics (l0, l1, l2) to the nearest drawn edge (``il > 0``: 1 / edge length)."""
    dmin = np.inf
    dd = abs(l0 * area) * il0
    if il0 > 0.0 and dd < dmin:
        dmin = dd
    dd = abs(l1 * area) * il1
    if il1 > 0.0 and dd < dmin:
        dmin = dd
    dd = abs(l2 * area) * il2
    if il2 > 0.0 and dd < dmin:
        dmin = dd
    return dmin


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _lane_mask(x0, y0, lw, lh, w, h, a0x, a0y, e0x, e0y, s0, a1x, a1y, e1x, e1y, s1, a2x, a2y, e2x, e2y, s2, ra):
    """
    The pixel centres of the ``w x h`` box at (x0, y0) that a triangle covers, as bits
    ``lw * row + column``, from ``lw x lh`` fixed lanes (those outside the box masked off; no branch on
    coverage): `raster_tiles`' own edge test, its operands in its order, so the same verdicts.
    """
    rowmask = (np.int64(1) << w) - 1
    m = np.int64(0)
    for r in range(lh):
        yc = (y0 + r) + 0.5
        t0 = (yc - a0y) * e0x
        t1 = (yc - a1y) * e1x
        t2 = (yc - a2y) * e2x
        rm = np.int64(0)
        for k in range(lw):
            xc = (x0 + k) + 0.5
            l0 = s0 * ((xc - a0x) * e0y - t0) * ra
            l1 = s1 * ((xc - a1x) * e1y - t1) * ra
            l2 = s2 * ((xc - a2x) * e2y - t2) * ra
            rm |= np.int64((l0 >= 0.0) & (l1 >= 0.0) & (l2 >= 0.0)) << k
        m |= (rm & (rowmask if r < h else 0)) << (lw * r)
    return m


@njit(parallel=True, cache=True)
def raster_tiles(bins, scene, look, fb, extra):
    """
    Draw the binned pieces of one chunk into the frame buffers, tile by tile (`raster_range`).

    Four tuples, so that no call inside has more than 30 arguments (CPython passes a longer
    argument list as one ``*args`` tuple, which numba builds per call, and which its IR inliner
    refuses), and so that a value added to one of them changes no call site in between:

    Parameters
    ----------
    bins : tuple
      ``(tile_start, items, slots, ntx, tile, width, height)``: ``items[tile_start[t]:tile_start[t + 1]]``
      are tile t's piece ids (int64 (ntiles + 1,), int32 or int64), in order; `slots` (nitems, SLOT_COLS)
      int32 from `setup_and_count` (a piece id is ``2 * slot + piece``); `ntx` tiles per row of
      `tile` x `tile` samples; the raster size.
    scene : tuple
      ``(vs, vc, points, tris, normals, colors, opacity, inst_colors, inst_ids, color, nmat, flips,
      double_sided, left_handed, smooth, inst_base, prim_id, near, far)``: the chunk's transformed
      vertices (`transform_vertices`); the batch's object-space attributes (empty (0, ...) arrays
      mean absent); per-instance colours (K, 3) float32 and ids (K, 2) int32 of the whole batch
      (indexed by ``inst_base + i``; the ids are written to the id buffers instead of `prim_id` and
      ``inst_base + i``), or empty; the fallback `color` (3,) float64; the chunk's normal matrices
      (k, 3, 3) float64 and winding flips (k,) int8; `smooth`: interpolate authored normals (when
      present), else face normals; the clipping planes.
    look : tuple
      ``(light_dirs, light_int, ambient, background, wire, wire_width, wire_color)``: the rig's two
      lights in world space ((2, 3), (2,) float64, `Lights.world`), the background (4,) float64, the
      wireframe overlay.
    fb : tuple
      ``(zbuf, rgba, nrm, pid, iid, pending)``: the frame buffers (`zbuf` (H, W) float32 view
      depth, +inf where empty; ``nrm`` may be (0, 0, 3) when the normal AOV is not wanted), and
      `pending` (ntiles,) bool: tiles holding another frame's values, cleared here (to
      `background`) as this chunk draws into them — depth first, the other buffers by the shading
      pass wherever the chunk drew nothing, so each pixel is written once — and their flag reset
      (see `framebuffer.allocate`).
    extra : tuple
      Empty for the plain shading pass; the values of another pass's `shade_tile`, `shade_setup` and
      `keep` (`tile_kernels`), passed through unread.
    """
    for tl in prange(bins[0].shape[0] - 1):
        # (the loop index is unsigned here: as int64, the type of the serial calls, one compiled body)
        raster_range(np.int64(tl), np.int64(tl) + 1, bins, scene, look, fb, extra)


@njit(cache=True)
def raster_range(t0, t1, bins, scene, look, fb, extra):
    """
    Tiles ``t0 <= t < min(t1, ntiles)`` of `raster_tiles`, on the calling thread (``(0, ALL)``: its
    serial twin). A tile is its visibility pass (written out here), then its shading pass
    (`shade_tile`) over the pixels it won.
    """
    tile_start, items, slots, ntx, tile, width, height = bins
    vs, vc, points, tris = scene[0], scene[1], scene[2], scene[3]
    n = points.shape[0]
    flips, double_sided, near, far = scene[11], scene[12], scene[17], scene[18]
    wire = look[4]
    zbuf = fb[0]
    pending = fb[5]
    ntiles = tile_start.shape[0] - 1
    for tl in range(t0, ntiles if ntiles < t1 else t1):
        s = tile_start[tl]
        e = tile_start[tl + 1]
        if s == e:
            continue
        X0 = (tl % ntx) * tile
        Y0 = (tl // ntx) * tile
        X1 = (width if width < X0 + tile else X0 + tile) - 1
        Y1 = (height if height < Y0 + tile else Y0 + tile) - 1
        # a tile holding another frame's values: its depth is cleared now, its other buffers
        # by the shading pass (which visits every pixel anyway), each pixel written once
        fresh = pending[tl]
        if fresh:
            for y in range(Y0, Y1 + 1):
                for x in range(X0, X1 + 1):
                    zbuf[y, x] = np.inf
            pending[tl] = False
        # per-tile scratch: only `tid` needs clearing (the others are read where tid >= 0)
        tid = np.empty(tile * tile, np.int32)
        for k in range(tile * tile):
            tid[k] = -1
        ob0 = np.empty(tile * tile)
        ob1 = np.empty(tile * tile)
        bk = np.empty(tile * tile, np.bool_)
        ed = np.empty(tile * tile if wire else 0)
        # the shading pass's table of the tile's pieces (`shade_setup`), when they are fewer than its pixels
        eager = e - s <= tile * tile
        pd = np.empty((e - s if eager else 0, 16))
        # the visibility pass: the tile's pieces in order, z-tested. Where a piece wins pixel (px, py)
        # (``loc = (py - Y0) * tile + (px - X0)``), `tid` gets the piece's index in the tile (``it - s``),
        # `ob0`/`ob1` the barycentrics of the original triangle's first two corners, `bk` whether it
        # faces away, and `ed` (when `wire`) the distance to its nearest drawn edge in pixels: all
        # the shading pass reads, with `pd`. (Written out here, not a function of its own: numba
        # would optimise and compile its machine code twice, on its own and inside this kernel.)
        poly = np.empty((4, 7))
        out = np.empty((3, 7))
        # indices known to be >= 0 are made unsigned where they index arrays in the hot loops: numba
        # then emits no negative-index wrap-around (a compare and select per index in the hot loops)
        for it in range(s, e):
            item = items[it]
            sl = item >> 1
            su = np.uint64(sl)
            ct = slots[su, 0]
            ci = slots[su, 5]
            code = slots[su, 1]
            if code >= 0:
                # unclipped: straight from the vertex buffer, box from setup_and_count
                base = ci * n
                ctu = np.uint64(ct)
                va = np.uint64(base + tris[ctu, 0])
                vb_ = np.uint64(base + tris[ctu, 1])
                vcc = np.uint64(base + tris[ctu, 2])
                x0 = X0 if X0 > code else code
                x1 = X1 if X1 < slots[su, 2] else slots[su, 2]
                y0 = Y0 if Y0 > slots[su, 3] else slots[su, 3]
                y1 = Y1 if Y1 < slots[su, 4] else slots[su, 4]
                if x1 < x0 or y1 < y0:
                    continue
                ax = np.float64(vs[va, SX])
                ay = np.float64(vs[va, SY])
                bx = np.float64(vs[vb_, SX])
                by = np.float64(vs[vb_, SY])
                cx = np.float64(vs[vcc, SX])
                cy = np.float64(vs[vcc, SY])
                q0 = 1.0 / np.float64(vs[va, CW])
                q1 = 1.0 / np.float64(vs[vb_, CW])
                q2 = 1.0 / np.float64(vs[vcc, CW])
                z0 = np.float64(vs[va, CD]) * q0
                z1 = np.float64(vs[vb_, CD]) * q1
                z2 = np.float64(vs[vcc, CD]) * q2
                area = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay)
                back = (area > 0.0) != (flips[np.uint64(ci)] != 0)
                clipped = False
                cov = np.int64(slots[su, 6])  # int64 (as without the JIT): bit arithmetic below
            else:
                ok, back, x0, x1, y0, y1 = _item(vs, vc, tris, n, np.int64(ci), np.int64(ct), np.int64(item & 1),
                                                 near, far, width, height, flips, double_sided, poly, out)
                if not ok:
                    continue
                x0 = X0 if X0 > x0 else x0
                x1 = X1 if X1 < x1 else x1
                y0 = Y0 if Y0 > y0 else y0
                y1 = Y1 if Y1 < y1 else y1
                if x1 < x0 or y1 < y0:
                    continue
                ax = out[0, PX]
                ay = out[0, PY]
                bx = out[1, PX]
                by = out[1, PY]
                cx = out[2, PX]
                cy = out[2, PY]
                q0 = out[0, PQ]
                q1 = out[1, PQ]
                q2 = out[2, PQ]
                z0 = out[0, PZQ]
                z1 = out[1, PZQ]
                z2 = out[2, PZQ]
                area = signed_area(out)
                clipped = True
                cov = np.int64(0)
            if eager:
                shade_setup(pd, np.uint64(it - s), np.uint64(ct), np.uint64(ci), scene, extra)
            kit = np.int32(it - s)
            ra = -1.0 / area
            a0x, a0y, e0x, e0y, s0 = edge4(bx, by, cx, cy)
            a1x, a1y, e1x, e1y, s1 = edge4(cx, cy, ax, ay)
            a2x, a2y, e2x, e2y, s2 = edge4(ax, ay, bx, by)
            il0 = 0.0
            il1 = 0.0
            il2 = 0.0
            if wire:
                if not clipped or _is_orig_edge(out, _1, _2):
                    il0 = 1.0 / math.sqrt(e0x * e0x + e0y * e0y)
                if not clipped or _is_orig_edge(out, _2, _0):
                    il1 = 1.0 / math.sqrt(e1x * e1x + e1y * e1y)
                if not clipped or _is_orig_edge(out, _0, _1):
                    il2 = 1.0 / math.sqrt(e2x * e2x + e2y * e2y)
            E = (a0x, e0y, s0, a1x, e1y, s1, a2x, e2y, s2, ra)
            T = (np.uint64(ct), np.uint64(ci))
            Q = (q0, q1, q2, z0, z1, z2)
            W = (area, il0, il1, il2)
            if cov != 0:
                # an unclipped small box whose covered pixels setup_and_count found (by the same
                # test as the loop below, so the same verdicts): visit just those, the set bits of
                # cov, with no branch on coverage
                bw = cov >> 16
                bits = cov & 0xFFFF
                bx0 = code
                by0 = slots[su, 3]
                while bits != 0:
                    bit = np.uint64(_lowest_bit(bits))
                    bits &= bits - 1
                    py = by0 + _BIT_ROW[np.uint64(bw), bit]
                    px = bx0 + _BIT_COL[np.uint64(bw), bit]
                    if px > x1 or py > y1 or px < x0 or py < y0:
                        continue  # in a neighbouring tile
                    yc = py + 0.5
                    _visit(px, py, (yc - a0y) * e0x, (yc - a1y) * e1x, (yc - a2y) * e2x, E, Q, far, zbuf, X0, Y0, tile,
                           tid, ob0, ob1, bk, ed, kit, back, wire, W, T, scene, extra)
                continue
            bwid = x1 - x0 + 1
            bht = y1 - y0 + 1
            if not clipped and bwid <= 8 and bht <= (8 if bwid <= 4 else 7):
                # a box of at most 4 x 8 or 8 x 7 pixels (in this tile): its coverage in fixed lanes
                # (8 rows of 4 or 7 rows of 8, those outside the box masked off; no branch on coverage;
                # the loop's own arithmetic, so the same verdicts), then the covered pixels visited
                # as set bits ``(row << csh) + column``
                if bwid <= 4:
                    csh = 2
                    m = _lane_mask(x0, y0, _4, _8, bwid, bht, a0x, a0y, e0x, e0y, s0, a1x, a1y, e1x, e1y, s1,
                                   a2x, a2y, e2x, e2y, s2, ra)
                else:
                    csh = 3
                    m = _lane_mask(x0, y0, _8, _7, bwid, bht, a0x, a0y, e0x, e0y, s0, a1x, a1y, e1x, e1y, s1,
                                   a2x, a2y, e2x, e2y, s2, ra)
                while m != 0:
                    # (`_lowest_bit` takes 32 bits at most without the JIT; m < 2**56)
                    low = m & 0xFFFFFFFF
                    if low != 0:
                        bit = _lowest_bit(low)
                    else:
                        bit = 32 + _lowest_bit(m >> 32)
                    m &= m - 1
                    py = y0 + (bit >> csh)
                    px = x0 + (bit & ((1 << csh) - 1))
                    yc = py + 0.5
                    _visit(px, py, (yc - a0y) * e0x, (yc - a1y) * e1x, (yc - a2y) * e2x, E, Q, far, zbuf, X0, Y0, tile,
                           tid, ob0, ob1, bk, ed, kit, back, wire, W, T, scene, extra)
                continue
            if not clipped and bwid <= 16:
                # wider boxes: each row's coverage in 16 fixed lanes, then its set bits
                for py in range(y0, y1 + 1):
                    yc = py + 0.5
                    t0 = (yc - a0y) * e0x
                    t1 = (yc - a1y) * e1x
                    t2 = (yc - a2y) * e2x
                    rm = _lane_mask(x0, py, _16, _1, bwid, _1, a0x, a0y, e0x, e0y, s0, a1x, a1y, e1x, e1y, s1,
                                    a2x, a2y, e2x, e2y, s2, ra)
                    while rm != 0:
                        px = x0 + _lowest_bit(rm)
                        rm &= rm - 1
                        _visit(px, py, t0, t1, t2, E, Q, far, zbuf, X0, Y0, tile, tid, ob0, ob1, bk, ed, kit, back,
                               wire, W, T, scene, extra)
                continue
            for py in range(y0, y1 + 1):
                yc = py + 0.5
                t0 = (yc - a0y) * e0x
                t1 = (yc - a1y) * e1x
                t2 = (yc - a2y) * e2x
                for px in range(x0, x1 + 1):
                    xc = px + 0.5
                    l0 = s0 * ((xc - a0x) * e0y - t0) * ra
                    l1 = s1 * ((xc - a1x) * e1y - t1) * ra
                    l2 = s2 * ((xc - a2x) * e2y - t2) * ra
                    if not ((l0 >= 0.0) & (l1 >= 0.0) & (l2 >= 0.0)):
                        continue
                    riq = 1.0 / (l0 * q0 + l1 * q1 + l2 * q2)
                    z = (l0 * z0 + l1 * z1 + l2 * z2) * riq
                    if not (z <= far):
                        continue
                    z32 = np.float32(z)
                    pyu = np.uint64(py)
                    pxu = np.uint64(px)
                    if z32 < zbuf[pyu, pxu]:
                        p0 = l0 * q0 * riq
                        p1 = l1 * q1 * riq
                        if clipped:
                            p2 = l2 * q2 * riq
                            w0 = p0 * out[0, PB0] + p1 * out[1, PB0] + p2 * out[2, PB0]
                            w1 = p0 * out[0, PB0 + 1] + p1 * out[1, PB0 + 1] + p2 * out[2, PB0 + 1]
                        else:
                            w0 = p0
                            w1 = p1
                        if not keep(T[0], T[1], w0, w1, px, py, scene, extra):
                            continue
                        zbuf[pyu, pxu] = z32
                        loc = np.uint64((py - Y0) * tile + (px - X0))
                        tid[loc] = kit
                        ob0[loc] = w0
                        ob1[loc] = w1
                        bk[loc] = back
                        if wire:
                            ed[loc] = _edge_distance(l0, l1, l2, area, il0, il1, il2)
        shade_tile(s, e, X0, Y0, X1, Y1, tile, fresh, items, slots, tid, ob0, ob1, bk, ed, pd, scene, look, fb,
                   extra)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def _visit(px, py, t0, t1, t2, E, Q, far, zbuf, X0, Y0, tile, tid, ob0, ob1, bk, ed, kit, back, wire, W, T, scene,
           extra):
    """
    The z-test of pixel (px, py), known to be covered, of an unclipped piece, and what the tile keeps of it
    when it wins (the three coverage paths of `raster_range` share it; ``t = (yc - ay) * ex`` of the
    pixel's row). `E`: the piece's edge terms ``(a0x, e0y, s0, a1x, e1y, s1, a2x, e2y, s2, ra)``, `Q`:
    ``(q0, q1, q2, z0, z1, z2)``, `W`: ``(area, il0, il1, il2)`` (tuples: fewer than 30 arguments, or
    CPython passes them as one ``*args`` tuple, built per pixel; no reference counting: ``_nrt=False``).
    """
    a0x, e0y, s0, a1x, e1y, s1, a2x, e2y, s2, ra = E
    q0, q1, q2, z0, z1, z2 = Q
    xc = px + 0.5
    l0 = s0 * ((xc - a0x) * e0y - t0) * ra
    l1 = s1 * ((xc - a1x) * e1y - t1) * ra
    l2 = s2 * ((xc - a2x) * e2y - t2) * ra
    riq = 1.0 / (l0 * q0 + l1 * q1 + l2 * q2)
    z = (l0 * z0 + l1 * z1 + l2 * z2) * riq
    if not (z <= far):
        return
    z32 = np.float32(z)
    pyu = np.uint64(py)
    pxu = np.uint64(px)
    if z32 < zbuf[pyu, pxu]:
        w0 = l0 * q0 * riq  # unclipped: the barycentrics themselves
        w1 = l1 * q1 * riq
        if not keep(T[0], T[1], w0, w1, px, py, scene, extra):
            return
        zbuf[pyu, pxu] = z32
        loc = np.uint64((py - Y0) * tile + (px - X0))
        tid[loc] = kit
        ob0[loc] = w0
        ob1[loc] = w1
        bk[loc] = back
        if wire:
            area, il0, il1, il2 = W
            ed[loc] = _edge_distance(l0, l1, l2, area, il0, il1, il2)


def tile_kernels(shade, name: str, setup=None, keep=None):
    """
    `raster_tiles` and its serial twin drawing through another shading pass, as kernel variants of
    their own: only a frame that calls them compiles them.

    Parameters
    ----------
    shade : jitted function
      The shading pass, with `shade_tile`'s parameters (its `extra` is the kernels' last argument).
    name : str
      Names their cache entries: one name per set of functions.
    setup, keep : jitted functions, optional
      With the parameters of `shade_setup` (the per-piece table) and `keep` (the per-fragment
      test of the visibility pass); default those of the plain pass.

    Returns
    -------
    parallel, serial : jitted functions
      With the parameters of `raster_tiles` and `raster_range`.
    """
    serial = variant(raster_range, name, shade_tile=shade, shade_setup=shade_setup if setup is None else setup,
                     keep=globals()["keep"] if keep is None else keep)
    return variant(raster_tiles, name, raster_range=serial), serial
