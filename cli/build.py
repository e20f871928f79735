"""``hierusd build``: a model file (JSON) to a USD stage. L5."""
from __future__ import annotations

import argparse
import json

from hierusd import build_model, check_usd_output, load_model

EPILOG = """\
The model format is schemas/model.schema.json: a flat list of nodes, each naming its parent,
with ordered placement ops, DOFs on single-axis ops, geometry, and shared parts that are
authored once and instanced.

examples:
  hierusd build samples/models/robot_arm.json -o arm.usda
  hierusd build samples/models/hotel.json -o hotel_copies.usda --no-instancing
"""


def register(sub):
    p = sub.add_parser("build", help="build a hierarchical/articulated model file into a USD stage",
                       description="Author a model (JSON) as nested Xforms whose xformOps are the nodes' "
                                   "incremental matrices, with DOFs recorded by HierusdDofAPI.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", metavar="MODEL.json", help="model file")
    p.add_argument("-o", "--output", required=True, metavar="OUT.usda", help="stage to write (.usda/.usdc/.usd/.usdz)")
    p.add_argument("--up-axis", choices=("Y", "Z"), default=None, type=str.upper, help="override the model's upAxis (default: the model's)")
    p.add_argument("--no-instancing", action="store_true",
                   help="author every use of a shared part as an independent copy (default: instanced)")
    p.add_argument("--physics", action="store_true", help="also author UsdPhysics revolute/prismatic joints")
    p.add_argument("--no-animation", action="store_true", help="do not author the model's animation")
    p.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")
    return p


def _count(node) -> int:
    """Nodes of the tree once arrays are expanded (parts' insides not counted)."""
    n = node.array[0] if node.array is not None else 1
    return n * (1 + sum(_count(c) for c in node.children))


def run(args, console) -> int:
    check_usd_output(args.output)
    model = load_model(args.model)
    stage = build_model(model, args.output, up_axis=args.up_axis, instancing=not args.no_instancing,
                        physics=True if args.physics else None, animate=not args.no_animation)
    nodes = _count(model.root)
    protos = len(stage.GetPrototypes())
    if args.json:
        console.print(json.dumps({"output": str(args.output), "model": str(args.model), "nodes": nodes,
                                  "dofs": list(model.dofs()), "prototypes": protos}))
    console.info(f"wrote {args.output}: {nodes} nodes, {len(model.dofs())} DOFs, "
                 f"{protos} prototype{'' if protos == 1 else 's'}")
    return 0
