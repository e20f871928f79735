"""
Texture and environment image files through OpenImageIO, decoded to linear float. L2.

Reads 8/16-bit PNG, grayscale, RGB and CMYK JPEG (OpenImageIO converts CMYK to RGB), EXR,
TIFF and ``.tx`` (the first subimage at full resolution; the rasteriser builds its own mip
levels). Colour spaces follow UsdUVTexture's ``sourceColorSpace``: ``sRGB`` decodes the colour
channels with the sRGB curve, ``raw`` keeps the values, and ``auto`` decodes 8-bit images of
3 or 4 channels and keeps everything else (single-channel, 16-bit and float images), as
Storm's image reader does. Alpha is never decoded.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._optional import require
from .srgb import srgb_decode

COLOR_SPACES = ("auto", "raw", "sRGB")
#: OpenImageIO's names in a file's ``wrapmodes`` attribute (as maketx writes them) -> UsdUVTexture's
WRAP_NAMES = {"black": "black", "clamp": "clamp", "periodic": "repeat", "repeat": "repeat", "mirror": "mirror"}


def _oiio():
    return require("OpenImageIO", hint="pip install OpenImageIO")


@dataclass(frozen=True)
class TextureImage:
    """
    One decoded image.

    Attributes
    ----------
    pixels : (h, w, c) float32
      Linear values, row 0 = the top row of the file, c in 1..4.
    wrap : (str or None, str or None)
      The file's own wrap modes for s and t (``wrapmodes`` metadata), None where it states none.
    srgb : bool
      The colour channels were decoded from sRGB.
    source_bits : int
      Bits per channel in the file (8, 16, 32...).
    """

    pixels: np.ndarray
    wrap: tuple = (None, None)
    srgb: bool = False
    source_bits: int = 8


def _wrap_of(spec) -> tuple:
    text = spec.get_string_attribute("wrapmodes", "")
    if not text:
        return None, None
    parts = [p.strip() for p in text.split(",")]
    s = WRAP_NAMES.get(parts[0])
    t = WRAP_NAMES.get(parts[1] if len(parts) > 1 else parts[0])
    return s, t


def read_texture(path, *, data: bytes | None = None, color_space: str = "auto") -> TextureImage:
    """
    Read a texture file (or its bytes, from inside a ``.usdz`` package) as linear float.

    Parameters
    ----------
    path : path
      The file; with `data`, only its name counts (the format is told by its extension).
    data : bytes, optional
      The file's contents.
    color_space : {"auto", "raw", "sRGB"}

    Returns
    -------
    TextureImage

    Raises
    ------
    OSError
      The file cannot be opened or decoded (the message says why).
    """
    if color_space not in COLOR_SPACES:
        raise ValueError(f"color_space must be one of {COLOR_SPACES}, got {color_space!r}")
    oiio = _oiio()
    tmp = None
    try:
        if data is not None:
            suffix = Path(str(path)).suffix or ".img"
            fd, tmp = tempfile.mkstemp(suffix=suffix, prefix="hierusd-tex-")
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            name = tmp
        else:
            name = str(path)
        inp = oiio.ImageInput.open(name)
        if inp is None:
            raise OSError(_clean(oiio.geterror()) or "cannot open the image")
        try:
            spec = inp.spec()
            pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
            if pixels is None:
                raise OSError(_clean(inp.geterror()) or "cannot decode the image")
            bits = int(spec.format.size() * 8)
            is8 = spec.format.basetype == oiio.UINT8
            wrap = _wrap_of(spec)
        finally:
            inp.close()
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    a = np.asarray(pixels, dtype=np.float32)
    if a.ndim == 2:
        a = a[:, :, None]
    nc = a.shape[2]
    if nc > 4:
        a = a[:, :, :4]
        nc = 4
    srgb = color_space == "sRGB" or (color_space == "auto" and is8 and nc in (3, 4))
    if srgb:
        colour = 3 if nc >= 3 else 1
        a = a.copy()
        a[..., :colour] = srgb_decode(a[..., :colour])
    return TextureImage(pixels=np.ascontiguousarray(a), wrap=wrap, srgb=bool(srgb), source_bits=bits)


def _clean(text: str) -> str:
    return " ".join(str(text).split())
