"""``hierusd flatten STAGE -o OUT [--deinstance]``: one layer holding the composed stage. L5."""
from __future__ import annotations

import argparse


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "flatten",
        help="write the composed stage as one layer (Usd.Stage.Flatten), optionally de-instanced",
        description="Usd.Stage.Flatten: every composition arc is resolved into plain specs in one layer. "
                    "Scenegraph instancing is kept (instances reference flattened prototypes) unless "
                    "--deinstance makes every instance an independent copy. PointInstancers are kept as they are.",
        epilog="Exit codes: 0 ok; 2 bad input (missing or unreadable STAGE, OUT without a USD extension).",
    )
    p.add_argument("stage", metavar="STAGE", help="USD file to flatten")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="file to write; the format follows the extension: .usda, .usdc, .usd or .usdz "
                        "(replaced atomically)")
    p.add_argument("--deinstance", action="store_true",
                   help="turn instances into independent copies (\"make unique\"): no instanceable prims remain")
    return p


def run(args, console) -> int:
    from hierusd import flatten_stage

    rep = flatten_stage(args.stage, args.output, deinstance=args.deinstance)
    extra = f", {rep.made_unique} instance(s) made unique" if args.deinstance else f", {rep.instances} instance(s) kept"
    console.info(f"wrote {args.output}: {rep.prims} prims{extra}")
    return 0
