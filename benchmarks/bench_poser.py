"""
``hierusd poser``: milliseconds per update at 640x480, rasteriser warm. Target: <= 100 ms.

    .venv/bin/python benchmarks/bench_poser.py [--updates 40] [--size 640x480] [--json]

An update is what one slider move costs: ``POST /api/pose`` (validate, author the DOF, drop
the extracted scene) then ``GET /api/frame`` (re-extract, rasterise, PNG). Measured two ways:

- library: ``PoserSession.set_pose`` + ``PoserSession.frame``, split into set_pose, extract,
  raster and PNG by timing the same calls one by one;
- HTTP: the same update through urllib against the server on 127.0.0.1 (what the page sees,
  minus the browser's image decode).

Each model is built from ``samples/models`` into a temporary folder; a few updates run first
so the numba kernels are compiled/loaded from cache before timing.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODELS = {"robot arm": ROOT / "samples" / "models" / "robot_arm.json",
          "humanoid": ROOT / "samples" / "models" / "humanoid.json"}


def _poses(session, n: int):
    """Deterministic slider sweeps: DOF i moves through its range, one step per update."""
    free = [d for d in session.dofs if not d.driven_by]
    out = []
    for i in range(n):
        d = free[i % len(free)]
        lo = d.lower if d.lower > -1e9 else -180.0
        hi = d.upper if d.upper < 1e9 else 180.0
        out.append({d.name: round(lo + (hi - lo) * ((i * 0.37) % 1.0), 3)})
    return out


def _stats(ms: list[float]) -> dict:
    ms = sorted(ms)
    return {"median": statistics.median(ms), "p90": ms[min(len(ms) - 1, int(0.9 * len(ms)))], "max": ms[-1]}


def bench_model(name: str, model: Path, updates: int, size: tuple[int, int]) -> dict:
    from hierusd import build_model, make_poser
    from hierusd.images import srgb
    from hierusd import raster
    from hierusd.render.extract import extract_scene
    from hierusd.images.srgb import encode8

    w, h = size
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp) / (model.stem + ".usda")
        build_model(model, stage)
        t0 = time.perf_counter()
        server = make_poser(stage, port=0, size=size)
        start_ms = (time.perf_counter() - t0) * 1e3
        s = server.session
        poses = _poses(s, updates)
        cam = s.camera(30.0, 20.0, w, h)
        # warm: numba kernels and OIIO's PNG writer
        for p in poses[:5]:
            s.set_pose(p)
            s.frame(30.0, 20.0, w, h)
        # library, whole update
        lib = []
        for i, p in enumerate(poses):
            t = time.perf_counter()
            s.set_pose(p)
            s.frame(30.0 + i * 0.01, 20.0, w, h)  # a new view key: never the cached frame
            lib.append((time.perf_counter() - t) * 1e3)
        # library, stage by stage
        parts = {"set_pose": [], "extract": [], "raster": [], "srgb": [], "png": []}
        for p in poses:
            t = time.perf_counter()
            s.set_pose(p)
            t1 = time.perf_counter()
            dl = extract_scene(s.stage)
            t2 = time.perf_counter()
            frame = raster.render(dl, cam, w, h)
            t3 = time.perf_counter()
            pixels = encode8(frame.rgba)
            t4 = time.perf_counter()
            srgb.encode_png(pixels)
            t5 = time.perf_counter()
            for k, a, b in (("set_pose", t, t1), ("extract", t1, t2), ("raster", t2, t3), ("srgb", t3, t4),
                            ("png", t4, t5)):
                parts[k].append((b - a) * 1e3)
        tris = dl.triangle_count
        # HTTP
        th = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        th.start()
        http = []
        try:
            for i, p in enumerate(poses):
                t = time.perf_counter()
                req = urllib.request.Request(server.url + "api/pose", data=json.dumps(p).encode(), method="POST",
                                             headers={"Content-Type": "application/json"})
                with urllib.request.urlopen(req, timeout=60) as r:
                    r.read()
                with urllib.request.urlopen(f"{server.url}api/frame?az={40 + i * 0.01}&el=20&w={w}&h={h}",
                                            timeout=60) as r:
                    png = r.read()
                http.append((time.perf_counter() - t) * 1e3)
        finally:
            server.shutdown()
            server.server_close()
    return {"model": name, "dofs": len(s.dofs), "triangles": tris, "start_ms": start_ms, "png_bytes": len(png),
            "library": _stats(lib), "http": _stats(http),
            "parts": {k: statistics.median(v) for k, v in parts.items()}}


def main() -> int:
    from hierusd.cli._args import parse_size  # the CLI's own WxH parser

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--updates", type=int, default=40)
    ap.add_argument("--size", type=parse_size, default=(640, 480))
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = [bench_model(name, path, args.updates, args.size) for name, path in MODELS.items()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    w, h = args.size
    load = os.getloadavg()[0]
    print(f"hierusd poser, ms per update at {w}x{h} ({args.updates} updates, median / p90; target <= 100 ms; "
          f"{os.cpu_count()} cores, load average {load:.1f} at the end)\n")
    print("| model | DOFs | triangles | library update | HTTP update | set_pose | extract | raster | sRGB | PNG "
          "| server start |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        p = r["parts"]
        print(f"| {r['model']} | {r['dofs']} | {r['triangles']} | {r['library']['median']:.1f} / {r['library']['p90']:.1f}"
              f" | {r['http']['median']:.1f} / {r['http']['p90']:.1f} | {p['set_pose']:.1f} | {p['extract']:.1f}"
              f" | {p['raster']:.1f} | {p['srgb']:.1f} | {p['png']:.1f} | {r['start_ms']:.0f} |")
    worst = max(r["http"]["p90"] for r in rows)
    print(f"\nworst p90 over HTTP: {worst:.1f} ms -> {'meets' if worst <= 100 else 'MISSES'} the 100 ms target")
    return 0


if __name__ == "__main__":
    sys.exit(main())
