"""``hierusd check STAGE [--only/--skip GLOB] [--warn-only] [--json]``: USD's validators as a gate. L5."""
from __future__ import annotations

import argparse
import json

EPILOG = """\
Choosing what is checked (globs, repeatable or comma separated): a validator is named in full
(usdValidation:StageMetadataChecker) or without its plugin (StageMetadataChecker); a finding
by its name (MissingDefaultPrim) or its validator's. --skip leaves out the validators and the
findings it matches; --only runs only the validators it matches (a pattern matching no
validator keeps only the findings it matches). --list-validators shows every name.

exit codes: 0 no validation errors (warnings allowed), or any with --warn-only; 1 validation
errors; 2 bad input (missing or unreadable STAGE).

examples:
  hierusd check arm.usda
  hierusd check asset.usda --skip 'Missing*'            # a repository without stage metadata
  hierusd check asset.usda --only StageMetadataChecker --json
  hierusd check shot.usda --warn-only                   # report, never fail
  hierusd check --list-validators
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "check",
        help="validate a stage with every pxr.UsdValidation validator",
        description="Runs every validator the installed USD plugins provide (usdchecker's successor) and lists "
                    "errors and warnings with the prims they are about. A validator whose plugin cannot be "
                    "loaded is listed as 'not run', apart from the stage's own errors.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("stage", metavar="STAGE", nargs="?", help="USD file to check")
    p.add_argument("--only", action="append", default=[], metavar="GLOB",
                   help="run only the validators (or keep only the findings) matching GLOB (default: all)")
    p.add_argument("--skip", action="append", default=[], metavar="GLOB",
                   help="leave out the validators and findings matching GLOB, e.g. 'Missing*' (default: none)")
    p.add_argument("--warn-only", action="store_true",
                   help="report the errors but exit 0 (default: exit 1 on a validation error)")
    p.add_argument("--list-validators", action="store_true",
                   help="list every validator's name and what it checks, and exit")
    p.add_argument("--json", action="store_true",
                   help="print exactly one JSON document on stdout (its 'validators' lists the names that ran)")
    return p


def _globs(values) -> tuple:
    return tuple(g.strip() for v in values for g in v.split(",") if g.strip())


def run(args, console) -> int:
    from hierusd import InputError, check_stage, list_validators

    if args.list_validators:
        found = list_validators()
        if args.json:
            console.print(json.dumps({"validators": found}, indent=1))
        else:
            for v in found:
                console.print(f"{v['name']}\t{v['doc']}")
        return 0
    if not args.stage:
        raise InputError(None, "STAGE", "give the USD file to check (or --list-validators)")
    report = check_stage(args.stage, only=_globs(args.only), skip=_globs(args.skip))
    if args.json:
        console.print(json.dumps(report.to_dict() | {"warn_only": args.warn_only}, indent=1))
    else:
        console.write(report.to_text())
    if not report.ok and args.warn_only:
        console.warn(f"{len(report.errors)} validation error(s) reported, not failing (--warn-only)")
        return 0
    return 0 if report.ok else 1
