"""
One stage to one image: open -> extract -> camera -> rasterise -> write. L4.

``render_stage`` is what ``hierusd render`` calls. Every user mistake (bad size, unknown
camera, unknown AOV, wrong output extension, unreadable stage) is an InputError raised
before anything is rendered, and the image is written atomically, so a failed render
never leaves a file behind.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Sequence

from .._fs import may_access
from .._types import PathLike
from .._version import __version__
from ..errors import InputError
from ..geometry.camera import frame_bounds
from ..geometry.drawlist import AOVS, MAX_AA, MAX_SIZE, frame_size_problem
from ..geometry.looks import LIGHTING_MODES
from ..images import imageio as _imageio
from ..images.imageio import BYTE_FORMATS, FLOAT_FORMATS
from ..usd.stageio import AUTO_TIME, open_stage, resolve_time, time_code
from . import extract as _extract

#: The automatic camera's view when none is given (degrees), as ``hierusd render`` documents it.
DEFAULT_VIEW = {"azimuth": 30.0, "elevation": 20.0, "fov": 40.0}


def render_time(stage, time: float | None | str = AUTO_TIME) -> float | None:
    """
    The time code a render shows: :func:`hierusd.usd.stageio.resolve_time`, the rule of every command.

    ``"auto"`` is the stage's startTimeCode when it authors a time range, else the default
    time (None); a number is kept; None is the default time.
    """
    return resolve_time(stage, time)


def check_render_args(output, size, aa, aovs, background) -> tuple[int, int]:
    """
    Validate the options of `render_stage`; InputError on the first bad one.

    Returns
    -------
    (width, height) : tuple of int
    """
    try:
        w, h = (int(size[0]), int(size[1]))
        ok = (w, h) == (size[0], size[1])
    except (TypeError, ValueError, IndexError):
        ok, w, h = False, 0, 0
    if not ok:
        raise InputError(None, None, f"size must be (width, height) in pixels, got {size!r}")
    if w < 1 or h < 1:
        raise InputError(None, None, f"size must be at least 1x1, got {w}x{h}")
    if w > MAX_SIZE or h > MAX_SIZE:
        raise InputError(None, None, f"size must be at most {MAX_SIZE} per side, got {w}x{h}")
    if isinstance(aa, bool) or not isinstance(aa, (int, float)) or int(aa) != aa or not 1 <= aa <= MAX_AA:
        raise InputError(None, None, f"aa must be a whole number in 1..{MAX_AA}, got {aa!r}")
    aa = int(aa)
    if max(w, h) * aa > 4 * MAX_SIZE:  # the rasteriser's sample-buffer limit
        raise InputError(None, None, f"{w}x{h} with aa {aa} is too many samples "
                                     f"(at most {4 * MAX_SIZE} per side after anti-aliasing)")
    for a in aovs:
        if a not in AOVS:
            raise InputError(None, None, f"unknown AOV {a!r} (known: {', '.join(AOVS)})")
    problem = frame_size_problem(w, h, aa, "normal" in aovs)  # before anything is allocated
    if problem:
        raise InputError(None, None, problem)
    if background is not None:
        bg = list(background)
        if len(bg) not in (3, 4) or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in bg):
            raise InputError(None, None, f"background must be 3 or 4 finite numbers, got {background!r}")
    if output is not None:
        if Path(output).is_dir():
            raise InputError(output, None, "is a folder; give an image file name")
        ext = Path(output).suffix.lower()
        if ext not in FLOAT_FORMATS + BYTE_FORMATS:
            raise InputError(output, None, f"unsupported image format {ext or '(none)'!r}; use one of "
                                           f"{', '.join(FLOAT_FORMATS + BYTE_FORMATS)}")
        if aovs and ext not in FLOAT_FORMATS:
            raise InputError(output, None, f"AOVs ({', '.join(aovs)}) need a float format: .exr or .tif")
        folder = Path(output).absolute().parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir() or not may_access(folder, os.W_OK):
            raise InputError(output, None, f"cannot write the image: {folder} is not a writable folder")
    return w, h


def stage_camera(stage, drawlist, camera: str | None, time, width: int, height: int, *,
                 azimuth: float = DEFAULT_VIEW["azimuth"], elevation: float = DEFAULT_VIEW["elevation"],
                 fov: float = DEFAULT_VIEW["fov"], fit: str = "box", padding: float = 0.1):
    """
    The camera to render `drawlist` through: the stage's Camera prim at `camera`, else an
    automatic perspective camera framing the BBoxCache world bound (clipping range from
    that bound), looking from `azimuth` / `elevation` around the stage's up axis, as close as
    `fit` allows (``"box"``: the bound's corners touch the frame at 1 / (1 + `padding`);
    ``"sphere"``: the bound's sphere does, the same from every direction).

    Returns
    -------
    camera : hierusd.geometry.camera.Camera
    description : str
      The prim path, or ``"auto (azimuth A, elevation E, fov F)"`` for the metadata.
    """
    if camera is not None:
        return _extract.camera_from_usd(stage, camera, time), str(camera)
    for name, v in (("azimuth", azimuth), ("elevation", elevation), ("fov", fov)):
        if not math.isfinite(v):
            raise InputError(None, None, f"{name} must be finite, got {v!r}")
    if not 0 < fov < 180:
        raise InputError(None, None, f"fov must be in (0, 180) degrees, got {fov:g}")
    if not -90 <= elevation <= 90:
        raise InputError(None, None, f"elevation must be in -90..90 degrees, got {elevation:g}")
    if fit not in ("box", "sphere"):
        raise InputError(None, "--fit", f"fit must be box or sphere, got {fit!r}")
    if not (math.isfinite(padding) and 0 <= padding <= 10):
        raise InputError(None, "--padding", f"padding must be in 0..10 (a fraction of the frame), got {padding:g}")
    bounds = drawlist.bounds if drawlist.bounds is not None else drawlist.computed_bounds()
    if bounds is None:
        bounds = [[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]
    cam = frame_bounds(bounds, drawlist.up_axis, azimuth, elevation, fov_deg=fov, aspect=width / height,
                       margin=1.0 + padding, fit=fit)
    framing = "" if (fit, padding) == ("box", 0.1) else f", fit {fit}, padding {padding:g}"
    return cam, f"auto (azimuth {azimuth:g}, elevation {elevation:g}, fov {fov:g}{framing})"


def render_stage(stage_or_path, output: PathLike | None = None, *, size: tuple[int, int] = (512, 512),
                 camera: str | None = None, time: float | None | str = AUTO_TIME, aa: int = 1, aovs: Sequence[str] = (),
                 background: Sequence[float] | None = None, purposes: Sequence[str] = ("default", "render"),
                 wireframe: bool = False, shading: str = "smooth", azimuth: float = DEFAULT_VIEW["azimuth"],
                 elevation: float = DEFAULT_VIEW["elevation"], fov: float = DEFAULT_VIEW["fov"], lights="auto",
                 warnings: list | None = None, ids: list | None = None, fit: str = "box", padding: float = 0.1):
    """
    Render a stage to a Frame, and to `output` when given.

    Parameters
    ----------
    stage_or_path : Usd.Stage or path
      The stage, or a USD file to open.
    output : path, optional
      ``.png``/``.jpg``/``.webp``/``.gif`` (8-bit sRGB) or ``.exr``/``.tif`` (float linear,
      with the AOVs as named channels). Written atomically, with the metadata
      ``hierusd:stage``, ``hierusd:camera``, ``hierusd:time``.
    size : (int, int)
      Width and height in pixels, 1..16384 each; with `aa`, at most ``MAX_SAMPLES`` samples and an
      estimated ``MAX_FRAME_BYTES`` (:func:`hierusd.geometry.drawlist.frame_size_problem`).
    camera : str, optional
      Prim path of a UsdGeom.Camera; default an automatic camera framing the world bound.
    time : float, None or "auto"
      Time code; None is the default time; ``"auto"`` (the default) is the stage's
      startTimeCode when it authors a time range, else the default time (see `render_time`).
      The time used is written as ``hierusd:time``.
    aa : int
      Supersampling factor per axis, 1..16 (1 = off).
    aovs : sequence of {"depth", "normal", "id", "albedo", "st"}
      Extra channels to write (float formats only); the Frame always has depth and ids.
    background : (3,) or (4,) float, optional
      Linear RGB(A); alpha 0 is a transparent background. Default: the rasteriser's slate.
    purposes : sequence of str
      Purposes drawn (default ``default`` and ``render``).
    wireframe : bool
      Overlay the triangle edges.
    shading : {"smooth", "flat"}
    azimuth, elevation, fov : float
      The automatic camera's view, in degrees (ignored with `camera`).
    lights : str or hierusd.raster.Lighting or hierusd.raster.Lights
      ``auto`` (the default: the stage's UsdLux lights when it has any, else usdview's camera
      light), ``stage``, ``camera``, ``studio`` (hierusd's earlier rig) or ``none`` (unlit);
      see :mod:`hierusd.raster.lighting`.
    fit : {"box", "sphere"}
      How close the automatic camera comes (see `stage_camera`); ignored with `camera`.
    padding : float
      Room around the bound, a fraction of the frame (default 0.1).
    warnings : list, optional
      Receives a message per prim that was skipped or partly drawn.
    ids : list, optional
      Receives the id -> prim path table: ``ids[i]`` is the prim whose pixels hold ``i`` in
      the ``id`` AOV (``DrawList.prim_paths``). With the ``id`` AOV the image's metadata
      holds it too, as JSON under ``hierusd:ids``.

    Returns
    -------
    frame : hierusd.raster.Frame

    Raises
    ------
    InputError
      A bad option, an unreadable stage, an unknown camera; nothing is written.
    """
    from ..raster import render as _render  # numba: loaded when a frame is drawn
    from ..raster.lighting import for_drawlist  # (numba, as above)

    aovs = tuple(aovs)
    width, height = check_render_args(output, size, aa, aovs, background)
    if shading not in ("smooth", "flat"):
        raise InputError(None, None, f"shading must be smooth or flat, got {shading!r}")
    if isinstance(lights, str) and lights not in LIGHTING_MODES:
        raise InputError(None, None, f"lights must be one of {', '.join(LIGHTING_MODES)}, got {lights!r}")
    if not isinstance(time, str):
        time_code(time, where=None)  # InputError on a bad time, before the stage is opened
    if isinstance(stage_or_path, (str, Path)):
        stage_name = str(stage_or_path)
        stage = open_stage(stage_or_path)
    else:
        stage = stage_or_path
        layer = stage.GetRootLayer()
        stage_name = layer.identifier
    time = render_time(stage, time)
    t = time_code(time, where=None)
    if camera is not None:
        _extract.camera_from_usd(stage, camera, time)  # fail before tessellating
    warnings = [] if warnings is None else warnings
    drawlist = _extract.extract_scene(stage, time=time, purposes=purposes, warnings=warnings)
    if not drawlist.batches:
        warnings.append(f"{stage_name}: nothing to draw (purposes: {', '.join(purposes)})")
    if ids is not None:
        ids[:] = list(drawlist.prim_paths)
    cam, cam_desc = stage_camera(stage, drawlist, camera, time, width, height,
                                 azimuth=azimuth, elevation=elevation, fov=fov, fit=fit, padding=padding)
    kw = {} if background is None else {"background": tuple(float(x) for x in background)}
    lighting = for_drawlist(lights, drawlist)
    if lights == "stage" and drawlist.lights is None:
        warnings.append(f"{stage_name}: the stage has no lights (--lights stage): only the ambient light shows")
    frame = _render(drawlist, cam, width, height, aa=int(aa), lights=lighting, aovs=aovs, wireframe=wireframe,
                    shading=shading, **kw)
    if output is not None:
        meta = {"hierusd:stage": stage_name, "hierusd:camera": cam_desc,
                "hierusd:time": "default" if t.IsDefault() else f"{t.GetValue():g}",
                "Software": f"hierusd {__version__}"}
        if "id" in aovs:  # the id -> prim path table, so the id channel can be read without hierusd
            import json

            meta["hierusd:ids"] = json.dumps(list(drawlist.prim_paths), separators=(",", ":"))
        try:
            _imageio.write_image(output, frame, aovs=aovs, metadata=meta)
        except OSError as exc:
            raise InputError(output, None, f"cannot write the image: {exc.strerror or exc}") from None
    return frame
