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
