"""``hierusd tree``: the hierarchy with types, kinds, instancing markers and DOFs. L5."""
from __future__ import annotations

import argparse
import json

from hierusd import format_tree, open_stage, stage_tree

from ._args import add_json_arg, add_time_arg, nonnegative_int

EPILOG = """\
Every prim is shown once, instance proxies included (marked "(proxy)"); instance roots name
their prototype; DOFs show value and [lower, upper] (degrees or stage units) at --time.

examples:
  hierusd tree arm.usda
  hierusd tree humanoid.usda --order bfs --depth 1
  hierusd tree hotel.usda --depth 2 --json
"""


def register(sub):
    p = sub.add_parser("tree", help="show a stage's hierarchy with DOFs",
                       description="Print the prim hierarchy (depth- or breadth-first) with type, kind, "
                                   "instance/prototype markers and each DOF's value and limits.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", metavar="STAGE", help="USD file (.usda, .usdc, .usd, .usdz)")
    p.add_argument("--order", choices=("dfs", "bfs"), default="dfs",
                   help="depth-first pre-order or breadth-first (default: dfs)")
    p.add_argument("--depth", type=nonnegative_int, default=None, metavar="N", help="deepest level shown, roots are 0 "
                                                                            "(default: all)")
    add_time_arg(p, "time code of the DOF values")
    add_json_arg(p)
    return p


def run(args, console) -> int:
    stage = open_stage(args.stage)
    tree = stage_tree(stage, order=args.order, depth=args.depth, time=args.time)
    if args.json:
        console.print(json.dumps({"stage": str(args.stage), **tree}, allow_nan=False))
    else:
        console.print(format_tree(tree))
    return 0

