"""
`render`: a DrawList seen through a Camera, to a `Frame`. L2.

camera matrices -> per chunk of instances: vertex transform -> bin (clip, cull, bbox)
-> per tile: barycentric, z-test, shade -> AA resolve.
"""
from __future__ import annotations

import math
import threading
from typing import Sequence

import numpy as np
from numba import config as _numba_config, set_parallel_chunksize as _numba_set_chunksize

from ..geometry.camera import Camera, projection_matrix
from ..geometry.drawlist import AOVS, MAX_SIZE, DrawList, MeshBatch, frame_size_problem
from . import _jitcache
from .framebuffer import DEFAULT_BACKGROUND, Frame, allocate, clear_pending, finish, release_buffers
from .kernels import SLOT_COLS, bin_cursors, bin_write, bin_write_range, raster_range, raster_tiles, \
    setup_and_count, setup_range
from . import materialpass as _mp
from .lighting import Lighting
from .shading import CAM_LEN as _CAM_LEN
from .shading import Lights
from .vertex import ALL, camera_matrices, normal_matrices, serial_only, transform_range, transform_vertices

# serial twins (same code, same bytes; called with ``0, ALL`` first): below SMALL elements, waking
# the worker threads costs more than the work, and on a loaded machine a wake-up can take
# milliseconds. Each parallel kernel is a thin loop over its twin's blocks.
SMALL = 1 << 13
_transform_serial = transform_range
_setup_serial = setup_range
_bin_write_serial = bin_write_range
_raster_serial = raster_range
#: below this many (tile, piece) entries a chunk is drawn on the calling thread
SMALL_RASTER = 1024
#: tiles handed to a raster thread at a time (dynamic scheduling)
TILE_CHUNK = 2
#: A frame of at least this many triangles (instances x triangles) or samples draws with the parallel
#: kernels whatever the machine's load: its kernels are long enough that threads waiting for a core
#: at their ends cost less than drawing on one thread. Smaller frames go serial while other work holds
#: the cores (`_jitcache.room_for_threads`).
BIG_FRAME_TRIANGLES = 1 << 18
BIG_FRAME_SAMPLES = 1 << 20

#: Tile edge in samples.
TILE = 32
#: Triangles (instances x triangles) transformed and binned at once; bounds the working memory.
CHUNK_TRIANGLES = 1 << 21
#: Instances per chunk at most (their matrices are expanded to P V M, V M, normal matrix).
CHUNK_INSTANCES = 1 << 16
#: Blocks of the binning passes (fixed, so bins do not depend on the thread count).
BIN_BLOCKS = 64
SHADINGS = ("smooth", "flat")

# absent attributes: empty and read-only like MeshBatch's arrays, so every batch has the
# same kernel signature (one compile, one cache entry, instead of one per combination)
_E3 = np.zeros((0, 3), np.float32)
_E1 = np.zeros((0,), np.float32)
_EI2 = np.zeros((0, 2), np.int32)
_E3.flags.writeable = False
_E1.flags.writeable = False
_EI2.flags.writeable = False


def set_parallel_chunksize(n: int) -> int:
    """
    numba's `set_parallel_chunksize` (this thread's next parallel loops hand out `n` iterations at
    a time; returns the previous value): once its thread pool is up, straight to the backend's
    setter, as numba's own wrapper does after taking two locks and checking the pool (a per-frame cost).
    """
    fast = _FAST_CHUNKSIZE[0]
    if fast is not None:
        return fast(n)
    prev = _numba_set_chunksize(n)
    from numba.np.ufunc import parallel as _par

    fast = getattr(_par, "_set_parallel_chunksize", None)
    if callable(fast) and getattr(_par, "_is_initialized", False):
        _FAST_CHUNKSIZE[0] = fast
    return prev


_FAST_CHUNKSIZE = [None]
#: numba's thread count (read once, at its import)
_THREADS = int(_numba_config.NUMBA_NUM_THREADS)
_SCRATCH = threading.local()
#: the default rig (a frozen dataclass: one instance serves every frame)
_DEFAULT_LIGHTS = Lights()
#: the default wire colour (writeable, as the kernels' signature has it; never written)
_BLACK = np.zeros(3)


def _scratch(name: str, shape, dtype) -> np.ndarray:
    """
    A per-thread working array, reused from frame to frame (never returned to callers).

    Fresh multi-megabyte arrays cost a page fault per 4 KiB on every frame; reusing them
    keeps that out of the frame time. Contents are garbage: every kernel writes before it reads.
    """
    pool = getattr(_SCRATCH, "pool", None)
    if pool is None:
        pool = _SCRATCH.pool = {}
    got = pool.get(name)  # [buffer, {(shape, dtype): view of it}]
    if got is not None:
        view = got[1].get((shape, dtype))
        if view is not None:
            return view  # the same view as last frame (no numpy calls per array per frame)
    dtype = np.dtype(dtype)
    need = math.prod(shape) * dtype.itemsize
    if got is None or got[0].nbytes < need:
        got = pool[name] = [np.empty(max(need, 1), np.uint8), {}]
    views = got[1]
    if len(views) >= 8:
        views.clear()
    view = views[(shape, dtype.type)] = got[0][:need].view(dtype).reshape(shape)
    return view


def _normal_data(batch):
    """
    `normal_matrices` of a batch's (read-only) instance stack and each instance's winding flip
    (mirrored xor `left_handed`, int8), kept on the batch: a turntable or the poser draws one
    DrawList from many cameras, and these do not depend on the camera.

    None for a stack of more than `CHUNK_INSTANCES` (a point instancer): its chunks compute
    their own, so that drawing it needs no memory in proportion to it beyond its matrices.
    """
    if len(batch.instances) > CHUNK_INSTANCES:
        return None
    got = batch.__dict__.get("_hierusd_normal_data")
    if got is None or got[0] is not batch.instances:
        nmat, mirrored = normal_matrices(batch.instances)
        got = (batch.instances, nmat, _flips(mirrored, batch))
        object.__setattr__(batch, "_hierusd_normal_data", got)
    return got[1], got[2]


def _drawn_batches(drawlist: DrawList) -> tuple:
    """
    The batches to draw: those that draw one shared tessellation the same way (copies of a gprim
    with the same parameters, to which the extractor hands the same arrays) merged into one, each
    instance keeping the prim id and instance id it had (`MeshBatch.instance_ids`). One raster pass
    instead of one per copy (many copies of one gprim draw as fast as instances); every pixel
    gets the same values. Kept on the (frozen) DrawList for its next frames.
    """
    got = drawlist.__dict__.get("_hierusd_drawn")
    if got is not None and got[0] is drawlist.batches:
        return got[1]
    groups: dict = {}
    for b in drawlist.batches:
        plain = b.colors is None and b.instance_colors is None
        colour = tuple(np.asarray(b.color, dtype=np.float64).ravel().tolist()) if plain else None  # (a list, an array)
        key = (id(b.points), id(b.triangles), id(b.normals), id(b.colors), id(b.opacity), b.double_sided,
               b.left_handed, colour, b.instance_colors is not None, id(b.material), id(b.varyings))
        groups.setdefault(key, []).append(b)
    out = []
    for members in groups.values():
        first = members[0]
        if len(members) == 1:
            out.append(first)
            continue
        ids = np.concatenate([b.instance_ids if b.instance_ids is not None else
                              np.stack([np.full(len(b.instances), b.prim_id), np.arange(len(b.instances))], axis=1)
                              for b in members]).astype(np.int32)
        icol = None if first.instance_colors is None else np.concatenate([b.instance_colors for b in members])
        out.append(MeshBatch(points=first.points, triangles=first.triangles,
                             instances=np.concatenate([b.instances for b in members]), normals=first.normals,
                             colors=first.colors, opacity=first.opacity, instance_colors=icol, color=first.color,
                             double_sided=first.double_sided, left_handed=first.left_handed, prim_id=first.prim_id,
                             name=first.name, instance_ids=ids))
    out = tuple(out) if len(out) < len(drawlist.batches) else drawlist.batches
    object.__setattr__(drawlist, "_hierusd_drawn", (drawlist.batches, out))
    return out


def _flips(mirrored, batch):
    """Per instance: 1 where its triangles wind the other way (a mirroring matrix xor `left_handed`)."""
    return (mirrored ^ np.int8(bool(batch.left_handed))).astype(np.int8)


_CONSTANTS = threading.local()


def _camera_constants(camera: Camera, aspect: float, fit: str, lights: Lights):
    """
    View and projection matrices and world-space lights of a frame, kept for the next frame
    through the same `camera` and `lights` (both frozen: the poser and benchmarks redraw
    one view: no small numpy calls per frame).
    """
    key = (camera, aspect, fit, lights, camera.to_world.tobytes())
    got = getattr(_CONSTANTS, "last", None)
    if got is not None and got[0][0] is camera and got[0][3] is lights and got[0][1:3] == key[1:3] \
            and got[0][4] == key[4]:
        return got[1]
    value = (camera.view, projection_matrix(camera, aspect, fit), *lights.world(camera.to_world))
    _CONSTANTS.last = (key, value)
    return value


def release_scratch() -> None:
    """Drop this thread's reusable working arrays and frame buffers (kept between frames)."""
    _SCRATCH.pool = {}
    release_buffers()


_CHECKED: dict = {}


def _check(width, height, aa, background, aovs, shading):
    """The background as (4,) float64 (shared between calls: never written), the arguments checked."""
    try:
        key = (width, height, aa, background, aovs, shading)
        got = _CHECKED.get(key)  # arguments checked before: a frame loop pays for the numpy checks once
    except TypeError:  # an array or list argument: not hashable
        key = got = None
    if got is not None:
        return got
    bg = _check_args(width, height, aa, background, aovs, shading)
    if key is not None:
        if len(_CHECKED) >= 64:
            _CHECKED.clear()
        _CHECKED[key] = bg
    return bg


def _check_args(width, height, aa, background, aovs, shading):
    for name, v in (("width", width), ("height", height)):
        if int(v) != v or not (1 <= v <= MAX_SIZE):
            raise ValueError(f"{name} must be an integer in 1..{MAX_SIZE}, got {v!r}")
    if int(aa) != aa or not (1 <= aa <= 16):
        raise ValueError(f"aa must be an integer in 1..16, got {aa!r}")
    if int(width) * aa > 4 * MAX_SIZE or int(height) * aa > 4 * MAX_SIZE:
        raise ValueError(f"{width}x{height} with aa={aa} is too many samples")
    problem = frame_size_problem(int(width), int(height), int(aa), "normal" in aovs)  # before allocating
    if problem:
        raise ValueError(problem)
    bg = np.asarray(background, dtype=np.float64).ravel()
    if bg.shape == (3,):
        bg = np.append(bg, 1.0)
    if bg.shape != (4,) or not np.all(np.isfinite(bg)):
        raise ValueError(f"background must be RGB or RGBA, got {background!r}")
    for a in aovs:
        if a not in AOVS:
            raise ValueError(f"unknown AOV {a!r}; known: {', '.join(AOVS)}")
    if shading not in SHADINGS:
        raise ValueError(f"shading must be one of {SHADINGS}, got {shading!r}")
    return bg


_EZ = np.zeros((0, 0), np.float32)
_NO_RAYS = np.zeros((6, 3))


def _camera_light(lights, camera, view, proj, W, H):
    """``look[7:9]``: the camera light's values and the frame's rays (zeros when the mode is not ``camera``)."""
    if isinstance(lights, Lighting):
        cl = lights.camera_light(camera.to_world)
        if cl[0] != 0.0:
            return cl, np.array(_mp.ray_constants(view, proj, W, H))
        return cl, _NO_RAYS.copy()
    return np.zeros(_CAM_LEN), _NO_RAYS.copy()


def _lit_frame(drawlist, batches, lights, view, proj, camera, W, H, aovs):
    """
    None when every batch takes the plain pass (the studio rig, no materials, no albedo or st AOV); else (the
    frame's arrays for the lit passes, whether it has a dome, whether every batch takes the lit passes, whether
    any material of the frame has a texture).
    """
    # the camera light and "none" on batches without a material: the plain pass (`shading.camera_light`, or
    # the albedo as an ambient of 1), so that stills of stages without materials compile no other pass
    every = (isinstance(lights, Lighting) and lights.mode == "stage") or "albedo" in aovs or "st" in aovs
    if not every and not any(b.material is not None for b in batches):
        return None
    lighting = lights if isinstance(lights, Lighting) else Lighting("studio", rig=lights)
    # kept for the next frame through the same lights and camera (a turntable, the poser): by identity and
    # bytes, as the frozen values hold arrays (their == is not a truth value)
    key = (camera.to_world.tobytes(), W, H, view.tobytes(), proj.tobytes())
    got = drawlist.__dict__.get("_hierusd_lit")
    if got is not None and got[0] is lights and got[1] is camera and got[2] == key:
        return got[3]
    fa, dome = _mp.frame_arrays(drawlist, lighting, view, proj, camera.to_world, W, H)
    value = (fa, dome, every, any(b.material is not None and b.material.textured for b in batches))
    object.__setattr__(drawlist, "_hierusd_lit", (lights, camera, key, value))
    return value


def _with_looks_aovs(frame, aa, alb, stb):
    """`frame` with the albedo and st AOVs, box-filtered like the colour."""
    import dataclasses

    def resolve(a):
        if not a.size:
            return None
        h, w, c = a.shape
        r = a.reshape(h // aa, aa, w // aa, aa, c).mean(axis=(1, 3), dtype=np.float64).astype(np.float32) \
            if aa > 1 else a.copy()
        r.flags.writeable = False
        return r

    return dataclasses.replace(frame, albedo=resolve(alb), st=resolve(stb))


def render(drawlist: DrawList, camera: Camera, width: int, height: int, *, aa: int = 1,
           background=DEFAULT_BACKGROUND, lights: Lights | None = None, aovs: Sequence[str] = (),
           wireframe: bool = False, shading: str = "smooth", wire_color=(0.0, 0.0, 0.0),
           wire_width: float = 1.0, fit: str = "vertical") -> Frame:
    """
    Rasterise `drawlist` through `camera` into a `width` x `height` frame.

    Parameters
    ----------
    drawlist : DrawList
      Triangle batches with instance stacks (never expanded).
    camera : Camera
      Its window is conformed to ``width / height`` by `fit` (usdrecord: vertical).
    width, height : int
      Image size in pixels, 1..16384.
    aa : int
      Supersampling: ``aa x aa`` samples per pixel, box-filtered (1 = off).
    background : (3,) or (4,) float
      Linear RGB(A); alpha 0 gives a transparent background. Default `DEFAULT_BACKGROUND`.
    lights : Lights or lighting.Lighting, optional
      Default ``Lights()``: headlight plus key light (the ``studio`` mode). A `Lighting` of another mode
      draws every batch through the lit passes (:mod:`hierusd.raster.materialpass`); batches with a
      material always take them.
    aovs : sequence of {"depth", "normal", "id", "albedo", "st"}
      Depth and ids are always filled; the others allocate their buffers.
    wireframe : bool
      Overlay triangle edges (`wire_width` pixels, `wire_color`).
    shading : {"smooth", "flat"}
      Smooth uses authored normals where a batch has them; flat (or no normals) uses face normals.

    Returns
    -------
    frame : Frame
    """
    bg = _check(width, height, aa, background, aovs, shading)
    width, height, aa = int(width), int(height), int(aa)
    lights = _DEFAULT_LIGHTS if lights is None else lights
    W, H = width * aa, height * aa
    view, proj, ldirs, lint = _camera_constants(camera, width / height, fit, lights)
    big = W * H >= BIG_FRAME_SAMPLES or \
        sum(len(b.triangles) * len(b.instances) for b in drawlist.batches) >= BIG_FRAME_TRIANGLES
    par = not serial_only() and (big or _jitcache.room_for_threads(_THREADS))
    zbuf, rgba, nrm, pid, iid, pending, ro = allocate(W, H, bg, "normal" in aovs, par, TILE)
    ntx = (W + TILE - 1) // TILE
    nty = (H + TILE - 1) // TILE
    ntiles = ntx * nty
    drawn = np.zeros(ntiles, np.bool_)  # tiles this frame draws into: the next frame's to clear
    near, far = float(camera.near), float(camera.far)
    wire_color = _BLACK if isinstance(wire_color, tuple) and wire_color == (0.0, 0.0, 0.0) \
        else np.asarray(wire_color, dtype=np.float64)
    wire_width = wire_width * aa
    camlight, rays = _camera_light(lights, camera, view, proj, W, H)
    look = (ldirs, lint, float(lights.ambient), bg, bool(wireframe), float(wire_width), wire_color, camlight, rays)
    fb = (zbuf, rgba, nrm, pid, iid, pending)
    batches = _drawn_batches(drawlist)
    lit = _lit_frame(drawlist, batches, lights, view, proj, camera, W, H, aovs)
    alb = np.zeros((H, W, 3) if lit is not None and "albedo" in aovs else (0, 0, 3), np.float32)
    stb = np.zeros((H, W, 2) if lit is not None and "st" in aovs else (0, 0, 2), np.float32)
    try:
        for batch in batches:
            m = len(batch.triangles)
            n = len(batch.points)
            k = len(batch.instances)
            if m == 0 or k == 0:
                continue
            normals = batch.normals if batch.normals is not None else _E3
            colors = batch.colors if batch.colors is not None else _E3
            opacity = batch.opacity if batch.opacity is not None else _E1
            icol = batch.instance_colors if batch.instance_colors is not None else _E3
            ids = batch.instance_ids if batch.instance_ids is not None else _EI2
            color = np.array(batch.color, dtype=np.float64)  # (a new array: writable, one kernel signature)
            per = max(1, min(CHUNK_INSTANCES, CHUNK_TRIANGLES // m))
            kept = _normal_data(batch)
            for i0 in range(0, k, per):
                inst = batch.instances[i0:i0 + per]
                kc = len(inst)
                pvm, vm = camera_matrices(inst, view, proj)
                if kept is None:
                    nmat, mirrored = normal_matrices(inst)
                    flips = _flips(mirrored, batch)
                elif kc == k:
                    nmat, flips = kept
                else:
                    nmat, flips = kept[0][i0:i0 + per], kept[1][i0:i0 + per]
                vs = _scratch("vs", (kc * n, 4), np.float32)
                vc = _scratch("vc", (kc * n, 2), np.float64)
                args = (batch.points, pvm, vm, near, W, H, vs, vc)
                if par and kc * n > SMALL and _jitcache.parallel_ready(transform_vertices, args):
                    transform_vertices(*args)
                else:
                    _jitcache.call(_transform_serial, 0, ALL, *args)
                nitems = kc * m
                ds = bool(batch.double_sided)
                nblocks = int(min(BIN_BLOCKS, max(1, nitems // 2048)))
                slots = _scratch("slots", (nitems, SLOT_COLS), np.int32)  # only survivors' rows are written
                nslots = np.zeros(nblocks, np.int64)
                counts = _scratch("counts", (nblocks, ntiles), np.int64)
                counts.fill(0)
                args = (vs, vc, batch.triangles, n, nitems, near, far, W, H, flips, ds, TILE, ntx, slots, nslots,
                        counts)
                if par and nitems > SMALL and _jitcache.parallel_ready(setup_and_count, args):
                    setup_and_count(*args)
                else:
                    _jitcache.call(_setup_serial, 0, ALL, *args)
                args = (slots, nslots, nitems, vs, vc, batch.triangles, n, near, far, W, H, flips, ds, TILE, ntx)
                tile_start = _scratch("tile_start", (ntiles + 1,), np.int64)
                pos = _scratch("pos", (nblocks, ntiles), np.int64)
                total = _jitcache.call(bin_cursors, counts, tile_start, pos, drawn)
                if total == 0:
                    continue
                items = _scratch("items", (total,), np.int32 if 2 * nitems < 2**31 else np.int64)
                if par and nitems > SMALL and _jitcache.parallel_ready(bin_write, args + (pos, items)):
                    bin_write(*args, pos, items)
                else:
                    _jitcache.call(_bin_write_serial, 0, ALL, *args, pos, items)
                kernel, serial, blook = raster_tiles, _raster_serial, look
                if lit is not None and (lit[2] or batch.material is not None):
                    kernel, serial = _mp.kernels(_mp.pass_for(batch, lit[1], lit[3]))
                    zprev = zbuf.copy() if batch.material is not None and batch.material.cutout else _EZ
                    blook = look + (*_mp.batch_arrays(batch), inst, *lit[0], alb, stb, zprev)
                args = ((tile_start, items, slots, ntx, TILE, W, H),
                        (vs, vc, batch.points, batch.triangles, normals, colors, opacity, icol, ids, color,
                         nmat, flips, bool(batch.double_sided), bool(batch.left_handed), shading == "smooth",
                         i0, int(batch.prim_id), near, far),
                        blook, fb, ())
                parallel = par and total >= SMALL_RASTER and _jitcache.parallel_ready(kernel, args)
                # tiles differ wildly in work (empty sky, a dense silhouette): hand them to the
                # threads a few at a time instead of one fixed half each (the bytes do not depend on it)
                prev = set_parallel_chunksize(TILE_CHUNK) if parallel else None
                try:
                    if parallel:
                        kernel(*args)
                    else:
                        _jitcache.call(serial, 0, ALL, *args)
                finally:
                    if prev is not None:
                        set_parallel_chunksize(prev)
    except BaseException:
        pending[:] = True  # drawn into but maybe not all flagged: the next frame clears everything
        raise
    clear_pending(pending, drawn, zbuf, rgba, nrm, pid, iid, bg, par, TILE)
    frame = finish(aa, zbuf, rgba, nrm, pid, iid, par, ro)
    if lit is not None and (alb.size or stb.size):
        frame = _with_looks_aovs(frame, aa, alb, stb)
    _jitcache.frame_drawn()
    return frame
