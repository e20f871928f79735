"""
Turntables: one stage, extracted once, rendered from N views on an orbit. L4.

The camera orbits the stage's up axis around the centre of its world bound
(``BBoxCache``), framed so the whole bound stays in view on every frame, with the
clipping range taken from the bound. The asset is never modified: the orbit camera
is written next to the frames as a small ``NAME.turntable.usda`` overlay that
sublayers the asset and holds a time-sampled ``UsdGeom.Camera``, so anyone can
reproduce a view: frame N is that layer's camera at time code N (with ``animate``, at the
asset time the frame shows); its customLayerData lists frames and times.

The work is split in three plain steps so that :mod:`hierusd.batch.run` (and later a
cluster) can run them in different processes:

``plan_turntable``  options -> frame file names (no rendering; validates the pattern)
``render_frames``   stage + some frame indices -> frames on disk (+ golden checks)
``finish_turntable`` frames on disk -> GIF, contact sheet, camera layer, record

The options and the plan (:class:`TurntableOptions`, :func:`plan_turntable`, frame
names) are plain values in :mod:`hierusd.turntable.plan`; this module reads the stage
(resume key, frame times, orbit cameras), renders the frames and finishes them.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time as _time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .._fs import check_not_input, write_bytes_atomic, write_text_atomic
from .._types import PathLike
from .._version import __version__
from ..errors import InputError
from ..geometry import camera as _camera
from ..images import imageio as _imageio
from ..images.srgb import srgb_decode
from ..render import extract as _extract
from ..render.stage import render_time
from ..usd.stageio import AUTO_TIME, open_stage, stage_files
from .golden import FrameCheck, Thresholds, compare_frames, golden_options, option_changes, write_golden_record
from .overlay import (CAMERA_PRIM, animation_times, camera_layer, layers_digest, stage_metrics, world_bound,
                      write_camera_layer)
from .plan import TurntableOptions, TurntablePlan, camera_sample_times, check_out_folder, plan_turntable

KEY_ATTRIBUTE = "hierusd:turntable_key"

# ---------------------------------------------------------------------------------------------
# the resume key and the frame times


def shown_time(stage, options: TurntableOptions) -> float | None:
    """
    The time code every frame shows the asset at without ``animate``.

    ``options.time`` resolved on `stage` by :func:`hierusd.render.stage.render_time`: ``"auto"``
    becomes the stage's startTimeCode when it authors a time range, else None (the default
    time). None with ``animate`` (the frames then play the time range).
    """
    if options.animate:
        return None
    return render_time(stage, options.time)


def time_source(stage, options: TurntableOptions) -> str:
    """Where the shown time came from: ``"animate"``, ``"--time"``, ``"startTimeCode"`` or ``"default"``."""
    if options.animate:
        return "animate"
    if options.time == AUTO_TIME:
        return "startTimeCode" if shown_time(stage, options) is not None else "default"
    return "default" if options.time is None else "--time"


def resolved_render_dict(stage, options: TurntableOptions) -> dict:
    """:meth:`TurntableOptions.render_dict` with ``time`` resolved on `stage` (see `shown_time`)."""
    return options.render_dict() | {"time": shown_time(stage, options)}


def stage_key(stage, options: TurntableOptions) -> str:
    """
    A hash of everything a frame's pixels depend on.

    The content of every layer the stage uses (:func:`hierusd.turntable.overlay.layers_digest`), the
    options that change pixels (with the time resolved on the stage, so ``"auto"`` keys by
    the time code it picked), and the hierusd version. Equal keys mean an existing frame
    can be reused by ``--resume``.
    """
    h = hashlib.sha256()
    h.update(f"hierusd {__version__}\n".encode())
    h.update(json.dumps(resolved_render_dict(stage, options), sort_keys=True).encode())
    h.update(layers_digest(stage).encode())
    return h.hexdigest()[:32]


def frame_times(stage, options: TurntableOptions, where: str) -> list:
    """The time code each frame shows the asset at (None = default time); see `shown_time`, `animation_times`."""
    if not options.animate:
        return [shown_time(stage, options)] * options.frames
    return animation_times(stage, options.frames, where)


# ---------------------------------------------------------------------------------------------
# cameras and times


def orbit(bounds: np.ndarray, up_axis: str, options: TurntableOptions) -> list:
    """The orbit cameras, one per frame, from :func:`hierusd.geometry.camera.orbit_cameras`."""

    w, h = options.size
    cams = _camera.orbit_cameras(bounds, up_axis, options.frames, options.elevation, fov_deg=options.fov,
                                 aspect=w / h, start_azimuth=options.start_azimuth, fit=options.fit,
                                 margin=1.0 + options.padding)
    return [_as_authored(c) for c in cams]


def _as_authored(c):
    """
    The camera exactly as the overlay layer stores it: UsdGeom.Camera's lens and clipping
    attributes are 32-bit floats (the transform is a double matrix), so rounding them here
    makes ``hierusd render NAME.turntable.usda --camera ... --time N`` reproduce frame N bit for bit.
    """
    from dataclasses import replace

    f32 = lambda v: float(np.float32(v))  # noqa: E731
    return replace(c, focal_length=f32(c.focal_length), horizontal_aperture=f32(c.horizontal_aperture),
                   vertical_aperture=f32(c.vertical_aperture),
                   horizontal_aperture_offset=f32(c.horizontal_aperture_offset),
                   vertical_aperture_offset=f32(c.vertical_aperture_offset), near=f32(c.near), far=f32(c.far))


# ---------------------------------------------------------------------------------------------
# rendering frames


# the last extracted scenes of this process: (stage path, key, time) -> DrawList
_SCENES: dict = {}
_SCENE_CACHE_SIZE = 4


def _scene(stage, stage_path: str, key: str, t):

    k = (stage_path, key, t)
    dl = _SCENES.get(k)
    if dl is None:
        dl = _extract.extract_scene(stage, time=t)
        while len(_SCENES) >= _SCENE_CACHE_SIZE:
            _SCENES.pop(next(iter(_SCENES)))
        _SCENES[k] = dl
    return dl


def clear_scene_cache() -> None:
    """Let go of the scenes this process extracted (a batch calls it when its assets are done)."""
    _SCENES.clear()


def _existing_key(path: Path) -> str | None:

    try:
        meta = _imageio.read_metadata(path)
    except Exception:  # unreadable or half-written by someone else: render it again
        return None
    value = meta.get(KEY_ATTRIBUTE)
    return str(value) if value is not None else None


def kept_frame(path: Path, key: str) -> tuple[bool, str | None]:
    """
    Whether ``--resume`` may keep the frame at `path`: ``(True, None)`` when it carries the resume
    key `key` and decodes whole; ``(False, why)`` when it is there but unreadable (truncated, corrupt:
    it is rendered again, and the reason is reported); ``(False, None)`` when it is missing or was
    made from other inputs.
    """
    if not path.exists():
        return False, None
    problem = _imageio.image_problem(path)
    if problem is not None:
        return False, problem
    return _existing_key(path) == key, None


def _all_kept(plan, key: str, frames: int) -> bool:
    """Whether every frame of `plan` exists with resume key `key` (``--resume`` would render none)."""
    return all(kept_frame(plan.frame_path(i), key)[0] for i in range(frames))


def check_outputs(stage, plan: TurntablePlan, options: TurntableOptions) -> None:
    """
    Refuse a turntable whose outputs (frames, camera layer, record, GIF/WebP, contact sheet) would
    replace a file `stage` reads (an asset kept in its own output folder under such a name).
    """
    files = stage_files(stage)
    folders = {os.path.dirname(os.path.realpath(f)) for f, _ in files}
    out = Path(plan.out_dir)
    if os.path.realpath(out) not in folders:
        return
    names = [plan.frame_path(i) for i in range(options.frames)] + [plan.camera_path, plan.record_path]
    names += [out / f"{plan.name}.{k}" for k in ("gif", "webp")] + [out / f"{plan.name}.sheet.png"]
    for path in names:
        check_not_input(path, files)


def prepare_turntable(stage_path: PathLike, options: TurntableOptions, *, scene: bool = True,
                      stage=None, resume_plan=None, plan=None) -> dict:
    """
    Everything :func:`render_frames` and :func:`finish_turntable` read from the stage, as plain values.

    One process (the batch's parent) can open and extract the stage once and ship the
    result to the processes that render and finish (they then need no USD at all):
    ``render_frames(..., prepared=p)``, ``finish_turntable(..., prepared=p)`` give the same
    bytes as without it.

    Parameters
    ----------
    stage_path : path
    options : TurntableOptions
    scene : bool
      Also extract the scene (the DrawList) at the time every frame shows; never with
      ``options.animate`` (frames show different times, and are extracted where they render).
    stage : Usd.Stage, optional
      The stage, already open.
    resume_plan : TurntablePlan, optional
      The plan of a ``--resume`` run: when every one of its frames exists with this stage's
      key, the scene is not extracted (no frame will be rendered).
    plan : TurntablePlan, optional
      The plan the outputs follow (`resume_plan` counts as one): checked not to replace a file the
      stage reads (:func:`check_outputs`).

    Returns
    -------
    prepared : dict
      Plain, picklable values: ``stage``, ``key``, ``times``, ``up_axis``, ``meters_per_unit``,
      ``default_prim``, ``bounds`` (2, 3), ``cameras`` (one per frame), the record's
      ``options``, ``time``, ``time_source``, and ``scenes`` ({time: DrawList}).

    Raises
    ------
    InputError
      The stage cannot be read, or has nothing to frame.
    """

    stage_path = str(stage_path)
    if stage is None:
        stage = open_stage(stage_path)
    if (plan or resume_plan) is not None:
        check_outputs(stage, plan or resume_plan, options)
    key = stage_key(stage, options)
    times = frame_times(stage, options, stage_path)
    up_axis, meters_per_unit, default_prim = stage_metrics(stage)
    bounds = world_bound(stage, times, stage_path)
    prepared = {"stage": stage_path, "key": key, "times": times, "up_axis": up_axis,
                "meters_per_unit": meters_per_unit, "default_prim": default_prim, "bounds": bounds,
                "cameras": orbit(bounds, up_axis, options), "options": resolved_render_dict(stage, options),
                "time": shown_time(stage, options), "time_source": time_source(stage, options), "scenes": {}}
    if scene and not options.animate and not (resume_plan is not None and _all_kept(resume_plan, key, options.frames)):

        prepared["scenes"][times[0]] = _extract.extract_scene(stage, time=times[0])
    return prepared


#: frames are written on a second thread while the next renders when rendering one takes at least this
#: share of the time writing one takes (measured on the second and third frames)
OVERLAP_RATIO = 0.5


def render_frames(stage_path: PathLike, plan: TurntablePlan, options: TurntableOptions,
                  indices: Sequence[int] | None = None, *, resume: bool = False,
                  on_frame=None, prepared: dict | None = None) -> dict:
    """
    Render some frames of a turntable to disk (and check them against goldens).

    The stage is opened and extracted once (per time with ``animate``); each frame is
    written atomically with the resume key in its metadata. When the rasteriser has more
    than one thread and rendering a frame takes at least half as long as writing one, a
    frame is encoded and written on a second thread while the next one renders (OpenImageIO
    lets go of the GIL while it compresses; for cheaper frames the hand-offs cost more than
    they save); frames are still reported and listed in order.

    Parameters
    ----------
    stage_path : path
    plan : TurntablePlan
    options : TurntableOptions
    indices : sequence of int, optional
      Frame indices (0-based) to produce; default all.
    resume : bool
      Keep a frame that exists with the same key instead of rendering it.
    on_frame : callable, optional
      Called as ``on_frame(index, status)`` after each frame (status ``"rendered"``/``"kept"``).
    prepared : dict, optional
      :func:`prepare_turntable` of this stage and options, made elsewhere: the stage is then
      not opened here (unless a frame's scene is not in it).

    Returns
    -------
    result : dict
      Plain values: ``key``, ``rendered`` / ``kept`` (frame indices), ``checks``
      (list of FrameCheck dicts), ``seconds``, ``extract_seconds``, ``up_axis``, ``bounds``,
      ``warnings`` (one line per frame that ``resume`` found unreadable and rendered again).
    """

    t0 = _time.perf_counter()
    stage_path = str(stage_path)
    indices = list(range(options.frames)) if indices is None else [int(i) for i in indices]
    stage = None
    if prepared is None:
        # a stage that cannot be read fails before the rasteriser is even loaded
        stage = open_stage(stage_path)
        prepared = prepare_turntable(stage_path, options, scene=False, stage=stage, plan=plan)
    from .. import raster as _raster  # numba: loaded when frames are drawn
    from ..raster.lighting import for_drawlist  # (numba, as above)
    key, times, cameras = prepared["key"], prepared["times"], prepared["cameras"]
    out_dir = Path(plan.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    w, h = options.size
    rendered, kept, warnings = [], [], []
    extract_s = 0.0
    kwargs: dict[str, Any] = {"aa": options.aa}
    if options.background is not None:
        kwargs["background"] = options.background
    lighting = None  # (the scene, its Lighting)
    # one frame at a time in flight on the writer thread: the frame-buffer pool's two sets are then
    # enough (the frame being written, the frame being rendered); decided on the best render and
    # write times of the second and third frames rendered (the first also pays for the scene's first draw)
    overlap = not _raster.serial_only() and len(indices) > 3
    costs: list = []  # (render, write) seconds of the frames rendered before deciding
    writer = None
    pending: list = []  # [(future, index)] of the frame being written

    def written():
        while pending:
            fut, j = pending.pop()
            fut.result()  # a write error surfaces here, in this thread
            rendered.append(j)
            if on_frame:
                on_frame(j, "rendered")

    try:
        for i in indices:
            path = plan.frame_path(i)
            if resume:
                keep, problem = kept_frame(path, key)
                if keep:
                    written()
                    kept.append(i)
                    if on_frame:
                        on_frame(i, "kept")
                    continue
                if problem:
                    warnings.append(f"{path}: unreadable, {problem}; rendered again")
            te = _time.perf_counter()
            dl = prepared["scenes"].get(times[i])
            if dl is None:
                if stage is None:
                    stage = open_stage(stage_path)
                dl = _scene(stage, stage_path, key, times[i])
            extract_s += _time.perf_counter() - te
            tr = _time.perf_counter()
            if lighting is None or lighting[0] is not dl:
                lighting = (dl, for_drawlist(options.lights, dl))  # one per scene: the rasteriser keeps its arrays
            frame = _raster.render(dl, cameras[i], w, h, lights=lighting[1], **kwargs)
            meta = {KEY_ATTRIBUTE: key, "hierusd:frame": str(plan.frame_numbers[i])}
            if writer is None:
                tw = _time.perf_counter()
                _imageio.write_image(path, frame, metadata=meta)
                rendered.append(i)
                if on_frame:
                    on_frame(i, "rendered")
                if overlap:
                    costs.append((tw - tr, _time.perf_counter() - tw))
                    if len(costs) == 3:
                        overlap = False
                        if min(c[0] for c in costs[1:]) >= OVERLAP_RATIO * min(c[1] for c in costs[1:]):
                            writer = ThreadPoolExecutor(1, thread_name_prefix="hierusd-write")
                continue
            written()  # the previous frame first: one write in flight
            pending.append((writer.submit(_imageio.write_image, path, frame, metadata=meta), i))
            del frame  # the writer holds it; the next render takes the pool's other buffer set
        written()
    finally:
        if writer is not None:
            writer.shutdown(wait=True)
    changes = []
    if options.golden and not options.update_golden:
        changes = option_changes(golden_options(options.golden, plan.stem), prepared["options"])
    checks = [asdict(c) for c in check_golden(plan, options, indices, changes)] if options.golden else []
    return {"key": key, "rendered": rendered, "kept": kept, "checks": checks, "option_changes": changes,
            "warnings": warnings,
            "seconds": _time.perf_counter() - t0, "extract_seconds": extract_s,
            "up_axis": prepared["up_axis"], "bounds": np.asarray(prepared["bounds"]).tolist()}


# ---------------------------------------------------------------------------------------------
# finishing: animation, contact sheet, camera layer, record


def check_golden(plan: TurntablePlan, options: TurntableOptions, indices: Sequence[int],
                 changes: Sequence[str] = ()) -> list[FrameCheck]:
    """
    Compare (or, with ``options.update_golden``, copy) the frames `indices` with ``options.golden``.

    `changes` (:func:`hierusd.turntable.golden.option_changes`) are named in each failure:
    ``the goldens were approved with other options: frames 8 -> 12: run with --update-golden``.
    """
    note = ""
    if changes:
        note = f"the goldens were approved with other options: {', '.join(changes)}: run with --update-golden"
    return compare_frames([(plan.frame_numbers[i], plan.frame_path(i)) for i in indices], options.golden,
                          options.thresholds, update=options.update_golden, note=note, label=plan.name)


def _thumbnail(a: np.ndarray, tile: int) -> np.ndarray:
    """Box-filter `a` down by the smallest whole factor that fits `tile` (in linear light; float linear out)."""

    h, w = a.shape[:2]
    k = max(1, math.ceil(max(h, w) / tile))
    if k == 1:
        return a
    lin = srgb_decode(a) if a.dtype == np.uint8 else a.astype(np.float64)
    if a.dtype == np.uint8 and a.shape[2] in (2, 4):  # alpha is linear coverage, not sRGB
        lin[..., -1] = a[..., -1] / 255.0
    hh, ww = h // k, w // k
    lin = lin[:hh * k, :ww * k].reshape(hh, k, ww, k, -1).mean(axis=(1, 3))
    return lin.astype(np.float32)


def _load_frame(path: Path) -> np.ndarray:
    """A frame file back as written: 8-bit files as their encoded uint8 values, float files as linear."""
    try:
        a = _imageio.read_image(path)
    except ValueError as exc:  # truncated or replaced since it was rendered
        text = str(exc)
        text = text[len(f"{path}: "):] if text.startswith(f"{path}: ") else text
        raise InputError(path, None, f"{text}; render it again (--resume renders unreadable frames again)") \
            from None
    if path.suffix.lower() in (".png",):
        return np.floor(a * 255.0 + 0.5).astype(np.uint8)
    return a


def _camera_args(plan: TurntablePlan, options: TurntableOptions, prepared: dict) -> dict:
    return dict(stage_path=prepared["stage"], cameras=prepared["cameras"],
                sample_times=camera_sample_times(plan, options, prepared["times"]), up_axis=prepared["up_axis"],
                meters_per_unit=prepared["meters_per_unit"], frame_numbers=plan.frame_numbers,
                asset_times=prepared["times"], default_prim=prepared["default_prim"])


def write_turntable_camera(path: PathLike, plan: TurntablePlan, options: TurntableOptions,
                           prepared: dict) -> Path:
    """
    Write the camera overlay of `plan` (see :func:`hierusd.turntable.overlay.write_camera_layer`) to `path`.

    `path` is ``plan.camera_path``, or a file in the same folder (:func:`camera_layer_bytes`):
    the layer refers to the asset by a path relative to its folder.
    """
    return write_camera_layer(path, **_camera_args(plan, options, prepared))


def camera_layer_bytes(plan: TurntablePlan, options: TurntableOptions, prepared: dict) -> bytes:
    """
    The bytes :func:`write_turntable_camera` writes to ``plan.camera_path``, made in memory (nothing
    is written): a batch's parent makes them while its workers load, and the finishing step writes
    them, so that process needs no USD.
    """
    return camera_layer(plan.camera_path, **_camera_args(plan, options, prepared)).ExportToString().encode("utf-8")


def finish_turntable(stage_path: PathLike, plan: TurntablePlan, options: TurntableOptions,
                     frame_results: Sequence[dict], prepared: dict | None = None) -> dict:
    """
    Assemble the per-asset outputs once every frame is on disk.

    Writes the GIF and contact sheet when asked (from the frame files), the camera
    overlay ``NAME.turntable.usda`` and the record ``NAME.turntable.json``.

    Parameters
    ----------
    stage_path : path
    plan : TurntablePlan
    options : TurntableOptions
    frame_results : sequence of dict
      The :func:`render_frames` results (their ``key`` and ``checks``).
    prepared : dict, optional
      :func:`prepare_turntable` of this stage, made elsewhere: the stage is then not
      opened here. With ``prepared["camera_layer"]`` (:func:`camera_layer_bytes`) those
      bytes are written as the camera layer (no USD needed).

    Returns
    -------
    outputs : dict
      Plain values: paths written (``gif``, ``webp``, ``sheet``, ``camera``, ``record``).
    """

    if prepared is None:
        prepared = prepare_turntable(stage_path, options, scene=False)
    times, up_axis, bounds = prepared["times"], prepared["up_axis"], np.asarray(prepared["bounds"])
    out_dir = Path(plan.out_dir)
    outputs: dict[str, Any] = {}
    sample_times = camera_sample_times(plan, options, times)
    if prepared.get("camera_layer") is not None:
        write_bytes_atomic(plan.camera_path, prepared["camera_layer"])
        outputs["camera"] = str(plan.camera_path)
    else:
        outputs["camera"] = str(write_turntable_camera(plan.camera_path, plan, options, prepared))
    if options.gif or options.webp or options.sheet:
        images = [_load_frame(plan.frame_path(i)) for i in range(options.frames)]
        for kind in ("gif", "webp"):
            if getattr(options, kind):
                p = out_dir / f"{plan.stem}.{kind}"
                _imageio.write_animation(p, images, options.fps)
                outputs[kind] = str(p)
        if options.sheet:
            p = out_dir / f"{plan.stem}.sheet.png"
            cols = options.sheet_columns or max(1, math.ceil(math.sqrt(options.frames)))
            tiles = [_thumbnail(a, options.sheet_tile) for a in images]
            sheet = _imageio.contact_sheet(tiles, [str(n) for n in plan.frame_numbers], cols)
            _imageio.write_image(p, sheet)
            outputs["sheet"] = str(p)
    keys = {r["key"] for r in frame_results if r.get("key")}
    checks = [c for r in frame_results for c in r.get("checks", [])]
    checks.sort(key=lambda c: c["frame"])
    record = {
        "hierusd": __version__,
        "asset": plan.name,
        "stage": str(stage_path),
        "key": sorted(keys)[0] if len(keys) == 1 else sorted(keys),
        "options": prepared["options"],
        "time": prepared["time"],
        "time_source": prepared["time_source"],
        "frames": [str(plan.frame_path(i)) for i in range(options.frames)],
        "up_axis": up_axis,
        "bounds": bounds.tolist(),
        "camera": {"prim": CAMERA_PRIM, "layer": outputs["camera"],
                   "times": [float(t) for t in sample_times]},
        "golden": checks,
        "outputs": {k: v for k, v in outputs.items()},
    }
    write_text_atomic(plan.record_path, json.dumps(record, indent=1, sort_keys=True) + "\n")
    outputs["record"] = str(plan.record_path)
    if options.golden and options.update_golden:  # what the approved frames were rendered with
        outputs["golden_record"] = str(write_golden_record(options.golden, plan.stem, {
            "hierusd": __version__, "asset": plan.name, "options": prepared["options"],
            # relative to the record's folder: goldens live in the repository, wherever it is checked out
            "stage": Path(os.path.relpath(os.path.abspath(stage_path), os.path.abspath(options.golden))).as_posix(),
            "frames": [plan.frame_files[i] for i in range(options.frames)]}))
    return outputs


# ---------------------------------------------------------------------------------------------
# the one-call API


@dataclass(frozen=True)
class TurntableResult:
    """
    What :func:`render_turntable` produced.

    Attributes
    ----------
    name : str
      Asset name.
    stage : str
    frames : tuple of str
      Frame paths in frame order.
    rendered, kept : int
      Frames rendered now / reused by ``resume``.
    outputs : dict
      Paths of ``camera``, ``record`` and (when asked) ``gif``, ``webp``, ``sheet``.
    checks : tuple of FrameCheck
      Golden comparisons (empty without ``golden``).
    seconds : float
    key : str
      The resume key.
    warnings : tuple of str
      Frames that ``resume`` found unreadable and rendered again, one line each.
    """

    name: str
    stage: str
    frames: tuple
    rendered: int
    kept: int
    outputs: dict
    checks: tuple
    seconds: float
    key: str
    warnings: tuple = ()

    @property
    def passed(self) -> bool:
        """True unless a golden check failed (or a golden is missing)."""
        return all(c.passed for c in self.checks)


def render_turntable(stage_path: PathLike, out_dir: PathLike, *, frames: int = 36, elevation: float = 20.0,
                     start_azimuth: float = 0.0, fit: str = "box", padding: float = 0.1,
                     size: tuple[int, int] = (512, 512), time: float | str | None = AUTO_TIME,
                     animate: bool = False,
                     fmt: str = "png", pattern: str | None = None, gif: bool = False, webp: bool = False,
                     sheet: bool = False, aa: int = 1, fov: float = 40.0, background=None,
                     golden: PathLike | None = None, update_golden: bool = False,
                     fail: float = 0.02, failpercent: float = 0.1, hardfail: float | None = 0.5,
                     warn: float = 0.01, warnpercent: float = 0.0, fps: float = 12.0,
                     start_frame: int = 1, sheet_tile: int = 256, sheet_columns: int | None = None,
                     resume: bool = False, name: str | None = None, lights: str = "auto") -> TurntableResult:
    """
    Render a turntable of one stage into `out_dir`.

    The stage is opened and extracted once and rendered from `frames` views orbiting its
    up axis (with `animate`, extracted per frame time instead). See :class:`TurntableOptions`
    for the options; the thresholds have idiff's meaning.

    Parameters
    ----------
    stage_path : path
      The asset (never modified).
    out_dir : path
      Output folder, created if missing.
    frames, elevation, start_azimuth, fit, padding, size, time, animate, fmt, pattern, gif, webp, sheet, aa,
    fov, background,
    golden, update_golden, fail, failpercent, hardfail, warn, warnpercent, fps, start_frame, sheet_tile,
    sheet_columns, lights
      As :class:`TurntableOptions` / :class:`Thresholds`.
    resume : bool
      Keep frames that already exist with the same inputs.
    name : str, optional
      Asset name in file names (default: the stage's file stem).

    Returns
    -------
    result : TurntableResult
    """
    t0 = _time.perf_counter()
    options = TurntableOptions(
        frames=frames, elevation=float(elevation), start_azimuth=float(start_azimuth), fit=fit,
        padding=float(padding), size=tuple(size), time=time, animate=animate, fmt=fmt,
        pattern=pattern, gif=gif, webp=webp, sheet=sheet, aa=aa, fov=float(fov), background=background,
        golden=None if golden is None else str(golden), update_golden=update_golden, fps=float(fps),
        start_frame=start_frame, sheet_tile=sheet_tile, sheet_columns=sheet_columns, lights=lights,
        thresholds=Thresholds(fail=fail, failpercent=failpercent, hardfail=hardfail, warn=warn,
                              warnpercent=warnpercent))
    check_out_folder(out_dir)
    plan = plan_turntable(stage_path, out_dir, options, name)
    # opened and extracted once for frames and finishing (not extracted when resuming finds every frame)
    prepared = prepare_turntable(stage_path, options, resume_plan=plan if resume else None, plan=plan)
    res = render_frames(stage_path, plan, options, resume=resume, prepared=prepared)
    outputs = finish_turntable(stage_path, plan, options, [res], prepared=prepared)
    return TurntableResult(
        name=plan.name, stage=str(stage_path), frames=tuple(str(plan.frame_path(i)) for i in range(frames)),
        rendered=len(res["rendered"]), kept=len(res["kept"]), outputs=outputs,
        checks=tuple(FrameCheck(**c) for c in res["checks"]), seconds=_time.perf_counter() - t0, key=res["key"],
        warnings=tuple(res["warnings"]))
