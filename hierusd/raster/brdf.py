"""
Shading models of the rasteriser, per pixel, over plain arrays. L2: numba.

Two models, as Storm (usdview's renderer) draws them:

- **UsdPreviewSurface** (the specification; Storm's ``previewSurface.glslfx``): Lambert diffuse
  ``diffuseColor / pi`` pre-multiplied by opacity, a GGX specular lobe ``F G D / (4 n.l n.v)``
  (D = alpha^2 / (pi ((n.h)^2 (alpha^2 - 1) + 1)^2), alpha = roughness^2 with roughness >= 0.001;
  G = Smith-Schlick with k = alpha / 2; F = Schlick, ``F0 + (F90 - F0)(1 - v.h)^5``), the metallic
  workflow (``specColor = mix(1, diffuse, metallic)``, ``F0 = mix(R^2 specColor, specColor,
  metallic)``, ``F90 = specColor``, diffuse times ``1 - metallic``; ``R = (1 - ior) / (1 + ior)``)
  or the specular one (``F0 = specularColor``, ``F90 = 1``), the diffuse times ``1 - F``, a
  clearcoat lobe ``clearcoat x spec(R^2, 1, clearcoatRoughness)``, all times ``occlusion x n.l x
  irradiance``, plus emission. A dome adds ``occlusion (d (1 - F0) irradiance/pi + prefiltered
  (F0 A + B))`` with the split-sum table (A, B).
- **simple lighting** for gprims without a material (Storm's ``simpleLighting.glslfx`` with
  usdview's default material): ``ambient + sum_l atten (n.l diffuse_l albedo + (n.h)^shininess
  specular_l matSpecular)``, h = normalize(l + the camera's backward axis) (a directional viewer).
"""
from __future__ import annotations

import math

from numba import njit

# surface parameters of a pixel, in a small per-tile scratch array
(S_DR, S_DG, S_DB, S_SR, S_SG, S_SB, S_MET, S_ROUGH, S_CC, S_CCR, S_IOR, S_OCC, S_USESPEC, S_ER, S_EG, S_EB,
 S_OPACITY, S_THR, S_NX, S_NY, S_NZ) = range(21)
SURF_LEN = 21

from ..geometry.looks import C_LCOLOR as _COLOR
from ..geometry.looks import C_LDIFFUSE as _DIFF
from ..geometry.looks import C_LDIR as _DIR
from ..geometry.looks import C_LFALLOFF as _FALLOFF
from ..geometry.looks import C_LKIND as _KIND
from ..geometry.looks import C_LPOS as _POS
from ..geometry.looks import C_LSPECULAR as _SPEC
from ..geometry.looks import L_DISK, L_DISTANT, L_RECT


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def ggx(rough, nh):
    """GGX normal distribution D for roughness `rough` (alpha = rough^2)."""
    alpha = rough * rough
    a2 = alpha * alpha
    q = nh * nh * (a2 - 1.0) + 1.0
    return a2 / (math.pi * q * q)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def smith(rough, nl, nv):
    """Smith-Schlick geometry term with k = alpha / 2."""
    k = rough * rough * 0.5
    return (nv / (nv * (1.0 - k) + k)) * (nl / (nl * (1.0 - k) + k))


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def light_dir(lights, i, px, py, pz):
    """Direction to light `i` from (px, py, pz) and its irradiance factor (falloff, emitter cosine)."""
    kind = lights[i, _KIND]
    if kind == L_DISTANT:
        return -lights[i, _DIR], -lights[i, _DIR + 1], -lights[i, _DIR + 2], 1.0
    lx = lights[i, _POS] - px
    ly = lights[i, _POS + 1] - py
    lz = lights[i, _POS + 2] - pz
    d2 = lx * lx + ly * ly + lz * lz
    if not (d2 > 0.0):
        return 0.0, 0.0, 1.0, 0.0
    rd = 1.0 / math.sqrt(d2)
    lx *= rd
    ly *= rd
    lz *= rd
    f = 1.0 / d2 if lights[i, _FALLOFF] == 2.0 else 1.0
    if kind == L_DISK or kind == L_RECT:  # one-sided emitter facing its DIR
        ce = -(lights[i, _DIR] * lx + lights[i, _DIR + 1] * ly + lights[i, _DIR + 2] * lz)
        f *= ce if ce > 0.0 else 0.0
    return lx, ly, lz, f


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def preview_direct(surf, nx, ny, nz, vx, vy, vz, lx, ly, lz, er, eg, eb, kd, ks):
    """One light's UsdPreviewSurface contribution (irradiance e, diffuse/specular multipliers kd, ks)."""
    nl = nx * lx + ny * ly + nz * lz
    if not (nl > 0.0):
        return 0.0, 0.0, 0.0
    nv = nx * vx + ny * vy + nz * vz
    nv = nv if nv > 0.0 else 0.0
    hx = lx + vx
    hy = ly + vy
    hz = lz + vz
    hl = math.sqrt(hx * hx + hy * hy + hz * hz)
    if hl > 0.0:
        hx /= hl
        hy /= hl
        hz /= hl
    nh = nx * hx + ny * hy + nz * hz
    nh = nh if nh > 0.0 else 0.0
    vh = vx * hx + vy * hy + vz * hz
    vh = vh if vh > 0.0 else 0.0
    fres = (1.0 - vh) ** 5
    rough = max(0.001, surf[S_ROUGH])
    ccr = max(0.001, surf[S_CCR])
    ior = surf[S_IOR]
    r = (1.0 - ior) / (1.0 + ior)
    r2 = r * r
    dr = surf[S_DR] / math.pi
    dg = surf[S_DG] / math.pi
    db = surf[S_DB] / math.pi
    if surf[S_USESPEC] != 0.0:
        f0r, f0g, f0b = surf[S_SR], surf[S_SG], surf[S_SB]
        f9r = f9g = f9b = 1.0
    else:
        m = surf[S_MET]
        scr = 1.0 + (surf[S_DR] - 1.0) * m
        scg = 1.0 + (surf[S_DG] - 1.0) * m
        scb = 1.0 + (surf[S_DB] - 1.0) * m
        f0r = r2 * scr + (scr - r2 * scr) * m
        f0g = r2 * scg + (scg - r2 * scg) * m
        f0b = r2 * scb + (scb - r2 * scb) * m
        f9r, f9g, f9b = scr, scg, scb
        dr *= 1.0 - m
        dg *= 1.0 - m
        db *= 1.0 - m
    fr = f0r + (f9r - f0r) * fres
    fg = f0g + (f9g - f0g) * fres
    fb = f0b + (f9b - f0b) * fres
    den = 4.0 * nl * nv
    sr = sg = sb = 0.0
    if den > 0.0:
        dg_ = ggx(rough, nh) * smith(rough, nl, nv) / den
        sr = fr * dg_
        sg = fg * dg_
        sb = fb * dg_
        cc = surf[S_CC]
        if cc > 0.0:
            c = cc * (r2 + (1.0 - r2) * fres) * ggx(ccr, nh) * smith(ccr, nl, nv) / den
            sr += c
            sg += c
            sb += c
    dr *= 1.0 - fr
    dg *= 1.0 - fg
    db *= 1.0 - fb
    k = surf[S_OCC] * nl
    return (k * (dr * er * kd + sr * er * ks), k * (dg * eg * kd + sg * eg * ks), k * (db * eb * kd + sb * eb * ks))


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def sh_irradiance(sh, x, y, z):
    """Irradiance / pi from band 0-2 SH coefficients (9, 3) at unit direction (x, y, z): (r, g, b)."""
    b0 = 0.282095
    b1 = 0.488603 * y
    b2 = 0.488603 * z
    b3 = 0.488603 * x
    b4 = 1.092548 * x * y
    b5 = 1.092548 * y * z
    b6 = 0.315392 * (3.0 * z * z - 1.0)
    b7 = 1.092548 * x * z
    b8 = 0.546274 * (x * x - y * y)
    out0 = (sh[0, 0] * b0 + sh[1, 0] * b1 + sh[2, 0] * b2 + sh[3, 0] * b3 + sh[4, 0] * b4 + sh[5, 0] * b5
            + sh[6, 0] * b6 + sh[7, 0] * b7 + sh[8, 0] * b8)
    out1 = (sh[0, 1] * b0 + sh[1, 1] * b1 + sh[2, 1] * b2 + sh[3, 1] * b3 + sh[4, 1] * b4 + sh[5, 1] * b5
            + sh[6, 1] * b6 + sh[7, 1] * b7 + sh[8, 1] * b8)
    out2 = (sh[0, 2] * b0 + sh[1, 2] * b1 + sh[2, 2] * b2 + sh[3, 2] * b3 + sh[4, 2] * b4 + sh[5, 2] * b5
            + sh[6, 2] * b6 + sh[7, 2] * b7 + sh[8, 2] * b8)
    return max(out0, 0.0), max(out1, 0.0), max(out2, 0.0)


# atan(t) = t P(t^2) on [0, 1]: P's coefficients, a least-squares fit refined towards minimax (largest error
# 9e-10 rad; `tests/test_brdf.py` holds it to 2e-9 against math.atan2 over the sphere)
_A0, _A1, _A2, _A3, _A4 = 0.9999999805608702, -0.3333318037984523, 0.19996436863582576, -0.1424722308920028, \
    0.10878011766733399
_A5, _A6, _A7, _A8, _A9 = -0.08213766546497986, 0.05502817841250193, -0.028490849377871857, 0.009567378171361607, \
    -0.001509311411189198


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def atan2_fast(y, x):
    """atan2(y, x) to within 1e-9 rad, by octant from a polynomial of atan on [0, 1] (libm's atan2 and asin
    were half of a dome's cost per pixel); 0 at (0, 0) and where either is not finite."""
    ax = abs(x)
    ay = abs(y)
    mx = ax if ax > ay else ay
    mn = ay if ax > ay else ax
    if not (mx > 0.0 and mx < math.inf):
        return 0.0
    t = mn / mx
    u = t * t
    p = _A9
    p = p * u + _A8
    p = p * u + _A7
    p = p * u + _A6
    p = p * u + _A5
    p = p * u + _A4
    p = p * u + _A3
    p = p * u + _A2
    p = p * u + _A1
    p = p * u + _A0
    a = t * p
    if ay > ax:
        a = 0.5 * math.pi - a
    if x < 0.0:
        a = math.pi - a
    return -a if y < 0.0 else a


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def latlong_uv(pf, x, y, z):
    """Where dome-frame direction (x, y, z) falls on the lat-long levels of `pf` (OpenEXR's layout), in
    texels (centres at + 0.5): (u, v). All levels have one size, so one direction is found once."""
    h = pf.shape[1]
    w = pf.shape[2]
    lon = atan2_fast(x, z)
    lat = atan2_fast(y, math.sqrt(x * x + z * z))  # asin(y) of a unit direction
    return (math.pi - lon) / (2.0 * math.pi) * w - 0.5, (0.5 * math.pi - lat) / math.pi * h - 0.5


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def latlong_blend(pf, k0, k1, t, u, v):
    """Bilinear lookups of lat-long levels `k0` and `k1` at texel position (u, v) (`latlong_uv`), blended
    ``(1 - t) L0 + t L1``: longitude wraps, latitude clamps; the texels and weights found once for both
    levels (all levels have one size)."""
    h = pf.shape[1]
    w = pf.shape[2]
    x0 = math.floor(u)
    y0 = math.floor(v)
    fx = u - x0
    fy = v - y0
    ix = int(x0)
    iy = int(y0)
    if -1 <= ix < w:  # all but non-finite directions (u is in [-0.5, w - 0.5]): no division
        c0 = ix + w if ix < 0 else ix
        c1 = ix + 1 if ix + 1 < w else ix + 1 - w
    else:
        c0 = ix % w
        c1 = (ix + 1) % w
        if c0 < 0:
            c0 += w
        if c1 < 0:
            c1 += w
    s = 1.0 - t
    r = g = b = 0.0
    for j in range(2):
        row = iy + j
        row = 0 if row < 0 else (h - 1 if row >= h else row)
        wy = fy if j == 1 else 1.0 - fy
        for i in range(2):
            col = c0 if i == 0 else c1
            wt = wy * (fx if i == 1 else 1.0 - fx)
            w0 = wt * s
            w1 = wt * t
            r += w0 * pf[k0, row, col, 0] + w1 * pf[k1, row, col, 0]
            g += w0 * pf[k0, row, col, 1] + w1 * pf[k1, row, col, 1]
            b += w0 * pf[k0, row, col, 2] + w1 * pf[k1, row, col, 2]
    return r, g, b


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def latlong(pf, level, x, y, z):
    """Bilinear lookup of lat-long level `level` in dome-frame direction (x, y, z) (OpenEXR's layout)."""
    u, v = latlong_uv(pf, x, y, z)
    return latlong_blend(pf, level, level, 0.0, u, v)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def prefiltered_at(pf, rough, u, v):
    """Pre-filtered radiance for `rough` at lat-long position (u, v), between the levels of roughness
    k / (R - 1)."""
    top = pf.shape[0] - 1
    f = min(max(rough, 0.0), 1.0) * top
    k = int(math.floor(f))
    if k >= top:
        return latlong_blend(pf, top, top, 0.0, u, v)
    return latlong_blend(pf, k, k + 1, f - k, u, v)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def prefiltered(pf, rough, x, y, z):
    """Pre-filtered radiance for `rough` in dome-frame direction (x, y, z)."""
    u, v = latlong_uv(pf, x, y, z)
    return prefiltered_at(pf, rough, u, v)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def split_sum(lut, nv, rough):
    """(A, B) of the split-sum table at n.v and roughness (bilinear, texel centres at (i + 0.5) / size)."""
    n = lut.shape[0]
    u = min(max(nv, 0.0), 1.0) * n - 0.5
    v = min(max(rough, 0.0), 1.0) * n - 0.5
    i0 = int(math.floor(u))
    j0 = int(math.floor(v))
    fu = u - i0
    fv = v - j0
    a = b = 0.0
    for di in range(2):
        i = min(max(i0 + di, 0), n - 1)
        wi = fu if di == 1 else 1.0 - fu
        for dj in range(2):
            j = min(max(j0 + dj, 0), n - 1)
            wt = wi * (fv if dj == 1 else 1.0 - fv)
            a += wt * lut[i, j, 0]
            b += wt * lut[i, j, 1]
    return a, b


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def to_dome(rot, x, y, z):
    return (rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z, rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z,
            rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def preview_dome(surf, nx, ny, nz, vx, vy, vz, sh, pf, rot, kd, ks, lut):
    """The dome's UsdPreviewSurface contribution (Storm's evaluateIndirectLighting, n = v at h: fresnel 0)."""
    nv = nx * vx + ny * vy + nz * vz
    nv = nv if nv > 0.0 else 0.0
    ior = surf[S_IOR]
    r = (1.0 - ior) / (1.0 + ior)
    r2 = r * r
    dr, dg, db = surf[S_DR], surf[S_DG], surf[S_DB]
    if surf[S_USESPEC] != 0.0:
        f0r, f0g, f0b = surf[S_SR], surf[S_SG], surf[S_SB]
    else:
        m = surf[S_MET]
        scr = 1.0 + (dr - 1.0) * m
        scg = 1.0 + (dg - 1.0) * m
        scb = 1.0 + (db - 1.0) * m
        f0r = r2 * scr + (scr - r2 * scr) * m
        f0g = r2 * scg + (scg - r2 * scg) * m
        f0b = r2 * scb + (scb - r2 * scb) * m
        dr *= 1.0 - m
        dg *= 1.0 - m
        db *= 1.0 - m
    dr *= 1.0 - f0r
    dg *= 1.0 - f0g
    db *= 1.0 - f0b
    ux, uy, uz = to_dome(rot, nx, ny, nz)
    ir, ig, ib = sh_irradiance(sh, ux, uy, uz)
    # the mirror direction of v about n
    d = 2.0 * nv
    rx, ry, rz = to_dome(rot, d * nx - vx, d * ny - vy, d * nz - vz)
    rough = max(0.001, surf[S_ROUGH])
    u, v = latlong_uv(pf, rx, ry, rz)
    pr, pg, pb = prefiltered_at(pf, rough, u, v)
    a, b = split_sum(lut, nv, rough)
    sr = pr * (f0r * a + b)
    sg = pg * (f0g * a + b)
    sb = pb * (f0b * a + b)
    cc = surf[S_CC]
    if cc > 0.0:
        ccr = max(0.001, surf[S_CCR])
        qr, qg, qb = prefiltered_at(pf, ccr, u, v)
        ca, cb = split_sum(lut, nv, ccr)
        f = cc * r2
        sr += qr * (f * ca + cb * cc)
        sg += qg * (f * ca + cb * cc)
        sb += qb * (f * ca + cb * cc)
    occ = surf[S_OCC]
    return occ * (dr * ir * kd + sr * ks), occ * (dg * ig * kd + sg * ks), occ * (db * ib * kd + sb * ks)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def preview_surface(surf, nx, ny, nz, vx, vy, vz, px, py, pz, lights, light_scale, has_dome, sh, pf, rot,
                    dome_kd, dome_ks, lut):
    """UsdPreviewSurface under the frame's lights (world space): emission + lights + dome."""
    r = surf[S_ER]
    g = surf[S_EG]
    b = surf[S_EB]
    for i in range(lights.shape[0]):
        lx, ly, lz, f = light_dir(lights, i, px, py, pz)
        if not (f > 0.0):
            continue
        e = f * light_scale
        cr, cg, cb = preview_direct(surf, nx, ny, nz, vx, vy, vz, lx, ly, lz, e * lights[i, _COLOR],
                                    e * lights[i, _COLOR + 1], e * lights[i, _COLOR + 2], lights[i, _DIFF],
                                    lights[i, _SPEC])
        r += cr
        g += cg
        b += cb
    if has_dome:
        cr, cg, cb = preview_dome(surf, nx, ny, nz, vx, vy, vz, sh, pf, rot, dome_kd, dome_ks, lut)
        r += cr
        g += cg
        b += cb
    return r, g, b


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def simple_lighting(ar, ag, ab, nx, ny, nz, px, py, pz, wx, wy, wz, lights, ambient, albedo_ambient,
                    mat_specular, shininess, has_dome, sh, pf, rot, dome_kd, dome_ks, lut):
    """
    Storm's simple lighting of albedo (ar, ag, ab) at normal n, position p; (wx, wy, wz) is the camera's
    backward axis (the directional viewer of the Blinn-Phong half vector).
    """
    r = ambient + ar * albedo_ambient
    g = ambient + ag * albedo_ambient
    b = ambient + ab * albedo_ambient
    for i in range(lights.shape[0]):
        lx, ly, lz, f = light_dir(lights, i, px, py, pz)
        if not (f > 0.0):
            continue
        nl = nx * lx + ny * ly + nz * lz
        if nl > 0.0:
            kd = f * nl * lights[i, _DIFF]
            r += kd * lights[i, _COLOR] * ar
            g += kd * lights[i, _COLOR + 1] * ag
            b += kd * lights[i, _COLOR + 2] * ab
        if mat_specular > 0.0 and lights[i, _SPEC] > 0.0:
            hx = lx + wx
            hy = ly + wy
            hz = lz + wz
            hl = math.sqrt(hx * hx + hy * hy + hz * hz)
            if hl > 0.0:
                nh = (nx * hx + ny * hy + nz * hz) / hl
                if nh > 0.0:
                    ks = f * nh ** shininess * lights[i, _SPEC] * mat_specular
                    r += ks * lights[i, _COLOR]
                    g += ks * lights[i, _COLOR + 1]
                    b += ks * lights[i, _COLOR + 2]
    if has_dome:
        dr, dg, db = simple_dome(ar, ag, ab, nx, ny, nz, wx, wy, wz, mat_specular, sh, pf, rot, dome_kd, dome_ks, lut)
        r += dr
        g += dg
        b += db
    return r, g, b


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def simple_dome(ar, ag, ab, nx, ny, nz, wx, wy, wz, mat_specular, sh, pf, rot, dome_kd, dome_ks, lut):
    """The dome's part of simple lighting: irradiance times albedo, the pre-filtered mirror direction
    times the default material's specular (Storm's evaluateIndirectLight with roughness 0)."""
    ux, uy, uz = to_dome(rot, nx, ny, nz)
    ir, ig, ib = sh_irradiance(sh, ux, uy, uz)
    r = ar * ir * dome_kd
    g = ag * ig * dome_kd
    b = ab * ib * dome_kd
    if mat_specular > 0.0:
        nv = nx * wx + ny * wy + nz * wz
        nv = nv if nv > 0.0 else 0.0
        d = 2.0 * nv
        rx, ry, rz = to_dome(rot, d * nx - wx, d * ny - wy, d * nz - wz)
        pr, pg, pb = prefiltered(pf, 0.0, rx, ry, rz)
        a, bb = split_sum(lut, nv, 0.0)
        k = (0.04 * mat_specular * a + bb) * dome_ks * mat_specular
        r += pr * k
        g += pg * k
        b += pb * k
    return r, g, b


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def no_dome(ar, ag, ab, nx, ny, nz, wx, wy, wz, mat_specular, sh, pf, rot, dome_kd, dome_ks, lut):
    """`simple_dome`'s stand-in for frames without a dome (kernel variants that never compile the dome)."""
    return 0.0, 0.0, 0.0


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def no_preview_dome(surf, nx, ny, nz, vx, vy, vz, sh, pf, rot, kd, ks, lut):
    """`preview_dome`'s stand-in in kernel variants for frames without a dome (never called there)."""
    return 0.0, 0.0, 0.0
