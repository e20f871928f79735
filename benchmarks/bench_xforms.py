"""
Benchmark of ``hierusd xforms --json`` (run: ``python benchmarks/bench_xforms.py [--prims N]``).

A stage of N prims (default 1 000 000, instance proxies counted) is generated once with the
Sdf API in one ChangeBlock: half of the prims are instance proxies of instanced "rooms" (a
10-prim prototype referenced by instanceable prims, like the hotel of the notes), half sit in
non-instanced chains of mixed depth (1, 4, 12 and 24 levels), every prim with translate,
rotateXYZ and scale ops.

1. ``ours``: ``hierusd xforms STAGE --json`` called in-process (``hierusd.cli.main.main``, the
   CLI's own code path) writing to /dev/null; the time includes opening the stage.
   ``ours-lib`` is the library call the CLI makes (``write_xforms``), with the open timed apart,
   so the traversal-and-output time can be compared without the (shared) cost of opening.
2. ``peer``: open the stage, then a plain Python loop over ``Usd.PrimRange`` with
   ``Usd.TraverseInstanceProxies`` calling ``XformCache.GetLocalToWorldTransform`` on every
   prim (it computes the matrices and writes nothing).
3. ``peer+json``: the peer writing the same document with ``json.dumps`` per prim, for scale.

Times are CPU seconds of the child process (imports and stage open included; the wall clock is
shown too but is noisy on a shared machine), fastest of ``--repeat`` runs on the big stage.
Each case runs in its own process, so peak RSS is that process's ``VmHWM``; ``py-heap``
is the tracemalloc peak of Python allocations during the ours run (a separate run: tracemalloc
slows it down). Memory flatness is shown at N/4 and N: ``ours - peer`` RSS and the Python heap
must not grow with N (the stage itself does, in both). The subtree rows split the N/4 stage into
its non-instanced and its instanced halves (``write_xforms(stage, out, ["/World/Chains"])`` vs
the peer from the same prim, stage open excluded). Target: ours <= 1.1 x peer on the whole stage.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

DEPTHS = (1, 4, 12, 24)
PROTO_SIZE = 10


def build_stage(path: Path, n: int) -> int:
    """Write the benchmark stage (about `n` prims, instance proxies counted) and return its prim count."""
    from pxr import Gf, Sdf, Vt

    layer = Sdf.Layer.CreateNew(str(path))
    D3, F3 = Sdf.ValueTypeNames.Double3, Sdf.ValueTypeNames.Float3
    order = Vt.TokenArray(["xformOp:translate", "xformOp:rotateXYZ", "xformOp:scale"])
    count = 1
    with Sdf.ChangeBlock():
        layer.defaultPrim = "World"
        layer.pseudoRoot.SetInfo("upAxis", "Y")
        layer.pseudoRoot.SetInfo("metersPerUnit", 1.0)

        def xf(parent, name, t, r, s, spec=Sdf.SpecifierDef):
            p = Sdf.PrimSpec(parent, name, spec, "Xform")
            Sdf.AttributeSpec(p, "xformOp:translate", D3).default = Gf.Vec3d(*t)
            Sdf.AttributeSpec(p, "xformOp:rotateXYZ", F3).default = Gf.Vec3f(*r)
            Sdf.AttributeSpec(p, "xformOp:scale", F3).default = Gf.Vec3f(*s)
            Sdf.AttributeSpec(p, "xformOpOrder", Sdf.ValueTypeNames.TokenArray,
                              variability=Sdf.VariabilityUniform).default = order
            return p

        one = (1, 1, 1)
        world = xf(layer.pseudoRoot, "World", (0, 0, 0), (0, 0, 0), one)
        proto = xf(layer.pseudoRoot, "Room", (0, 0, 0), (0, 0, 0), one, spec=Sdf.SpecifierClass)
        parent = proto
        for i in range(PROTO_SIZE - 1):
            parent = xf(parent if i % 3 else proto, f"Part_{i}", (i, 0.5, 0), (0, i * 10, 0), (1, 1.5, 1))
        rooms = max(1, (n // 2) // PROTO_SIZE)
        hotel = xf(world, "Hotel", (0, 0, 0), (0, 0, 0), one)
        count += 1
        for i in range(rooms):
            p = xf(hotel, f"Room_{i}", (i * 3.0, 0, 0), (0, i % 360, 0), one)
            p.referenceList.Prepend(Sdf.Reference(primPath="/Room"))
            p.instanceable = True
        count += rooms * PROTO_SIZE
        chains = xf(world, "Chains", (0, 0, 0), (0, 0, 0), one)
        count += 1
        k = 0
        while count < n:
            parent = xf(chains, f"C_{k}", (0, 0, k), (0, 0, 0), one)
            count += 1
            for d in range(min(DEPTHS[k % len(DEPTHS)] - 1, n - count)):
                parent = xf(parent, f"L{d}", (0, 1, 0), (0, 0, 7.5), (1.01, 1, 1))
                count += 1
            k += 1
    layer.Save()
    return count


CHILD = r"""
import json, resource, sys, time
case, path, *prims = sys.argv[1:]
t0 = time.perf_counter()
c0 = time.process_time()
peak_py = None
t_open = c_open = None
n = None
if case in ("ours", "ours-trace"):  # the CLI itself, in-process: argument parsing, open, write
    from hierusd.cli.main import main
    if case == "ours-trace":
        import tracemalloc
        tracemalloc.start()
    with open("/dev/null", "w") as out:
        code = main(["xforms", path, *prims, "--json"], out=out, err=sys.stderr)
    if case == "ours-trace":
        peak_py = tracemalloc.get_traced_memory()[1]
    assert code == 0
elif case == "ours-lib":  # the library call the CLI makes, with the stage open timed apart
    import hierusd
    stage = hierusd.open_stage(path)
    t_open, c_open = time.perf_counter() - t0, time.process_time() - c0
    with open("/dev/null", "w") as out:
        n = hierusd.write_xforms(stage, out, prims or None, as_json=True)
else:
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.Open(path)
    t_open, c_open = time.perf_counter() - t0, time.process_time() - c0
    roots = [stage.GetPrimAtPath(p) for p in prims] or [stage.GetPseudoRoot()]
    cache = UsdGeom.XformCache()
    n = 0
    if case == "peer":
        for root in roots:
            for prim in Usd.PrimRange(root, Usd.TraverseInstanceProxies()):
                cache.GetLocalToWorldTransform(prim)
                n += 1
    else:  # peer+json
        with open("/dev/null", "w") as out:
            out.write('{"layout": "usd", "prims": [')
            sep = "\n"
            for root in roots:
                for prim in Usd.PrimRange(root, Usd.TraverseInstanceProxies()):
                    m = cache.GetLocalToWorldTransform(prim)
                    out.write(sep + json.dumps({"path": str(prim.GetPath()), "matrix": [list(r) for r in m]}))
                    sep = ",\n"
                    n += 1
            out.write("\n]}\n")
dt = time.perf_counter() - t0
cpu = time.process_time() - c0
# VmHWM, not ru_maxrss: on Linux ru_maxrss carries the parent's peak over fork + exec
hwm = [int(ln.split()[1]) * 1024 for ln in open("/proc/self/status") if ln.startswith("VmHWM:")]
rss = hwm[0] if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"wall": dt, "cpu": cpu, "open": t_open, "open_cpu": c_open, "n": n, "rss": rss,
                  "py_peak": peak_py}))
"""


def run_case(case: str, path: Path, prims=()) -> dict:
    p = subprocess.run([sys.executable, "-c", CHILD, case, str(path), *prims], capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{case} failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--prims", type=int, default=1_000_000, help="prims in the big stage (default: 1000000)")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs per case on the big stage; the fastest counts")
    ap.add_argument("--json", metavar="FILE", help="also write the results here")
    args = ap.parse_args(argv)
    sizes = [max(1000, args.prims // 4), args.prims]
    rows, results = [], {}
    with tempfile.TemporaryDirectory(prefix="bench_xforms.") as tmp:
        paths = {}
        for n in sizes:
            import time

            t0 = time.perf_counter()
            paths[n] = Path(tmp) / f"stage_{n}.usdc"
            count = build_stage(paths[n], n)
            print(f"generated {count:,} prims in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        for n in sizes:
            reps = args.repeat if n == args.prims else 1
            best = {}
            for _ in range(reps):
                for case in ("peer", "ours", "ours-lib"):  # same run, alternating
                    r = run_case(case, paths[n])
                    if case not in best or r["cpu"] < best[case]["cpu"]:
                        best[case] = r
            best["peer+json"] = run_case("peer+json", paths[n])
            best["ours-trace"] = run_case("ours-trace", paths[n])
            results[n] = best
        n4 = sizes[0]
        subtrees = {}
        for root in ("/World/Chains", "/World/Hotel"):
            subtrees[root] = {c: run_case(c, paths[n4], [root]) for c in ("peer", "ours-lib")}

    mib = 1 / (1 << 20)
    print("\n| prims | case | CPU s | wall s | peak RSS MiB | CPU ratio to peer | wall ratio |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for n in sizes:
        b = results[n]
        for case in ("peer", "ours", "peer+json"):
            r = b[case]
            print(f"| {n:,} | {case} | {r['cpu']:.2f} | {r['wall']:.2f} | {r['rss'] * mib:.0f} | "
                  f"{r['cpu'] / b['peer']['cpu']:.2f} | {r['wall'] / b['peer']['wall']:.2f} |")
    print("\n| prims | peer open CPU s | peer traversal CPU s | ours open CPU s | ours traversal + JSON CPU s | "
          "traversal ratio |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n in sizes:
        pe, ol = results[n]["peer"], results[n]["ours-lib"]
        tp, to = pe["cpu"] - pe["open_cpu"], ol["cpu"] - ol["open_cpu"]
        print(f"| {n:,} | {pe['open_cpu']:.2f} | {tp:.2f} | {ol['open_cpu']:.2f} | {to:.2f} | {to / tp:.2f} |")
    print("\n| prims | ours - peer peak RSS MiB | ours Python heap peak MiB (tracemalloc) |")
    print("|---:|---:|---:|")
    for n in sizes:
        b = results[n]
        print(f"| {n:,} | {(b['ours']['rss'] - b['peer']['rss']) * mib:+.0f} | {b['ours-trace']['py_peak'] * mib:.1f} |")
    print(f"\n| subtree of the {n4:,}-prim stage (open excluded) | prims | peer CPU s | ours CPU s | ratio |")
    print("|---|---:|---:|---:|---:|")
    for root, r in subtrees.items():
        tp = r["peer"]["cpu"] - r["peer"]["open_cpu"]
        to = r["ours-lib"]["cpu"] - r["ours-lib"]["open_cpu"]
        print(f"| {root} | {r['peer']['n']:,} | {tp:.2f} | {to:.2f} | {to / tp:.2f} |")
    big = results[args.prims]
    ratio = big["ours"]["cpu"] / big["peer"]["cpu"]
    print(f"\nours / peer CPU time at {args.prims:,} prims: {ratio:.2f} (target <= 1.1): "
          f"{'met' if ratio <= 1.1 else 'NOT met'}; wall: {big['ours']['wall'] / big['peer']['wall']:.2f} "
          "(wall is noisy on a shared machine; each case is its own process, imports included)")
    if args.json:
        Path(args.json).write_text(json.dumps({"sizes": sizes, "results": {str(k): v for k, v in results.items()},
                                               "subtrees": subtrees, "ratio": ratio}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
