"""``hierusd table STAGE``: a stage back to a symbol/instance table. L5."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "table",
        help="write a stage back as a symbol/instance table (CSV or JSON)",
        description="One row per placed symbol (instances, references, copies, PointInstancer points), "
                    "its transform as sx..dz relative to its parent row (or the world). Converting the table "
                    "again with `hierusd convert` reproduces every world transform. A transform T·R·S cannot "
                    "express (shear) is an error naming the prim.",
        epilog="CSV has no symbol definitions: convert it again with the same --symbols; JSON output\n"
               "includes the symbols hierusd recorded on the stage. Only prims placed by `hierusd convert`\n"
               "are rows; a stage without any gives an empty table and a warning.\n\n"
               "examples:\n"
               "  hierusd table tray.usda > tray_again.csv\n"
               "  hierusd table solar.usda -o solar_again.json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("stage", metavar="STAGE", help="USD stage (.usda, .usdc, .usd, .usdz)")
    p.add_argument("-o", "--output", metavar="OUT", default=None,
                   help="write to OUT (.csv or .json, replaced atomically) instead of stdout (default: stdout)")
    p.add_argument("--json", action="store_true",
                   help="JSON table document (with symbols) on stdout instead of CSV")
    return p


def run(args, console) -> int:
    from hierusd import (InputError, check_not_input, format_table, open_stage, stage_files, stage_symbols,
                         stage_to_table, write_table)

    if args.output is not None and Path(args.output).suffix.lower() not in (".csv", ".json"):
        raise InputError(args.output, None, "table output must end in .csv or .json")
    stage = open_stage(args.stage)
    check_not_input(args.output, stage_files(stage))
    rows = stage_to_table(stage)
    syms = stage_symbols(stage)
    if not rows:
        console.warn(f"{args.stage}: no prim was placed by `hierusd convert` (no symbol instances, references, "
                     "copies or PointInstancer points): the table is empty")
    if args.output is None:
        console.write(format_table(rows, "json" if args.json else "csv", symbols=syms))
        return 0
    write_table(rows, args.output, symbols=syms)
    console.info(f"wrote {args.output}: {len(rows)} rows")
    if args.json:
        console.write(format_table(rows, "json", symbols=syms))
    return 0
