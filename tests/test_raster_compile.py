"""
What a cold kernel cache costs: each kernel compiled once, a first frame compiling no parallel kernel,
`warmup` covering every kernel a frame calls, and the twins drawing the same bytes.
"""
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import trimesh

from hierusd.geometry.camera import Camera, frame_bounds, look_at
from hierusd.geometry.drawlist import DrawList, MeshBatch
from hierusd.raster import _jitcache, pipeline, render, set_serial
from hierusd.geometry.xforms import scale, translate

PARALLEL = {"transform_vertices", "setup_and_count", "bin_write", "raster_tiles", "clear_tiles", "resolve"}

COLD = textwrap.dedent(r"""
    import json, os, sys, time
    import numpy as np
    from numba.core import event
    events = []
    class Listen(event.Listener):
        def on_start(self, ev):
            pass
        def on_end(self, ev):
            f = getattr(ev.data.get("dispatcher"), "py_func", None)
            if f is not None and f.__module__.startswith("hierusd"):
                events.append([f.__module__, f.__qualname__, str(ev.data.get("args"))])
    event.register("numba:compile", Listen())
    c0 = time.process_time()
    import trimesh
    from hierusd.images import srgb
    from hierusd.geometry.camera import frame_bounds
    from hierusd.geometry.drawlist import DrawList, MeshBatch
    from hierusd.raster import render, warmup
    s = trimesh.creation.icosphere(4)
    inst = np.stack([np.eye(4), np.eye(4)])
    inst[1, :3, 3] = (2.5, 0, 0)
    dl = DrawList([MeshBatch(points=s.vertices, triangles=s.faces, normals=s.vertex_normals, instances=inst,
                             colors=np.abs(s.vertex_normals)),
                   MeshBatch(points=s.vertices, triangles=s.faces, instances=inst[:1], prim_id=1)])
    cam = frame_bounds(dl.computed_bounds(), "Y", 30, 20, aspect=4 / 3)
    srgb.encode8(render(dl, cam, 512, 384).rgba)  # a still image, written as 8 bits
    first = list(events)
    first_cpu = time.process_time() - c0
    warmup()
    for kw in ({}, {"aa": 2}, {"aovs": ("normal",), "wireframe": True}, {"shading": "flat"}):
        srgb.encode8(render(dl, cam, 640, 480, **kw).rgba)
    print(json.dumps({"first": first, "first_cpu": first_cpu, "all": events}))
""")


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="compiles nothing without the JIT")
def test_a_cold_cache_compiles_each_kernel_once_and_a_still_no_parallel_kernel(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "NUMBA_NUM_THREADS": "2"}
    r = subprocess.run([sys.executable, "-c", COLD], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.splitlines()[-1])
    first = {q for _, q, _ in got["first"]}
    assert {"transform_range", "setup_range", "bin_write_range", "raster_range", "shade_tile"} <= first
    assert not first & PARALLEL, "a still image compiled a parallel kernel"
    assert "encode8_pixels" not in first  # numpy's encoding for a frame or two
    # every function of the package compiled for one signature only: no read-only/writable, literal
    # or int32/int64 twins, and no body compiled again for a parallel kernel
    seen: dict = {}
    for mod, q, sig in got["all"]:
        seen.setdefault((mod, q), set()).add(sig)
    twice = {k: v for k, v in seen.items() if len(v) > 1}
    assert not twice, twice
    assert {q for _, q in seen} >= PARALLEL | {"encode8_pixels"}  # warmup compiled the rest
    # the whole first frame, imports included (~8 s on 2 shared cores; it was ~40 s): a guard
    # against the compile growing back, not a benchmark
    assert got["first_cpu"] < 25


def _scene():
    s = trimesh.creation.icosphere(3)
    rng = np.random.default_rng(3)
    mats = np.array([translate(rng.uniform(-2, 2, 3)) @ scale(rng.uniform(0.4, 0.9) * (-1 if i % 3 == 0 else 1))
                     for i in range(12)])
    return DrawList([MeshBatch(points=s.vertices, triangles=s.faces, normals=s.vertex_normals, instances=mats,
                               colors=np.abs(s.vertex_normals), opacity=np.full(len(s.vertices), 0.7)),
                     MeshBatch(points=s.vertices, triangles=s.faces, instances=mats[:4], prim_id=1,
                               double_sided=True, instance_colors=rng.random((4, 3)))])


def _bytes(f):
    return [np.ascontiguousarray(a).tobytes() for a in (f.rgba, f.depth, f.prim_id, f.instance_id, f.normal)]


@pytest.mark.parametrize("cam", ["outside", "inside"])
def test_the_parallel_kernels_and_their_serial_twins_draw_the_same_bytes(monkeypatch, cam):
    dl = _scene()
    camera = frame_bounds(dl.computed_bounds(), "Y", 30, 20, aspect=4 / 3) if cam == "outside" else \
        Camera(to_world=look_at((0.3, 0.2, 0.4), (0.0, 0.0, -1.0)), near=0.05, far=100.0)  # near-clipped
    kw = dict(aovs=("normal",), wireframe=True)
    set_serial(True)
    try:
        serial = [_bytes(render(dl, camera, 320, 240, **kw)), _bytes(render(dl, camera, 200, 150, aa=2))]
    finally:
        set_serial(False)
    monkeypatch.setattr(pipeline, "SMALL", 0)  # every kernel parallel, however small its work
    monkeypatch.setattr(pipeline, "SMALL_RASTER", 0)
    with _jitcache.forcing_parallel():
        par = [_bytes(render(dl, camera, 320, 240, **kw)), _bytes(render(dl, camera, 200, 150, aa=2))]
    assert par == serial


def test_parallel_kernels_wait_for_a_few_frames_unless_compiled_or_cached(monkeypatch):
    from numba import njit

    def k(x):
        return x + 1

    fresh = njit(k)  # not cached, not compiled: compiling it would be a first frame's cost
    monkeypatch.setattr(_jitcache, "_STATE", {"frames": 0, "force": False})
    monkeypatch.setattr(_jitcache, "_READY", {})
    assert not _jitcache.ready(fresh, (1.0,))
    assert not _jitcache.parallel_ready(fresh, (1.0,))
    _jitcache.frame_drawn()
    assert not _jitcache.parallel_ready(fresh, (1.0,))
    _jitcache.frame_drawn()
    assert _jitcache.parallel_ready(fresh, (1.0,))  # a process drawing many frames compiles it once
    other = njit(k)
    other(2.0)
    assert _jitcache.ready(other, (1.0,)) and not _jitcache.ready(other, (1,))  # its float64 compiled only
    with _jitcache.forcing_parallel():
        assert _jitcache.parallel_ready(njit(k), (1.0,))


RUN = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[1])
    from hierusd.raster import _jitcache
    import kmod
    print(_jitcache.ready(kmod.k, (1.0,)), _jitcache.load(kmod.k, (1.0,)), kmod.k(1.0), _jitcache.ready(kmod.k, (1.0,)),
          "numba.np.arraymath" in sys.modules)
""")


def test_a_kernel_in_numbas_disk_cache_is_found_and_loaded_without_the_compiler(tmp_path):
    (tmp_path / "kmod.py").write_text("from numba import njit\n\n@njit(cache=True)\ndef k(x):\n    return x * 2\n")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_DISABLE_JIT", None)

    def run():
        r = subprocess.run([sys.executable, "-c", RUN, str(tmp_path)], capture_output=True, text=True, env=env,
                           timeout=120)
        assert r.returncode == 0, r.stderr
        return r.stdout.split()

    assert run() == ["False", "False", "2.0", "True", "True"]  # compiled by this process (numba's compiler loaded)
    # in the cache: loaded, not compiled, and without the compiler's implementation registries
    assert run() == ["True", "True", "2.0", "True", "False"]


def test_a_kernel_variant_with_the_same_shading_pass_draws_the_same_bytes(monkeypatch):
    from hierusd.raster import kernels, shading

    dl = _scene()
    cam = frame_bounds(dl.computed_bounds(), "Y", 30, 20, aspect=4 / 3)
    set_serial(True)
    try:
        want = _bytes(render(dl, cam, 160, 120, aovs=("normal",)))
        par, ser = kernels.tile_kernels(shading.shade_tile, "test_same", setup=shading.shade_setup)
        monkeypatch.setattr(pipeline, "_raster_serial", ser)
        got = _bytes(render(dl, cam, 160, 120, aovs=("normal",)))
    finally:
        set_serial(False)
    assert got == want
    assert len(ser.signatures) == 1


def test_the_warmup_command_fills_the_cache_and_says_where(cli):
    code, out, err = cli("warmup", "--serial-only", "--json")
    assert code == 0, err
    got = json.loads(out)
    assert got["parallel"] is False and got["seconds"] >= 0
    if os.environ.get("NUMBA_DISABLE_JIT") != "1":
        assert os.path.isdir(got["cache"])
    code, out, err = cli("warmup", "--serial-only")
    assert code == 0 and out == "" and "kernels ready in" in err


def test_parallel_kernels_give_way_when_other_work_holds_the_cores(monkeypatch):
    cores = len(os.sched_getaffinity(0))
    monkeypatch.setattr(_jitcache, "_STATE", {"frames": 0, "force": False, "room_at": -1.0, "room": True})
    monkeypatch.setattr(_jitcache, "_START", (_jitcache.time.monotonic() - 1e6, _jitcache.time.process_time()))
    monkeypatch.setattr(os, "getloadavg", lambda: (float(cores) + 1.0, 0.0, 0.0))
    assert not _jitcache.room_for_threads(2)  # every core busy with other work
    monkeypatch.setattr(_jitcache, "_STATE", {"frames": 0, "force": False, "room_at": -1.0, "room": True})
    monkeypatch.setattr(os, "getloadavg", lambda: (0.2, 0.0, 0.0))
    assert _jitcache.room_for_threads(min(2, cores))
    monkeypatch.setattr(os, "getloadavg", lambda: (99.0, 0.0, 0.0))
    assert _jitcache.room_for_threads(2)  # the verdict is kept for ROOM_EVERY seconds
    with _jitcache.forcing_parallel():
        monkeypatch.setattr(_jitcache, "_STATE", {"frames": 0, "force": True, "room_at": -1.0, "room": False})
        assert _jitcache.room_for_threads(2)


@pytest.mark.parametrize("big", [False, True], ids=["small frame", "big frame"])
def test_only_small_frames_give_way_to_other_work(monkeypatch, big):
    """Under load a small frame draws serially (thread wake-ups dominate it); a big one keeps its threads, whose
    long kernels gain more from a second core than they lose waiting for it. Same bytes either way."""
    import numpy as np

    from hierusd.geometry.camera import frame_bounds
    from hierusd.geometry.drawlist import DrawList, MeshBatch
    from hierusd.raster import pipeline, render

    monkeypatch.setattr(_jitcache, "room_for_threads", lambda threads: False)  # other work holds every core
    monkeypatch.setattr(_jitcache, "parallel_ready", lambda kernel, args: True)
    called = []
    monkeypatch.setattr(pipeline, "transform_vertices", lambda *a: called.append("parallel"))
    monkeypatch.setattr(pipeline, "_transform_serial", lambda *a: called.append("serial"))
    pts = np.zeros((pipeline.SMALL + 8, 3), np.float32)
    tris = np.zeros((pipeline.BIG_FRAME_TRIANGLES if big else 64, 3), np.int32)
    dl = DrawList([MeshBatch(points=pts, triangles=tris, instances=np.eye(4)[None])])
    cam = frame_bounds(np.array([[-1.0] * 3, [1.0] * 3]), "Y", 30, 20, aspect=1.0)
    try:
        render(dl, cam, 16, 16)
    except Exception:  # the stand-in transform wrote no vertices: what matters is which one was asked
        pass
    assert called[:1] == (["parallel"] if big else ["serial"])
