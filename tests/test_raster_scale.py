"""1M point instances render in bounded memory: instance matrices + frame buffer + one chunk."""
import subprocess
import sys

SCRIPT = r"""
import resource, time
import numpy as np
from hierusd.geometry.camera import frame_bounds
from hierusd.geometry.drawlist import DrawList, MeshBatch
from hierusd.raster import render
n = 1_000_000
rng = np.random.default_rng(0)
inst = np.zeros((n, 4, 4)); inst[:] = np.eye(4) * 0.004; inst[:, 3, 3] = 1
inst[:, :3, 3] = rng.uniform(-1, 1, (n, 3))
pts = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], np.float32)
tris = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], np.int32)
dl = DrawList([MeshBatch(points=pts, triangles=tris, instances=inst)])
cam = frame_bounds(np.array([[-1, -1, -1], [1, 1, 1.0]]), "Y", 30, 20)
render(DrawList([MeshBatch(points=pts, triangles=tris, instances=inst[:10])]), cam, 64, 64)  # warm
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t = time.perf_counter()
f = render(dl, cam, 256, 256)
dt = time.perf_counter() - t
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(after - before, dt, (f.prim_id >= 0).mean(), len(np.unique(f.instance_id)))
"""


def test_million_point_instances_bounded_memory():
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    extra_mb, seconds, covered, distinct = map(float, r.stdout.split())
    # the instance matrices alone are 128 MB and were allocated before; expanding the
    # instances to 4M triangles' worth of per-vertex data would need far more than this
    assert extra_mb < 120, f"render grew the process by {extra_mb:.0f} MB"
    assert covered > 0.3 and distinct > 10000
