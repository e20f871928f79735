"""``hierusd flatten STAGE -o OUT [--deinstance]``: one layer holding the composed stage. L5."""
from __future__ import annotations

import argparse
import json


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "flatten",
        help="write the composed stage as one layer (Usd.Stage.Flatten), optionally de-instanced",
        description="Usd.Stage.Flatten: every composition arc is resolved into plain specs in one layer. "
                    "Scenegraph instancing is kept (instances reference flattened prototypes) unless "
                    "--deinstance makes every instance an independent copy. PointInstancers are kept as they are.",
        epilog="exit codes: 0 ok; 2 bad input (missing or unreadable STAGE, OUT without a USD extension,\n"
               "OUT one of the stage's own layers).\n\n"
               "examples:\n"
               "  hierusd flatten hotel.usda -o hotel_flat.usda\n"
               "  hierusd flatten hotel.usda -o hotel_unique.usdc --deinstance --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("stage", metavar="STAGE", help="USD file to flatten")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="file to write; the format follows the extension: .usda, .usdc, .usd or .usdz "
                        "(replaced atomically)")
    p.add_argument("--deinstance", action="store_true",
                   help="turn instances into independent copies (\"make unique\"): no instanceable prims remain")
    p.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")
    return p


def run(args, console) -> int:
    from hierusd import flatten_stage

    rep = flatten_stage(args.stage, args.output, deinstance=args.deinstance)
    extra = f", {rep.made_unique} instance(s) made unique" if args.deinstance else f", {rep.instances} instance(s) kept"
    if args.json:
        console.print(json.dumps({"output": str(args.output), "stage": str(args.stage), "prims": rep.prims,
                                  "instances": rep.instances, "made_unique": rep.made_unique}))
    console.info(f"wrote {args.output}: {rep.prims} prims{extra}")
    return 0
