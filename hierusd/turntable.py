"""
Turntables: one stage, extracted once, rendered from N views on an orbit. L4.

The camera orbits the stage's up axis around the centre of its world bound
(``BBoxCache``), framed so the whole bound stays in view on every frame, with the
clipping range taken from the bound. The asset is never modified: the orbit camera
is written next to the frames as a small ``NAME.turntable.usda`` overlay that
sublayers the asset and holds a time-sampled ``UsdGeom.Camera``, so anyone can
reproduce a view: frame N is that layer's camera at time code N (with ``animate``, at the
asset time the frame shows); its customLayerData lists frames and times.

The work is split in three plain steps so that :mod:`hierusd.batch` (and later a
cluster) can run them in different processes:

``plan_turntable``  options -> frame file names (no rendering; validates the pattern)
``render_frames``   stage + some frame indices -> frames on disk (+ golden checks)
``finish_turntable`` frames on disk -> GIF, contact sheet, camera layer, record
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time as _time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from hierusd import __version__
from ._fs import write_bytes_atomic, write_text_atomic
from ._types import PathLike
from .errors import InputError
from .golden import FrameCheck, Thresholds, compare_frames, write_difference  # noqa: F401  (public here too)
from .overlay import (CAMERA_PRIM, animation_times, layers_digest, stage_metrics, world_bound,  # noqa: F401
                      write_camera_layer)
from .render import AUTO_TIME, render_time

FRAME_EXTENSIONS = (".png", ".exr")
DEFAULT_PATTERN = "{name}.####.{ext}"
KEY_ATTRIBUTE = "hierusd:turntable_key"
RECORD_SUFFIX = ".turntable.json"
CAMERA_SUFFIX = ".turntable.usda"

# ---------------------------------------------------------------------------------------------
# options


@dataclass(frozen=True)
class TurntableOptions:
    """
    Everything that decides a turntable's outputs; plain values, picklable and JSON-able.

    Attributes
    ----------
    frames : int
      Number of views on the orbit (>= 1); view i is at azimuth ``360 * i / frames`` degrees.
    elevation : float
      Camera elevation above the horizontal plane, in degrees (-89..89).
    size : (int, int)
      Image width and height in pixels.
    time : float, None or "auto"
      Time code the asset is shown at on every frame: None is the default time (the
      unanimated values); ``"auto"`` (the default) is the stage's startTimeCode when it
      authors a time range, else the default time, as ``hierusd render`` picks it (see
      :func:`hierusd.render.render_time`), so a stage whose geometry exists only as time
      samples is not empty. Ignored with `animate`.
    animate : bool
      Play the stage's time range while turning: frame i is shown at time
      ``start + (end - start) * i / (frames - 1)``, extracted per time.
    pattern : str or None
      Frame file names: ``{name}`` is the asset's name and one run of ``#`` the zero-padded
      frame number, e.g. ``"{name}.####.png"``. None: ``{name}.####.<fmt>``.
    fmt : {"png", "exr"}
      Frame format when `pattern` is None.
    start_frame : int
      Number of the first frame (default 1).
    fov : float
      Vertical field of view of the orbit camera, in degrees.
    aa : int
      Supersampling factor per axis passed to the rasteriser.
    background : (4,) float or None
      Linear RGBA background (None: the rasteriser's default).
    gif, sheet : bool
      Also write the animated ``NAME.gif`` and the labelled contact sheet ``NAME.sheet.png``.
    webp : bool
      Also write the animated ``NAME.webp`` (lossless, full colour: the GIF has 256 colours).
    fps : float
      Frames per second of the GIF and WebP.
    sheet_tile : int
      Largest side of a contact-sheet tile in pixels: bigger frames are box-filtered down
      by a whole factor (in linear light) so a 36-frame sheet stays small (default 256).
    sheet_columns : int or None
      Contact-sheet columns (None: about square).
    golden : str or None
      Folder of approved frames (same file names); every frame is compared with its golden.
    update_golden : bool
      Write the produced frames into `golden` instead of comparing.
    thresholds : Thresholds
    """

    frames: int = 36
    elevation: float = 20.0
    size: tuple = (512, 512)
    time: float | str | None = AUTO_TIME
    animate: bool = False
    pattern: str | None = None
    fmt: str = "png"
    start_frame: int = 1
    fov: float = 40.0
    aa: int = 1
    background: tuple | None = None
    gif: bool = False
    webp: bool = False
    sheet: bool = False
    fps: float = 12.0
    sheet_tile: int = 256
    sheet_columns: int | None = None
    golden: str | None = None
    update_golden: bool = False
    thresholds: Thresholds = field(default_factory=Thresholds)

    def __post_init__(self):
        if not isinstance(self.frames, int) or isinstance(self.frames, bool) or self.frames < 1:
            raise InputError(None, None, f"--frames must be a whole number >= 1, got {self.frames!r}")
        if self.frames > 100000:
            raise InputError(None, None, f"--frames must be at most 100000, got {self.frames}")
        if not (math.isfinite(self.elevation) and -89.0 <= self.elevation <= 89.0):
            raise InputError(None, None, f"--elevation must be between -89 and 89 degrees, got {self.elevation}")
        size = tuple(int(v) for v in self.size)
        if len(size) != 2 or min(size) < 1:
            raise InputError(None, None, f"--size must be two positive integers, got {self.size!r}")
        object.__setattr__(self, "size", size)
        if self.fmt not in ("png", "exr"):
            raise InputError(None, None, f"--format must be png or exr, got {self.fmt!r}")
        if not (math.isfinite(self.fov) and 1.0 <= self.fov <= 170.0):
            raise InputError(None, None, f"--fov must be between 1 and 170 degrees, got {self.fov}")
        if not isinstance(self.aa, int) or not 1 <= self.aa <= 8:
            raise InputError(None, None, f"--aa must be a whole number 1..8, got {self.aa!r}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise InputError(None, None, f"--fps must be > 0, got {self.fps}")
        if self.start_frame < 0:
            raise InputError(None, None, f"--start-frame must be >= 0, got {self.start_frame}")
        if self.background is not None:
            bg = tuple(float(v) for v in self.background)
            if len(bg) == 3:
                bg = bg + (1.0,)
            if len(bg) != 4:
                raise InputError(None, None, f"--background must be 3 or 4 numbers, got {self.background!r}")
            object.__setattr__(self, "background", bg)
        if isinstance(self.time, str):
            if self.time != AUTO_TIME:
                raise InputError(None, None, f"--time must be a number, None (default time) or 'auto', "
                                             f"got {self.time!r}")
        elif self.time is not None and (isinstance(self.time, bool) or not isinstance(self.time, (int, float))
                                        or not math.isfinite(self.time)):
            raise InputError(None, None, f"--time must be a finite number, got {self.time!r}")
        if self.time is not None and self.time != AUTO_TIME and self.animate:
            raise InputError(None, None, "--time and --animate exclude each other (--animate plays the stage's "
                                         "whole time range)")
        if self.update_golden and not self.golden:
            raise InputError(None, None, "--update-golden needs --golden DIR")
        if isinstance(self.thresholds, dict):
            object.__setattr__(self, "thresholds", Thresholds(**self.thresholds))
        if not isinstance(self.sheet_tile, int) or self.sheet_tile < 8:
            raise InputError(None, None, f"--sheet-tile must be a whole number >= 8, got {self.sheet_tile!r}")
        if self.sheet_columns is not None and self.sheet_columns < 1:
            raise InputError(None, None, f"--sheet-columns must be >= 1, got {self.sheet_columns}")
        # validates the pattern against the frame count before anything renders
        frame_names(self.resolved_pattern, "x", self.frames, self.start_frame)

    @property
    def resolved_pattern(self) -> str:
        return self.pattern if self.pattern is not None else DEFAULT_PATTERN.replace("{ext}", self.fmt)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["size"] = list(self.size)
        if self.background is not None:
            d["background"] = list(self.background)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TurntableOptions":
        d = dict(d)
        d["size"] = tuple(d["size"])
        if d.get("background") is not None:
            d["background"] = tuple(d["background"])
        d["thresholds"] = Thresholds(**d.get("thresholds", {}))
        return cls(**d)

    def render_dict(self) -> dict:
        """The options that change the pixels of a frame (the resume key's part)."""
        return {k: v for k, v in self.to_dict().items()
                if k in ("frames", "elevation", "size", "time", "animate", "pattern", "fmt",
                         "start_frame", "fov", "aa", "background")} | {"pattern": self.resolved_pattern}


_HASHES = re.compile(r"#+")


def frame_names(pattern: str, name: str, frames: int, start_frame: int = 1) -> list[str]:
    """
    The frame file names of a turntable, checked before anything renders.

    Parameters
    ----------
    pattern : str
      A file name (no folder) with ``{name}`` for the asset name and exactly one run of
      ``#`` for the zero-padded frame number, ending in ``.png`` or ``.exr``.
    name : str
      The asset's name.
    frames : int
      Number of frames.
    start_frame : int
      Number of the first frame.

    Returns
    -------
    names : list of str
      ``frames`` distinct file names, in frame order.

    Raises
    ------
    InputError
      When the pattern has no or several ``#`` runs, a folder part, an unknown
      placeholder, an extension other than .png/.exr, or too few ``#`` for the last
      frame number.
    """
    where = "--pattern"
    if not isinstance(pattern, str) or not pattern:
        raise InputError(None, where, "frame pattern must be a file name such as turntable.####.png")
    if "/" in pattern or "\\" in pattern:
        raise InputError(None, where, f"{pattern}: frame pattern must be a file name without a folder "
                                      f"(use -o DIR for the folder)")
    runs = _HASHES.findall(pattern)
    if len(runs) != 1:
        raise InputError(None, where, f"{pattern}: frame pattern needs exactly one run of '#' for the frame "
                                      f"number, e.g. turntable.####.png (found {len(runs)})")
    ext = os.path.splitext(pattern)[1].lower()
    if ext not in FRAME_EXTENSIONS:
        raise InputError(None, where, f"{pattern}: frames must be .png or .exr, got {ext or 'no extension'!r}")
    rest = pattern.replace("{name}", "")
    if "{" in rest or "}" in rest:
        raise InputError(None, where, f"{pattern}: the only placeholder allowed is {{name}}")
    width = len(runs[0])
    last = start_frame + frames - 1
    if len(str(last)) > width:
        need = len(str(last))
        fixed = _HASHES.sub("#" * need, pattern)
        raise InputError(None, where, f"{pattern}: {width} '#' cannot number frame {last} of --frames {frames} "
                                      f"(need {need}: {fixed})")
    head = pattern.replace("{name}", name)
    names = [_HASHES.sub(str(start_frame + i).zfill(width), head, count=1) for i in range(frames)]
    if len(set(names)) != len(names):  # pragma: no cover - guarded by the checks above
        raise InputError(None, where, f"{pattern}: frame names collide")
    return names


# ---------------------------------------------------------------------------------------------
# planning


@dataclass(frozen=True)
class TurntablePlan:
    """
    What a turntable will write, computed before any rendering.

    Attributes
    ----------
    name : str
      Asset name (used in file names).
    out_dir : str
      Folder of the frames and the other outputs.
    frame_files : tuple of str
      Frame file names (in `out_dir`), frame order.
    frame_numbers : tuple of int
    """

    name: str
    out_dir: str
    frame_files: tuple
    frame_numbers: tuple

    def frame_path(self, i: int) -> Path:
        return Path(self.out_dir) / self.frame_files[i]

    @property
    def record_path(self) -> Path:
        return Path(self.out_dir) / f"{self.name}{RECORD_SUFFIX}"

    @property
    def camera_path(self) -> Path:
        return Path(self.out_dir) / f"{self.name}{CAMERA_SUFFIX}"


def check_out_folder(path: PathLike) -> None:
    """
    Check that `path` is, or can be made, a writable folder, before anything renders.

    Raises
    ------
    InputError
      `path` is an existing file (``out: is a file, not a folder``), a part of it is a file,
      or the folder it would be made in is not writable.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(p, None, "is a file, not a folder")
    folder = next((a for a in (p, *p.parents) if a.exists()), Path("."))
    if not folder.is_dir():
        raise InputError(p, None, f"cannot make the folder: {folder} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(p, None, f"cannot write: {folder} is not a writable folder")


def asset_name(stage_path: PathLike) -> str:
    """The name a stage's outputs are written under: its file stem (``chair.usda`` -> ``chair``)."""
    stem = Path(stage_path).name
    for ext in (".usda", ".usdc", ".usdz", ".usd"):
        if stem.lower().endswith(ext):
            return stem[: -len(ext)]
    return Path(stage_path).stem


def plan_turntable(stage_path: PathLike, out_dir: PathLike, options: TurntableOptions,
                   name: str | None = None) -> TurntablePlan:
    """Frame names and output folder for `stage_path`; validates the pattern against the frame count."""
    name = name or asset_name(stage_path)
    files = frame_names(options.resolved_pattern, name, options.frames, options.start_frame)
    numbers = tuple(options.start_frame + i for i in range(options.frames))
    return TurntablePlan(name=name, out_dir=str(out_dir), frame_files=tuple(files), frame_numbers=numbers)


# ---------------------------------------------------------------------------------------------
# the resume key and the frame times


def shown_time(stage, options: TurntableOptions) -> float | None:
    """
    The time code every frame shows the asset at without ``animate``.

    ``options.time`` resolved on `stage` by :func:`hierusd.render.render_time`: ``"auto"``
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

    The content of every layer the stage uses (:func:`hierusd.overlay.layers_digest`), the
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
    """The orbit cameras, one per frame, from :func:`hierusd.camera.orbit_cameras`."""
    from . import camera as _camera

    w, h = options.size
    cams = _camera.orbit_cameras(bounds, up_axis, options.frames, options.elevation, fov_deg=options.fov,
                                 aspect=w / h)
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
    from . import extract as _extract

    k = (stage_path, key, t)
    dl = _SCENES.get(k)
    if dl is None:
        dl = _extract.extract_scene(stage, time=t)
        while len(_SCENES) >= _SCENE_CACHE_SIZE:
            _SCENES.pop(next(iter(_SCENES)))
        _SCENES[k] = dl
    return dl


def _existing_key(path: Path) -> str | None:
    from . import imageio as _imageio

    try:
        meta = _imageio.read_metadata(path)
    except Exception:  # unreadable or half-written by someone else: render it again
        return None
    value = meta.get(KEY_ATTRIBUTE)
    return str(value) if value is not None else None


def prepare_turntable(stage_path: PathLike, options: TurntableOptions, *, scene: bool = True,
                      stage=None) -> dict:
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
    from .stageio import open_stage

    stage_path = str(stage_path)
    if stage is None:
        stage = open_stage(stage_path)
    key = stage_key(stage, options)
    times = frame_times(stage, options, stage_path)
    up_axis, meters_per_unit, default_prim = stage_metrics(stage)
    bounds = world_bound(stage, times, stage_path)
    prepared = {"stage": stage_path, "key": key, "times": times, "up_axis": up_axis,
                "meters_per_unit": meters_per_unit, "default_prim": default_prim, "bounds": bounds,
                "cameras": orbit(bounds, up_axis, options), "options": resolved_render_dict(stage, options),
                "time": shown_time(stage, options), "time_source": time_source(stage, options), "scenes": {}}
    if scene and not options.animate:
        from . import extract as _extract

        prepared["scenes"][times[0]] = _extract.extract_scene(stage, time=times[0])
    return prepared


def render_frames(stage_path: PathLike, plan: TurntablePlan, options: TurntableOptions,
                  indices: Sequence[int] | None = None, *, resume: bool = False,
                  on_frame=None, prepared: dict | None = None) -> dict:
    """
    Render some frames of a turntable to disk (and check them against goldens).

    The stage is opened and extracted once (per time with ``animate``); each frame is
    written atomically with the resume key in its metadata.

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
      (list of FrameCheck dicts), ``seconds``, ``extract_seconds``, ``up_axis``, ``bounds``.
    """
    from .stageio import open_stage

    t0 = _time.perf_counter()
    stage_path = str(stage_path)
    indices = list(range(options.frames)) if indices is None else [int(i) for i in indices]
    stage = None
    if prepared is None:
        # a stage that cannot be read fails before the rasteriser is even loaded
        stage = open_stage(stage_path)
        prepared = prepare_turntable(stage_path, options, scene=False, stage=stage)
    from . import imageio as _imageio
    from . import raster as _raster
    key, times, cameras = prepared["key"], prepared["times"], prepared["cameras"]
    out_dir = Path(plan.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    w, h = options.size
    rendered, kept = [], []
    extract_s = 0.0
    kwargs: dict[str, Any] = {"aa": options.aa}
    if options.background is not None:
        kwargs["background"] = options.background
    for i in indices:
        path = plan.frame_path(i)
        if resume and path.exists() and _existing_key(path) == key:
            kept.append(i)
            if on_frame:
                on_frame(i, "kept")
            continue
        te = _time.perf_counter()
        dl = prepared["scenes"].get(times[i])
        if dl is None:
            if stage is None:
                stage = open_stage(stage_path)
            dl = _scene(stage, stage_path, key, times[i])
        extract_s += _time.perf_counter() - te
        frame = _raster.render(dl, cameras[i], w, h, **kwargs)
        _imageio.write_image(path, frame, metadata={KEY_ATTRIBUTE: key,
                                                    "hierusd:frame": str(plan.frame_numbers[i])})
        rendered.append(i)
        if on_frame:
            on_frame(i, "rendered")
    checks = [asdict(c) for c in check_golden(plan, options, indices)] if options.golden else []
    return {"key": key, "rendered": rendered, "kept": kept, "checks": checks,
            "seconds": _time.perf_counter() - t0, "extract_seconds": extract_s,
            "up_axis": prepared["up_axis"], "bounds": np.asarray(prepared["bounds"]).tolist()}


# ---------------------------------------------------------------------------------------------
# finishing: animation, contact sheet, camera layer, record


def check_golden(plan: TurntablePlan, options: TurntableOptions, indices: Sequence[int]) -> list[FrameCheck]:
    """Compare (or, with ``options.update_golden``, copy) the frames `indices` with ``options.golden``."""
    return compare_frames([(plan.frame_numbers[i], plan.frame_path(i)) for i in indices], options.golden,
                          options.thresholds, update=options.update_golden)


def _thumbnail(a: np.ndarray, tile: int) -> np.ndarray:
    """Box-filter `a` down by the smallest whole factor that fits `tile` (in linear light; float linear out)."""
    from . import imageio as _imageio

    h, w = a.shape[:2]
    k = max(1, math.ceil(max(h, w) / tile))
    if k == 1:
        return a
    lin = _imageio.srgb_decode(a) if a.dtype == np.uint8 else a.astype(np.float64)
    if a.dtype == np.uint8 and a.shape[2] in (2, 4):  # alpha is linear coverage, not sRGB
        lin[..., -1] = a[..., -1] / 255.0
    hh, ww = h // k, w // k
    lin = lin[:hh * k, :ww * k].reshape(hh, k, ww, k, -1).mean(axis=(1, 3))
    return lin.astype(np.float32)


def _load_frame(path: Path) -> np.ndarray:
    """A frame file back as written: 8-bit files as their encoded uint8 values, float files as linear."""
    from . import imageio as _imageio

    a = _imageio.read_image(path)
    if path.suffix.lower() in (".png",):
        return np.floor(a * 255.0 + 0.5).astype(np.uint8)
    return a


def camera_sample_times(plan: TurntablePlan, options: TurntableOptions, times: Sequence) -> list:
    """The camera layer's time code of each frame: the frame number, or with ``animate`` the time it shows."""
    return list(times) if options.animate else [float(n) for n in plan.frame_numbers]


def write_turntable_camera(path: PathLike, plan: TurntablePlan, options: TurntableOptions,
                           prepared: dict) -> Path:
    """
    Write the camera overlay of `plan` (see :func:`hierusd.overlay.write_camera_layer`) to `path`.

    `path` is ``plan.camera_path``, or a file in the same folder (:func:`camera_layer_bytes`):
    the layer refers to the asset by a path relative to its folder.
    """
    return write_camera_layer(
        path, prepared["stage"], prepared["cameras"], camera_sample_times(plan, options, prepared["times"]),
        up_axis=prepared["up_axis"], meters_per_unit=prepared["meters_per_unit"],
        frame_numbers=plan.frame_numbers, asset_times=prepared["times"], default_prim=prepared["default_prim"])


def camera_layer_bytes(plan: TurntablePlan, options: TurntableOptions, prepared: dict) -> bytes:
    """
    The bytes :func:`write_turntable_camera` writes to ``plan.camera_path``, without leaving it there.

    Written beside it (the layer names the asset by a path relative to its folder), read
    back and removed: a batch's parent makes them while its workers load, and the
    finishing step writes them, so that process needs no USD.
    """
    tmp = Path(plan.out_dir) / f".{plan.name}.camera.{os.getpid()}{CAMERA_SUFFIX}"
    try:
        write_turntable_camera(tmp, plan, options, prepared)
        return tmp.read_bytes()
    finally:
        tmp.unlink(missing_ok=True)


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
    from . import imageio as _imageio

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
                p = out_dir / f"{plan.name}.{kind}"
                _imageio.write_animation(p, images, options.fps)
                outputs[kind] = str(p)
        if options.sheet:
            p = out_dir / f"{plan.name}.sheet.png"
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

    @property
    def passed(self) -> bool:
        """True unless a golden check failed (or a golden is missing)."""
        return all(c.passed for c in self.checks)


def render_turntable(stage_path: PathLike, out_dir: PathLike, *, frames: int = 36, elevation: float = 20.0,
                     size: tuple[int, int] = (512, 512), time: float | str | None = AUTO_TIME,
                     animate: bool = False,
                     fmt: str = "png", pattern: str | None = None, gif: bool = False, webp: bool = False,
                     sheet: bool = False, aa: int = 1, fov: float = 40.0, background=None,
                     golden: PathLike | None = None, update_golden: bool = False,
                     fail: float = 0.02, failpercent: float = 0.1, hardfail: float | None = 0.5,
                     warn: float = 0.01, warnpercent: float = 0.0, fps: float = 12.0,
                     start_frame: int = 1, sheet_tile: int = 256, sheet_columns: int | None = None,
                     resume: bool = False, name: str | None = None) -> TurntableResult:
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
    frames, elevation, size, time, animate, fmt, pattern, gif, webp, sheet, aa, fov, background,
    golden, update_golden, fail, failpercent, hardfail, warn, warnpercent, fps, start_frame, sheet_tile,
    sheet_columns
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
        frames=frames, elevation=float(elevation), size=tuple(size), time=time, animate=animate, fmt=fmt,
        pattern=pattern, gif=gif, webp=webp, sheet=sheet, aa=aa, fov=float(fov), background=background,
        golden=None if golden is None else str(golden), update_golden=update_golden, fps=float(fps),
        start_frame=start_frame, sheet_tile=sheet_tile, sheet_columns=sheet_columns,
        thresholds=Thresholds(fail=fail, failpercent=failpercent, hardfail=hardfail, warn=warn,
                              warnpercent=warnpercent))
    check_out_folder(out_dir)
    plan = plan_turntable(stage_path, out_dir, options, name)
    prepared = prepare_turntable(stage_path, options)  # opened and extracted once for frames and finishing
    res = render_frames(stage_path, plan, options, resume=resume, prepared=prepared)
    outputs = finish_turntable(stage_path, plan, options, [res], prepared=prepared)
    return TurntableResult(
        name=plan.name, stage=str(stage_path), frames=tuple(str(plan.frame_path(i)) for i in range(frames)),
        rendered=len(res["rendered"]), kept=len(res["kept"]), outputs=outputs,
        checks=tuple(FrameCheck(**c) for c in res["checks"]), seconds=_time.perf_counter() - t0, key=res["key"])
