"""
Turntable throughput: ``hierusd turntable`` against one process per frame.

    .venv/bin/python benchmarks/bench_turntable.py [--frames 36] [--size 512x512] [--json out.json]

For the humanoid and the hotel sample (built from samples/models/), renders a
turntable of N frames and reports frames/s (wall time of the whole command, process
start included) for:

- ``peer``: N separate ``hierusd render NAME.turntable.usda --camera /HierusdTurntable/Camera
  --time i`` processes, one per frame, run one after the other with default threads: what a
  user looping a single-frame renderer does (the camera layer makes the views identical);
- ``jobs 1, 1 thread``: ``hierusd turntable --jobs 1`` with ``NUMBA_NUM_THREADS=1``;
- ``jobs 2, 1 thread each``: ``--jobs 2 --threads 1`` (the 1 -> 2 jobs scaling);
- ``jobs 1, default threads``: ``--jobs 1`` with the rasteriser's own thread count;
- the three turntable rows for one command over all the assets (``humanoid+hotel``): what a CI
  job does, with twice the frames for the same process start (``--no-batch`` skips them);
- the three turntable rows again with ``--aa 4`` (``--heavy-aa``): 16x the samples per
  frame, so that the 1 -> 2 jobs scaling is measured on frames that cost more than the
  process start (at 512x512 without supersampling a frame takes ~15 ms on one core).

The peer's frames are checked to be pixel-identical to the turntable's. The load
average is printed with every row: the machine is shared, so read numbers with it.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent / "hierusd"
CAMERA = "/HierusdTurntable/Camera"


def _run(cmd, env=None) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(map(str, cmd))}\n{r.stderr}")
    return dt


def _env(**kw) -> dict:
    env = dict(os.environ)
    env.pop("NUMBA_NUM_THREADS", None)
    env.update({k: str(v) for k, v in kw.items()})
    return env


def _load() -> str:
    return "%.1f" % os.getloadavg()[0]


SPIN = "import time\nt = time.perf_counter()\nx = 0\nfor i in range(15_000_000):\n    x += i\n"


def machine_scaling() -> float:
    """Speed-up of two independent CPU-bound processes over one, now: what 2 jobs can get at best."""
    one = _run([sys.executable, "-c", SPIN])
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(2)]
    for p in procs:
        p.wait()
    two = time.perf_counter() - t0
    return 2 * one / two


def bench_asset(stage, work: Path, frames: int, size: str, repeat: int, aa: int = 1,
                peer: bool = True) -> list[dict]:
    """The rows of one asset (a Path), or of one command for several assets (a list of Paths: no peer)."""
    stages = list(stage) if isinstance(stage, (list, tuple)) else [stage]
    name = "+".join(s.stem for s in stages)
    frames_total = frames * len(stages)
    rows = []
    common = [str(BIN), "turntable", *map(str, stages), "--frames", str(frames), "--size", size, "--aa", str(aa), "-q"]
    tag = "" if aa == 1 else f", aa {aa}"
    configs = [
        (f"jobs 1, 1 thread{tag}", ["--jobs", "1"], _env(NUMBA_NUM_THREADS=1)),
        (f"jobs 2, 1 thread each{tag}", ["--jobs", "2", "--threads", "1"], _env()),
        (f"jobs 1, default threads{tag}", ["--jobs", "1"], _env()),
    ]
    # warm the numba cache so that no configuration pays for compiling
    _run(common + ["-o", str(work / "warm"), "--frames", "1"], _env())
    ours = {}
    for label, extra, env in configs:
        best = one = None
        for k in range(repeat):
            out = work / f"{label.replace(' ', '_').replace(',', '')}_{k}"
            load = _load()
            dt = _run(common + ["-o", str(out)] + extra, env)
            if best is None or dt < best[0]:
                best = (dt, load, out)
            # the same command for one frame: its time is the fixed cost (process start, imports, workers)
            d1 = _run(common + ["-o", str(out) + "_one"] + extra + ["--frames", "1"], env)
            one = d1 if one is None else min(one, d1)
        ours[label] = best[2] / name
        marginal = (frames_total - len(stages)) / (best[0] - one) if best[0] > one else float("nan")
        rows.append({"asset": name, "config": label, "seconds": best[0], "fps": frames_total / best[0],
                     "load": best[1], "one_frame_seconds": one, "marginal_fps": marginal})
    if not peer:
        return rows
    # the peer: one process per frame through the camera layer the turntable wrote
    layer = ours["jobs 1, 1 thread"] / f"{name}.turntable.usda"
    peer_dir = work / "peer"
    peer_dir.mkdir(exist_ok=True)
    load = _load()
    t0 = time.perf_counter()
    for i in range(1, frames + 1):
        _run([str(BIN), "render", str(layer), "--camera", CAMERA, "--time", str(i), "--size", size,
              "-o", str(peer_dir / f"{name}.{i:04d}.png"), "-q"], _env())
    dt = time.perf_counter() - t0
    rows.insert(0, {"asset": name, "config": "peer: 1 process per frame", "seconds": dt, "fps": frames / dt,
                    "load": load, "one_frame_seconds": dt / frames, "marginal_fps": frames / dt})
    _check_same(peer_dir, ours, name, frames)
    return rows


def _check_same(peer_dir: Path, ours: dict, name: str, frames: int) -> None:
    from hierusd import read_image

    import numpy as np

    for i in range(1, frames + 1):
        ref = read_image(peer_dir / f"{name}.{i:04d}.png")
        for label, folder in ours.items():
            mine = read_image(folder / f"{name}.{i:04d}.png")
            if not np.array_equal(ref, mine):
                raise SystemExit(f"{name} frame {i}: '{label}' differs from the per-frame render")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=36)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--repeat", type=int, default=1, help="best of N for the turntable rows (default: 1)")
    ap.add_argument("--assets", default="humanoid,hotel")
    ap.add_argument("--heavy-aa", type=int, default=4,
                    help="also time the turntable rows with --aa N (16x the pixels at 4), where frames cost "
                         "enough for the process start to stop dominating (0: skip; default: 4)")
    ap.add_argument("--no-peer", action="store_true", help="skip the one-process-per-frame peer")
    ap.add_argument("--no-batch", action="store_true",
                    help="skip the rows of one command for all the assets together")
    ap.add_argument("--json", default=None, help="also write the rows there")
    ap.add_argument("--dask", action="store_true",
                    help="also the batch of all assets on a 2-worker Dask LocalCluster vs --jobs 2 "
                         "(benchmarks/bench_distributed.py; needs hierusd[dask])")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "samples"))
    from build_samples import build_samples

    work = Path(tempfile.mkdtemp(prefix="bench_turntable."))
    try:
        stages = build_samples(work / "stages", args.assets.split(","), copies=False)
        rows = []
        scaling = [machine_scaling()]
        for name in args.assets.split(","):
            rows += bench_asset(stages[name], work / name, args.frames, args.size, args.repeat,
                                peer=not args.no_peer)
        names = args.assets.split(",")
        if not args.no_batch and len(names) > 1:  # what a CI job does: one command for all its assets
            rows += bench_asset([stages[n] for n in names], work / "batch", args.frames, args.size, args.repeat,
                                peer=False)
        if args.heavy_aa > 1:
            for name in args.assets.split(","):
                rows += bench_asset(stages[name], work / f"{name}_aa", args.frames, args.size, args.repeat,
                                    aa=args.heavy_aa, peer=False)
        if args.dask:  # the dask rows: one batch of every asset (see bench_distributed.py)
            sys.path.insert(0, str(Path(__file__).resolve().parent))
            from bench_distributed import dask_rows

            dask = dask_rows([stages[n] for n in args.assets.split(",")], work / "dask", args.frames, args.size,
                             max(1, args.repeat))
        scaling.append(machine_scaling())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"turntable of {args.frames} frames at {args.size}, {os.cpu_count()} cores "
          f"(wall time of the whole command, process start included)\n")
    print("| asset | configuration | seconds | frames/s | vs peer | 1-frame run s | marginal frames/s "
          "| load avg at start |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        peer = next((p for p in rows if p["asset"] == r["asset"] and p["config"].startswith("peer")), None)
        heavy = ", aa " in r["config"] or peer is None
        r["vs_peer"] = None if heavy else r["fps"] / peer["fps"]
        vs = "n/a" if heavy else f"{r['vs_peer']:.1f}x"
        print(f"| {r['asset']} | {r['config']} | {r['seconds']:.2f} | {r['fps']:.1f} | {vs} "
              f"| {r['one_frame_seconds']:.2f} | {r['marginal_fps']:.1f} | {r['load']} |")
    print("\n(marginal frames/s = (frames - 1) / (seconds - seconds of the same command for 1 frame): "
          "throughput once processes are up)\n")
    print(f"machine: two CPU-bound processes run {scaling[0]:.2f}x (before) and {scaling[1]:.2f}x (after) "
          f"as fast as one: the ceiling for 1 -> 2 jobs on this shared machine\n")
    batch = ["+".join(args.assets.split(","))] if any("+" in r["asset"] for r in rows) else []
    for name in args.assets.split(",") + batch:
        by = {r["config"]: r for r in rows if r["asset"] == name}
        j1, j2 = by["jobs 1, 1 thread"], by["jobs 2, 1 thread each"]
        vs = "" if j1["vs_peer"] is None else \
            f"; jobs 2 vs peer {j2['vs_peer']:.1f}x, jobs 1 vs peer {j1['vs_peer']:.1f}x"
        print(f"{name}: 1 -> 2 jobs speed-up {j2['fps'] / j1['fps']:.2f}x wall, "
              f"{j2['marginal_fps'] / j1['marginal_fps']:.2f}x marginal{vs}")
        if args.heavy_aa > 1 and name not in batch:
            tag = f", aa {args.heavy_aa}"
            h1, h2 = by[f"jobs 1, 1 thread{tag}"], by[f"jobs 2, 1 thread each{tag}"]
            print(f"{name} with --aa {args.heavy_aa}: 1 -> 2 jobs speed-up {h2['fps'] / h1['fps']:.2f}x wall, "
                  f"{h2['marginal_fps'] / h1['marginal_fps']:.2f}x marginal")
    if args.dask:
        print(f"\nbatch of {args.assets} on a 2-worker Dask LocalCluster vs --jobs 2 (one command for all assets):\n")
        print("| configuration | seconds | frames/s | vs --jobs 2 | load avg at start |")
        print("|---|---:|---:|---:|---:|")
        for r in dask:
            print(f"| {r['config']} | {r['seconds']:.2f} | {r['fps']:.1f} | {r['vs_jobs2']:.2f}x | {r['load']} |")
        rows += [dict(r, asset="batch") for r in dask]
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
