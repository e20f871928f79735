"""``hierusd pose``: set, save and load the pose (DOF values) of an articulated stage. L5."""
from __future__ import annotations

import argparse
import json

from hierusd import (check_not_input, check_usd_output, load_pose, open_stage, read_pose, save_pose, save_stage,
                     set_pose, stage_files)

from ._args import add_json_arg, parse_time

EPILOG = """\
Values are degrees (revolute DOFs) or stage units (prismatic DOFs). Without -o or --in-place
nothing is written to the stage; the resulting pose is printed either way.

examples:
  hierusd pose arm.usda --set theta=30 --set phi=-45 -o posed.usda
  hierusd pose arm.usda --set phi=200 --clamp --in-place
  hierusd pose arm.usda --pose rest.json --save-pose now.json
"""


def parse_assignment(text: str) -> tuple[str, float]:
    """``"theta=30"`` -> ("theta", 30.0)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        v = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"value of {name!r} must be a number, got {value!r}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"value of {name!r} must be finite, got {value!r}")
    return name, v


def register(sub):
    p = sub.add_parser("pose", help="set / save / load the DOF values of an articulated stage",
                       description="Set DOF values (checked against their limits), optionally save or load "
                                   "them as a pose JSON file, and write the posed stage.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", metavar="STAGE", help="stage with HierusdDofAPI joints")
    p.add_argument("--set", dest="sets", action="append", default=[], type=parse_assignment, metavar="NAME=VALUE",
                   help="DOF value (degrees or stage units); repeatable")
    p.add_argument("--pose", metavar="POSE.json", help="load these values first (--set overrides them)")
    p.add_argument("--save-pose", metavar="POSE.json", help="write the resulting pose as JSON")
    out = p.add_mutually_exclusive_group()
    out.add_argument("-o", "--output", metavar="OUT.usda", help="write the posed stage here")
    out.add_argument("--in-place", action="store_true", help="overwrite STAGE")
    p.add_argument("--time", type=parse_time, default=None, metavar="T",
                   help="author the values as time samples at time code T, and read the pose there "
                        "(default: the default, unanimated values)")
    p.add_argument("--clamp", action="store_true", help="clamp values to their limits with a warning "
                                                        "(default: out-of-limit values are an error)")
    add_json_arg(p)
    return p


def _check_writable(path) -> None:
    """Fail before anything is written when `path` cannot be a file (a folder, or under a file)."""
    from pathlib import Path

    from hierusd import InputError

    path = Path(path)
    if path.is_dir():
        raise InputError(path, None, "is a folder; give a file name")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(path, None, f"cannot write: {parent} is a file, not a folder")
            break


def run(args, console) -> int:
    if args.output:
        check_usd_output(args.output)
        _check_writable(args.output)
    if args.save_pose:
        _check_writable(args.save_pose)
    stage = open_stage(args.stage)
    inputs = stage_files(stage) + ([(args.pose, "the --pose file")] if args.pose else [])
    check_not_input(args.output, inputs)  # (--in-place replaces the stage: that is what it asks)
    check_not_input(args.save_pose, inputs + [(args.output or (args.stage if args.in_place else None),
                                               "the posed stage's output")])
    values = load_pose(args.pose) if args.pose else {}
    for name, v in args.sets:
        values[name] = v
    if values:
        set_pose(stage, values, time=args.time, clamp=args.clamp, on_warning=console.warn)
    pose = read_pose(stage, args.time)
    if not pose:
        console.warn(f"{args.stage}: no DOFs (no prim has HierusdDofAPI; stages from `hierusd build` have them)")
    target = args.stage if args.in_place else args.output
    if target:
        save_stage(stage, target)
        console.info(f"wrote {target}")
    if args.save_pose:
        save_pose(args.save_pose, pose, time=args.time)
        console.info(f"wrote {args.save_pose}")
    if args.json:
        console.print(json.dumps({"stage": str(args.stage), "time": args.time, "values": pose}))
    else:
        for name, v in pose.items():
            console.print(f"{name} = {v:g}")
    return 0

