"""Flags shared by several subcommands. L5."""
from __future__ import annotations

import argparse
import re

from hierusd import DEFAULT_VIEW, LIGHTING_MODES, MAX_SIZE


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> (1280, 720); a single number is a square."""
    m = re.fullmatch(r"\s*(\d+)\s*(?:[xX]\s*(\d+))?\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, e.g. 512x512, got {text!r}")
    w = int(m.group(1))
    h = int(m.group(2) or m.group(1))
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"size must be at least 1x1, got {text!r}")
    if w > MAX_SIZE or h > MAX_SIZE:
        raise argparse.ArgumentTypeError(f"size must be at most {MAX_SIZE} per side, got {text!r}")
    return w, h


def parse_time(text: str):
    """A time code: a number, ``default`` (None) or ``auto`` (the rule of every command, see `time_help`)."""
    if text.strip().lower() == "default":
        return None
    if text.strip().lower() == "auto":
        return "auto"
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"time must be a number or 'default', got {text!r}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"time must be finite, got {text!r}")
    return v


def time_help(what: str = "time code to evaluate") -> str:
    """The ``--time`` help of every command: one rule, stated the same way (hierusd.TIME_RULE)."""
    from hierusd import TIME_RULE

    return f"{what}, a number or 'default' for the unanimated values (default: {TIME_RULE})"


def add_time_arg(parser: argparse.ArgumentParser, what: str = "time code to evaluate") -> None:
    """``--time T``: a number, ``'default'`` (None), or not given (``"auto"``: the rule of every command)."""
    parser.add_argument("--time", type=parse_time, default="auto", metavar="T", help=time_help(what))


def add_json_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")


def _whole_number(text: str, minimum: int) -> int:
    try:
        v = int(text)
    except ValueError:
        v = minimum - 1
    if v < minimum:
        raise argparse.ArgumentTypeError(f"must be a whole number >= {minimum}, got {text!r}")
    return v


def positive_int(text: str) -> int:
    """A whole number >= 1 (``--frames``, ``--jobs``)."""
    return _whole_number(text, 1)


def nonnegative_int(text: str) -> int:
    """A whole number >= 0 (``--depth``)."""
    return _whole_number(text, 0)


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


def size_value(text: str, flag: str = "--size") -> tuple[int, int]:
    """``"1280x720"`` -> (1280, 720) for a subcommand's ``run``; bad text is an InputError (exit 2, one line)."""
    from hierusd import InputError

    try:
        return parse_size(text)
    except argparse.ArgumentTypeError as exc:
        raise InputError(None, flag, str(exc)) from None


def time_value(text: str | None, flag: str = "--time"):
    """``--time`` text -> float or None (default time); not given (None) -> ``"auto"``; bad text is an InputError."""
    from hierusd import InputError

    if text is None:
        return "auto"
    try:
        return parse_time(text)
    except argparse.ArgumentTypeError as exc:
        raise InputError(None, flag, str(exc)) from None


def background_value(text: str | None, flag: str = "--background"):
    """``R,G,B[,A]`` (linear, 0..1) or ``transparent`` -> tuple or None; bad text is an InputError."""
    from hierusd import InputError

    if text is None:
        return None
    t = text.strip().lower()
    if t == "transparent":
        return (0.0, 0.0, 0.0, 0.0)
    try:
        vals = tuple(float(x) for x in t.split(","))
    except ValueError:
        vals = ()
    if len(vals) not in (3, 4) or not all(v == v and 0.0 <= v <= 1.0 for v in vals):
        raise InputError(None, flag, f"background must be R,G,B or R,G,B,A with values in 0..1, "
                                     f"or 'transparent', got {text!r}")
    return vals


LIGHTS_HELP = ("lighting: auto = the stage's UsdLux lights when it has any, else camera; stage = only the "
               "stage's lights; camera = usdview's default camera light (a point light at the eye, ambient 0.01, "
               "usdview's default material for prims without one); studio = hierusd's earlier headlight + key "
               "light rig; none = unlit base colours (default: auto, so a lit asset looks as its author lit it "
               "and an unlit one as usdview shows it)")


def add_lights_arg(group) -> None:
    """``--lights MODE``: how a stage is lit (render, turntable, poser)."""
    group.add_argument("--lights", choices=LIGHTING_MODES, default="auto", metavar="MODE", help=LIGHTS_HELP)


def add_camera_args(parser: argparse.ArgumentParser, size: tuple[int, int] = (512, 512), *,
                    orbit: bool = True) -> None:
    """
    ``--size``, ``--camera``, ``--fov`` (and ``--azimuth``, ``--elevation`` with `orbit`):
    how a stage is looked at. ``--size`` stays text until ``size_value`` checks it in ``run``,
    so a bad size is one ``error:`` line with exit code 2.
    """
    g = parser.add_argument_group("camera")
    g.add_argument("--size", default=f"{size[0]}x{size[1]}", metavar="WxH",
                   help=f"image size in pixels, 1..{MAX_SIZE} per side (default: {size[0]}x{size[1]})")
    g.add_argument("--camera", default=None, metavar="PATH",
                   help="prim path of a UsdGeom.Camera on the stage (default: an automatic camera "
                        "framing the stage's world bound, around its up axis)")
    g.add_argument("--fov", type=finite_float, default=DEFAULT_VIEW["fov"], metavar="DEG",
                   help="vertical field of view of the automatic camera, in degrees (default: %(default)g)")
    if orbit:
        g.add_argument("--azimuth", type=finite_float, default=DEFAULT_VIEW["azimuth"], metavar="DEG",
                       help="automatic camera: degrees around the up axis from the front (default: %(default)g)")
        g.add_argument("--elevation", type=finite_float, default=DEFAULT_VIEW["elevation"], metavar="DEG",
                       help="automatic camera: degrees above the horizon, -90..90 (default: %(default)g)")


def add_framing_args(group, orbit: bool = False) -> None:
    """``--fit``, ``--padding``: how close the automatic camera comes (stills and turntables)."""
    what = "every azimuth of the orbit" if orbit else "the view"
    group.add_argument("--fit", choices=("box", "sphere"), default="box",
                       help=f"automatic camera distance: 'box' as close as the world bound's corners allow from "
                            f"{what} (tight), 'sphere' the bound's sphere, the same from every side "
                            f"(default: box)")
    group.add_argument("--padding", type=finite_float, default=0.1, metavar="F",
                       help="room around the world bound, a fraction of the frame: 0 touches the edges "
                            "(default: 0.1)")


def add_hidden_alias(parser: argparse.ArgumentParser, action: argparse.Action, *aliases: str) -> None:
    """
    Also accept `aliases` (e.g. an old ``--out``) for `action`, without showing them in
    help, usage or error messages (those name ``action.option_strings`` only). The alias
    is the same action, so a required option given by its alias counts as given.
    """
    for alias in aliases:
        if alias in parser._option_string_actions:
            raise ValueError(f"{alias} is already an option of {parser.prog}")
        parser._option_string_actions[alias] = action
