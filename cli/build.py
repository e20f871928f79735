"""``hierusd build``: a model file (JSON) or a URDF robot to a USD stage. L5."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from hierusd import InputError, build_model, check_usd_output, load_model, load_urdf

EPILOG = """\
The model format is schemas/model.schema.json: a flat list of nodes, each naming its parent,
with ordered placement ops, DOFs on single-axis ops, geometry, and shared parts that are
authored once and instanced.

A .urdf robot is built the same way (Z-up, metres): each link an Xform whose ops are its joint's
origin (translate, rotateXYZ = rpy) and motion (a rotateX/Y/Z or translate op, turned onto the
joint axis by a fixed rotation when the axis is not +X, +Y or +Z), one DOF per revolute,
continuous or prismatic joint (limits in degrees), mimic joints driven by their joint
(gain = multiplier, offset); visuals drawn, collisions as purpose "guide". Joint names that are
not identifiers become DOF names with "_" in place of other characters.

examples:
  hierusd build samples/models/robot_arm.json -o arm.usda
  hierusd build samples/models/hotel.json -o hotel_copies.usda --no-instancing
  hierusd build robot.urdf -o robot.usda --package-path ~/ros_ws/src --physics
"""


def register(sub):
    p = sub.add_parser("build", help="build a hierarchical/articulated model file or a URDF robot into a USD stage",
                       description="Author a model (JSON) or a URDF robot as nested Xforms whose xformOps are the "
                                   "nodes' incremental matrices, with DOFs recorded by HierusdDofAPI.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", metavar="MODEL", help="model file (.json) or URDF robot (.urdf)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.usda", help="stage to write (.usda/.usdc/.usd/.usdz)")
    p.add_argument("--up-axis", choices=("Y", "Z"), default=None, type=str.upper,
                   help="override the model's upAxis (default: the model's; a URDF robot is always Z-up)")
    p.add_argument("--no-instancing", action="store_true",
                   help="author every use of a shared part as an independent copy (default: instanced)")
    p.add_argument("--physics", action="store_true",
                   help="also author UsdPhysics revolute/prismatic joints and the articulation root")
    p.add_argument("--no-animation", action="store_true", help="do not author the model's animation")
    p.add_argument("--package-path", action="append", default=[], metavar="DIR",
                   help="URDF only: a folder in which package://PKG/... mesh names are found as DIR/PKG/... "
                        "(repeatable; the folders above the URDF named PKG are searched too; default: none)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")
    return p


def _count(node) -> int:
    """Nodes of the tree once arrays are expanded (parts' insides not counted); no recursion (deep models)."""
    total, stack = 0, [(node, 1)]
    while stack:
        n, times = stack.pop()
        times *= n.array[0] if n.array is not None else 1
        total += times
        stack.extend((c, times) for c in n.children)
    return total


def run(args, console) -> int:
    check_usd_output(args.output)
    urdf = Path(args.model).suffix.lower() == ".urdf"
    if args.package_path and not urdf:
        raise InputError(args.model, None, "--package-path is for URDF robots (.urdf), not model files")
    if urdf:
        if args.up_axis == "Y":
            raise InputError(args.model, None, "a URDF robot is built Z-up (URDF robots are Z-up, metres); "
                                               "use the stage as a usd symbol to place it in a Y-up stage")
        model = load_urdf(args.model, package_paths=args.package_path, on_warning=console.warn)
    else:
        model = load_model(args.model)
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        stage = build_model(model, args.output, up_axis=args.up_axis, instancing=not args.no_instancing,
                            physics=True if args.physics else None, animate=not args.no_animation)
    for w in caught:
        console.warn(str(w.message))
    nodes = _count(model.root)
    protos = len(stage.GetPrototypes())
    if args.json:
        console.print(json.dumps({"output": str(args.output), "model": str(args.model), "nodes": nodes,
                                  "dofs": list(model.dofs()), "prototypes": protos}))
    console.info(f"wrote {args.output}: {nodes} nodes, {len(model.dofs())} DOFs, "
                 f"{protos} prototype{'' if protos == 1 else 's'}")
    return 0
