"""
Benchmark of URDF import (run: ``python benchmarks/bench_urdf.py [--links 50] [--repeat 5]``).

One generated robot (``tests/_urdfgen.py``: a tree of N links with box, cylinder, sphere and
STL-mesh visuals, a collision sphere per link, revolute / continuous / prismatic / fixed joints
with on-axis, negative and off-axis axes, mimic joints) is imported

1. ``ours``: ``hierusd.load_urdf`` + ``hierusd.build_model`` writing the ``.usda`` (what
   ``hierusd build robot.urdf -o robot.usda`` does after its start-up);
2. ``peer``: ``yourdfpy.URDF.load`` of the same file with its defaults (parses the XML, loads
   the meshes and builds its scene graph for forward kinematics).

Both run in this process, interleaved, after one warm-up each; times are wall-clock seconds
(median and min of ``--repeat``). The first ``ours`` run (cold: USD's plugins, the schema) is
shown apart. Target: ours under 2 s for 50 links.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--links", type=int, default=50, help="links in the robot (default: 50)")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs of each (default: 5)")
    args = ap.parse_args(argv)
    import os

    import numpy as np
    import trimesh
    import yourdfpy

    from hierusd import build_model, load_urdf
    from tests._urdfgen import random_urdf

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trimesh.creation.icosphere(3).export(tmp / "part.stl")
        text, links = random_urdf(np.random.default_rng(7), args.links, tree=True, mesh="part.stl")
        path = tmp / "robot.urdf"
        path.write_text(text)

        def ours():
            build_model(load_urdf(path, on_warning=lambda s: None), tmp / "robot.usda")

        def peer():
            yourdfpy.URDF.load(str(path))

        t0 = time.perf_counter()
        ours()
        cold = time.perf_counter() - t0
        peer()
        times = {"ours": [], "peer": []}
        for _ in range(args.repeat):
            for name, fn in (("ours", ours), ("peer", peer)):
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
        size = (tmp / "robot.usda").stat().st_size
    load = os.getloadavg()
    print(f"URDF import, {len(links)} links ({size:,d} bytes of .usda written); "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(f"{'case':<34s} {'median s':>9s} {'min s':>9s}")
    rows = [("ours: load_urdf + build_model", times["ours"]), ("peer: yourdfpy.URDF.load", times["peer"])]
    for name, ts in rows:
        print(f"{name:<34s} {statistics.median(ts):9.4f} {min(ts):9.4f}")
    print(f"{'ours, first run (cold)':<34s} {cold:9.4f}")
    ratio = statistics.median(times["ours"]) / statistics.median(times["peer"])
    print(f"ratio ours / peer (median): {ratio:.2f}x; target ours < 2 s: "
          f"{'met' if max(times['ours'] + [cold]) < 2.0 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
