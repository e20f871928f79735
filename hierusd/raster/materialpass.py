"""
The shading pass of batches with a UsdPreviewSurface material, and of every batch under lights
the simple pass does not draw (a dome, area lights). L2: numba.

It reads what the visibility pass left per pixel of a tile (the piece that won it, two
barycentrics, whether it faces away, its distance to the nearest edge) and writes colour, alpha,
normal, ids and the ``albedo`` and ``st`` AOVs. Its kernels are built apart from the plain
pass, so frames without materials never compile it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry.looks import C_KIND, I_NORMAL, K_CONST
from .brdf import (SURF_LEN, S_DB, S_DG, S_DR, S_EB, S_EG, S_ER, S_NX, S_NY, S_NZ, S_OPACITY, preview_surface,
                   simple_lighting)
from .framebuffer import clear_row
from .shading import ray
from .surface import bary_gradient, finish, perturb_normal, plane_bary, set_rows, split_rows, triangle_setup

# per-frame parameters (`frame_params`)
F_UNLIT, F_LIGHT_SCALE, F_BRDF_DOME, F_SIMPLE_DOME, F_DOME_KD, F_DOME_KS, F_AMBIENT, F_ALBEDO_AMBIENT, \
    F_MAT_SPECULAR, F_SHININESS, F_BACK = range(11)
F_LEN = 14


def frame_params(fl) -> np.ndarray:
    """The scalars of a `lighting.FrameLights` as one array (the kernels' argument)."""
    p = np.zeros(F_LEN)
    p[F_UNLIT] = fl.unlit
    p[F_LIGHT_SCALE] = fl.light_scale
    p[F_BRDF_DOME] = fl.brdf_dome
    p[F_SIMPLE_DOME] = fl.simple_dome
    p[F_DOME_KD] = fl.dome_diffuse
    p[F_DOME_KS] = fl.dome_specular
    p[F_AMBIENT] = fl.ambient
    p[F_ALBEDO_AMBIENT] = fl.albedo_ambient
    p[F_MAT_SPECULAR] = fl.mat_specular
    p[F_SHININESS] = fl.shininess
    p[F_BACK:F_BACK + 3] = fl.backward
    return p


def ray_constants(view, proj, width: int, height: int) -> np.ndarray:
    """
    (6, 3): the world ray through raster sample (x, y) (pixel centres at + 0.5) is origin
    ``O0 + x Ox + y Oy``, direction ``D0 + x Dx + y Dy`` (rows O0 Ox Oy D0 Dx Dy).
    """
    inv = np.linalg.inv(np.asarray(proj, np.float64) @ np.asarray(view, np.float64))

    def at(x, y, z):
        h = inv @ np.array([2.0 * x / width - 1.0, 1.0 - 2.0 * y / height, z, 1.0])
        return h[:3] / h[3]

    def od(x, y):
        o = at(x, y, -1.0)
        return o, at(x, y, 0.0) - o

    o0, d0 = od(0.0, 0.0)
    o1, d1 = od(1.0, 0.0)
    o2, d2 = od(0.0, 1.0)
    return np.stack([o0, o1 - o0, o2 - o0, d0, d1 - d0, d2 - d0])


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def _unit(x, y, z):
    ln = math.sqrt(x * x + y * y + z * z)
    if ln > 0.0:
        return x / ln, y / ln, z / ln
    return x, y, z


# what the lit passes read past the plain pass's 9 values of `look` (one flat tuple: numba's parallel
# kernels take no tuple inside a tuple), built by `batch_arrays` + `frame_arrays`
(X_USE_MATERIAL, X_MAT, X_VARYINGS, X_ST_SLOT, X_INST, X_TEXELS, X_HALF, X_LEVELS, X_NLEVELS, X_TSLOTS, X_LIGHTS,
 X_FP, X_SH, X_PF, X_ROT, X_LUT, X_RAYS, X_ALB, X_STB, X_ZPREV) = range(9, 29)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def shade_pixel(ex, base, dyn, nd, has_tex, tri, a, b, c, w0, w1, w2, nx, ny, nz, x, y, surf, val):
    """
    Colour of one pixel of a material batch: (r, g, b, opacity, albedo r g b, s, t, world normal x y z).
    `base` holds the material's constant inputs, ``dyn[:nd]`` the rows that vary (textures with `has_tex`);
    (x, y) is the sample position (pixel centre), n the interpolated world normal facing the viewer.
    """
    mat, varyings, st_slot, rays = ex[X_MAT], ex[X_VARYINGS], ex[X_ST_SLOT], ex[X_RAYS]
    texels, half, levels, nlevels, tslots = ex[X_TEXELS], ex[X_HALF], ex[X_LEVELS], ex[X_NLEVELS], ex[X_TSLOTS]
    fp = ex[X_FP]
    ox, oy, oz, dx, dy, dz = ray(rays, x, y)
    b0, b1, b2, px, py, pz = plane_bary(tri, ox, oy, oz, dx, dy, dz)
    for q in range(SURF_LEN):
        surf[q] = base[q]
    if nd > 0:
        d0x = d1x = d2x = d0y = d1y = d2y = 0.0
        if has_tex:  # the screen derivatives of the barycentrics (the mip level)
            d0x, d1x, d2x, d0y, d1y, d2y = bary_gradient(tri, rays, ox, oy, oz, dx, dy, dz)
        set_rows(mat, dyn, nd, varyings, a, b, c, w0, w1, w2, d0x, d1x, d2x, d0y, d1y, d2y,
                 texels, half, levels, nlevels, tslots, surf, val)
    finish(surf)
    if mat[I_NORMAL, C_KIND] != K_CONST:
        nx, ny, nz = perturb_normal(mat, varyings, tri, a, b, c, nx, ny, nz, surf[S_NX], surf[S_NY], surf[S_NZ])
    op = surf[S_OPACITY]
    s = t = 0.0
    if st_slot >= 0:
        s = w0 * varyings[st_slot, a, 0] + w1 * varyings[st_slot, b, 0] + w2 * varyings[st_slot, c, 0]
        t = w0 * varyings[st_slot, a, 1] + w1 * varyings[st_slot, b, 1] + w2 * varyings[st_slot, c, 1]
    # the unlit base colour (before the pre-multiplication by opacity)
    inv = 1.0 / op if op > 0.0 else 0.0
    ar, ag, ab = surf[S_DR] * inv, surf[S_DG] * inv, surf[S_DB] * inv
    if fp[F_UNLIT] != 0.0:
        return (surf[S_DR] + surf[S_ER], surf[S_DG] + surf[S_EG], surf[S_DB] + surf[S_EB], op, ar, ag, ab, s, t,
                nx, ny, nz)
    vx, vy, vz = _unit(-dx, -dy, -dz)
    r, g, bl = preview_surface(surf, nx, ny, nz, vx, vy, vz, px, py, pz, ex[X_LIGHTS], fp[F_LIGHT_SCALE],
                               fp[F_BRDF_DOME] != 0.0, ex[X_SH], ex[X_PF], ex[X_ROT], fp[F_DOME_KD], fp[F_DOME_KS],
                               ex[X_LUT])
    return r, g, bl, op, ar, ag, ab, s, t, nx, ny, nz


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def simple_pixel(ex, ar, ag, ab, nx, ny, nz, x, y, tri):
    """Colour of one pixel of a batch without a material under the frame's lights (simple lighting)."""
    fp = ex[X_FP]
    if fp[F_UNLIT] != 0.0:
        return ar, ag, ab
    ox, oy, oz, dx, dy, dz = ray(ex[X_RAYS], x, y)
    _b0, _b1, _b2, px, py, pz = plane_bary(tri, ox, oy, oz, dx, dy, dz)
    return simple_lighting(ar, ag, ab, nx, ny, nz, px, py, pz, fp[F_BACK], fp[F_BACK + 1], fp[F_BACK + 2],
                           ex[X_LIGHTS], fp[F_AMBIENT], fp[F_ALBEDO_AMBIENT], fp[F_MAT_SPECULAR], fp[F_SHININESS],
                           fp[F_SIMPLE_DOME] != 0.0, ex[X_SH], ex[X_PF], ex[X_ROT], fp[F_DOME_KD], fp[F_DOME_KS],
                           ex[X_LUT])


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def composite(r, g, b, op, background):
    """Straight colour and alpha of a surface of (premultiplied diffuse) colour rgb and opacity `op` over the
    background."""
    ba = background[3]
    alpha = op + ba * (1.0 - op)
    if op >= 1.0:
        return r, g, b, alpha
    if alpha > 0.0:
        kb = ba * (1.0 - op)
        return (r + background[0] * kb) / alpha, (g + background[1] * kb) / alpha, (b + background[2] * kb) / alpha, \
            alpha
    return 0.0, 0.0, 0.0, 0.0


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def corner_normals(t, i, points, tris, normals, nmat, has_n, left_handed):
    """Corners a, b, c (int64) of triangle t and its world normals at them (its face normal three times without
    `has_n`), as 12 values."""
    a = np.int64(tris[t, 0])
    b = np.int64(tris[t, 1])
    c = np.int64(tris[t, 2])
    if has_n:
        x0, y0, z0 = np.float64(normals[a, 0]), np.float64(normals[a, 1]), np.float64(normals[a, 2])
        x1, y1, z1 = np.float64(normals[b, 0]), np.float64(normals[b, 1]), np.float64(normals[b, 2])
        x2, y2, z2 = np.float64(normals[c, 0]), np.float64(normals[c, 1]), np.float64(normals[c, 2])
        return (a, b, c,
                nmat[i, 0, 0] * x0 + nmat[i, 0, 1] * y0 + nmat[i, 0, 2] * z0,
                nmat[i, 1, 0] * x0 + nmat[i, 1, 1] * y0 + nmat[i, 1, 2] * z0,
                nmat[i, 2, 0] * x0 + nmat[i, 2, 1] * y0 + nmat[i, 2, 2] * z0,
                nmat[i, 0, 0] * x1 + nmat[i, 0, 1] * y1 + nmat[i, 0, 2] * z1,
                nmat[i, 1, 0] * x1 + nmat[i, 1, 1] * y1 + nmat[i, 1, 2] * z1,
                nmat[i, 2, 0] * x1 + nmat[i, 2, 1] * y1 + nmat[i, 2, 2] * z1,
                nmat[i, 0, 0] * x2 + nmat[i, 0, 1] * y2 + nmat[i, 0, 2] * z2,
                nmat[i, 1, 0] * x2 + nmat[i, 1, 1] * y2 + nmat[i, 1, 2] * z2,
                nmat[i, 2, 0] * x2 + nmat[i, 2, 1] * y2 + nmat[i, 2, 2] * z2)
    ux = np.float64(points[b, 0]) - points[a, 0]
    uy = np.float64(points[b, 1]) - points[a, 1]
    uz = np.float64(points[b, 2]) - points[a, 2]
    vx = np.float64(points[c, 0]) - points[a, 0]
    vy = np.float64(points[c, 1]) - points[a, 1]
    vz = np.float64(points[c, 2]) - points[a, 2]
    nx = uy * vz - uz * vy
    ny = uz * vx - ux * vz
    nz = ux * vy - uy * vx
    if left_handed:
        nx, ny, nz = -nx, -ny, -nz
    wx = nmat[i, 0, 0] * nx + nmat[i, 0, 1] * ny + nmat[i, 0, 2] * nz
    wy = nmat[i, 1, 0] * nx + nmat[i, 1, 1] * ny + nmat[i, 1, 2] * nz
    wz = nmat[i, 2, 0] * nx + nmat[i, 2, 1] * ny + nmat[i, 2, 2] * nz
    wx, wy, wz = _unit(wx, wy, wz)
    return a, b, c, wx, wy, wz, wx, wy, wz, wx, wy, wz


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def no_setup(pd, k, t, i, scene, extra):
    """The lit passes keep no per-piece table (they look a triangle up once per run of pixels)."""
    pass


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def lit_tile(s, e, X0, Y0, X1, Y1, tile, fresh, items, slots, tid, ob0, ob1, bk, ed, pd, scene, look, fb, extra):
    """
    The shading pass of one tile under the frame's lights (`lighting.Lighting.frame`), with the plain pass's
    parameters (`shading.shade_tile`): a material batch through UsdPreviewSurface, any other through Storm's
    simple lighting; writes colour, alpha, normal, ids and (where allocated) the albedo and st AOVs. ``look[9:]``
    are `batch_arrays` + `frame_arrays` (``X_*``). A cut-out fragment (opacity 0 under opacityThreshold) leaves
    the pixel as it was before this batch (its depth from ``ex[X_ZPREV]``).
    """
    (vs, vc, points, tris, normals, colors, opacity, inst_colors, inst_ids, color, nmat, flips, double_sided,
     left_handed, smooth, inst_base, prim_id, near, far) = scene
    background, wire, wire_width, wire_color, ex = look[3], look[4], look[5], look[6], look
    zbuf, rgba, nrm, pid, iid = fb[0], fb[1], fb[2], fb[3], fb[4]
    use_material, mat, varyings, st_slot, inst = ex[X_USE_MATERIAL], ex[X_MAT], ex[X_VARYINGS], ex[X_ST_SLOT], \
        ex[X_INST]
    alb, stb, zprev = ex[X_ALB], ex[X_STB], ex[X_ZPREV]
    has_n = normals.shape[0] > 0 and smooth
    has_c = colors.shape[0] > 0
    has_o = opacity.shape[0] > 0
    has_ic = inst_colors.shape[0] > 0
    has_ids = inst_ids.shape[0] > 0
    want_n = nrm.shape[0] > 0
    want_alb = alb.shape[0] > 0
    want_st = stb.shape[0] > 0
    cut = zprev.shape[0] > 0
    hw = 0.5 * wire_width
    tri = np.empty(16)
    surf = np.empty(SURF_LEN)
    val = np.empty(4)
    a = b = c = np.int64(0)
    # the material's constant inputs once per tile; the rows that vary, per pixel
    base = np.zeros(SURF_LEN)
    dyn = np.empty(mat.shape[0], np.int64)
    nd = np.int64(0)
    has_tex = False
    if use_material:
        nd, has_tex = split_rows(mat, dyn)
        cst = np.empty(mat.shape[0], np.int64)
        nc = np.int64(0)
        for row in range(mat.shape[0]):
            if mat[row, C_KIND] == K_CONST:
                cst[nc] = row
                nc += 1
        set_rows(mat, cst, nc, varyings, a, b, c, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                 ex[X_TEXELS], ex[X_HALF], ex[X_LEVELS], ex[X_NLEVELS], ex[X_TSLOTS], base, val)
    last = np.int64(-1)
    i = np.int64(0)
    n0x = n0y = n0z = n1x = n1y = n1z = n2x = n2y = n2z = 0.0
    for py in range(Y0, Y1 + 1):
        for px in range(X0, X1 + 1):
            loc = (py - Y0) * tile + (px - X0)
            item = tid[loc]
            if item < 0:
                if fresh:
                    clear_row(py, px, px + 1, zbuf, rgba, nrm, pid, iid, background)
                continue
            sl = np.int64(items[s + item] >> 1)
            if sl != last:
                last = sl
                i = np.int64(slots[sl, 5])
                a, b, c, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z = corner_normals(
                    np.int64(slots[sl, 0]), i, points, tris, normals, nmat, has_n, left_handed)
                triangle_setup(inst, i, points, a, b, c, tri)
            w0 = ob0[loc]
            w1 = ob1[loc]
            w2 = 1.0 - w0 - w1
            wx, wy, wz = _unit(w0 * n0x + w1 * n1x + w2 * n2x, w0 * n0y + w1 * n1y + w2 * n2y,
                               w0 * n0z + w1 * n1z + w2 * n2z)
            if bk[loc]:
                wx, wy, wz = -wx, -wy, -wz
            x = px + 0.5
            y = py + 0.5
            sst = tst = 0.0
            if use_material:
                r, g, bl, op, ar, ag, ab, sst, tst, wx, wy, wz = shade_pixel(
                    ex, base, dyn, nd, has_tex, tri, a, b, c, w0, w1, w2, wx, wy, wz, x, y, surf, val)
                if cut and op <= 0.0:  # a hole: the pixel stays as the batches before this one left it
                    if fresh:
                        clear_row(py, px, px + 1, zbuf, rgba, nrm, pid, iid, background)
                    else:
                        zbuf[py, px] = zprev[py, px]
                    continue
            else:
                if has_ic:
                    ar = np.float64(inst_colors[inst_base + i, 0])
                    ag = np.float64(inst_colors[inst_base + i, 1])
                    ab = np.float64(inst_colors[inst_base + i, 2])
                elif has_c:
                    ar = w0 * colors[a, 0] + w1 * colors[b, 0] + w2 * colors[c, 0]
                    ag = w0 * colors[a, 1] + w1 * colors[b, 1] + w2 * colors[c, 1]
                    ab = w0 * colors[a, 2] + w1 * colors[b, 2] + w2 * colors[c, 2]
                else:
                    ar = color[0]
                    ag = color[1]
                    ab = color[2]
                op = 1.0
                if has_o:
                    op = min(max(w0 * opacity[a] + w1 * opacity[b] + w2 * opacity[c], 0.0), 1.0)
                r, g, bl = simple_pixel(ex, ar, ag, ab, wx, wy, wz, x, y, tri)
                r *= op
                g *= op
                bl *= op
                if st_slot >= 0:
                    sst = w0 * varyings[st_slot, a, 0] + w1 * varyings[st_slot, b, 0] + w2 * varyings[st_slot, c, 0]
                    tst = w0 * varyings[st_slot, a, 1] + w1 * varyings[st_slot, b, 1] + w2 * varyings[st_slot, c, 1]
            if wire and ed[loc] < hw:
                r = wire_color[0] * op
                g = wire_color[1] * op
                bl = wire_color[2] * op
            r, g, bl, alpha = composite(r, g, bl, op, background)
            rgba[py, px, 0] = r
            rgba[py, px, 1] = g
            rgba[py, px, 2] = bl
            rgba[py, px, 3] = alpha
            if want_n:
                nrm[py, px, 0] = wx
                nrm[py, px, 1] = wy
                nrm[py, px, 2] = wz
            if want_alb:
                alb[py, px, 0] = ar
                alb[py, px, 1] = ag
                alb[py, px, 2] = ab
            if want_st:
                stb[py, px, 0] = sst
                stb[py, px, 1] = tst
            if has_ids:
                pid[py, px] = inst_ids[inst_base + i, 0]
                iid[py, px] = inst_ids[inst_base + i, 1]
            else:
                pid[py, px] = prim_id
                iid[py, px] = inst_base + i


def _variants():
    """
    The lit passes as raster kernel pairs of their own (`kernels.tile_kernels`), from the smallest: a batch
    without a material in a frame without a dome compiles neither the UsdPreviewSurface nor the dome code; a
    material without textures compiles no texture code.
    """
    from . import brdf as _brdf
    from . import surface as _surface
    from . import textures as _textures
    from .kernels import tile_kernels
    from .vertex import variant

    # no material, no dome
    sl = variant(_brdf.simple_lighting, "nodome", simple_dome=_brdf.no_dome)
    sp = variant(simple_pixel, "nodome", simple_lighting=sl)
    simple = variant(lit_tile, "simple", simple_pixel=sp, shade_pixel=no_material)
    # no material, a dome
    simple_dome = variant(lit_tile, "simpledome", shade_pixel=no_material)
    # the material passes draw only batches with a material (`pass_for`): no simple lighting compiled in
    # (unused code in the pixel loop made the loop itself slower: a dome frame's pass without it, 1.3x faster)
    # materials without textures, no dome
    ev = variant(_surface.eval_input, "plain", lookup=_textures.no_lookup)
    sr = variant(_surface.set_rows, "plain", eval_input=ev)
    ps = variant(_brdf.preview_surface, "plain", preview_dome=_brdf.no_preview_dome)
    px = variant(shade_pixel, "plain", set_rows=sr, preview_surface=ps)
    plain = variant(lit_tile, "plain", shade_pixel=px, set_rows=sr, simple_pixel=no_simple)
    # materials without textures, a dome
    pxd = variant(shade_pixel, "plaindome", set_rows=sr)
    plain_dome = variant(lit_tile, "plaindome", shade_pixel=pxd, set_rows=sr, simple_pixel=no_simple)
    # textured materials, no dome
    tx = variant(shade_pixel, "tex", preview_surface=ps)
    textured = variant(lit_tile, "tex", shade_pixel=tx, simple_pixel=no_simple)
    # textured materials, a dome
    full = variant(lit_tile, "full", simple_pixel=no_simple)
    return {name: tile_kernels(fn, "lit_" + name, setup=no_setup)
            for name, fn in (("simple", simple), ("simpledome", simple_dome), ("plain", plain),
                             ("plaindome", plain_dome), ("textured", textured), ("full", full))}


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def no_material(ex, base, dyn, nd, has_tex, tri, a, b, c, w0, w1, w2, nx, ny, nz, x, y, surf, val):
    """`shade_pixel`'s stand-in in the passes for batches without a material (never called there)."""
    return 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, nx, ny, nz


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def no_simple(ex, ar, ag, ab, nx, ny, nz, x, y, tri):
    """`simple_pixel`'s stand-in in the passes for batches with a material (never called there)."""
    return ar, ag, ab


_KERNELS: dict = {}


def kernels(name: str):
    """(parallel, serial) raster kernels of lit pass `name` (``simple``, ``simpledome``, ``plain``, ``plaindome``,
    ``textured``, ``full``)."""
    if not _KERNELS:
        _KERNELS.update(_variants())
    return _KERNELS[name]


_E3 = np.zeros((0, 3), np.float32)
_E1 = np.zeros(0, np.float32)
_EV = np.zeros((0, 0, 4), np.float32)
_ET = np.zeros(0, np.uint16)
_EL = np.zeros((0, 16, 4), np.int64)
_EN = np.zeros(0, np.int64)
_ES = np.zeros((0, 101), np.int64)
_EMAT = np.zeros((13, 31))
for _a in (_E3, _E1, _EV, _ET, _EL, _EN, _ES, _EMAT):
    _a.flags.writeable = False
_HALF = []


def half_table() -> np.ndarray:
    """The half-float decoding table (made once per process)."""
    if not _HALF:
        from ..geometry.looks import half_table as _make

        t = _make()
        t.flags.writeable = False
        _HALF.append(t)
    return _HALF[0]


def _ro(a, dtype) -> np.ndarray:
    """A read-only C-contiguous copy (one type per kernel argument, whatever the source)."""
    a = np.array(a, dtype=dtype, order="C", copy=True)
    a.flags.writeable = False
    return a


def frame_arrays(drawlist, lighting, view, proj, camera_to_world, width: int, height: int) -> tuple:
    """
    What every batch of a frame shares in the lit passes: (texels, half, levels, nlevels, slots, lights, params,
    sh, prefiltered, to_dome, lut, rays), all read-only, and whether the frame has a dome.
    """
    fl = lighting.frame(camera_to_world)
    ts = getattr(drawlist, "textures", None)
    tex = (_ET, _EMPTY_HALF, _EL, _EN, _ES) if ts is None else (ts.texels, half_table(), ts.levels, ts.nlevels,
                                                                  ts.slots)
    dome = bool(fl.brdf_dome or fl.simple_dome)
    return (*tex, _ro(fl.lights, np.float64).reshape(-1, 13), _ro(frame_params(fl), np.float64),
            _ro(fl.sh, np.float64), _ro(fl.prefiltered, np.float32), _ro(fl.to_dome, np.float64),
            _ro(fl.lut, np.float64), _ro(ray_constants(view, proj, width, height), np.float64)), dome


_EMPTY_HALF = np.zeros(1, np.float32)
_EMPTY_HALF.flags.writeable = False


def batch_arrays(batch) -> tuple:
    """(use_material, mat, varyings, st_slot) of a batch for the lit passes."""
    m = batch.material
    v = batch.varyings if batch.varyings is not None else _EV
    if m is None:
        return np.bool_(False), _EMAT, v, np.int64(0 if batch.varyings is not None else -1)
    return np.bool_(True), m.table, v, np.int64(m.st_slot)


def pass_for(batch, dome: bool, textured: bool) -> str:
    """
    The name of the smallest lit pass that draws `batch` in a frame with or without a dome, where some
    material of the frame has a texture or none has. The material batches of a frame share one pass (an
    untextured material in a textured frame takes the textured pass, where it runs no texture code): a
    still of a stage that mixes them compiles one material pass, not two.
    """
    m = batch.material
    if m is None:
        return "simpledome" if dome else "simple"
    if dome:
        return "full" if textured else "plaindome"
    return "textured" if textured else "plain"
