"""``hierusd convert TABLE -o OUT.usda``: a symbol/instance table to a USD stage. L5."""
from __future__ import annotations

import argparse
import json
import math


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


EPILOG = """\
CSV columns: symbol, sx, sy, sz, ux, uy, uz, dx, dy, dz (required); name, mode, parent, color
(optional). sx..sz are scale factors, ux..uz rotateXYZ angles in degrees, dx..dz the
translation in stage units. symbol is a number or name from --symbols, or a primitive name
(box, sphere, geosphere, cylinder, cone, tube, torus, teapot) with default parameters.

A symbols table (--symbols, or "symbols" in a JSON table; schemas/symbols.schema.json) gives
each symbol key: kind (a primitive name, mesh or usd), source (mesh or USD file, relative to
the symbols file's folder), prim (a prim in a USD source; default its defaultPrim), color
(#rrggbb or "r g b" in 0..1), and parameters: in CSV every other column, in JSON "params".
  primitives   their 3ds Max parameters, e.g. box: length width height (+ *_segments);
               sphere: radius segments; cylinder: radius height sides ... (empty cell: default)
  mesh         .obj .stl .ply .off .glb .gltf, copied in with its node tree, normals, UVs,
               vertex colours and materials (UsdPreviewSurface; GLB images written to
               textures/ next to OUT). glTF is Y-up metres by its spec and is turned and
               scaled to the stage; for STL/PLY/OBJ/OFF give up_axis (Y or Z) and units
               (m cm mm km in ft) or meters_per_unit (default: the stage's, no conversion)
  usd          referenced (not copied); turned/scaled when its upAxis/metersPerUnit differ
Paths in the stage (references, textures) are relative to OUT's folder.

examples:
  hierusd convert samples/tables/tray.csv --symbols samples/tables/symbols.csv -o tray.usda
  hierusd convert samples/tables/solar.json -o solar.usda --mode copy --json
  printf 'symbol,kind,source,up_axis,units\\npyr,mesh,samples/meshes/pyramid.obj,Z,cm\\n' > syms.csv
  printf 'symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\\npyr,1,1,1,0,0,0,0,0,0\\n' > rows.csv
  hierusd convert rows.csv --symbols syms.csv -o pyramid.usda
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "convert",
        help="convert a symbol/instance table (CSV or JSON) to a USD stage",
        description="Each table row becomes a prim under /World with xformOpOrder "
                    "[translate, rotateXYZ, scale] (M = T·R·S), cloning its symbol (defined once as a class "
                    "prim under /Symbols) as an instance, a reference or a copy. JSON tables may also hold "
                    "symbols and arrays (clone prims or one PointInstancer). Nothing is written on error.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("table", metavar="TABLE", help="table file: .csv or .json")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="stage to write: .usda, .usdc, .usd or .usdz (replaced atomically)")
    p.add_argument("--symbols", metavar="S", default=None,
                   help="symbols table (.csv or .json): symbol number -> primitive and parameters (default: none)")
    p.add_argument("--up-axis", choices=("Y", "Z"), default="Y", type=str.upper,
                   help="stage upAxis (default: Y)")
    p.add_argument("--meters-per-unit", type=_positive, default=1.0, metavar="M",
                   help="stage metersPerUnit, metres per scene unit (default: 1.0)")
    p.add_argument("--mode", choices=("instance", "copy", "reference"), default="instance",
                   help="clone mode for rows and arrays that give none (default: instance)")
    p.add_argument("--force", action="store_true", help="allow more than 10,000,000 clones")
    p.add_argument("--json", action="store_true", help="print the conversion report as one JSON document on stdout")
    return p


def run(args, console) -> int:
    import warnings

    from hierusd import convert_table

    with warnings.catch_warnings(record=True) as caught:  # what a mesh file holds that is not kept, and such
        warnings.simplefilter("always")
        report = convert_table(args.table, args.output, symbols=args.symbols, up_axis=args.up_axis,
                               meters_per_unit=args.meters_per_unit, force=args.force, mode=args.mode)
    for w in caught:
        console.warn(str(w.message))
    if args.json:
        console.print(json.dumps(report, indent=1))
    pi = f", {report['point_instancers']} point instancer(s) with {report['point_instances']} points" \
        if report["point_instancers"] else ""
    console.info(f"wrote {report['output']}: {report['prims']} prims, {report['instances']} instances, "
                 f"{report['references']} references, {report['copies']} copies{pi}, "
                 f"{report['prototypes']} prototypes, {report['symbols']} symbols")
    return 0
