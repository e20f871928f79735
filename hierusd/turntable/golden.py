"""
Golden images: frames against approved frames with idiff's thresholds, difference images. L4.

Comparisons go through :func:`hierusd.images.imageio.compare_images` (OpenImageIO's compare,
idiff semantics); differences are of stored values (8-bit files as value / 255). A failing
frame gets a difference image and a golden | new | difference triplet
(:func:`hierusd.turntable.review.write_triplet`) beside it.

Approving goldens (``update``) also records the options they were rendered with in
``GOLDEN/NAME/STEM.golden.json``; a later check names every option that differs
(:func:`option_changes`: ``frames 8 -> 12``), so a failure says why. :func:`golden_assets`
lists the asset folders of a golden tree, to find the stale ones.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .._fs import write_bytes_atomic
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
    """One frame against its golden image (``triplet``: golden | new | difference of a failing one)."""

    frame: int
    path: str
    golden: str
    status: str  # "pass", "warn", "fail", "missing", "updated"
    message: str = ""
    diff: str | None = None
    max_error: float | None = None
    fail_percent: float | None = None
    triplet: str | None = None
    mean_error: float | None = None

    @property
    def passed(self) -> bool:
        return self.status in ("pass", "warn", "updated")


def compare_frames(frames: Sequence[tuple[int, PathLike]], golden: PathLike, thresholds: Thresholds | None = None,
                   *, update: bool = False, note: str = "", label: str = "") -> list[FrameCheck]:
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
    note : str
      Added to the message of a failing or missing frame (e.g. the options that changed).
    label : str
      The asset's name, in the triplets' captions.

    Returns
    -------
    checks : list of FrameCheck
    """
    gdir = Path(golden)
    th = thresholds or Thresholds()
    out = []
    for n, path in frames:
        path = Path(path)
        gpath = gdir / path.name
        if update:
            write_bytes_atomic(gpath, path.read_bytes())
            out.append(FrameCheck(n, str(path), str(gpath), "updated"))
            continue
        if not gpath.exists():
            out.append(FrameCheck(n, str(path), str(gpath), "missing",
                                  f"no golden image {gpath} (run with --update-golden to approve this frame)"
                                  + (f"; {note}" if note else "")))
            continue
        diff_path = path.with_name(_diff_name(path.name))
        triplet_path = path.with_name(_diff_name(path.name, "triplet"))
        kw = dict(fail=th.fail, failpercent=th.failpercent,
                  hardfail=math.inf if th.hardfail is None else th.hardfail, warn=th.warn, warnpercent=th.warnpercent)
        res = _imageio.compare_images(path, gpath, **kw)
        diff = triplet = None
        if not res.passed and res.npixels and not res.reason.startswith("size/channels differ"):
            from .review import write_triplet  # start-up: the review's text rendering only when a frame fails

            write_difference(path, gpath, diff_path)  # |frame - golden| beside the frame
            write_triplet(path, gpath, triplet_path, label=f"{label} frame {n}".strip(), fail=th.fail,
                          failpercent=th.failpercent)
            diff, triplet = str(diff_path), str(triplet_path)
        else:
            for stale in (diff_path, triplet_path):
                if stale.exists():
                    stale.unlink()  # from an earlier failure
        status = {"PASS": "pass", "WARNING": "warn"}.get(res.status, "fail")
        message = _describe(res) + (f"; {note}" if note and status == "fail" else "")
        out.append(FrameCheck(n, str(path), str(gpath), status, message, diff,
                              _num(res.maxerror), 100.0 * res.nfail / max(1, res.npixels), triplet,
                              _num(res.meanerror)))
    return out


#: The record beside approved frames: ``GOLDEN/NAME/STEM.golden.json``.
GOLDEN_RECORD_SUFFIX = ".golden.json"
_FRAME_SUFFIXES = (".png", ".exr")


def golden_record_path(golden: PathLike, stem: str) -> Path:
    return Path(golden) / f"{stem}{GOLDEN_RECORD_SUFFIX}"


def write_golden_record(golden: PathLike, stem: str, record: dict) -> Path:
    """Record the options approved frames were rendered with (atomically)."""
    import json

    from .._fs import write_text_atomic

    path = golden_record_path(golden, stem)
    write_text_atomic(path, json.dumps(record, indent=1, sort_keys=True) + "\n")
    return path


def golden_options(golden: PathLike, stem: str) -> dict | None:
    """The options recorded with approved frames, or None (no record: goldens from before records, or none)."""
    import json

    try:
        doc = json.loads(golden_record_path(golden, stem).read_text())
    except (OSError, ValueError):
        return None
    opts = doc.get("options") if isinstance(doc, dict) else None
    return opts if isinstance(opts, dict) else None


def _option_text(key: str, v) -> str:
    if key == "size" and isinstance(v, (list, tuple)) and len(v) == 2:
        return f"{v[0]}x{v[1]}"
    if v is None:
        return "default" if key == "time" else "none"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return ",".join(_option_text("", x) for x in v)
    return str(v).lower() if isinstance(v, bool) else str(v)


def option_changes(recorded: dict | None, current: dict) -> list[str]:
    """
    ``["frames 8 -> 12", "size 64x64 -> 128x128"]``: every option of `current` that differs from
    `recorded` (the golden's record), in a fixed order; empty without a record.
    """
    if not recorded:
        return []
    out = []
    for key in sorted(set(recorded) | set(current)):
        old, new = recorded.get(key), current.get(key)
        if _option_text(key, old) != _option_text(key, new):
            out.append(f"{key.replace('_', '-')} {_option_text(key, old)} -> {_option_text(key, new)}")
    return out


def golden_assets(golden: PathLike) -> list[str]:
    """
    The asset names a golden tree holds: each folder (relative, ``/``-joined) holding approved frames
    or a golden record, sorted. Difference images and triplets do not count.
    """
    root = Path(golden)
    if not root.is_dir():
        return []
    found = set()
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            if f.endswith(GOLDEN_RECORD_SUFFIX) or (f.lower().endswith(_FRAME_SUFFIXES)
                                                   and ".diff." not in f and ".triplet." not in f):
                rel = Path(dirpath).relative_to(root).as_posix()
                if rel != ".":
                    found.add(rel)
                break
    return sorted(found)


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


def _diff_name(frame_file: str, kind: str = "diff") -> str:
    stem, ext = os.path.splitext(frame_file)
    if kind != "diff":
        return f"{stem}.{kind}.png"
    return f"{stem}.diff{ext if ext == '.exr' else '.png'}"
