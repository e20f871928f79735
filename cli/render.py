"""``hierusd render``: one stage to one image through the bundled rasteriser. L5."""
from __future__ import annotations

import argparse
import json
import time as _time

from hierusd import (AOVS, DEFAULT_VIEW, MAX_AA, MAX_SAMPLES, InputError, check_not_input, open_stage, render_stage,
                     render_time, stage_files)

from ._args import (
    add_camera_args,
    add_framing_args,
    add_json_arg,
    add_lights_arg,
    background_value,
    size_value,
    time_help,
    time_value,
)

EXTRA_PURPOSES = ("proxy", "guide")

EPILOG = """\
formats: .png .jpg .webp .gif (8-bit sRGB colour) or .exr .tif (float linear colour; the
--aov channels are written as Z, N.x N.y N.z, id instanceId). Every image carries the
metadata hierusd:stage, hierusd:camera and hierusd:time (the time code used, or 'default');
with --aov id, hierusd:ids is the id -> prim path table as JSON (ids[N] is the prim whose
pixels hold N in the id channel; --json prints it as "ids" too).

exit codes: 0 ok; 2 bad input (unreadable stage, unknown camera, bad option) -- no image
is written; 1 internal failure.

examples:
  hierusd render samples/stages/gprims.usda -o gprims.png
  hierusd render samples/stages/instancing.usda -o chairs.exr --size 1280x720 --camera /World/Cam --time 12 --aov depth,id
  hierusd render samples/stages/displaycolor.usda -o dc.png --camera /World/Camera --background transparent
"""


def register(sub):
    p = sub.add_parser("render", help="render a stage to an image (PNG, EXR, TIFF, JPEG) headless",
                       description="Render a USD stage with the bundled CPU rasteriser: every UsdGeom gprim, "
                                   "displayColor/displayOpacity, instancing and PointInstancers.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", metavar="STAGE", help="the USD file to render")
    p.add_argument("-o", "--output", required=True, metavar="IMAGE",
                   help="output image: .png, .jpg, .webp, .gif, .exr or .tif (written atomically)")
    add_camera_args(p)
    add_framing_args(p._action_groups[-1])  # with the camera flags
    g = p.add_argument_group("render")
    g.add_argument("--time", default=None, metavar="T", help=time_help("time code to render"))
    g.add_argument("--aa", type=int, default=1, metavar="N",
                   help=f"anti-aliasing: N x N samples per pixel, 1..{MAX_AA}; width x height x N^2 is at most "
                        f"{MAX_SAMPLES:,} samples (default: 1, off)")
    g.add_argument("--aov", default="", metavar="LIST",
                   help="extra channels for .exr/.tif, comma separated: depth, normal, id (default: none)")
    g.add_argument("--background", default=None, metavar="R,G,B[,A]",
                   help="linear background colour in 0..1, or 'transparent' (default: dark slate)")
    g.add_argument("--purpose", default="", metavar="LIST",
                   help="also draw these purposes, comma separated: proxy, guide "
                        "(default: only 'default' and 'render')")
    g.add_argument("--wireframe", action="store_true", help="overlay the triangle edges")
    g.add_argument("--flat", action="store_true", help="flat shading (face normals) instead of smooth")
    add_lights_arg(g)
    add_json_arg(p)
    return p


def _list(text: str, known: tuple, flag: str) -> tuple:
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    for x in items:
        if x not in known:
            raise InputError(None, flag, f"unknown value {x!r} (known: {', '.join(known)})")
    return tuple(dict.fromkeys(items))


def run(args, console) -> int:
    size = size_value(args.size)
    t = time_value(args.time)  # None: the default time; "auto" when not given
    background = background_value(args.background)
    aovs = _list(args.aov, AOVS, "--aov")
    purposes = ("default", "render") + _list(args.purpose, EXTRA_PURPOSES, "--purpose")
    if not 1 <= args.aa <= MAX_AA:
        raise InputError(None, "--aa", f"must be in 1..{MAX_AA}, got {args.aa}")
    warnings: list = []
    ids: list = []
    t0 = _time.perf_counter()
    stage = open_stage(args.stage)
    check_not_input(args.output, stage_files(stage))
    used = render_time(stage, t)
    source = "--time" if args.time is not None else ("startTimeCode" if used is not None else "default")
    frame = render_stage(stage, args.output, size=size, camera=args.camera, time=used, aa=args.aa, aovs=aovs,
                         background=background, purposes=purposes, wireframe=args.wireframe,
                         shading="flat" if args.flat else "smooth", azimuth=getattr(args, "azimuth", DEFAULT_VIEW["azimuth"]),
                         elevation=getattr(args, "elevation", DEFAULT_VIEW["elevation"]), fov=args.fov, warnings=warnings,
                         ids=ids, fit=args.fit, padding=args.padding, lights=args.lights)
    seconds = _time.perf_counter() - t0
    for w in warnings:
        console.warn(w)
    covered = float(frame.coverage.mean())
    if args.json:
        console.print(json.dumps({
            "output": str(args.output), "stage": str(args.stage), "width": size[0], "height": size[1],
            "camera": args.camera, "time": used,
            "time_source": source, "aa": args.aa, "aovs": list(aovs), "purposes": list(purposes),
            "lights": args.lights,
            "coverage": round(covered, 6), "seconds": round(seconds, 3), "warnings": warnings,
            "ids": ids,
        }, indent=2))
    when = "default" if used is None else f"{used:g}"
    if source == "startTimeCode":
        when += " (the stage's startTimeCode)"
    console.info(f"wrote {args.output} ({size[0]}x{size[1]}, time {when}, {covered:.1%} covered, {seconds:.2f} s)")
    return 0
