"""
8-bit sRGB: linear float pixels to the 8-bit values image files store, and back; PNG in memory. L2.

:func:`srgb_encode` is the definition (IEC 61966-2-1, rounded to nearest); :func:`encode8`
gives the same bytes for RGBA frames by table look-up (the largest per-frame cost of
PNG frames otherwise); :func:`encode_png` wraps them in a PNG with the standard
library's zlib (``hierusd poser``). numpy only: no OpenImageIO, no numba (once the
rasteriser is loaded, it lends :func:`encode8` its compiled loop over the same tables,
:func:`use_kernel`); the files themselves are :mod:`hierusd.images.imageio`'s.
"""
from __future__ import annotations

import numpy as np


def srgb_encode(linear) -> np.ndarray:
    """
    Linear [0, 1] -> 8-bit sRGB (IEC 61966-2-1), rounded to nearest; values are clipped.

    Parameters
    ----------
    linear : array of float

    Returns
    -------
    encoded : array of uint8, same shape
    """
    x = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0), 0.0, 1.0)
    v = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.floor(v * 255.0 + 0.5).astype(np.uint8)


def srgb_decode(encoded) -> np.ndarray:
    """8-bit (or [0, 1] float) sRGB -> linear float64."""
    e = np.asarray(encoded)
    v = e.astype(np.float64) / 255.0 if e.dtype == np.uint8 else e.astype(np.float64)
    return np.where(v <= 0.04045, v / 12.92, np.power((v + 0.055) / 1.055, 2.4))


def _as_image(img) -> np.ndarray:
    """Frame / array -> (h, w, c) array (float32 linear or uint8 encoded)."""
    if hasattr(img, "rgba"):
        img = img.rgba
    a = np.asarray(img)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 2, 3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"image must be (h, w), (h, w, 3) or (h, w, 4), got {a.shape}")
    if a.dtype != np.uint8:
        a = a.astype(np.float32, copy=False)  # a frame's float32 pixels as they are (read, never written)
    return a


def _encode8(a: np.ndarray) -> np.ndarray:
    """The 8-bit pixels PNG/JPEG/GIF get: the table encoder for RGBA float32, else the reference."""
    if a.dtype == np.float32 and a.ndim == 3 and a.shape[2] == 4:
        return encode8(a)
    return _encode8_reference(a)


def _encode8_reference(a: np.ndarray) -> np.ndarray:
    """Colour through :func:`srgb_encode`, alpha quantised: the definition the fast path must equal."""
    if a.dtype == np.uint8:
        return a
    out = np.empty(a.shape, np.uint8)
    nc = a.shape[2]
    colour = 3 if nc >= 3 else 1
    out[..., :colour] = srgb_encode(a[..., :colour])
    if nc > colour:  # alpha is linear coverage: plain quantisation
        out[..., colour:] = np.floor(np.clip(np.nan_to_num(a[..., colour:]), 0, 1) * 255.0 + 0.5).astype(np.uint8)
    return out


# 8-bit sRGB exactly as srgb_encode, by table: the largest per-frame cost of PNG frames otherwise
_SHIFT = 13  # float32 bit patterns of [0, 1] in buckets of 2**13: at most one output step per bucket
_ONE_BITS = int(np.float32(1.0).view(np.int32))
_TABLES: tuple | None = None


def _srgb_tables() -> tuple[np.ndarray, np.ndarray]:
    """
    Per bucket of float32 bit patterns: the encoded value at its start, and the first pattern
    inside it that encodes one higher.

    The encoding is monotone in the bit pattern (for floats >= 0), so it is fixed by its 255
    steps: the first pattern of each output value 1..255, found by bisection against
    :func:`srgb_encode` (32 rounds over 255 values, not the 2**17 buckets).
    """
    global _TABLES
    if _TABLES is None:
        def enc(bits):
            return srgb_encode(np.asarray(bits, np.int64).astype(np.int32).view(np.float32)).astype(np.int16)

        want = np.arange(1, 256, dtype=np.int16)
        lo = np.zeros(255, np.int64)  # invariant: enc(lo) < want <= enc(hi)
        hi = np.full(255, _ONE_BITS, np.int64)
        while np.any(hi - lo > 1):
            mid = (lo + hi) // 2
            up = enc(mid) >= want
            hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
        steps = hi  # steps[k - 1]: the first pattern encoding to k
        starts = np.arange((_ONE_BITS >> _SHIFT) + 1, dtype=np.int64) << _SHIFT
        ends = np.minimum(starts + (1 << _SHIFT) - 1, _ONE_BITS)
        if np.any(np.diff(steps >> _SHIFT) < 1):  # never: the steepest bucket moves less than one step
            raise AssertionError("sRGB table: a bucket spans two output steps")
        base = np.searchsorted(steps, starts, side="right")  # the value at each bucket's start
        nxt = steps[np.minimum(base, 254)]
        thr = np.where((base < 255) & (nxt <= ends), nxt, np.iinfo(np.int32).max).astype(np.int32)
        _TABLES = (base.astype(np.uint8), thr)
    return _TABLES


def _encode_pixels(p: np.ndarray) -> np.ndarray:
    """(n, 4) float32 -> (n, 4) uint8, as :func:`_encode8_reference`."""
    base, thr = _srgb_tables()
    out = np.empty(p.shape, np.uint8)
    # negatives and -0.0 -> 0, above 1 and +inf -> 1 (bit patterns of floats >= 0 sort as the floats)
    bits = np.clip(p.view(np.int32)[:, :3], 0, _ONE_BITS)
    idx = np.right_shift(bits, _SHIFT)
    col = base[idx]
    col += bits >= thr[idx]
    nan = np.isnan(p[:, :3])
    if nan.any():
        col[nan] = 0
    out[:, :3] = col
    out[:, 3] = np.floor(np.clip(np.nan_to_num(p[:, 3]), 0, 1) * 255.0 + 0.5).astype(np.uint8)
    return out


#: the compiled loop of `encode8` (`hierusd.raster.encode.encode8_pixels`), once the rasteriser has lent it
_KERNEL: list = [None]


def use_kernel(kernel) -> None:
    """
    Encode RGBA float32 frames with `kernel` (``kernel(px, bits, base, thr, one_bits, shift, out)``
    over (n, 4) arrays: the same bytes, one pass), or with numpy again (None). The rasteriser
    calls it when it loads.
    """
    _KERNEL[0] = kernel


def encode8(rgba) -> np.ndarray:
    """
    Linear float RGBA -> 8-bit: colour sRGB-encoded, alpha quantised, equal to
    :func:`srgb_encode` on the colour, several times faster: two table look-ups per value, and
    the pixels equal to the top-left one (the background, mostly) are encoded once.

    Parameters
    ----------
    rgba : (h, w, 4) float32

    Returns
    -------
    pixels : (h, w, 4) uint8
    """
    a = np.ascontiguousarray(rgba, dtype=np.float32)
    if a.ndim != 3 or a.shape[2] != 4:
        raise ValueError(f"rgba must be (h, w, 4), got {a.shape}")
    flat = a.reshape(-1, 4)
    if not len(flat):
        return np.empty(a.shape, np.uint8)
    kernel = _KERNEL[0]
    if kernel is not None:
        base, thr = _srgb_tables()
        out = np.empty(a.shape, np.uint8)
        kernel(flat, flat.view(np.int32), base, thr, _ONE_BITS, _SHIFT, out.reshape(-1, 4))
        return out
    # compare bit patterns: exact, and NaN or -0.0 never pass for the background by accident
    # (a pixel as two int64 words: two flat comparisons, where any() along rows of 4 was 3x slower)
    words = flat.view(np.int64)
    rest = np.flatnonzero((words[:, 0] != words[0, 0]) | (words[:, 1] != words[0, 1]))
    if len(rest) > len(flat) // 2:
        return _encode_pixels(flat).reshape(a.shape)
    out = np.empty(flat.shape, np.uint8)
    out[:] = _encode_pixels(flat[:1])
    out[rest] = _encode_pixels(flat[rest])
    return out.reshape(a.shape)


def encode_png(frame_or_rgba, *, level: int = 1) -> bytes:
    """
    A PNG of `frame_or_rgba` in memory: the pixels :func:`hierusd.images.imageio.write_image` writes to a .png, as bytes.

    Encoded with the standard library's zlib (no file is written anywhere), unfiltered
    rows, an ``sRGB`` chunk; ``level`` 1 favours speed over size. Used by ``hierusd poser``.

    Parameters
    ----------
    frame_or_rgba : Frame or (h, w[, c]) array
      Float arrays are linear (sRGB-encoded here); uint8 arrays are already encoded.
    level : int
      zlib compression level, 0-9.

    Returns
    -------
    png : bytes
    """
    import struct
    import zlib

    if not (isinstance(level, int) and 0 <= level <= 9):
        raise ValueError(f"level must be an integer 0-9, got {level!r}")
    px = _encode8(_as_image(frame_or_rgba))
    h, w, nc = px.shape
    rows = np.zeros((h, 1 + w * nc), np.uint8)  # filter byte 0 (None) per row
    rows[:, 1:] = px.reshape(h, w * nc)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    colour_type = {1: 0, 2: 4, 3: 2, 4: 6}[nc]
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0))
            + chunk(b"sRGB", b"\x00") + chunk(b"IDAT", zlib.compress(rows.tobytes(), level)) + chunk(b"IEND", b""))
