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

examples:
  hierusd convert samples/tables/tray.csv --symbols samples/tables/symbols.csv -o tray.usda
  hierusd convert samples/tables/solar.json -o solar.usda --mode copy --json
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
    from hierusd import convert_table

    report = convert_table(args.table, args.output, symbols=args.symbols, up_axis=args.up_axis,
                           meters_per_unit=args.meters_per_unit, force=args.force, mode=args.mode)
    if args.json:
        console.print(json.dumps(report, indent=1))
    pi = f", {report['point_instancers']} point instancer(s) with {report['point_instances']} points" \
        if report["point_instancers"] else ""
    console.info(f"wrote {report['output']}: {report['prims']} prims, {report['instances']} instances, "
                 f"{report['references']} references, {report['copies']} copies{pi}, "
                 f"{report['prototypes']} prototypes, {report['symbols']} symbols")
    return 0
