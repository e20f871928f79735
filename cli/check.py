"""``hierusd check STAGE [--json]``: run USD's validators (pxr.UsdValidation) on a stage. L5."""
from __future__ import annotations

import argparse
import json


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "check",
        help="validate a stage with every pxr.UsdValidation validator",
        description="Runs every validator the installed USD plugins provide (usdchecker's successor) and lists "
                    "errors and warnings with the prims they are about. A validator whose plugin cannot be "
                    "loaded is listed as 'not run', apart from the stage's own errors.",
        epilog="exit codes: 0 no validation errors (warnings allowed); 1 validation errors;\n"
               "2 bad input (missing or unreadable STAGE).\n\n"
               "examples:\n"
               "  hierusd check arm.usda\n"
               "  hierusd check samples/stages/gprims.usda --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("stage", metavar="STAGE", help="USD file to check")
    p.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")
    return p


def run(args, console) -> int:
    from hierusd import check_stage

    report = check_stage(args.stage)
    if args.json:
        console.print(json.dumps(report.to_dict(), indent=1))
    else:
        console.write(report.to_text())
    return 0 if report.ok else 1
