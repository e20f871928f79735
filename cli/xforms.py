"""``hierusd xforms STAGE [PRIM ...]``: composed world transforms of any stage. L5."""
from __future__ import annotations

import argparse
import json

from ._args import time_help, time_value


class _PrimsAnywhere:
    """PRIM paths may follow options (``xforms s.usda --time 1 /World``): argparse alone stops
    collecting ``nargs="*"`` positionals at the first option and calls the rest unrecognized."""

    def parse_known_args(self, args=None, namespace=None):
        ns, extras = super().parse_known_args(args, namespace)
        ns.prims = list(ns.prims or []) + [a for a in extras if a.startswith("/")]
        return ns, [a for a in extras if not a.startswith("/")]


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "xforms",
        help="print the composed local-to-world matrix of every prim (or explain one)",
        description="For every prim of STAGE (or of the named prims' subtrees), the composed local-to-world "
                    "matrix, as UsdGeom.XformCache computes it, instance proxies included. Matrices are printed "
                    "the way USD prints them: row-vector form (p' = p * M), translation in the last row. "
                    "Output streams: memory does not grow with the number of prims.",
        epilog="exit codes: 0 ok; 2 bad input (missing or unreadable file, unknown prim path, bad time).\n"
               "With --instances, a malformed PointInstancer (no positions at --time, a bad prototype index)\n"
               "is a warning naming it; the other instancers are still printed.\n\n"
               "examples:\n"
               "  hierusd xforms arm.usda /Arm/Lower\n"
               "  hierusd xforms samples/stages/instancing.usda --time 12 --json\n"
               "  hierusd xforms arm.usda --explain /Arm/Lower/Upper\n"
               "  hierusd xforms samples/stages/pointinstancer.usda --instances --time 1",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("stage", metavar="STAGE", help="USD file (.usda, .usdc, .usd, .usdz)")
    p.add_argument("prims", metavar="PRIM", nargs="*", default=[], help="prim paths whose subtrees to print (default: all)")
    p.add_argument("--time", metavar="T", default=None, help=time_help())
    p.add_argument("--json", action="store_true",
                   help='print exactly one JSON document ({"layout": "usd", ..., "prims": [...]})')
    p.add_argument("--explain", metavar="PRIM", default=None,
                   help="show how PRIM's world matrix is built: every prim from the root down, each xformOp "
                        "with its matrix, the local matrix and the running product, and the T·R·S "
                        "decomposition of the result")
    p.add_argument("--instances", action="store_true",
                   help="list each UsdGeom.PointInstancer instance's world transform instead of prims")
    p.__class__ = type("XformsParser", (_PrimsAnywhere, type(p)), {})  # keeps whatever parser class main uses
    return p


def run(args, console) -> int:
    import hierusd

    time = time_value(args.time)
    stage = args.stage  # opened by the library, so messages name the file as given
    if args.explain is not None:
        if args.prims or args.instances:
            raise hierusd.InputError(None, "--explain", "takes one prim; give no other PRIM and no --instances")
        exp = hierusd.explain_transform(stage, args.explain, time=time)
        if args.json:
            console.print(json.dumps(exp.to_dict()))
        else:
            console.write(exp.to_text())
        return 0
    hierusd.write_xforms(stage, console.out, args.prims, time=time, as_json=args.json,
                         instances=args.instances, on_warning=console.warn)
    return 0
