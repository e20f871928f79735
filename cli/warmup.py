"""``hierusd warmup``: compile every rasteriser kernel into numba's cache, ahead of the first render. L5."""
from __future__ import annotations

import argparse
import json

from hierusd import warmup_kernels

from ._args import add_json_arg

EPILOG = """\
A render compiles the kernels it runs the first time they run on a machine (seconds, before a
first image) and caches them (NUMBA_CACHE_DIR, else beside the package); later processes load
them from the cache. This compiles all of them at once, the parallel ones included,
which a single image does not use before they are cached: run it where a CI job installs hierusd,
in the background of the other install steps, with the same NUMBA_CACHE_DIR as the renders.

exit codes: 0 ok; 1 internal failure.

examples:
  hierusd warmup
  NUMBA_CACHE_DIR=.numba-cache hierusd warmup --json &
"""


def register(sub):
    p = sub.add_parser("warmup", help="compile the rasteriser's kernels into the cache (for CI install steps)",
                       description="Compile (or load, where they are cached already) every kernel the bundled "
                                   "rasteriser runs, serial and parallel, into numba's on-disk cache.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--serial-only", action="store_true",
                   help="only the kernels a one-thread process runs (batch workers); default: all")
    add_json_arg(p)
    return p


def run(args, console) -> int:
    stats = warmup_kernels(parallel=not args.serial_only)
    if args.json:
        console.print(json.dumps(stats))
    else:
        console.info(f"kernels ready in {stats['seconds']:.1f} s ({'serial and parallel' if stats['parallel'] else 'serial'})"
                     f", cache: {stats['cache']}")
    return 0
