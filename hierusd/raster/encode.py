"""
8-bit sRGB encoding of a frame in one pass: :func:`hierusd.images.srgb.encode8`'s tables, compiled. L2.

The rasteriser lends this loop to :mod:`hierusd.images.srgb` when it loads (numba lives here): the
same bytes as srgb's numpy path in one pass, instead of fancy-indexed look-ups and masks over the
whole frame.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)  # a turntable encodes on its writer thread while the next frame renders
def encode8_pixels(px, bits, base, thr, one_bits, shift, out):
    """
    (n, 4) float32 RGBA `px` (and `bits`, the same memory as int32) -> (n, 4) uint8 `out`.

    Colour: the bucket `base` value of its bit pattern, plus one at or above the bucket's
    threshold `thr` (see :func:`hierusd.images.srgb._srgb_tables`); negatives and -0.0 -> 0, above 1
    and +inf -> 255, NaN -> 0. Alpha: ``floor(clip(a, 0, 1) * 255 + 0.5)`` in float32 (as numpy
    computes it for a float32 array), NaN -> 0.
    """
    s255 = px.dtype.type(255.0)
    half = px.dtype.type(0.5)
    zero = px.dtype.type(0.0)
    one = px.dtype.type(1.0)
    n = px.shape[0]
    if n == 0:
        return
    # pixels with the first one's bit pattern (the background, mostly) copy its encoding
    b0 = bits[0, 0]
    b1 = bits[0, 1]
    b2 = bits[0, 2]
    b3 = bits[0, 3]
    for i in range(n):
        iu = np.uint64(i)
        if i > 0 and bits[iu, 0] == b0 and bits[iu, 1] == b1 and bits[iu, 2] == b2 and bits[iu, 3] == b3:
            out[iu, 0] = out[0, 0]
            out[iu, 1] = out[0, 1]
            out[iu, 2] = out[0, 2]
            out[iu, 3] = out[0, 3]
            continue
        for c in range(3):
            b = bits[iu, c]
            if (b & 0x7FFFFFFF) > 0x7F800000:  # NaN, either sign
                out[iu, c] = 0
                continue
            if b < 0:
                b = 0
            elif b > one_bits:
                b = one_bits
            k = np.uint64(b >> shift)
            v = base[k]
            if b >= thr[k]:
                v += 1
            out[iu, c] = v
        a = px[iu, 3]
        if a != a:
            a = zero
        elif a < zero:
            a = zero
        elif a > one:
            a = one
        out[iu, 3] = int(a * s255 + half)


def typical_args() -> tuple:
    """Arguments of the types :func:`hierusd.srgb.encode8` calls `encode8_pixels` with (a read-only frame)."""
    px = np.zeros((1, 4), np.float32)
    px.flags.writeable = False
    return (px, px.view(np.int32), np.zeros(1, np.uint8), np.zeros(1, np.int32), 0, 0, np.zeros((1, 4), np.uint8))
