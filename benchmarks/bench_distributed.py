"""
Scheduling overhead of Dask: the same turntable batch on a 2-worker local cluster vs ``--jobs 2``.

    .venv/bin/python benchmarks/bench_distributed.py [--frames 24] [--size 256x256] [--repeat 3]

One batch = the turntables of the humanoid and the hotel sample (samples/models/),
rendered by one ``hierusd turntable`` command (wall time of the whole command,
process start included), as:

- ``jobs 2, 1 thread each``: ``--jobs 2 --threads 1`` (the local fork-server pool);
- ``dask 2 workers x 1 thread``: ``--scheduler tcp://127.0.0.1:PORT`` on a
  ``distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True)`` started
  once by this script (a farm's workers are up before the batch; the cluster's start is
  not timed). The first batch on the fresh workers is reported on its own ("cold": the
  workers import pxr/numba then), the others are best of N ("warm");
- ``dask ... --collect``: the same, the frames sent back to the client and written there.

The rasteriser runs one thread per worker in every row (2 cores: cores // 2). Rows
alternate so that load changes hit all of them; frames are checked byte-identical to
the local batch. Target: dask within 15 % of ``--jobs 2``.

:func:`dask_rows` is the part ``benchmarks/bench_turntable.py`` can call.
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


def _run(cmd, env=None) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([str(c) for c in cmd], env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(map(str, cmd))}\n{r.stderr}")
    return dt


def _env() -> dict:
    env = dict(os.environ)
    for k in ("NUMBA_NUM_THREADS", "HIERUSD_SCHEDULER", "HIERUSD_FAULT"):
        env.pop(k, None)
    return env


def _load() -> str:
    return "%.1f" % os.getloadavg()[0]


def _frames(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*.png"))}


def dask_rows(stages, work: Path, frames: int, size: str, repeat: int = 3) -> list[dict]:
    """
    Time one batch of `stages` locally (``--jobs 2 --threads 1``) and on a 2-worker LocalCluster.

    Parameters
    ----------
    stages : sequence of path
      The stages of the batch (one command renders them all).
    work : Path
      Scratch folder.
    frames : int
    size : str
      ``WxH``.
    repeat : int
      Best of N for the local and the warm cluster rows.

    Returns
    -------
    rows : list of dict
      ``config``, ``seconds``, ``fps`` (frames of the batch / s), ``load`` (1-min load
      average at the start), ``vs_jobs2`` (seconds / the local row's seconds).
    """
    from distributed import LocalCluster

    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    common = [BIN, "turntable", *stages, "--frames", frames, "--size", size, "-q"]
    n_frames = frames * len(stages)
    env = _env()
    _run(common + ["-o", work / "warm", "--frames", "1"], env)  # numba cache warm: nobody pays compiling
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=40,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    try:
        addr = cluster.scheduler_address
        configs = {
            "jobs 2, 1 thread each": ["--jobs", "2", "--threads", "1"],
            "dask 2 workers x 1 thread": ["--scheduler", addr],
            "dask 2 workers x 1 thread, --collect": ["--scheduler", addr, "--collect"],
        }
        best: dict[str, tuple] = {}
        load = _load()
        cold = _run(common + ["-o", work / "cold"] + configs["dask 2 workers x 1 thread"], env)
        cold_row = {"config": "dask 2 workers x 1 thread, first batch (cold workers)", "seconds": cold,
                    "load": load}
        for k in range(repeat):
            for label, extra in configs.items():
                out = work / f"{label.split(',')[0].replace(' ', '_')}_{len(extra)}_{k}"
                load = _load()
                dt = _run(common + ["-o", out] + extra, env)
                if label not in best or dt < best[label][0]:
                    best[label] = (dt, load, out)
    finally:
        cluster.close()
    ref = _frames(best["jobs 2, 1 thread each"][2])
    for label, (_, _, out) in best.items():
        if _frames(out) != ref:
            raise SystemExit(f"'{label}': frames differ from the local batch")
    if _frames(work / "cold") != ref:
        raise SystemExit("cold dask batch: frames differ from the local batch")
    rows = [{"config": label, "seconds": dt, "load": load} for label, (dt, load, _) in best.items()]
    rows.insert(2, cold_row)
    base = rows[0]["seconds"]
    for r in rows:
        r["fps"] = n_frames / r["seconds"]
        r["vs_jobs2"] = r["seconds"] / base
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--size", default="256x256")
    ap.add_argument("--repeat", type=int, default=3, help="best of N (default: 3)")
    ap.add_argument("--assets", default="humanoid,hotel")
    ap.add_argument("--json", default=None, help="also write the rows there")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "samples"))
    from build_samples import build_samples

    work = Path(tempfile.mkdtemp(prefix="bench_distributed."))
    try:
        names = args.assets.split(",")
        built = build_samples(work / "stages", names, copies=False)
        rows = dask_rows([built[n] for n in names], work / "runs", args.frames, args.size, args.repeat)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"batch: {args.assets} x {args.frames} frames at {args.size}, {os.cpu_count()} cores "
          f"(wall time of the whole command, process start included; best of {args.repeat})\n")
    print("| configuration | seconds | frames/s | vs --jobs 2 | load avg at start |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['config']} | {r['seconds']:.2f} | {r['fps']:.1f} | {r['vs_jobs2']:.2f}x | {r['load']} |")
    warm = rows[1]["vs_jobs2"]
    print(f"\ndask (warm workers) / --jobs 2 = {warm:.2f} (target <= 1.15: {'met' if warm <= 1.15 else 'NOT met'})")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
