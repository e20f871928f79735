"""
`warmup`: compile (or load from numba's cache) every kernel a frame can call, ahead of the frames. L2.

A frame compiles only the kernels it runs, and a process's first frames run the serial kernels
only (``_jitcache.parallel_ready``); `warmup` fills the cache with all of them, serial and
parallel, so that a later process draws its first frame with every kernel loaded, not compiled:
what a CI job's install step can do in the background (``hierusd warmup``).
"""
from __future__ import annotations

import time

import numpy as np
from numba import config as numba_config

from ..geometry.camera import Camera, look_at
from ..geometry.drawlist import DrawList, MeshBatch
from ..images import srgb
from . import _jitcache, encode, framebuffer, kernels, pipeline, shading, vertex


def _scene():
    """A small DrawList whose batches have the attribute types real scenes have (all, and none)."""
    # an octahedron, subdivided: enough triangles that every tile kernel has work
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float64)
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    for _ in range(3):
        mids: dict = {}
        out = []
        for tri in f:
            m = []
            for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
                key = (min(a, b), max(a, b))
                if key not in mids:
                    mids[key] = len(v)
                    p = v[a] + v[b]
                    v = np.vstack([v, p / np.linalg.norm(p)])
                m.append(mids[key])
            out += [[tri[0], m[0], m[2]], [tri[1], m[1], m[0]], [tri[2], m[2], m[1]], m]
        f = np.array(out)
    pts = v.astype(np.float32)
    tris = f.astype(np.int32)
    inst = np.stack([np.eye(4), np.eye(4), np.eye(4)])
    inst[1, :3, 3] = (2.2, 0.0, 0.0)
    inst[2, :3, 3] = (-2.2, 0.0, 0.0)
    inst[2, 0, 0] = -1.0  # mirrored
    full = MeshBatch(points=pts, triangles=tris, instances=inst, normals=pts, colors=np.abs(pts),
                     opacity=np.full(len(pts), 0.8, np.float32), instance_colors=np.full((3, 3), 0.5),
                     instance_ids=[[0, 0], [0, 1], [0, 2]], name="warm_full")
    bare = MeshBatch(points=pts, triangles=tris, instances=inst[:1] @ np.diag([1.0, 1.0, 1.0, 1.0]),
                     prim_id=1, double_sided=True, name="warm_bare")
    return DrawList(batches=(full, bare), prim_paths=("/full", "/bare"))


def warmup(parallel: bool = True) -> dict:
    """
    Compile or load every kernel that `render` and 8-bit encoding call, serial and (unless
    `parallel` is False or numba has one thread) parallel, into numba's cache.

    Returns
    -------
    stats : dict
      ``seconds`` (wall), ``parallel`` (whether the parallel kernels were included), ``cache`` (the
      cache folder, or None without the JIT).
    """
    t0 = time.perf_counter()
    scene = _scene()
    far = Camera(to_world=look_at((3.0, 6.0, 21.0), (0.0, 0.0, 0.0)), near=0.1, far=100.0)
    near = Camera(to_world=look_at((0.2, 0.3, 1.3), (0.0, 0.0, 0.0)), near=0.5, far=100.0)  # clips
    was = vertex._SERIAL[0], pipeline.SMALL, pipeline.SMALL_RASTER
    runs = [True] + ([False] if parallel and not vertex._ONE_THREAD else [])
    try:
        # every chunk of this small scene large enough for the parallel kernels, when they run
        pipeline.SMALL = pipeline.SMALL_RASTER = 0
        for serial in runs:
            vertex.set_serial(serial)
            pipeline.release_scratch()  # fresh buffers: every tile to clear (a kernel of its own when many)
            with _jitcache.forcing_parallel(not serial):
                for cam in (far, near):
                    # wide enough that many tiles stay empty (their clearing is a kernel of its own),
                    # with and without supersampling (its resolve), wireframe and the normal AOV
                    frame = pipeline.render(scene, cam, 1024, 768, aovs=("normal",), wireframe=True)
                    if not numba_config.DISABLE_JIT:  # (without the JIT the loop is Python: numpy's path is faster)
                        srgb.use_kernel(encode.encode8_pixels)
                        srgb.encode8(frame.rgba)
                    del frame
                    pipeline.render(scene, cam, 320, 240, aa=2)
    finally:
        vertex.set_serial(was[0])
        pipeline.SMALL, pipeline.SMALL_RASTER = was[1:]
    folders = sorted(_jitcache.cache_folders([encode, framebuffer, kernels, pipeline, shading, vertex]))
    return {"seconds": time.perf_counter() - t0, "parallel": len(runs) > 1, "cache": folders[0] if folders else None}

