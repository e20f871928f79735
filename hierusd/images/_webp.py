"""
The animated WebP container around still WebP images. L0: bytes only.

A still WebP is a RIFF file holding its image as a ``VP8L`` chunk (lossless), a ``VP8 ``
chunk (lossy) or, with extended features, ``VP8X`` followed by ``ALPH`` + ``VP8 ``. An
animation is ``RIFF`` ``WEBP`` ``VP8X`` (animation flag, canvas size), ``ANIM`` (background,
loop count) and one ``ANMF`` per frame: position, size, duration, blending, then the
frame's image chunks. (Google's "WebP Container Specification"; OpenImageIO's WebP writer
encodes the stills, this module only rewraps their chunks.)
"""
from __future__ import annotations

import struct
from typing import Sequence

#: largest canvas side (the VP8L bitstream's 14-bit size fields)
MAX_SIDE = 16384
#: ANMF flags: bit 1 "do not blend" (each frame replaces the canvas), bit 0 "dispose" off
_NO_BLEND = 0x02
_FLAG_ANIMATION = 0x02
_FLAG_ALPHA = 0x10
_IMAGE_CHUNKS = (b"VP8L", b"VP8 ", b"ALPH")


def _u24(v: int) -> bytes:
    if not 0 <= v < 1 << 24:
        raise ValueError(f"{v} does not fit the 24-bit field of a WebP header")
    return struct.pack("<I", v)[:3]


def chunk(tag: bytes, payload: bytes) -> bytes:
    """One RIFF chunk: four-character tag, little-endian size, payload, a pad byte to an even length."""
    return tag + struct.pack("<I", len(payload)) + payload + (b"\0" if len(payload) % 2 else b"")


def image_chunks(still: bytes) -> bytes:
    """
    The image chunks of a still WebP file (``VP8L``, or ``ALPH`` + ``VP8 ``, as they are stored).

    Raises
    ------
    ValueError
      Not a RIFF WebP, truncated, already animated, or without an image chunk.
    """
    if len(still) < 20 or still[:4] != b"RIFF" or still[8:12] != b"WEBP":
        raise ValueError("not a WebP file")
    end = min(len(still), 8 + struct.unpack("<I", still[4:8])[0])
    pos = 12
    out = []
    while pos + 8 <= end:
        tag = still[pos:pos + 4]
        size = struct.unpack("<I", still[pos + 4:pos + 8])[0]
        stop = pos + 8 + size + (size & 1)
        if pos + 8 + size > end:
            raise ValueError(f"truncated {tag!r} chunk")
        if tag in (b"ANIM", b"ANMF"):
            raise ValueError("already an animation")
        if tag in _IMAGE_CHUNKS:
            out.append(still[pos:min(stop, end)] + (b"\0" if stop > end else b""))
        pos = stop
    if not out:
        raise ValueError("no image chunk")
    return b"".join(out)


def animated(stills: Sequence[bytes], width: int, height: int, duration_ms: int, *, loop: int = 0,
             alpha: bool = False) -> bytes:
    """
    An animated WebP file of full-canvas frames, each shown `duration_ms` and replacing the last.

    Parameters
    ----------
    stills : sequence of bytes
      Still WebP files, all `width` x `height`.
    duration_ms : int
      Display time of each frame, 1 .. 2**24 - 1 ms.
    loop : int
      Loop count, 0 = forever (at most 65535).
    alpha : bool
      Some frame has transparent pixels (sets the container's alpha flag).
    """
    if not stills:
        raise ValueError("no frames")
    if not (1 <= width <= MAX_SIDE and 1 <= height <= MAX_SIDE):
        raise ValueError(f"{width}x{height}: WebP canvases are 1..{MAX_SIDE} pixels a side")
    if not 0 <= loop <= 0xFFFF:
        raise ValueError(f"loop count must be 0..65535, got {loop}")
    if not 1 <= duration_ms < 1 << 24:
        raise ValueError(f"frame duration must be 1..{(1 << 24) - 1} ms, got {duration_ms}")
    flags = _FLAG_ANIMATION | (_FLAG_ALPHA if alpha else 0)
    body = [chunk(b"VP8X", bytes([flags, 0, 0, 0]) + _u24(width - 1) + _u24(height - 1)),
            chunk(b"ANIM", bytes(4) + struct.pack("<H", loop))]
    head = _u24(0) + _u24(0) + _u24(width - 1) + _u24(height - 1) + _u24(duration_ms) + bytes([_NO_BLEND])
    for s in stills:
        body.append(chunk(b"ANMF", head + image_chunks(s)))
    data = b"".join(body)
    return b"RIFF" + struct.pack("<I", 4 + len(data)) + b"WEBP" + data
