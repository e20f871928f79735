"""
The UsdPreviewSurface shading of one pixel: inputs evaluated, textures looked up, lights applied. L2.

Called by the material shading pass for each pixel a batch with a material won. Everything is
recomputed from the pixel's ray: the world position (the ray meets the triangle's plane), the
screen derivatives of the barycentrics (the chain rule through the ray's meeting with that
plane), from them the st derivatives that pick the mip level, and the tangent frame of
normal maps (from the triangle's positions and st, the way a per-triangle tangent is built).
"""
from __future__ import annotations

import math

from numba import njit

from ..geometry.looks import (C_BIAS, C_CHAN, C_FALLBACK, C_KIND, C_SCALE, C_SLOT, C_ST, C_TEX, C_VALUE, C_WIDTH,
                              C_WRAP_S, C_WRAP_T, C_XF, I_NORMAL, INPUTS, K_CONST, K_PRIMVAR)
from .brdf import (S_CC, S_CCR, S_DB, S_DG, S_DR, S_ER, S_IOR, S_MET, S_NX, S_OCC, S_OPACITY, S_ROUGH, S_SR, S_THR,
                   S_USESPEC)
from .textures import lookup


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def plane_bary(tri, ox, oy, oz, dx, dy, dz):
    """
    Where the ray meets the plane of `tri` (a (16,) array from `triangle_setup`): the barycentrics
    (w0, w1, w2) of corners a, b, c and the point.
    """
    nx, ny, nz = tri[9], tri[10], tri[11]
    den = nx * dx + ny * dy + nz * dz
    t = 0.0
    if den != 0.0:
        t = (nx * (tri[0] - ox) + ny * (tri[1] - oy) + nz * (tri[2] - oz)) / den
    px = ox + t * dx
    py = oy + t * dy
    pz = oz + t * dz
    # barycentrics by the dual vectors of the edges
    e1x, e1y, e1z = tri[3] - tri[0], tri[4] - tri[1], tri[5] - tri[2]
    e2x, e2y, e2z = tri[6] - tri[0], tri[7] - tri[1], tri[8] - tri[2]
    qx, qy, qz = px - tri[0], py - tri[1], pz - tri[2]
    d00, d01, d11 = tri[13], tri[14], tri[15]
    d20 = qx * e1x + qy * e1y + qz * e1z
    d21 = qx * e2x + qy * e2y + qz * e2z
    den2 = tri[12]
    w1 = (d11 * d20 - d01 * d21) / den2 if den2 != 0.0 else 0.0
    w2 = (d00 * d21 - d01 * d20) / den2 if den2 != 0.0 else 0.0
    return 1.0 - w1 - w2, w1, w2, px, py, pz


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def bary_gradient(tri, rays, ox, oy, oz, dx, dy, dz):
    """
    The screen derivatives (d/dx of w0 w1 w2, then d/dy) of `plane_bary`'s barycentrics for the ray
    (o, d) through sample (x, y) of the frame's `rays`: the chain rule through the ray's parameter at
    the plane (the origin and direction are linear in x and y), exact at the sample where a
    next-pixel difference is a step away.
    """
    nx, ny, nz = tri[9], tri[10], tri[11]
    den = nx * dx + ny * dy + nz * dz
    den2 = tri[12]
    if den == 0.0 or den2 == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    t = (nx * (tri[0] - ox) + ny * (tri[1] - oy) + nz * (tri[2] - oz)) / den
    e1x, e1y, e1z = tri[3] - tri[0], tri[4] - tri[1], tri[5] - tri[2]
    e2x, e2y, e2z = tri[6] - tri[0], tri[7] - tri[1], tri[8] - tri[2]
    d00, d01, d11 = tri[13], tri[14], tri[15]
    gx0 = gx1 = gx2 = gy0 = gy1 = gy2 = 0.0
    for axis in range(2):
        ro = 1 + axis
        rd = 4 + axis
        dt = -(nx * rays[ro, 0] + ny * rays[ro, 1] + nz * rays[ro, 2]
               + t * (nx * rays[rd, 0] + ny * rays[rd, 1] + nz * rays[rd, 2])) / den
        qx = rays[ro, 0] + t * rays[rd, 0] + dt * dx
        qy = rays[ro, 1] + t * rays[rd, 1] + dt * dy
        qz = rays[ro, 2] + t * rays[rd, 2] + dt * dz
        g1 = qx * e1x + qy * e1y + qz * e1z
        g2 = qx * e2x + qy * e2y + qz * e2z
        w1 = (d11 * g1 - d01 * g2) / den2
        w2 = (d00 * g2 - d01 * g1) / den2
        if axis == 0:
            gx0, gx1, gx2 = -w1 - w2, w1, w2
        else:
            gy0, gy1, gy2 = -w1 - w2, w1, w2
    return gx0, gx1, gx2, gy0, gy1, gy2


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def triangle_setup(inst, i, points, a, b, c, tri):
    """World corners of triangle (a, b, c) of instance `i` (column-form matrices `inst`), its plane
    normal, the Gram determinant and the Gram products e1.e1, e1.e2, e2.e2, into `tri` (16,)."""
    for k, v in enumerate((a, b, c)):
        x = points[v, 0]
        y = points[v, 1]
        z = points[v, 2]
        for r in range(3):
            tri[3 * k + r] = inst[i, r, 0] * x + inst[i, r, 1] * y + inst[i, r, 2] * z + inst[i, r, 3]
    e1x, e1y, e1z = tri[3] - tri[0], tri[4] - tri[1], tri[5] - tri[2]
    e2x, e2y, e2z = tri[6] - tri[0], tri[7] - tri[1], tri[8] - tri[2]
    tri[9] = e1y * e2z - e1z * e2y
    tri[10] = e1z * e2x - e1x * e2z
    tri[11] = e1x * e2y - e1y * e2x
    d00 = e1x * e1x + e1y * e1y + e1z * e1z
    d01 = e1x * e2x + e1y * e2y + e1z * e2z
    d11 = e2x * e2x + e2y * e2y + e2z * e2z
    tri[12] = d00 * d11 - d01 * d01
    tri[13] = d00  # the Gram products, per triangle rather than per pixel
    tri[14] = d01
    tri[15] = d11


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def _st_at(mat, row, varyings, a, b, c, w0, w1, w2):
    """The (transformed) st a texture row reads at barycentrics (w0, w1, w2)."""
    slot = int(mat[row, C_SLOT])
    if slot < 0:
        return mat[row, C_ST], mat[row, C_ST + 1]
    s = w0 * varyings[slot, a, 0] + w1 * varyings[slot, b, 0] + w2 * varyings[slot, c, 0]
    t = w0 * varyings[slot, a, 1] + w1 * varyings[slot, b, 1] + w2 * varyings[slot, c, 1]
    return (mat[row, C_XF] * s + mat[row, C_XF + 1] * t + mat[row, C_XF + 2],
            mat[row, C_XF + 3] * s + mat[row, C_XF + 4] * t + mat[row, C_XF + 5])


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def _st_step(mat, row, varyings, a, b, c, d0, d1, d2):
    """How far the (transformed) st of a texture row moves for barycentric steps (d0, d1, d2)."""
    slot = int(mat[row, C_SLOT])
    if slot < 0:
        return 0.0, 0.0
    s = d0 * varyings[slot, a, 0] + d1 * varyings[slot, b, 0] + d2 * varyings[slot, c, 0]
    t = d0 * varyings[slot, a, 1] + d1 * varyings[slot, b, 1] + d2 * varyings[slot, c, 1]
    return mat[row, C_XF] * s + mat[row, C_XF + 1] * t, mat[row, C_XF + 3] * s + mat[row, C_XF + 4] * t


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def eval_input(mat, row, varyings, a, b, c, w0, w1, w2, dw0x, dw1x, dw2x, dw0y, dw1y, dw2y,
               texels, half, levels, nlevels, slots, out):
    """Input `row` of the material table at the pixel into `out` (4,): a constant, a primvar, a texture."""
    kind = mat[row, C_KIND]
    if kind == K_CONST:
        for q in range(4):
            out[q] = mat[row, C_VALUE + q]
        return
    chan = int(mat[row, C_CHAN])
    width = int(mat[row, C_WIDTH])
    if kind == K_PRIMVAR:
        slot = int(mat[row, C_SLOT])
        for q in range(4):
            out[q] = w0 * varyings[slot, a, q] + w1 * varyings[slot, b, q] + w2 * varyings[slot, c, q]
        if width == 1:
            out[1] = out[0]
            out[2] = out[0]
        return
    s, t = _st_at(mat, row, varyings, a, b, c, w0, w1, w2)
    dsdx, dtdx = _st_step(mat, row, varyings, a, b, c, dw0x, dw1x, dw2x)
    dsdy, dtdy = _st_step(mat, row, varyings, a, b, c, dw0y, dw1y, dw2y)
    found, r, g, bl, al = lookup(texels, half, levels, nlevels, slots, int(mat[row, C_TEX]), s, t, dsdx, dtdx,
                                 dsdy, dtdy, int(mat[row, C_WRAP_S]), int(mat[row, C_WRAP_T]),
                                 mat[row, C_FALLBACK], mat[row, C_FALLBACK + 1], mat[row, C_FALLBACK + 2],
                                 mat[row, C_FALLBACK + 3])
    if found:
        r = r * mat[row, C_SCALE] + mat[row, C_BIAS]
        g = g * mat[row, C_SCALE + 1] + mat[row, C_BIAS + 1]
        bl = bl * mat[row, C_SCALE + 2] + mat[row, C_BIAS + 2]
        al = al * mat[row, C_SCALE + 3] + mat[row, C_BIAS + 3]
    v0, v1, v2, v3 = r, g, bl, al
    if chan == 0:
        out[0] = v0
        out[1] = v1
        out[2] = v2
        out[3] = v3
    else:
        v = v1 if chan == 1 else (v2 if chan == 2 else v3)
        out[0] = v
        out[1] = v
        out[2] = v
        out[3] = v
    if width == 1 and chan == 0:
        out[1] = v0
        out[2] = v0


#: per input row (INPUTS order): its first slot in the surface array and how many it fills
ROW_SLOT = (S_DR, S_ER, S_SR, S_MET, S_ROUGH, S_CC, S_CCR, S_OPACITY, S_THR, S_IOR, S_OCC, S_NX, S_USESPEC)
ROW_WIDTH = (3, 3, 3, 1, 1, 1, 1, 1, 1, 1, 1, 3, 1)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def set_rows(mat, rows, nrows, varyings, a, b, c, w0, w1, w2, dw0x, dw1x, dw2x, dw0y, dw1y, dw2y,
             texels, half, levels, nlevels, slots, surf, val):
    """Inputs ``rows[:nrows]`` at the pixel into their slots of `surf` (the raw values, before `finish`)."""
    for k in range(nrows):
        row = rows[k]
        eval_input(mat, row, varyings, a, b, c, w0, w1, w2, dw0x, dw1x, dw2x, dw0y, dw1y, dw2y,
                   texels, half, levels, nlevels, slots, val)
        first = ROW_SLOT[row]
        for q in range(ROW_WIDTH[row]):
            surf[first + q] = val[q]


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def finish(surf):
    """The specification's rules on raw inputs: opacity in 0..1, cut out below opacityThreshold (0 or 1),
    useSpecularWorkflow an integer, the diffuse colour pre-multiplied by opacity (as Storm)."""
    surf[S_USESPEC] = 1.0 if surf[S_USESPEC] >= 0.5 else 0.0
    op = min(max(surf[S_OPACITY], 0.0), 1.0)
    if surf[S_THR] > 0.0:
        op = 0.0 if op < surf[S_THR] else 1.0
    surf[S_OPACITY] = op
    surf[S_DR] *= op
    surf[S_DG] *= op
    surf[S_DB] *= op


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def split_rows(mat, dyn):
    """The rows that vary over a surface (not constants) into `dyn`; returns (their count, any a texture)."""
    nd = 0
    tex = False
    for row in range(mat.shape[0]):
        if mat[row, C_KIND] != K_CONST:
            dyn[nd] = row
            nd += 1
            if mat[row, C_KIND] != K_PRIMVAR:
                tex = True
    return nd, tex


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def perturb_normal(mat, varyings, tri, a, b, c, nx, ny, nz, tx, ty, tz):
    """The world normal for tangent-space normal (tx, ty, tz) on a triangle with interpolated normal n: the
    tangent from the triangle's positions and the st of the normal input's texture, orthogonalised."""
    ln = math.sqrt(tx * tx + ty * ty + tz * tz)
    if not (ln > 0.0):
        return nx, ny, nz
    tx /= ln
    ty /= ln
    tz /= ln
    sa, ta = _st_at(mat, I_NORMAL, varyings, a, b, c, 1.0, 0.0, 0.0)
    sb, tb = _st_at(mat, I_NORMAL, varyings, a, b, c, 0.0, 1.0, 0.0)
    sc, tc = _st_at(mat, I_NORMAL, varyings, a, b, c, 0.0, 0.0, 1.0)
    ds1, dt1 = sb - sa, tb - ta
    ds2, dt2 = sc - sa, tc - ta
    det = ds1 * dt2 - ds2 * dt1
    e1x, e1y, e1z = tri[3] - tri[0], tri[4] - tri[1], tri[5] - tri[2]
    e2x, e2y, e2z = tri[6] - tri[0], tri[7] - tri[1], tri[8] - tri[2]
    if det == 0.0:
        return nx, ny, nz
    r = 1.0 / det
    ux = (e1x * dt2 - e2x * dt1) * r
    uy = (e1y * dt2 - e2y * dt1) * r
    uz = (e1z * dt2 - e2z * dt1) * r
    vx = (e2x * ds1 - e1x * ds2) * r
    vy = (e2y * ds1 - e1y * ds2) * r
    vz = (e2z * ds1 - e1z * ds2) * r
    # tangent orthogonal to n; bitangent n x t with the handedness of (u, v)
    d = ux * nx + uy * ny + uz * nz
    ux -= d * nx
    uy -= d * ny
    uz -= d * nz
    lu = math.sqrt(ux * ux + uy * uy + uz * uz)
    if not (lu > 0.0):
        return nx, ny, nz
    ux /= lu
    uy /= lu
    uz /= lu
    bx = ny * uz - nz * uy
    by = nz * ux - nx * uz
    bz = nx * uy - ny * ux
    if bx * vx + by * vy + bz * vz < 0.0:
        bx, by, bz = -bx, -by, -bz
    ox = ux * tx + bx * ty + nx * tz
    oy = uy * tx + by * ty + ny * tz
    oz = uz * tx + bz * ty + nz * tz
    lo = math.sqrt(ox * ox + oy * oy + oz * oz)
    return ox / lo, oy / lo, oz / lo


assert len(ROW_SLOT) == len(ROW_WIDTH) == len(INPUTS)
