"""
Golden images: frames against approved frames with idiff's thresholds, difference images. L4.

Comparisons go through :func:`hierusd.images.imageio.compare_images` (OpenImageIO's compare,
idiff semantics); differences are of stored values (8-bit files as value / 255).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .._fs import atomic_path
from .._types import PathLike
from ..errors import InputError
from ..images import imageio as _imageio


@dataclass(frozen=True)
class Thresholds:
    """
    Golden-image tolerances, with idiff's meaning (see :func:`hierusd.images.imageio.compare_images`).

    Attributes
    ----------
    fail : float
      A pixel fails when a channel differs by more than this (0..1 for 8-bit images).
    failpercent : float
      The image passes while at most this percentage of pixels fail.
    hardfail : float or None
      Any single pixel differing by more than this fails the image (None: no limit).
    warn : float
      A pixel warns when a channel differs by more than this.
    warnpercent : float
      Warnings are reported once more than this percentage of pixels warn.
    """

    fail: float = 0.02
    failpercent: float = 0.1
    hardfail: float | None = 0.5
    warn: float = 0.01
    warnpercent: float = 0.0

    def __post_init__(self):
        for name in ("fail", "failpercent", "warn", "warnpercent"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(None, None, f"threshold {name} must be a finite number >= 0, got {v!r}")
        if self.hardfail is not None and not (math.isfinite(self.hardfail) and self.hardfail >= 0):
            raise InputError(None, None, f"threshold hardfail must be a finite number >= 0, got {self.hardfail!r}")
        if self.failpercent > 100 or self.warnpercent > 100:
            raise InputError(None, None, "threshold percentages must be between 0 and 100")


@dataclass(frozen=True)
class FrameCheck:
    """One frame against its golden image."""

    frame: int
    path: str
    golden: str
    status: str  # "pass", "warn", "fail", "missing", "updated"
    message: str = ""
    diff: str | None = None
    max_error: float | None = None
    fail_percent: float | None = None

    @property
    def passed(self) -> bool:
        return self.status in ("pass", "warn", "updated")


def compare_frames(frames: Sequence[tuple[int, PathLike]], golden: PathLike, thresholds: Thresholds | None = None,
                   *, update: bool = False) -> list[FrameCheck]:
    """
    Compare each frame with the file of the same name in `golden` (or, with `update`, copy it there).

    A frame that fails gets a difference image beside it (``NAME.0003.diff.png``, see
    `write_difference`); a stale one from an earlier failure is removed when it passes.

    Parameters
    ----------
    frames : sequence of (int, path)
      Frame number and frame file.
    golden : path
      Folder of approved frames.
    thresholds : Thresholds, optional
    update : bool
      Write the frames into `golden` (atomically) instead of comparing.

    Returns
    -------
    checks : list of FrameCheck
    """
    import shutil

    gdir = Path(golden)
    th = thresholds or Thresholds()
    out = []
    for n, path in frames:
        path = Path(path)
        gpath = gdir / path.name
        if update:
            with atomic_path(gpath) as tmp:
                shutil.copyfile(path, tmp)
            out.append(FrameCheck(n, str(path), str(gpath), "updated"))
            continue
        if not gpath.exists():
            out.append(FrameCheck(n, str(path), str(gpath), "missing",
                                  f"no golden image {gpath} (run with --update-golden to approve this frame)"))
            continue
        diff_path = path.with_name(_diff_name(path.name))
        kw = dict(fail=th.fail, failpercent=th.failpercent,
                  hardfail=math.inf if th.hardfail is None else th.hardfail, warn=th.warn, warnpercent=th.warnpercent)
        res = _imageio.compare_images(path, gpath, **kw)
        diff = None
        if not res.passed and res.npixels and not res.reason.startswith("size/channels differ"):
            write_difference(path, gpath, diff_path)  # |frame - golden| beside the frame
            diff = str(diff_path)
        elif diff_path.exists():
            diff_path.unlink()  # a stale difference image from an earlier failure
        status = {"PASS": "pass", "WARNING": "warn"}.get(res.status, "fail")
        out.append(FrameCheck(n, str(path), str(gpath), status, _describe(res), diff,
                              _num(res.maxerror), 100.0 * res.nfail / max(1, res.npixels)))
    return out


def write_difference(a: PathLike, b: PathLike, out: PathLike, scale: float = 1.0) -> Path:
    """
    Write a viewable difference image ``|a - b| * scale`` of two same-sized images.

    Colour channels carry their own differences; an alpha difference is folded into
    them (per pixel maximum) and the result is opaque RGB, so a difference that only
    exists in alpha still shows, and an 8-bit viewer never hides colour behind a
    zero alpha. 8-bit outputs hold ``round(255 * d)``; .exr holds the float values.

    Parameters
    ----------
    a, b : path
      Images of the same size and channel count (stored values, as compared).
    out : path
      ``.png`` or ``.exr`` (written atomically).
    scale : float
      Multiplier, like ``idiff -scale``.
    """

    A, B = _imageio.read_image(a), _imageio.read_image(b)
    if A.shape != B.shape:
        raise ValueError(f"{a} and {b} differ in size: {A.shape} vs {B.shape}")
    d = np.abs(A.astype(np.float64) - B.astype(np.float64)) * float(scale)
    nc = d.shape[2]
    colour = d[..., :3] if nc >= 3 else np.repeat(d[..., :1], 3, axis=2)
    if nc in (2, 4):
        colour = np.maximum(colour, d[..., -1:])
    out = Path(out)
    if out.suffix.lower() == ".exr":
        return _imageio.write_image(out, colour.astype(np.float32))
    return _imageio.write_image(out, np.floor(np.clip(colour, 0, 1) * 255 + 0.5).astype(np.uint8))


def _num(v):
    return None if v is None else float(v)


def _describe(res) -> str:
    if res.reason:
        return res.reason
    return (f"{res.status}: max error {res.maxerror:.4g} at ({res.maxx}, {res.maxy}), mean {res.meanerror:.3g}, "
            f"{res.nfail} failed / {res.nwarn} warned of {res.npixels} pixels")


def _diff_name(frame_file: str) -> str:
    stem, ext = os.path.splitext(frame_file)
    return f"{stem}.diff{ext if ext == '.exr' else '.png'}"
