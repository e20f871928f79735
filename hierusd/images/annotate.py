"""
Text under a picture: a review image's numbers, drawn with OpenImageIO's bundled font. L2.

:func:`with_caption` adds a band of text lines below a linear RGBA image (as
:func:`hierusd.images.imageio.contact_sheet` returns), so that a difference image carries
its own numbers when it is looked at outside any report.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .._optional import require


def with_caption(image: np.ndarray, lines: Sequence[str], *, font_size: int = 14, pad: int = 6,
                 background=(0.0, 0.0, 0.0), text_color=(1.0, 1.0, 1.0)) -> np.ndarray:
    """
    `image` with `lines` of text in a band below it.

    Parameters
    ----------
    image : (h, w, 4) float
      Linear RGBA.
    lines : sequence of str
      One line each, left-aligned; a line longer than the width is cut by the picture's edge.
    font_size : int
      Pixels.

    Returns
    -------
    captioned : (h + band, w, 4) float32
      Linear RGBA, opaque band.
    """
    oiio = require("OpenImageIO", hint="pip install OpenImageIO")
    a = np.asarray(image, dtype=np.float32)
    if a.ndim != 3 or a.shape[2] != 4:
        raise ValueError(f"image must be (h, w, 4) RGBA, got {a.shape}")
    lines = [str(s) for s in lines]
    line_h = int(font_size * 1.35)
    band = np.empty((pad * 2 + line_h * len(lines), a.shape[1], 4), np.float32)
    band[..., :3] = np.asarray(background, np.float32)
    band[..., 3] = 1.0
    buf = oiio.ImageBuf(np.ascontiguousarray(band))
    tc = tuple(float(v) for v in text_color) + (1.0,)
    for i, text in enumerate(lines):
        y = pad + (i + 1) * line_h - int(font_size * 0.3)
        if text and not oiio.ImageBufAlgo.render_text(buf, pad, y, text, font_size, "", tc, "left", "baseline", 1):
            raise OSError(f"render_text failed: {oiio.geterror()}")
    band = np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(band.shape)
    return np.concatenate([a, band], axis=0)
