"""``hierusd animate``: time-sampled DOF values (unwrapped degrees on single-axis ops). L5."""
from __future__ import annotations

import argparse
import json

from hierusd import animate, check_not_input, check_usd_output, open_stage, save_stage, stage_files

from ._args import add_json_arg, finite_float

EPILOG = """\
Each --key is TIME:NAME=VALUE. Samples go on the DOF's own scalar op (rotateX/Y/Z in
unwrapped degrees: 0 -> 360 is one full turn, unlike quaternions), replacing that DOF's
earlier samples; DOFs driven by it (a car's wheels) get matching samples. The stage's
startTimeCode/endTimeCode cover all DOF samples; timeCodesPerSecond is --fps.

examples:
  hierusd animate arm.usda --key 0:theta=0 --key 48:theta=360 -o spin.usda
  hierusd animate car.usda --key 0:drive=0 --key 96:drive=20 --fps 24 --in-place
"""


def parse_key(text: str) -> tuple[float, str, float]:
    """``"48:theta=360"`` -> (48.0, "theta", 360.0)."""
    t, sep, rest = text.partition(":")
    name, sep2, value = rest.partition("=")
    if not sep or not sep2 or not name.strip():
        raise argparse.ArgumentTypeError(f"expected TIME:NAME=VALUE, got {text!r}")
    try:
        tv, vv = float(t), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"time and value must be numbers, got {text!r}") from None
    for x in (tv, vv):
        if x != x or x in (float("inf"), float("-inf")):
            raise argparse.ArgumentTypeError(f"time and value must be finite, got {text!r}")
    return tv, name.strip(), vv


def register(sub):
    p = sub.add_parser("animate", help="key DOF values over time (time samples on their ops)",
                       description="Write time samples for DOFs and the stage's time range.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", metavar="STAGE", help="stage with HierusdDofAPI joints")
    p.add_argument("--key", dest="keys", action="append", default=[], type=parse_key, metavar="T:NAME=VALUE",
                   help="a key: time code, DOF name, value; repeatable")
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("-o", "--output", metavar="OUT.usda", help="write the animated stage here")
    out.add_argument("--in-place", action="store_true", help="overwrite STAGE")
    p.add_argument("--fps", type=finite_float, default=None, metavar="FPS",
                   help="timeCodesPerSecond and framesPerSecond (default: the stage's, else 24)")
    p.add_argument("--start", type=finite_float, default=None, metavar="T",
                   help="startTimeCode (default: the first sample)")
    p.add_argument("--end", type=finite_float, default=None, metavar="T", help="endTimeCode (default: the last sample)")
    p.add_argument("--clamp", action="store_true", help="clamp out-of-limit keys with a warning")
    add_json_arg(p)
    return p


def run(args, console) -> int:
    if not args.keys:
        console.error("give at least one --key TIME:NAME=VALUE")
        return 2
    if args.output:
        check_usd_output(args.output)
    stage = open_stage(args.stage)
    check_not_input(args.output, stage_files(stage))  # (--in-place replaces the stage: that is what it asks)
    keys: dict[str, list[tuple[float, float]]] = {}
    for t, name, v in args.keys:
        keys.setdefault(name, []).append((t, v))
    written = animate(stage, keys, fps=args.fps, start=args.start, end=args.end, clamp=args.clamp,
                      on_warning=console.warn)
    target = args.stage if args.in_place else args.output
    save_stage(stage, target)
    rng = (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond())
    if args.json:
        console.print(json.dumps({"output": str(target), "start": rng[0], "end": rng[1], "fps": rng[2],
                                  "samples": {k: [list(x) for x in v] for k, v in written.items()}}))
    else:
        for name, ks in written.items():
            driven = "" if name in keys else " (driven)"
            console.print(f"{name}{driven}: " + ", ".join(f"{t:g}:{v:g}" for t, v in ks))
    console.info(f"wrote {target}: time codes {rng[0]:g}..{rng[1]:g} at {rng[2]:g} per second")
    return 0
