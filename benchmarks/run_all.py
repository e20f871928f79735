"""
`make bench`: every benchmark in turn, each printing its own table with ratios against its peer.

    .venv/bin/python benchmarks/run_all.py [--only convert,render,...] [--quick]

The peers (named in each script's docstring) are measured in the same run. On this
project's 2-core machine the whole set takes several minutes; `--quick` passes each
script its smaller workload where it has one.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# name -> (script, extra args for --quick)
BENCHES = {
    "convert": ("bench_convert.py", ["--rows", "20000", "--points", "200000"]),
    "xforms": ("bench_xforms.py", ["--prims", "100000"]),
    "render": ("bench_render.py", ["--quick"]),
    "turntable": ("bench_turntable.py", ["--frames", "12", "--size", "256x256"]),
    "distributed": ("bench_distributed.py", ["--frames", "12", "--size", "128x128"]),
    "poser": ("bench_poser.py", ["--updates", "10"]),
    "urdf": ("bench_urdf.py", ["--repeat", "3"]),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--only", default="", help=f"comma-separated subset of: {', '.join(BENCHES)}")
    ap.add_argument("--quick", action="store_true", help="smaller workloads (not the issue targets' sizes)")
    args = ap.parse_args(argv)
    names = [n for n in args.only.split(",") if n] or list(BENCHES)
    unknown = [n for n in names if n not in BENCHES]
    if unknown:
        ap.error(f"unknown benchmark(s): {', '.join(unknown)}")
    failed = []
    for name in names:
        script, quick = BENCHES[name]
        cmd = [sys.executable, str(HERE / script)] + (quick if args.quick else [])
        print(f"\n=== {name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.perf_counter()
        code = subprocess.call(cmd)
        print(f"=== {name}: exit {code}, {time.perf_counter() - t0:.0f} s", flush=True)
        if code:
            failed.append(name)
    if failed:
        print(f"\nfailed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
