"""
Image files through OpenImageIO: frames with AOVs, comparisons, animations, contact sheets. L2.

Conventions: colour arrays are linear float unless they are ``uint8`` (then they are
already-encoded 8-bit values and are written as they are). PNG/JPEG/GIF/WebP get
sRGB-encoded 8-bit colour; EXR/TIFF keep linear float32 and carry AOVs as named
channels. Row 0 is the top of the image; nothing flips. Every image is encoded in memory
first (OpenImageIO's writers do not all report a failed write), checked to be complete,
then written by :func:`hierusd._fs.write_bytes_atomic` (every byte checked, flushed, renamed
into place; a full disk is one line naming the file). The 8-bit
sRGB encoding (and the in-memory PNG of ``hierusd poser``) is :mod:`hierusd.images.srgb`'s.
"""
from __future__ import annotations

import contextlib
import math
import os
import stat
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .._fs import write_bytes_atomic
from .._inputs import check_input_file
from .._optional import require
from .._types import PathLike
from ..errors import InputError
from . import _webp
from .srgb import _as_image, _encode8, srgb_decode

FLOAT_FORMATS = (".exr", ".tif", ".tiff")
BYTE_FORMATS = (".png", ".jpg", ".jpeg", ".webp", ".gif")
#: AOV name -> channel names in float files.
AOV_CHANNELS = {"depth": ("Z",), "normal": ("N.x", "N.y", "N.z"), "id": ("id", "instanceId"),
                "albedo": ("albedo.R", "albedo.G", "albedo.B"), "st": ("st.s", "st.t")}


def _oiio():
    return require("OpenImageIO", hint="pip install OpenImageIO")


def _names(nc: int):
    return {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}[nc]


def _aov_planes(frame, aovs: Sequence[str]):
    planes, names = [], []
    for aov in aovs:
        if aov not in AOV_CHANNELS:
            raise ValueError(f"unknown AOV {aov!r}; known: {', '.join(AOV_CHANNELS)}")
        if not hasattr(frame, "rgba"):
            raise ValueError(f"AOV {aov!r} needs a rendered frame, not a bare array")
        if aov == "depth":
            planes.append(np.asarray(frame.depth, np.float32)[..., None])
        elif aov in ("normal", "albedo", "st"):
            got = getattr(frame, aov, None)
            if got is None:
                raise ValueError(f"the frame has no {aov} AOV (render with aovs=({aov!r},))")
            planes.append(np.asarray(got, np.float32))
        else:
            planes.append(np.stack([np.asarray(frame.prim_id, np.float32),
                                    np.asarray(frame.instance_id, np.float32)], axis=-1))
        names += AOV_CHANNELS[aov]
    return planes, names


@contextlib.contextmanager
def _memory_file(ext: str):
    """
    ``(name, read)``: a file name OpenImageIO can write `ext` data to that lives in memory (a
    ``memfd`` on Linux; elsewhere a file in the system's temporary folder), and a function
    returning the bytes written there.
    """
    if hasattr(os, "memfd_create") and os.path.isdir("/proc/self/fd"):
        fd = os.memfd_create("hierusd-image", getattr(os, "MFD_CLOEXEC", 0))
        try:
            def read() -> bytes:
                size = os.fstat(fd).st_size
                chunks, pos = [], 0
                while pos < size:
                    b = os.pread(fd, size - pos, pos)
                    if not b:
                        break
                    chunks.append(b)
                    pos += len(b)
                return b"".join(chunks)

            yield f"/proc/self/fd/{fd}", read
        finally:
            os.close(fd)
        return
    import tempfile

    with tempfile.TemporaryDirectory(prefix="hierusd-image-") as d:
        name = os.path.join(d, "image" + ext)
        yield name, lambda: Path(name).read_bytes()


def _incomplete(ext: str, data: bytes, name: str) -> str | None:
    """Why the encoded `data` of a `ext` file is not a whole file (None when it is)."""
    if not data:
        return "the encoder wrote nothing"
    if ext == ".png":
        ok = data[:8] == b"\x89PNG\r\n\x1a\n" and data[-12:] == b"\x00\x00\x00\x00IEND\xaeB`\x82"
    elif ext in (".jpg", ".jpeg"):
        ok = data[:2] == b"\xff\xd8" and data[-2:] == b"\xff\xd9"
    elif ext == ".gif":
        ok = data[:3] == b"GIF" and data[-1:] == b";"
    elif ext == ".webp":
        ok = data[:4] == b"RIFF" and len(data) >= 12 and struct.unpack("<I", data[4:8])[0] + 8 == len(data)
    else:  # .exr, .tif: read it back
        oiio = _oiio()
        inp = oiio.ImageInput.open(name)
        ok = inp is not None
        if ok:
            try:
                ok = inp.read_image(format="float") is not None
            finally:
                inp.close()
    return None if ok else "the encoded image is incomplete"


def _encode(path: Path, write_fn) -> bytes:
    """
    The bytes of an image file of `path`'s format, made by ``write_fn(out, name)`` with an
    OpenImageIO ``ImageOutput`` on a file `name` in memory (see `_memory_file`).

    Raises
    ------
    ValueError
      OpenImageIO has no writer for the format.
    OSError
      The encoder failed (out of memory): its message.
    """
    oiio = _oiio()
    ext = path.suffix.lower()
    with _memory_file(ext) as (name, read):
        out = oiio.ImageOutput.create(ext.lstrip(".") if name.startswith("/proc/") else name)
        if out is None:
            raise ValueError(f"{path}: OpenImageIO cannot write this format ({oiio.geterror()})")
        try:
            write_fn(out, name)
        finally:
            closed = out.close()
        if not closed:
            raise OSError(f"{path}: cannot encode the image: {out.geterror() or 'the encoder failed'}")
        data = read()
        problem = _incomplete(ext, data, name)
    if problem:
        raise OSError(f"{path}: cannot encode the image: {problem}")
    return data


def _image_spec(path: Path, pixels: np.ndarray, names, metadata, quality):
    oiio = _oiio()
    h, w, nc = pixels.shape
    fmt = oiio.UINT8 if pixels.dtype == np.uint8 else oiio.FLOAT
    spec = oiio.ImageSpec(w, h, nc, fmt)
    spec.channelnames = tuple(names)
    if "A" in names:
        spec.alpha_channel = list(names).index("A")
    if "Z" in names:
        spec.z_channel = list(names).index("Z")
    spec.attribute("oiio:ColorSpace", "sRGB" if fmt == oiio.UINT8 else "lin_rec709")
    if path.suffix.lower() != ".exr":
        # the pixels carry straight alpha: tell OpenImageIO not to un-premultiply them
        spec.attribute("oiio:UnassociatedAlpha", 1)
    if path.suffix.lower() == ".exr":
        spec.attribute("compression", "zip")
    if path.suffix.lower() == ".png":
        # libpng's row filter "none" (PNG_FILTER_NONE): renders are flat colour, so trying every filter
        # per row (the default) costs twice the time for larger files
        spec.attribute("png:filter", 8)
        # zlib level 3, not libpng's 6: writing is the largest per-frame cost of a turntable, and level 3
        # writes about twice as fast for somewhat larger files (benchmarks/bench_turntable.py)
        spec.attribute("png:compressionLevel", 3)
    if path.suffix.lower() == ".webp":
        # lossless unless a quality asks for lossy (WebP's lossy mode smears render edges)
        spec.attribute("compression", "lossless" if quality is None else f"webp:{int(quality)}")
    elif quality is not None:
        spec.attribute("Compression", f"jpeg:{int(quality)}")
    # no automatic DateTime: the same frame gives the same bytes (pass one in `metadata` to keep it)
    spec.attribute("DateTime", "")
    for k, v in (metadata or {}).items():
        spec.attribute(str(k), str(v))
    return spec


def _encode_array(path: Path, pixels: np.ndarray, names, metadata, quality) -> bytes:
    """The file bytes of `pixels` in `path`'s format (see `_encode`)."""
    spec = _image_spec(path, pixels, names, metadata, quality)

    def write(out, name):
        if not out.open(name, spec):
            raise OSError(f"{path}: {out.geterror()}")
        if not out.write_image(np.ascontiguousarray(pixels)):
            raise OSError(f"{path}: {out.geterror()}")

    return _encode(path, write)


def encode_image(path: PathLike, frame_or_rgba, *, aovs: Sequence[str] = (),
                 metadata: Mapping[str, str] | None = None, quality: int | None = None) -> bytes:
    """
    The bytes :func:`write_image` writes to `path` (whose extension picks the format), made in
    memory; nothing is written. Parameters as :func:`write_image`.
    """
    path = Path(path)
    pixels, names = _pixels(path, frame_or_rgba, aovs)
    return _encode_array(path, pixels, names, metadata, quality)


def _pixels(path: Path, frame_or_rgba, aovs):
    ext = path.suffix.lower()
    if ext not in FLOAT_FORMATS + BYTE_FORMATS:
        raise ValueError(f"{path}: unsupported image format {ext or '(none)'!r}; "
                         f"use one of {', '.join(FLOAT_FORMATS + BYTE_FORMATS)}")
    img = _as_image(frame_or_rgba)
    names = list(_names(img.shape[2]))
    if ext in BYTE_FORMATS:
        if aovs:
            raise ValueError(f"{path}: AOVs ({', '.join(aovs)}) need a float format (.exr or .tif)")
        pixels = _encode8(img)
        if ext in (".jpg", ".jpeg") and "A" in names:
            pixels = pixels[..., :-1]
            names = names[:-1]
    else:
        planes, extra = _aov_planes(frame_or_rgba, aovs)
        base = img.astype(np.float32) / 255.0 if img.dtype == np.uint8 else img
        if ext == ".exr" and base.shape[2] in (2, 4):  # OpenEXR stores premultiplied colour
            base = np.concatenate([base[..., :-1] * base[..., -1:], base[..., -1:]], axis=-1)
        pixels = np.concatenate([base] + planes, axis=-1) if planes else base
        names += extra
    return pixels, names


def write_image(path: PathLike, frame_or_rgba, *, aovs: Sequence[str] = (),
                metadata: Mapping[str, str] | None = None, quality: int | None = None) -> Path:
    """
    Write a frame (or a colour array) to `path`, atomically.

    Parameters
    ----------
    path : path
      ``.png``/``.jpg``/``.jpeg``/``.gif``/``.webp``: 8-bit sRGB colour (JPEG drops alpha).
      ``.exr``/``.tif``/``.tiff``: float32 linear colour plus AOV channels. EXR colour is
      premultiplied by alpha (the OpenEXR convention); all other formats keep straight alpha.
    frame_or_rgba : Frame or (h, w[, c]) array
      Float arrays are linear; uint8 arrays are written as already encoded.
    aovs : sequence of {"depth", "normal", "id", "albedo", "st"}
      Extra channels (float formats only): depth as ``Z``, normal as ``N.x N.y N.z``,
      ids as ``id`` (prim) and ``instanceId`` (-1 where empty).
    metadata : mapping of str to str, optional
      Stored as string attributes (e.g. ``{"hierusd:stage": "a.usda", "hierusd:camera": ..., "hierusd:time": ...}``).
    quality : int, optional
      JPEG quality (1-100); for ``.webp``, lossy at that quality (default: lossless).

    Returns
    -------
    path : Path
    """
    path = Path(path)
    data = encode_image(path, frame_or_rgba, aovs=aovs, metadata=metadata, quality=quality)
    write_bytes_atomic(path, data)
    return path


def _read_config():
    # keep straight (unassociated) alpha as stored: OpenImageIO premultiplies PNG/GIF on read otherwise
    oiio = _oiio()
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)
    return cfg


def _input(path: PathLike):
    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path), _read_config())
    if inp is None:
        raise ValueError(f"{path}: cannot read image ({oiio.geterror()})")
    return inp


def read_image(path: PathLike, *, linear: bool = False) -> np.ndarray:
    """
    The pixel values of the first subimage, as float32 (h, w, c).

    8-bit files come back as their stored (sRGB-encoded) values scaled to [0, 1], float
    files as stored; alpha stays straight, as stored. With ``linear=True``, the colour
    channels of 8-bit files are decoded to linear light, which is what `write_image`
    takes, so ``write_image(out, read_image(png, linear=True))`` writes the same pixels.
    """
    inp = _input(path)
    try:
        eight_bit = str(inp.spec().format) in ("uint8", "int8")
        data = inp.read_image(format="float")
        if data is None:  # truncated or corrupt
            raise ValueError(f"{path}: cannot read image ({_first_line(inp.geterror())})")
    finally:
        inp.close()
    a = np.asarray(data, dtype=np.float32)
    a = a if a.ndim == 3 else a[:, :, None]
    if linear and eight_bit:
        a = a.copy()
        colour = min(a.shape[2], 3)
        a[..., :colour] = srgb_decode(a[..., :colour]).astype(np.float32)
    return a


def _first_line(text: str) -> str:
    lines = [ln.strip() for ln in str(text).splitlines() if ln.strip()]
    return lines[0] if lines else "unknown error"


def _png_problem(data: bytes) -> str | None:
    """Why `data` is not a whole, uncorrupted PNG (signature, every chunk's CRC, the image data, IEND)."""
    import zlib

    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return "not a PNG file"
    pos, n, idat, ihdr = 8, len(data), zlib.decompressobj(), None
    raw = 0
    while True:
        if pos + 12 > n:
            return f"truncated after {n} bytes, before its IEND chunk"
        size, kind = struct.unpack(">I4s", data[pos:pos + 8])
        end = pos + 12 + size
        if end > n:
            return f"truncated after {n} bytes, inside its {kind.decode('latin-1')} chunk"
        body = data[pos + 8:pos + 8 + size]
        if zlib.crc32(kind + body) & 0xFFFFFFFF != struct.unpack(">I", data[end - 4:end])[0]:
            return f"its {kind.decode('latin-1')} chunk at byte {pos} is corrupt (CRC mismatch)"
        if kind == b"IHDR" and size == 13:
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            try:
                raw += len(idat.decompress(body))
            except zlib.error as exc:
                return f"its image data is corrupt: {exc}"
        elif kind == b"IEND":
            break
        pos = end
    if ihdr is None or not idat.eof:
        return "its image data is incomplete"
    w, h, depth, ctype, _c, _f, interlace = ihdr
    channels = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}.get(ctype)
    if channels and not interlace and raw != h * (1 + (w * channels * depth + 7) // 8):
        return f"its image data holds {raw} bytes, a {w}x{h} image needs {h * (1 + (w * channels * depth + 7) // 8)}"
    return None


def image_problem(path: PathLike) -> str | None:
    """
    Why the image file at `path` cannot be used as it is -- missing, truncated, corrupt -- or None
    when it decodes whole. PNGs are checked chunk by chunk (every CRC, the whole compressed image
    data, IEND); other formats are decoded by OpenImageIO.
    """
    path = Path(path)
    try:
        data = path.read_bytes() if path.suffix.lower() == ".png" else None
    except OSError as exc:
        return exc.strerror or str(exc)
    if data is not None:
        return _png_problem(data)
    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        return _first_line(oiio.geterror())
    try:
        return None if inp.read_image(format="float") is not None else _first_line(inp.geterror())
    finally:
        inp.close()


def read_channels(path: PathLike) -> dict[str, np.ndarray]:
    """Channel name -> (h, w) float32 plane, e.g. ``{"R": ..., "Z": ..., "N.x": ...}``."""
    inp = _input(path)
    try:
        names = list(inp.spec().channelnames)
        data = np.asarray(inp.read_image(format="float"), dtype=np.float32)
    finally:
        inp.close()
    if data.ndim == 2:
        data = data[:, :, None]
    return {n: data[:, :, i] for i, n in enumerate(names)}


def read_metadata(path: PathLike) -> dict[str, str]:
    """String attributes of the first subimage (e.g. the ``hierusd:*`` metadata)."""
    inp = _input(path)
    try:
        spec = inp.spec()
        return {p.name: str(p.value) for p in spec.extra_attribs if isinstance(p.value, str)}
    finally:
        inp.close()



def check_image_file(path: PathLike) -> Path:
    """
    `path`, once it is known to be a regular file this process can read (a picture to compare).

    Raises
    ------
    InputError
      One line naming `path`: missing, a folder, unreadable, or not a regular file (a FIFO, a device).
    """
    path = check_input_file(path, "an image file", denied="cannot read: permission denied")
    if not stat.S_ISREG(os.stat(path).st_mode):
        raise InputError(path, None, "not a regular file")
    return path


@dataclass(frozen=True)
class CompareResult:
    """
    The outcome of `compare_images` (idiff semantics).

    Attributes
    ----------
    meanerror, rms, psnr, maxerror : float
      As ``ImageBufAlgo.compare`` (inf/NaN when the images cannot be compared).
    maxx, maxy : int
      Where the largest error is.
    nfail, nwarn : int
      Pixels with some channel error above the fail / warn threshold.
    npixels : int
    status : {"PASS", "WARNING", "FAILURE"}
    passed : bool
      ``status != "FAILURE"``.
    reason : str
      Why it failed ("" when it passed).
    """

    meanerror: float
    rms: float
    psnr: float
    maxerror: float
    maxx: int
    maxy: int
    nfail: int
    nwarn: int
    npixels: int
    status: str
    passed: bool
    reason: str = ""


def _buf(x):
    oiio = _oiio()
    if isinstance(x, oiio.ImageBuf):
        return x
    if isinstance(x, (str, Path)):
        # read as idiff reads (OpenImageIO's defaults: PNG colour comes back premultiplied)
        b = oiio.ImageBuf(str(x))
        if not b.read(force=True):
            raise ValueError(f"{x}: cannot read image ({b.geterror()})")
        return b
    a = _as_image(x)
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
    return oiio.ImageBuf(np.ascontiguousarray(a))


def compare_images(a, b, *, fail: float = 1e-6, failpercent: float = 0.0, hardfail: float = math.inf,
                   allowfailures: int = 0, warn: float = 1e-6, warnpercent: float = 0.0,
                   hardwarn: float = math.inf, diff: PathLike | None = None,
                   diff_scale: float = 1.0) -> CompareResult:
    """
    Compare two images the way ``idiff`` does.

    A pixel fails when any channel differs by more than `fail` (warns above `warn`).
    The comparison is a FAILURE when more than `allowfailures` pixels fail and either
    more than `failpercent` % of the pixels fail or the largest error exceeds
    `hardfail`; a WARNING on the same rules with the warn thresholds; else PASS. As in
    idiff 3.x, `warn` is raised to at least `fail`. Different sizes or channel counts
    fail at once.
    These rules were checked against the ``idiff`` executable (tests/test_imageio.py).

    Parameters
    ----------
    a, b : path, array, Frame or ImageBuf
      Paths are read as idiff reads them (OpenImageIO defaults: 8-bit values / 255,
      PNG colour premultiplied by its alpha); arrays are compared as given.
    diff : path, optional
      Write ``|a - b| * diff_scale`` there (atomic), like ``idiff -o -abs -scale``.

    Returns
    -------
    result : CompareResult
    """
    oiio = _oiio()
    A, B = _buf(a), _buf(b)
    sa, sb = A.spec(), B.spec()
    npix = sa.width * sa.height
    if (sa.width, sa.height, sa.nchannels) != (sb.width, sb.height, sb.nchannels):
        return CompareResult(math.inf, math.inf, 0.0, math.inf, 0, 0, npix, npix, npix, "FAILURE", False,
                             f"size/channels differ: {sa.width}x{sa.height}x{sa.nchannels} vs "
                             f"{sb.width}x{sb.height}x{sb.nchannels}")
    # idiff 3.x: the warn threshold is at least the fail threshold, and up to
    # `allowfailures` failing (or warning) pixels are always accepted
    warn = max(warn, fail)
    cr = oiio.ImageBufAlgo.compare(A, B, fail, warn)  # cr.error only says "some pixel failed"
    pct_fail = failpercent / 100.0 * npix
    pct_warn = warnpercent / 100.0 * npix
    if cr.nfail > allowfailures and (cr.nfail > pct_fail or cr.maxerror > hardfail):
        status = "FAILURE"
        reason = (f"{cr.nfail} of {npix} pixels differ by more than {fail} (allowed {max(pct_fail, allowfailures):g})"
                  if cr.nfail > pct_fail else f"max error {cr.maxerror:g} > hardfail {hardfail:g}")
    elif cr.nwarn > allowfailures and (cr.nwarn > pct_warn or cr.maxerror > hardwarn):
        status, reason = "WARNING", ""
    else:
        status, reason = "PASS", ""
    if diff is not None:
        d = oiio.ImageBufAlgo.absdiff(A, B)
        if diff_scale != 1.0:
            d = oiio.ImageBufAlgo.mul(d, float(diff_scale))
        arr = np.asarray(d.get_pixels(oiio.FLOAT), dtype=np.float32)
        dpath = Path(diff)
        if dpath.suffix.lower() in BYTE_FORMATS:
            arr = np.floor(np.clip(arr, 0, 1) * 255 + 0.5).astype(np.uint8)
        write_bytes_atomic(dpath, _encode_array(dpath, arr, _names(arr.shape[2]) if arr.shape[2] <= 4 else
                                                [f"c{i}" for i in range(arr.shape[2])], None, None))
    return CompareResult(float(cr.meanerror), float(cr.rms_error), float(cr.PSNR), float(cr.maxerror),
                         int(cr.maxx), int(cr.maxy), int(cr.nfail), int(cr.nwarn), npix, status,
                         status != "FAILURE", reason)


def write_animation(path: PathLike, frames: Sequence, fps: float = 12.0, *, loop: int = 0) -> Path:
    """
    Write `frames` as one animated GIF or WebP, atomically.

    Parameters
    ----------
    path : path
      ``.gif`` (one OpenImageIO subimage per frame, 256 colours) or ``.webp`` (lossless,
      full colour and alpha: each frame encoded by OpenImageIO, the stills wrapped in the
      animated WebP container, since OpenImageIO's WebP writer has no animation).
    frames : sequence of Frame or (h, w[, c]) arrays
      All the same size; float = linear, uint8 = encoded.
    fps : float
      Frames per second (> 0; WebP stores whole milliseconds per frame).
    loop : int
      Loop count, 0 = forever.

    Returns
    -------
    path : Path
    """
    oiio = _oiio()
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in (".gif", ".webp"):
        raise ValueError(f"{path}: animations are written as .gif or .webp, not "
                         f"{path.suffix or 'extensionless'}")
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"fps must be > 0, got {fps}")
    imgs = [_encode8(_as_image(f)) for f in frames]
    if not imgs:
        raise ValueError("no frames to write")
    shape = imgs[0].shape
    for i, im in enumerate(imgs):
        if im.shape != shape:
            raise ValueError(f"frame {i} is {im.shape[1]}x{im.shape[0]}, frame 0 is {shape[1]}x{shape[0]}")
    if ext == ".webp":
        return _write_webp_animation(path, imgs, fps, loop)
    names = _names(shape[2])
    num, den = (int(round(fps * 100)), 100) if fps != int(fps) else (int(fps), 1)
    specs = []
    for _ in imgs:
        spec = oiio.ImageSpec(shape[1], shape[0], shape[2], oiio.UINT8)
        spec.channelnames = names
        spec.attribute("FramesPerSecond", oiio.TypeDesc("rational"), (num, den))
        spec.attribute("oiio:Movie", 1)
        spec.attribute("oiio:LoopCount", int(loop))
        specs.append(spec)
    def write(out, name):
        if not out.open(name, specs):
            raise OSError(f"{path}: {out.geterror()}")
        for i, im in enumerate(imgs):
            if i and not out.open(name, specs[i], "AppendSubimage"):
                raise OSError(f"{path}: {out.geterror()}")
            if not out.write_image(np.ascontiguousarray(im)):
                raise OSError(f"{path}: {out.geterror()}")

    write_bytes_atomic(path, _encode(path, write))
    return path


def _write_webp_animation(path: Path, imgs: list, fps: float, loop: int) -> Path:
    h, w, nc = imgs[0].shape
    if nc in (1, 2):  # WebP has no grey: repeat the channel
        imgs = [np.concatenate([im[..., :1]] * 3 + ([im[..., 1:]] if nc == 2 else []), axis=2) for im in imgs]
    stills = [_encode_array(path, im, _names(im.shape[2]), None, None) for im in imgs]
    alpha = imgs[0].shape[2] == 4 and any(bool((im[..., 3] < 255).any()) for im in imgs)
    try:
        data = _webp.animated(stills, w, h, max(1, int(round(1000.0 / fps))), loop=int(loop), alpha=alpha)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    write_bytes_atomic(path, data)
    return path


def contact_sheet(images: Sequence, labels: Sequence[str] | None = None, columns: int | None = None, *,
                  pad: int = 4, font_size: int | None = None, background=(0.0, 0.0, 0.0),
                  text_color=(1.0, 1.0, 1.0)) -> np.ndarray:
    """
    Lay `images` out in a grid, each labelled (default: its frame number, 1-based).

    Parameters
    ----------
    images : sequence of Frame or (h, w[, c]) arrays
      All the same size; float = linear, uint8 = encoded sRGB.
    labels : sequence of str, optional
      One per image; drawn bottom-left with ``ImageBufAlgo.render_text``.
    columns : int, optional
      Default ``ceil(sqrt(n))``.
    pad : int
      Pixels between cells.

    Returns
    -------
    sheet : (H, W, 4) float32
      Linear RGBA (opaque), ready for `write_image`.
    """
    oiio = _oiio()
    imgs = []
    for f in images:
        a = _as_image(f)
        a = srgb_decode(a).astype(np.float32) if a.dtype == np.uint8 and a.shape[2] >= 3 else a.astype(np.float32)
        if a.shape[2] == 1:
            a = np.repeat(a, 3, axis=2)
        if a.shape[2] == 3:
            a = np.concatenate([a, np.ones(a.shape[:2] + (1,), np.float32)], axis=2)
        imgs.append(a[:, :, :4])
    n = len(imgs)
    if n == 0:
        raise ValueError("no images for the contact sheet")
    h, w = imgs[0].shape[:2]
    for i, a in enumerate(imgs):
        if a.shape[:2] != (h, w):
            raise ValueError(f"image {i} is {a.shape[1]}x{a.shape[0]}, image 0 is {w}x{h}")
    labels = [str(i + 1) for i in range(n)] if labels is None else [str(s) for s in labels]
    if len(labels) != n:
        raise ValueError(f"{len(labels)} labels for {n} images")
    cols = int(columns) if columns else int(math.ceil(math.sqrt(n)))
    if cols < 1:
        raise ValueError(f"columns must be >= 1, got {columns}")
    rows = (n + cols - 1) // cols
    H, W = rows * h + (rows + 1) * pad, cols * w + (cols + 1) * pad
    sheet = np.empty((H, W, 4), np.float32)
    sheet[..., :3] = np.asarray(background, np.float32)
    sheet[..., 3] = 1.0
    for i, a in enumerate(imgs):
        r, c = divmod(i, cols)
        y, x = pad + r * (h + pad), pad + c * (w + pad)
        al = a[..., 3:4]
        sheet[y:y + h, x:x + w, :3] = a[..., :3] * al + sheet[y:y + h, x:x + w, :3] * (1 - al)
    buf = oiio.ImageBuf(np.ascontiguousarray(sheet))
    fs = int(font_size) if font_size else max(10, min(32, h // 8))
    tc = tuple(float(v) for v in text_color) + (1.0,)
    for i, text in enumerate(labels):
        r, c = divmod(i, cols)
        y, x = pad + r * (h + pad), pad + c * (w + pad)
        if not oiio.ImageBufAlgo.render_text(buf, x + 3, y + h - 4, text, fs, "", tc, "left", "baseline", 1):
            raise OSError(f"render_text failed: {oiio.geterror()}")
    return np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(H, W, 4)
