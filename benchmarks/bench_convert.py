"""
Benchmark of ``hierusd convert`` (run: ``python benchmarks/bench_convert.py``).

1. ``ours``: ``convert_table`` on a CSV of N rows (default 100 000) in instance mode to ``.usdc``:
   reading + validating the CSV, symbols, Sdf authoring in one ChangeBlock, atomic save.
2. ``peer``: a plain Sdf API loop writing the same prims (Xform, internal reference to the
   symbol class, instanceable) and the same three double ops + xformOpOrder in one
   ``Sdf.ChangeBlock``, then ``Layer.Export`` — from rows already parsed into floats (its
   CSV parsing is not timed, ours is).
3. ``pointinstancer``: a JSON table with one radial array of M clones (default 1 000 000)
   ``as: pointinstancer`` to ``.usdc``; rows/s = M / time.

Each case runs in its own process (peak RSS = that process's ``ru_maxrss``), ``--repeat``
times; the table shows the fastest run. Every process first warms up untimed (USD's plugin
registry; for hierusd also a two-row conversion, which loads the JSON Schemas), so one-off
import costs count for neither side. Targets: ours <= 1.25 x peer; >= 1M rows/s.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
from pathlib import Path

HEADER = "symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz"


def make_csv(path: Path, n: int, seed: int = 1) -> None:
    rnd = random.Random(seed)
    with open(path, "w") as f:
        f.write(HEADER + "\n")
        for _ in range(n):
            s = [round(rnd.uniform(0.5, 2), 6) for _ in range(3)]
            u = [round(rnd.uniform(-180, 180), 6) for _ in range(3)]
            d = [round(rnd.uniform(-100, 100), 6) for _ in range(3)]
            f.write(",".join([rnd.choice(("box", "sphere"))] + [repr(x) for x in s + u + d]) + "\n")


CHILD = r'''
import json, os, resource, sys, tempfile, time
case, src, out = sys.argv[1:4]
# warm-up, not timed, the same for every case: load USD's plugins and (for hierusd) the JSON Schemas
from pxr import Sdf, Usd
Usd.Stage.CreateInMemory()
if case != "peer":
    from hierusd import convert_table
    convert_table({"instances": [{"symbol": "box"}, {"symbol": "sphere"}]}, os.path.join(os.path.dirname(out), "warm.usdc"))
c0 = None
if case == "ours":
    from hierusd import convert_table
    c0 = time.process_time()
    t0 = time.perf_counter()
    rep = convert_table(src, out, mode="instance")
    dt = time.perf_counter() - t0
    extra = rep["timings"]
elif case == "peer":
    import csv
    from pxr import Gf, Sdf, Vt
    rows = [(r[0], [float(x) for x in r[1:]]) for r in list(csv.reader(open(src)))[1:]]
    c0 = time.process_time()
    t0 = time.perf_counter()
    layer = Sdf.Layer.CreateAnonymous(".usdc")
    D3 = Sdf.ValueTypeNames.Double3
    TOK = Sdf.ValueTypeNames.TokenArray
    order = Vt.TokenArray(["xformOp:translate", "xformOp:rotateXYZ", "xformOp:scale"])
    with Sdf.ChangeBlock():
        world = Sdf.PrimSpec(layer, "World", Sdf.SpecifierDef, "Xform")
        for i, (sym, v) in enumerate(rows, 1):
            p = Sdf.PrimSpec(world, f"{sym}_{i}", Sdf.SpecifierDef, "Xform")
            p.referenceList.Prepend(Sdf.Reference(primPath="/Symbols/" + sym))
            p.instanceable = True
            a = Sdf.AttributeSpec(p, "xformOp:translate", D3); a.default = Gf.Vec3d(v[6], v[7], v[8])
            a = Sdf.AttributeSpec(p, "xformOp:rotateXYZ", D3); a.default = Gf.Vec3d(v[3], v[4], v[5])
            a = Sdf.AttributeSpec(p, "xformOp:scale", D3); a.default = Gf.Vec3d(v[0], v[1], v[2])
            a = Sdf.AttributeSpec(p, "xformOpOrder", TOK, Sdf.VariabilityUniform); a.default = order
    t1 = time.perf_counter()
    layer.Export(out)
    dt = time.perf_counter() - t0
    extra = {"author": round(t1 - t0, 3), "save": round(dt - (t1 - t0), 3)}
else:
    from hierusd import convert_table
    n = int(src)
    doc = {"arrays": [{"name": "belt", "symbol": "box", "type": "radial", "axis": "Y", "radius": 100,
                       "count": n, "rotate": [1, 2, 3], "as": "pointinstancer"}]}
    c0 = time.process_time()
    t0 = time.perf_counter()
    rep = convert_table(doc, out)
    dt = time.perf_counter() - t0
    extra = rep["timings"]
cpu = time.process_time() - c0
print(json.dumps({"seconds": dt, "cpu_seconds": cpu, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "extra": extra}))
'''


def run_case(case: str, src: str, out: str) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, case, src, out], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{case} failed:\n{r.stderr}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def same_content(ours: Path, peer: Path, sample: int = 200) -> bool:
    """The peer wrote the same prims and op values as we did (checked on a sample of rows)."""
    from pxr import Sdf

    a, b = Sdf.Layer.FindOrOpen(str(ours)), Sdf.Layer.FindOrOpen(str(peer))
    wa, wb = a.GetPrimAtPath("/World"), b.GetPrimAtPath("/World")
    if len(wa.nameChildren) != len(wb.nameChildren):
        return False
    names = list(wa.nameChildren.keys())
    for name in names[:: max(1, len(names) // sample)]:
        pa, pb = wa.nameChildren[name], wb.nameChildren[name]
        if pa.instanceable != pb.instanceable or list(pa.referenceList.prependedItems) != \
                list(pb.referenceList.prependedItems):
            return False
        for op in ("xformOp:translate", "xformOp:rotateXYZ", "xformOp:scale", "xformOpOrder"):
            if pa.attributes[op].default != pb.attributes[op].default:
                return False
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", type=int, default=100_000, help="rows for ours vs peer (default: 100000)")
    ap.add_argument("--points", type=int, default=1_000_000, help="PointInstancer clones (default: 1000000)")
    ap.add_argument("--repeat", type=int, default=1, help="runs per case, fastest kept (default: 1)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON too")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        csv_path = tmp / "rows.csv"
        make_csv(csv_path, args.rows)
        res = {}
        for case, src, out in (("ours", str(csv_path), tmp / "ours.usdc"), ("peer", str(csv_path), tmp / "peer.usdc"),
                               ("pointinstancer", str(args.points), tmp / "pi.usdc")):
            runs = [run_case(case, src, str(out)) for _ in range(max(1, args.repeat))]
            res[case] = min(runs, key=lambda r: r["seconds"])
        same = same_content(tmp / "ours.usdc", tmp / "peer.usdc")
    ratio = res["ours"]["seconds"] / res["peer"]["seconds"]
    pi_rate = args.points / res["pointinstancer"]["seconds"]
    pi_cpu_rate = args.points / res["pointinstancer"]["cpu_seconds"]
    cpu_ratio = res["ours"]["cpu_seconds"] / res["peer"]["cpu_seconds"]

    def line(label, r, n):
        return (f"{label:<34} {r['seconds']:>9.3f} {r['cpu_seconds']:>9.3f} {n / r['seconds']:>12,.0f} "
                f"{r['peak_rss_mb']:>12.1f}")

    lines = [
        f"{'case':<34} {'wall s':>9} {'cpu s':>9} {'rows/s':>12} {'peak RSS MB':>12}",
        line(f"ours: convert {args.rows} rows, instance", res["ours"], args.rows),
        line("peer: plain Sdf loop, same prims", res["peer"], args.rows),
        f"{'ratio ours / peer':<34} {ratio:>9.3f} {cpu_ratio:>9.3f}   target <= 1.25 (wall): "
        f"{'ok' if ratio <= 1.25 else 'MISSED'}; same content: {same}",
        line(f"pointinstancer: {args.points} clones", res["pointinstancer"], args.points),
        f"{'':<34} {'':>9} {'':>9}   target >= 1,000,000 rows/s (wall): {'ok' if pi_rate >= 1e6 else 'MISSED'}"
        f" ({pi_cpu_rate:,.0f} rows per CPU second)",
        f"ours: {res['ours']['extra']}",
        f"peer: {res['peer']['extra']}",
        f"pointinstancer: {res['pointinstancer']['extra']}",
        f"(fastest of {max(1, args.repeat)} run(s) per case; {os.cpu_count()} CPUs; load average "
        f"{os.getloadavg()[0]:.2f})",
    ]
    print("\n".join(lines))
    if args.json:
        print(json.dumps({"results": res, "ratio": ratio, "pointinstancer_rows_per_s": pi_rate, "same": same}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
