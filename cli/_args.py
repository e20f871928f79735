"""Flags shared by several subcommands. L5."""
from __future__ import annotations

import argparse
import re


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> (1280, 720); a single number is a square."""
    m = re.fullmatch(r"\s*(\d+)\s*(?:[xX]\s*(\d+))?\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, e.g. 512x512, got {text!r}")
    w = int(m.group(1))
    h = int(m.group(2) or m.group(1))
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"size must be at least 1x1, got {text!r}")
    if w > 16384 or h > 16384:
        raise argparse.ArgumentTypeError(f"size must be at most 16384 per side, got {text!r}")
    return w, h


def parse_time(text: str):
    """A time code: a number or ``default``."""
    if text.strip().lower() == "default":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"time must be a number or 'default', got {text!r}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"time must be finite, got {text!r}")
    return v


def add_time_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--time", type=parse_time, default=None, metavar="T",
                        help="time code to evaluate (default: the stage's default time)")


def add_json_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")


def positive_int(text: str) -> int:
    """A whole number >= 1 (``--frames``, ``--jobs``)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return v


def finite_float(text: str) -> float:
    """A finite number (angles, thresholds)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def add_frames_args(parser: argparse.ArgumentParser, frames: int = 36, elevation: float = 20.0) -> None:
    """
    ``--frames``, ``--elevation``, ``--pattern``, ``--start-frame``: the frames of a turntable.

    The pattern is checked against ``--frames`` (enough ``#`` for the last frame number)
    before anything renders, by ``hierusd.frame_names``.
    """
    g = parser.add_argument_group("frames")
    g.add_argument("--frames", type=positive_int, default=frames, metavar="N",
                   help=f"number of views around the up axis, 360/N degrees apart (default: {frames})")
    g.add_argument("--elevation", type=finite_float, default=elevation, metavar="DEG",
                   help=f"camera elevation above the horizon in degrees, -89..89 (default: {elevation:g})")
    g.add_argument("--pattern", default=None, metavar="NAME.####.png",
                   help="frame file names: {name} is the asset name, one run of # the zero-padded frame number; "
                        ".png or .exr (default: {name}.####.png, or .exr with --format exr)")
    g.add_argument("--start-frame", type=int, default=1, metavar="N",
                   help="number of the first frame (default: 1)")
