"""
Texture sampling for the rasteriser: filtered, deterministic, st (0, 0) at the bottom-left. L2.

Textures come as a :class:`hierusd.looks.TextureSet` (half-float mip pyramids in one flat
array, decoded through a 65536-entry table). A lookup is bilinear within a level (texel centres
at ``(i + 0.5) / width``), and trilinear between the two levels around the level of detail
``log2(texels per pixel)`` (the larger of the two screen axes' footprints, as OpenGL's
isotropic rule), so magnified textures are bilinear and minified ones mip-mapped. Wrap modes
apply per texel: repeat, mirror, clamp (to the edge texel) and black (transparent black outside).
UDIM slots pick the tile from the integer part of st and clamp inside it.
"""
from __future__ import annotations

import math

from numba import njit

from ..geometry.looks import WRAP_CLAMP, WRAP_MIRROR, WRAP_REPEAT


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def wrap_index(i, n, mode):
    """Texel index `i` of a row of `n` under `mode`; -1 for a black border texel."""
    if mode == WRAP_REPEAT:
        k = i % n
        return k if k >= 0 else k + n
    if mode == WRAP_MIRROR:
        p = 2 * n
        k = i % p
        if k < 0:
            k += p
        return k if k < n else p - 1 - k
    if mode == WRAP_CLAMP:
        return 0 if i < 0 else (n - 1 if i >= n else i)
    return i if 0 <= i < n else -1


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def _texel(texels, half, off, w, c, x, y):
    """Texel (x, y) of a level as RGBA (channel expansion: 1 -> v v v 1, 2 -> v v v a, 3 -> r g b 1)."""
    base = off + (y * w + x) * c
    if c == 1:
        v = half[texels[base]]
        return v, v, v, 1.0
    if c == 2:
        v = half[texels[base]]
        return v, v, v, half[texels[base + 1]]
    a = half[texels[base + 3]] if c == 4 else 1.0
    return half[texels[base]], half[texels[base + 1]], half[texels[base + 2]], a


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def _wrap_pair(i, n, mode):
    """Texel indices of `i` and ``i + 1`` in a row of `n` under `mode` (`wrap_index`; no division for the
    common case of both inside the row)."""
    if 0 <= i and i + 1 < n:
        return i, i + 1
    return wrap_index(i, n, mode), wrap_index(i + 1, n, mode)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def sample_level(texels, half, levels, t, k, s, tt, wrap_s, wrap_t):
    """Bilinear lookup of texture `t` level `k` at (s, tt): (r, g, b, a)."""
    off = levels[t, k, 0]
    w = levels[t, k, 1]
    h = levels[t, k, 2]
    c = levels[t, k, 3]
    u = s * w - 0.5
    v = tt * h - 0.5
    x0 = math.floor(u)
    y0 = math.floor(v)
    fx = u - x0
    fy = v - y0
    xa, xb = _wrap_pair(int(x0), w, wrap_s)
    ya, yb = _wrap_pair(int(y0), h, wrap_t)
    if xa >= 0 and xb >= 0 and ya >= 0 and yb >= 0:  # the common case: four texels inside
        r00, g00, b00, a00 = _texel(texels, half, off, w, c, xa, ya)
        r10, g10, b10, a10 = _texel(texels, half, off, w, c, xb, ya)
        r01, g01, b01, a01 = _texel(texels, half, off, w, c, xa, yb)
        r11, g11, b11, a11 = _texel(texels, half, off, w, c, xb, yb)
        gx = 1.0 - fx
        gy = 1.0 - fy
        w00 = gx * gy
        w10 = fx * gy
        w01 = gx * fy
        w11 = fx * fy
        return (w00 * r00 + w10 * r10 + w01 * r01 + w11 * r11, w00 * g00 + w10 * g10 + w01 * g01 + w11 * g11,
                w00 * b00 + w10 * b10 + w01 * b01 + w11 * b11, w00 * a00 + w10 * a10 + w01 * a01 + w11 * a11)
    r = g = b = a = 0.0
    for j in range(2):
        y = ya if j == 0 else yb
        wy = fy if j == 1 else 1.0 - fy
        for i in range(2):
            x = xa if i == 0 else xb
            if x < 0 or y < 0:
                continue  # a black border texel: (0, 0, 0, 0)
            wt = (fx if i == 1 else 1.0 - fx) * wy
            tr, tg, tb, ta = _texel(texels, half, off, w, c, x, y)
            r += wt * tr
            g += wt * tg
            b += wt * tb
            a += wt * ta
    return r, g, b, a


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def sample(texels, half, levels, nlevels, t, s, tt, lod, wrap_s, wrap_t):
    """Trilinear lookup at level of detail `lod` (<= 0: bilinear on level 0): (r, g, b, a)."""
    if not (lod > 0.0):
        return sample_level(texels, half, levels, t, 0, s, tt, wrap_s, wrap_t)
    top = nlevels[t] - 1
    k = math.floor(lod)
    if k >= top:
        return sample_level(texels, half, levels, t, top, s, tt, wrap_s, wrap_t)
    f = lod - k
    ki = int(k)
    r0, g0, b0, a0 = sample_level(texels, half, levels, t, ki, s, tt, wrap_s, wrap_t)
    r1, g1, b1, a1 = sample_level(texels, half, levels, t, ki + 1, s, tt, wrap_s, wrap_t)
    return r0 + f * (r1 - r0), g0 + f * (g1 - g0), b0 + f * (b1 - b0), a0 + f * (a1 - a0)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def level_of_detail(levels, t, dsdx, dtdx, dsdy, dtdy):
    """log2 of the texels one pixel step covers on level 0 (the longer of the two screen axes)."""
    w = levels[t, 0, 1]
    h = levels[t, 0, 2]
    ax = (dsdx * w) ** 2 + (dtdx * h) ** 2
    ay = (dsdy * w) ** 2 + (dtdy * h) ** 2
    rho2 = ax if ax > ay else ay
    if not (rho2 > 0.0):
        return 0.0
    return 0.5 * math.log2(rho2)  # log2 of the footprint's length, without its square root


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def lookup(texels, half, levels, nlevels, slots, slot, s, tt, dsdx, dtdx, dsdy, dtdy, wrap_s, wrap_t,
           f0, f1, f2, f3):
    """
    Sample material texture slot `slot` at (s, tt) given the screen derivatives of st: (found, r, g,
    b, a). A UDIM slot picks its tile; where the tile has no file, the fallback (f0..f3) shows.
    """
    if slots[slot, 0] != 0:
        fu = math.floor(s)
        fv = math.floor(tt)
        tile = -1
        if 0.0 <= fu < 10.0 and 0.0 <= fv < 10.0:
            tile = slots[slot, 1 + int(fu) + 10 * int(fv)]
        if tile < 0:
            return False, f0, f1, f2, f3
        lod = level_of_detail(levels, tile, dsdx, dtdx, dsdy, dtdy)
        r, g, b, a = sample(texels, half, levels, nlevels, tile, s - fu, tt - fv, lod, WRAP_CLAMP, WRAP_CLAMP)
        return True, r, g, b, a
    t = slots[slot, 1]
    lod = level_of_detail(levels, t, dsdx, dtdx, dsdy, dtdy)
    r, g, b, a = sample(texels, half, levels, nlevels, t, s, tt, lod, wrap_s, wrap_t)
    return True, r, g, b, a


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
def no_lookup(texels, half, levels, nlevels, slots, slot, s, tt, dsdx, dtdx, dsdy, dtdy, wrap_s, wrap_t,
              f0, f1, f2, f3):
    """`lookup`'s stand-in in kernel variants for materials without textures (never called there)."""
    return False, f0, f1, f2, f3
