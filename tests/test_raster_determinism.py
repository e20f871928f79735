"""Byte-identical output for any thread count, and the same kernels without the JIT."""
import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

SCRIPT = r"""
import hashlib, os, sys
import numpy as np, trimesh
from hierusd.geometry.camera import frame_bounds
from hierusd.geometry.drawlist import DrawList, MeshBatch
from hierusd.raster import render, set_serial
if os.environ.get("SERIAL"):
    set_serial(True)
from hierusd.geometry.xforms import translate, rotate_y, scale
size = int(sys.argv[1]); aa = int(sys.argv[2])
s = trimesh.creation.icosphere(int(sys.argv[3]))
rng = np.random.default_rng(7)
mats = np.array([translate(rng.uniform(-2, 2, 3)) @ rotate_y(rng.uniform(0, 360)) @ scale(rng.uniform(0.3, 0.9))
                 for _ in range(40)])
# coplanar duplicates: ties are resolved by submission order
dl = DrawList([MeshBatch(points=s.vertices, triangles=s.faces, normals=s.vertex_normals, instances=mats,
                         colors=np.abs(s.vertices).astype("f4")),
               MeshBatch(points=s.vertices, triangles=s.faces, instances=mats[:5], prim_id=1, double_sided=True)])
cam = frame_bounds(dl.computed_bounds(), "Y", 30, 20)
f = render(dl, cam, size, size, aa=aa, aovs=("normal",), wireframe=True)
h = hashlib.sha256()
for a in (f.rgba, f.depth, f.normal, f.prim_id, f.instance_id):
    h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
if os.environ.get("SERIAL"):
    import numba.np.ufunc.parallel as par
    print("pool started" if par._is_initialized else "no pool")
"""


def _run(args, **env):
    e = dict(os.environ, **env)
    r = subprocess.run([sys.executable, "-c", SCRIPT, *map(str, args)], capture_output=True, text=True, env=e)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_thread_count_does_not_change_bytes():
    one = _run((160, 2, 3), NUMBA_NUM_THREADS="1")
    two = _run((160, 2, 3), NUMBA_NUM_THREADS="2")
    assert one == two and len(one) == 64


def test_disable_jit_runs_the_same_kernels():
    jit = _run((24, 1, 1))
    nojit = _run((24, 1, 1), NUMBA_DISABLE_JIT="1")
    assert jit == nojit


def test_serial_mode_is_the_same_bytes_and_starts_no_thread_pool():
    """`set_serial`: what a one-thread worker uses; forking such a process stays safe."""
    two = _run((400, 1, 4), NUMBA_NUM_THREADS="2")
    out = _run((400, 1, 4), NUMBA_NUM_THREADS="2", SERIAL="1").splitlines()
    assert out == [two, "no pool"]


@pytest.mark.parametrize("env, want", [({}, "3000"), ({"OMP_WAIT_POLICY": "PASSIVE"}, None),
                                       ({"GOMP_SPINCOUNT": "7"}, "7")])
def test_openmp_spins_briefly_between_kernels_unless_told_otherwise(env, want):
    """A short spin (not GNU OpenMP's ~5 ms default, not a wake-up per kernel); the user's setting wins."""
    import subprocess

    base = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    code = "import os, hierusd.raster; print(os.environ.get('GOMP_SPINCOUNT'))"
    r = subprocess.run([sys.executable, "-c", code], env={**base, **env}, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-1] == str(want)
