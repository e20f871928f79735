"""
Vertex stage: instance matrices -> clip/view coordinates -> near clipping -> screen triangles. L2.

Each stage is a small function that can be called by hand (and runs as plain Python
under ``NUMBA_DISABLE_JIT=1``):

- `instance_matrices`: per-instance ``P V M``, ``V M``, normal matrix and mirror flag (numpy);
- `transform_vertices`: every vertex of every instance of a chunk to ``(cx, cy, w, d, sx, sy)``
  where ``d`` is the view depth (distance in front of the camera plane) and ``(sx, sy)`` the
  screen position in pixels (row 0 at the top);
- `triangle_piece`: one triangle, clipped against the near plane (0, 1 or 2 pieces), as
  screen vertices with 1/w, d/w and barycentrics relative to the original triangle;
- `cull_bbox`: signed-area culling and the pixel-centre bounding box clipped to the screen.
"""
from __future__ import annotations

import math
import types

import numpy as np
from numba import config as numba_config, njit, prange

# column layout of the per-vertex buffers: vs (N, 4) = sx, sy, d, w; vc (N, 2) = clip x, y
SX, SY, CD, CW = range(4)
CX, CY = range(2)
# column layout of a piece (3 rows, one per vertex)
PX, PY, PQ, PZQ, PB0, PB1, PB2 = range(7)
# small integers as int64 values, not literals: a jitted helper called with a literal argument is
# compiled once per distinct value (numba specialises on literals); with these, once
_0, _1, _2, _3, _4 = (np.int64(k) for k in range(5))
#: `b1` of the range kernels (`transform_range`, ...) for all blocks: their serial twins
ALL = 1 << 62


def instance_matrices(instances: np.ndarray, view: np.ndarray, proj: np.ndarray):
    """
    Per-instance matrices for the vertex kernel.

    Parameters
    ----------
    instances : (k, 4, 4) float64
      Object-to-world, column form.
    view, proj : (4, 4) float64
      World-to-camera and camera-to-clip.

    Returns
    -------
    pvm, vm : (k, 4, 4) float64
    nmat : (k, 3, 3) float64
      Inverse transpose of the linear part (world normals); zeros for singular instances.
    mirrored : (k,) int8
      1 where det < 0 (winding flips on screen).
    """
    pvm, vm = camera_matrices(instances, view, proj)
    nmat, mirrored = normal_matrices(instances)
    return pvm, vm, nmat, mirrored


def camera_matrices(instances: np.ndarray, view: np.ndarray, proj: np.ndarray):
    """``P V M`` and ``V M`` of each instance: the part of `instance_matrices` that follows the camera."""
    inst = np.ascontiguousarray(instances, dtype=np.float64)
    vm = np.matmul(view, inst)
    pvm = np.matmul(proj, vm)
    return np.ascontiguousarray(pvm), np.ascontiguousarray(vm)


def normal_matrices(instances: np.ndarray):
    """Normal matrices and mirror flags of `instance_matrices`: they do not depend on the camera."""
    inst = np.ascontiguousarray(instances, dtype=np.float64)
    lin = inst[:, :3, :3]
    det = np.linalg.det(lin)
    ok = np.isfinite(det) & (np.abs(det) > 1e-300)
    nmat = np.zeros((len(inst), 3, 3))
    if ok.any():
        nmat[ok] = np.transpose(np.linalg.inv(lin[ok]), (0, 2, 1))
    mirrored = (det < 0).astype(np.int8)
    return nmat, mirrored


@njit(parallel=True, cache=True)
def transform_vertices(points, pvm, vm, near, width, height, vs, vc):
    """
    Transform all points of all instances of a chunk.

    A thin parallel loop over the fixed blocks of `transform_range`, whose call over all of
    them is its serial twin (the same bytes; the block code is compiled once, for both).

    Parameters
    ----------
    points : (n, 3) float32
    pvm, vm : (k, 4, 4) float64
    near : float
    width, height : int
      Raster size in (super)samples.
    vs : (k * n, 4) float32
      Filled with ``sx, sy, d, w``: screen position in pixels (only where ``d >= near``,
      else NaN), view depth, clip w.
    vc : (k * n, 2) float64
      Clip x, y (for near-plane clipping).
    """
    for blk in prange(_vertex_blocks(pvm.shape[0] * points.shape[0])):
        # (the loop index is unsigned here: as int64, the type of the serial calls, one compiled body)
        transform_range(np.int64(blk), np.int64(blk) + 1, points, pvm, vm, near, width, height, vs, vc)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _vertex_blocks(total):
    """The fixed blocks of `transform_vertices` for `total` vertices."""
    nb = total // 4096
    nb = 1 if 1 > nb else nb
    return 256 if 256 < nb else nb


@njit(cache=True)
def transform_range(b0, b1, points, pvm, vm, near, width, height, vs, vc):
    """
    Blocks ``b0 <= b < min(b1, nblocks)`` of `transform_vertices`, on the calling thread: block b
    is the vertices ``[b * total // nblocks, (b + 1) * total // nblocks)``. ``(0, ALL)`` is the
    serial twin of `transform_vertices`.
    """
    n = points.shape[0]
    total = pvm.shape[0] * n
    nblocks = _vertex_blocks(total)
    for blk in range(b0, nblocks if nblocks < b1 else b1):
        i0 = blk * total // nblocks
        i1 = (blk + 1) * total // nblocks
        idx = i0
        while idx < i1:
            # a run of one instance's vertices, its matrix rows held in registers (not loaded per
            # vertex); unsigned indices: no negative-index wrap-around code
            i = idx // n
            v0 = idx - i * n
            v1 = v0 + (i1 - idx)
            v1 = n if n < v1 else v1
            iu = np.uint64(i)
            a00 = pvm[iu, 0, 0]
            a01 = pvm[iu, 0, 1]
            a02 = pvm[iu, 0, 2]
            a03 = pvm[iu, 0, 3]
            a10 = pvm[iu, 1, 0]
            a11 = pvm[iu, 1, 1]
            a12 = pvm[iu, 1, 2]
            a13 = pvm[iu, 1, 3]
            a30 = pvm[iu, 3, 0]
            a31 = pvm[iu, 3, 1]
            a32 = pvm[iu, 3, 2]
            a33 = pvm[iu, 3, 3]
            b20 = vm[iu, 2, 0]
            b21 = vm[iu, 2, 1]
            b22 = vm[iu, 2, 2]
            b23 = vm[iu, 2, 3]
            base = idx - v0
            for v in range(v0, v1):
                vu = np.uint64(v)
                ou = np.uint64(base + v)
                x = np.float64(points[vu, 0])
                y = np.float64(points[vu, 1])
                z = np.float64(points[vu, 2])
                cx = a00 * x + a01 * y + a02 * z + a03
                cy = a10 * x + a11 * y + a12 * z + a13
                cw = a30 * x + a31 * y + a32 * z + a33
                d = -(b20 * x + b21 * y + b22 * z + b23)
                vc[ou, CX] = cx
                vc[ou, CY] = cy
                vs[ou, CD] = d
                vs[ou, CW] = cw
                # decide on the stored (possibly float32) values, as every later stage sees them
                if vs[ou, CD] >= near and vs[ou, CW] > 0.0:
                    vs[ou, SX] = (cx / cw + 1.0) * 0.5 * width
                    vs[ou, SY] = (1.0 - cy / cw) * 0.5 * height
                else:
                    vs[ou, SX] = np.nan
                    vs[ou, SY] = np.nan
            idx += v1 - v0


_SERIAL = [False]


def set_serial(flag: bool) -> None:
    """
    Run every kernel on the calling thread only (the serial twins), whatever the sizes.

    For one-thread worker processes: no thread pool is ever started, so a process that
    only rendered this way stays safe to fork, and one thread skips the pool's hand-offs.
    The bytes are the same either way.
    """
    _SERIAL[0] = bool(flag)


def serial_only() -> bool:
    """True when `set_serial` asked for it or numba was started with ``NUMBA_NUM_THREADS=1``."""
    return _SERIAL[0] or _ONE_THREAD


#: numba reads NUMBA_NUM_THREADS once, at import
_ONE_THREAD = int(numba_config.NUMBA_NUM_THREADS) == 1


def _serial(kernel):
    """
    The same kernel compiled without threads, for inputs too small to pay for waking them.

    Every parallel kernel of this package is a thin ``prange`` loop over a serial body
    (`transform_block`, `kernels.setup_block`, ...), so the twin is a copy of that loop only:
    the body is compiled once and shared by both.
    """
    return variant(kernel, "serial", parallel=False)


def variant(kernel, suffix: str, *, parallel: bool | None = None, **names):
    """
    A copy of jitted `kernel` compiled on its own, with global `names` replaced (a kernel variant).

    A renamed copy of the Python function (``<name>_<suffix>``), so its JIT cache entry does not
    collide with the original's (numba keys cache files by qualified name, not by options or
    globals): each set of replacements needs a `suffix` of its own. `parallel` overrides the
    kernel's own option. ``variant(raster_range, "pbr", shade_tile=shade_tile_pbr)`` is the
    tile kernel drawing through another shading pass, compiled only when a frame calls it
    (``kernels.tile_kernels``).
    """
    f = getattr(kernel, "py_func", kernel)
    glb = {**f.__globals__, **names} if names else f.__globals__
    g = types.FunctionType(f.__code__, glb, f"{f.__name__}_{suffix}", f.__defaults__, f.__closure__)
    g.__qualname__ = f"{f.__qualname__}_{suffix}"
    g.__module__ = f.__module__
    g.__doc__ = f.__doc__
    opts = dict(getattr(kernel, "targetoptions", {}))
    opts.pop("nopython", None)  # njit's own
    opts["cache"] = True  # (a dispatcher's option, not among its targetoptions)
    if parallel is not None:
        opts.pop("parallel", None)
        if parallel:
            opts["parallel"] = True
    return njit(**opts)(g)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _emit(poly, j, vs, vc, a, c):
    poly[j, 0] = vc[a, CX]
    poly[j, 1] = vc[a, CY]
    poly[j, 2] = vs[a, CW]
    poly[j, 3] = vs[a, CD]
    poly[j, 4] = 0.0
    poly[j, 5] = 0.0
    poly[j, 6] = 0.0
    poly[j, 4 + c] = 1.0


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _emit_cut(poly, j, vs, vc, a, b, ia, ib, near):
    # point on edge a->b where d == near; ia, ib are the corner numbers (0..2)
    da = np.float64(vs[a, CD])
    t = (near - da) / (np.float64(vs[b, CD]) - da)
    poly[j, 0] = vc[a, CX] + t * (vc[b, CX] - vc[a, CX])
    poly[j, 1] = vc[a, CY] + t * (vc[b, CY] - vc[a, CY])
    poly[j, 2] = np.float64(vs[a, CW]) + t * (np.float64(vs[b, CW]) - np.float64(vs[a, CW]))
    poly[j, 3] = near
    poly[j, 4] = 0.0
    poly[j, 5] = 0.0
    poly[j, 6] = 0.0
    poly[j, 4 + ia] += 1.0 - t
    poly[j, 4 + ib] += t


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _project(poly, j, out, r, width, height):
    cw = poly[j, 2]
    out[r, PX] = (poly[j, 0] / cw + 1.0) * 0.5 * width
    out[r, PY] = (1.0 - poly[j, 1] / cw) * 0.5 * height
    out[r, PQ] = 1.0 / cw
    out[r, PZQ] = poly[j, 3] / cw
    out[r, PB0] = poly[j, 4]
    out[r, PB1] = poly[j, 5]
    out[r, PB2] = poly[j, 6]


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _load(out, r, vs, v):
    cw = np.float64(vs[v, CW])
    out[r, PX] = vs[v, SX]
    out[r, PY] = vs[v, SY]
    out[r, PQ] = 1.0 / cw
    out[r, PZQ] = np.float64(vs[v, CD]) / cw
    out[r, PB0] = 0.0
    out[r, PB1] = 0.0
    out[r, PB2] = 0.0
    out[r, PB0 + r] = 1.0


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def triangle_piece(vs, vc, va, vb, vcc, piece, near, far, width, height, poly, out):
    """
    Piece `piece` (0 or 1) of the triangle with vertex rows `va, vb, vcc`.

    A triangle wholly in front of the near plane is piece 0; one crossing it becomes a
    triangle or a quad (two pieces, fanned from the first polygon corner). Orientation
    is preserved.

    Parameters
    ----------
    vs, vc : (N, 4), (N, 2) float64
      Output of `transform_vertices`.
    poly : (4, 7) float64
      Scratch.
    out : (3, 7) float64
      Filled with ``sx, sy, 1/w, d/w, b0, b1, b2`` per piece corner.

    Returns
    -------
    ok : bool
      False when the piece does not exist (behind the near plane, beyond the far plane,
      or a triangle that needs fewer pieces).
    """
    da = np.float64(vs[va, CD])
    db = np.float64(vs[vb, CD])
    dc = np.float64(vs[vcc, CD])
    if da > far and db > far and dc > far:
        return False
    ina = da >= near
    inb = db >= near
    inc = dc >= near
    if ina and inb and inc:
        if piece != 0:
            return False
        _load(out, _0, vs, va)
        _load(out, _1, vs, vb)
        _load(out, _2, vs, vcc)
        return True
    if not (ina or inb or inc):
        return False
    # Sutherland-Hodgman against d >= near
    j = _0
    ids = (va, vb, vcc)
    ins = (ina, inb, inc)
    for e in range(3):
        f = (e + 1) % 3
        a = ids[e]
        b = ids[f]
        if ins[e]:
            _emit(poly, j, vs, vc, a, e)
            j += 1
        if ins[e] != ins[f]:
            _emit_cut(poly, j, vs, vc, a, b, e, f, near)
            j += 1
    if piece == 0:
        _project(poly, _0, out, _0, width, height)
        _project(poly, _1, out, _1, width, height)
        _project(poly, _2, out, _2, width, height)
        return True
    if j < 4:
        return False
    _project(poly, _0, out, _0, width, height)
    _project(poly, _2, out, _1, width, height)
    _project(poly, _3, out, _2, width, height)
    return True


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def signed_area(out):
    """Twice the signed screen area of a piece (> 0: clockwise on screen = counter-clockwise in NDC)."""
    return (out[1, PX] - out[0, PX]) * (out[2, PY] - out[0, PY]) - \
        (out[2, PX] - out[0, PX]) * (out[1, PY] - out[0, PY])


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def cull6(x0, y0, x1, y1, x2, y2, flip, double_sided, width, height):
    """
    Cull a screen triangle and find the pixels whose centres its bounding box contains.

    Parameters
    ----------
    x0, y0, x1, y1, x2, y2 : float
      Screen corners in pixels (y down).
    flip : bool
      Clockwise front faces (``left_handed`` XOR a mirroring instance matrix).
    double_sided : bool
      Keep back faces.

    Returns
    -------
    ok, back : bool
      Drawn at all; is a back face.
    px0, px1, py0, py1 : int
      Inclusive pixel range, clipped to the screen.
    """
    # the signed area first: cheap, and it rejects the back half of a closed mesh
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    if not (area == area) or area == 0.0:
        return False, False, 0, -1, 0, -1
    # screen y points down, so a counter-clockwise (front) triangle has negative area here
    back = (area > 0.0) != flip
    if back and not double_sided:
        return False, back, 0, -1, 0, -1
    # then the pixel-centre box: it rejects most of the rest of a dense mesh
    # (conditional expressions, not min/max: the same values, as numba's min(a, b) is b if b < a
    # else a, without compiling its min/max for every combination of argument types)
    m = x2 if x2 < x1 else x1
    xmin = m if m < x0 else x0
    m = x2 if x2 > x1 else x1
    xmax = m if m > x0 else x0
    m = y2 if y2 < y1 else y1
    ymin = m if m < y0 else y0
    m = y2 if y2 > y1 else y1
    ymax = m if m > y0 else y0
    if not (xmax >= 0.0 and ymax >= 0.0 and xmin <= width and ymin <= height):
        return False, False, 0, -1, 0, -1
    px0 = int(math.ceil((-1.0 if -1.0 > xmin else xmin) - 0.5))
    px0 = 0 if 0 > px0 else px0
    wx = width + 1.0
    px1 = int(math.floor((wx if wx < xmax else xmax) - 0.5))
    px1 = width - 1 if width - 1 < px1 else px1
    if px1 < px0:
        return False, False, 0, -1, 0, -1
    py0 = int(math.ceil((-1.0 if -1.0 > ymin else ymin) - 0.5))
    py0 = 0 if 0 > py0 else py0
    hy = height + 1.0
    py1 = int(math.floor((hy if hy < ymax else ymax) - 0.5))
    py1 = height - 1 if height - 1 < py1 else py1
    if py1 < py0:
        return False, False, 0, -1, 0, -1
    return True, back, px0, px1, py0, py1


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def cull_bbox(out, flip, double_sided, width, height):
    """`cull6` on a piece from `triangle_piece`."""
    return cull6(out[0, PX], out[0, PY], out[1, PX], out[1, PY], out[2, PX], out[2, PY],
                 flip, double_sided, width, height)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def edge4(xi, yi, xj, yj):
    """
    Edge function coefficients of the edge from (xi, yi) to (xj, yj), in a canonical order.

    The shared edge of two triangles gives exactly negated values at every point,
    so pixel centres on it are covered by at least one of them (no cracks).

    Returns
    -------
    ax, ay, ex, ey, s : float
      ``e(px, py) = s * ((px - ax) * ey - (py - ay) * ex)``.
    """
    # written as selects, not branches: the orientation of an edge is a coin toss, and
    # mispredicted branches here cost more than the arithmetic of both sides
    fw = (xi < xj) | ((xi == xj) & (yi < yj))
    ax = xi if fw else xj
    ay = yi if fw else yj
    bx = xj if fw else xi
    by = yj if fw else yi
    return ax, ay, bx - ax, by - ay, 1.0 if fw else -1.0


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _edges(ax, ay, bx, by, cx, cy):
    """The three `edge4` of a screen triangle, as `raster_tiles` sets them up, each with its sign
    folded into ``-1 / area``: ``s * e * ra == e * (s * ra)`` bit for bit (``s = +-1``: both are
    the exact product ``+-e * ra``, rounded once), one multiply less per pixel and edge."""
    area = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay)
    ra = -1.0 / area
    a0x, a0y, e0x, e0y, s0 = edge4(bx, by, cx, cy)
    a1x, a1y, e1x, e1y, s1 = edge4(cx, cy, ax, ay)
    a2x, a2y, e2x, e2y, s2 = edge4(ax, ay, bx, by)
    return (a0x, a0y, e0x, e0y, s0 * ra, a1x, a1y, e1x, e1y, s1 * ra, a2x, a2y, e2x, e2y, s2 * ra)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _covers(px, py, edges):
    """Whether pixel (px, py)'s centre is inside: `raster_tiles`' edge test, with its operands in its
    order (``l = s * e * ra`` there, the same value as ``e * (s * ra)`` here)."""
    a0x, a0y, e0x, e0y, r0, a1x, a1y, e1x, e1y, r1, a2x, a2y, e2x, e2y, r2 = edges
    yc = py + 0.5
    xc = px + 0.5
    l0 = ((xc - a0x) * e0y - (yc - a0y) * e0x) * r0
    l1 = ((xc - a1x) * e1y - (yc - a1y) * e1x) * r1
    l2 = ((xc - a2x) * e2y - (yc - a2y) * e2x) * r2
    return (l0 >= 0.0) & (l1 >= 0.0) & (l2 >= 0.0)


#: `tight_box` looks at the pixel centres of boxes up to this many pixels
TIGHT_MAX = 16


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, inline='always')
def tight_box(ax, ay, bx, by, cx, cy, px0, px1, py0, py1):
    """
    The box of the pixel centres a small screen triangle covers, by the rasteriser's own test.

    For a box of at most `TIGHT_MAX` pixels, every centre is tested with exactly the edge
    arithmetic of `raster_tiles` (same operands, same order, so the same verdicts); larger
    boxes are returned unchanged. Sub-pixel triangles of a dense mesh mostly cover no
    centre at all: rejected here, they are never binned or visited again.

    Returns
    -------
    px0, px1, py0, py1 : int
      The shrunk inclusive box; ``px1 < px0`` when no centre is covered.
    cov : int
      0 when not known (a box larger than `TIGHT_MAX`, or nothing covered); else the covered
      centres as bits ``(py - py0) * w + (px - px0)`` of the shrunk box, where ``w`` (the
      width of the box before shrinking, at most 16) is in ``cov >> 16``: `raster_tiles`
      then visits exactly those pixels.
    """
    w = px1 - px0 + 1
    h = py1 - py0 + 1
    # fixed lanes, no branch on coverage: two for one or two pixels (most boxes of a dense
    # mesh at a low resolution), sixteen (vector code) for the rest of 4 x 4 and for the
    # thin shapes 16 x 1, 8 x 2, 1 x 16, 2 x 8; the loop for 3 x 5 and 5 x 3 only.
    # Inlined (numba IR) into setup_range: LLVM did not, and the call showed in its profile
    n = w * h
    if n <= 2:
        return _tight_2(ax, ay, bx, by, cx, cy, px0, px1, py0, py1)
    if w <= 4 and h <= 4:
        return _tight_16(ax, ay, bx, by, cx, cy, px0, py0, w, h, _2)
    if n > TIGHT_MAX:
        return px0, px1, py0, py1, 0
    if h == 1:
        return _tight_16(ax, ay, bx, by, cx, cy, px0, py0, w, h, _4)
    if h == 2:
        return _tight_16(ax, ay, bx, by, cx, cy, px0, py0, w, h, _3)
    if w == 1:
        return _tight_16(ax, ay, bx, by, cx, cy, px0, py0, w, h, _0)
    if w == 2:
        return _tight_16(ax, ay, bx, by, cx, cy, px0, py0, w, h, _1)
    return _tight_loop(ax, ay, bx, by, cx, cy, px0, px1, py0, py1)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _tight_loop(ax, ay, bx, by, cx, cy, px0, px1, py0, py1):
    """`tight_box` for any box, one pixel centre at a time."""
    w = px1 - px0 + 1
    if w * (py1 - py0 + 1) > TIGHT_MAX:
        return px0, px1, py0, py1, 0
    edges = _edges(ax, ay, bx, by, cx, cy)
    box = (px1 + 1, px0 - 1, py1 + 1, py0 - 1, _0)
    for py in range(py0, py1 + 1):
        for px in range(px0, px1 + 1):
            box = _grow(box, _covers(px, py, edges), px, py, (py - py0) * w + (px - px0))
    return _shrunk(box, px0, py0, w)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _tight_16(ax, ay, bx, by, cx, cy, px0, py0, w, h, cl):
    """`tight_box` for a box of at most ``2**cl`` columns and ``16 >> cl`` rows: 16 fixed lanes
    (lane k at column ``k & (2**cl - 1)``, row ``k >> cl``), those outside the box masked off."""
    edges = _edges(ax, ay, bx, by, cx, cy)
    box = (px0 + w, px0 - 1, py0 + h, py0 - 1, _0)
    cm = (1 << cl) - 1
    for k in range(16):
        c = k & cm
        r = k >> cl
        box = _grow(box, _covers(px0 + c, py0 + r, edges) & (c < w) & (r < h), px0 + c, py0 + r, r * w + c)
    return _shrunk(box, px0, py0, w)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _grow(box, inside, px, py, bit):
    """The covered box and bits ``(nx0, nx1, ny0, ny1, bits)``, with pixel (px, py) added when
    `inside` (selects, not branches)."""
    nx0, nx1, ny0, ny1, mk = box
    return ((px if px < nx0 else nx0) if inside else nx0, (px if px > nx1 else nx1) if inside else nx1,
            (py if py < ny0 else ny0) if inside else ny0, (py if py > ny1 else ny1) if inside else ny1,
            mk | (np.int64(inside) << bit))


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _shrunk(box, px0, py0, w):
    """`tight_box`'s result from a grown box: bits re-based on the shrunk box's corner, its row stride `w` on top."""
    nx0, nx1, ny0, ny1, mk = box
    if mk == 0:
        return nx0, nx1, ny0, ny1, 0
    mk >>= (ny0 - py0) * w + (nx0 - px0)
    return nx0, nx1, ny0, ny1, mk | (w << 16)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _tight_2(ax, ay, bx, by, cx, cy, px0, px1, py0, py1):
    """`tight_box` for a box of one or two pixels: its first and last pixel as two lanes (the same
    one for one pixel)."""
    edges = _edges(ax, ay, bx, by, cx, cy)
    in0 = _covers(px0, py0, edges)
    in1 = _covers(px1, py1, edges)
    if not (in0 | in1):
        return px1 + 1, px0 - 1, py1 + 1, py0 - 1, 0
    two = in0 & in1 & ((px1 != px0) | (py1 != py0))
    mk = 1 + np.int64(two) * 2
    nx0 = px0 if in0 else px1
    nx1 = px1 if in1 else px0
    ny0 = py0 if in0 else py1
    ny1 = py1 if in1 else py0
    return nx0, nx1, ny0, ny1, mk | ((px1 - px0 + 1) << 16)
