"""
The turntable's USD side: layer digests for resume, animation times, world bounds, camera overlay. L3.

The overlay is a small layer that sublayers the asset (by a relative path, never
changing it) and defines the orbit camera ``/HierusdTurntable/Camera`` as a
time-sampled ``UsdGeom.Camera``: anyone can open it and look through any frame's view.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from .._types import PathLike
from .._version import __version__
from ..errors import InputError
from ..usd.gf import to_gf
from ..usd.stageio import deep_stage_work, export_layer, instancer_cycles

CAMERA_PRIM = "/HierusdTurntable/Camera"


class NothingToDraw(InputError):
    """The stage has no geometry with a bound (a camera-only or empty layer): a batch skips it, not fails."""


def layers_digest(stage) -> str:
    """
    sha256 over the content of every layer `stage` uses (sublayers, references, payloads).

    File layers count by their bytes on disk (so an edit anywhere in the asset's layer
    stack changes the digest); anonymous layers by their text; an empty session layer
    not at all. Layers are named by file name, so moving the folder keeps the digest.
    """
    h = hashlib.sha256()
    entries = []
    for layer in stage.GetUsedLayers():
        if layer.anonymous:
            if layer == stage.GetSessionLayer() and layer.empty:
                continue
            data = layer.ExportToString().encode()
            ident = "anon"
        else:
            real = layer.realPath
            try:
                data = Path(real).read_bytes() if real else layer.ExportToString().encode()
            except OSError:
                data = layer.ExportToString().encode()
            ident = Path(real).name if real else layer.identifier
        entries.append((ident, hashlib.sha256(data).hexdigest()))
    for ident, digest in sorted(entries):
        h.update(f"{ident} {digest}\n".encode())
    return h.hexdigest()


def animation_times(stage, frames: int, where) -> list[float]:
    """
    `frames` time codes evenly over the stage's time range, both ends included.

    Raises
    ------
    InputError
      The stage has no authored time range (startTimeCode < endTimeCode).
    """
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    if not stage.HasAuthoredTimeCodeRange() or end <= start:
        raise InputError(where, None, "--animate needs a stage with a time range (startTimeCode < endTimeCode)")
    if frames == 1:
        return [float(start)]
    return [float(start + (end - start) * i / (frames - 1)) for i in range(frames)]


def stage_metrics(stage) -> tuple[str, float, str | None]:
    """(upAxis ``"Y"``/``"Z"``, metersPerUnit, defaultPrim name or None) of `stage`."""
    from pxr import UsdGeom

    up = "Z" if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else "Y"
    return up, float(UsdGeom.GetStageMetersPerUnit(stage)), (stage.GetRootLayer().defaultPrim or None)


def world_bound(stage, times: Sequence, where: str) -> np.ndarray:
    """
    Union of the stage's world bounds over `times`, from ``UsdGeom.BBoxCache`` (default and render purposes).

    Returns
    -------
    bounds : (2, 3) float64
      min and max corners.
    """
    from pxr import Usd, UsdGeom

    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    purposes = [UsdGeom.Tokens.default_, UsdGeom.Tokens.render]
    cycles = instancer_cycles(stage)  # USD's bounding boxes recurse forever on them: bound what is drawn
    for t in sorted(set(times), key=lambda v: (v is not None, v or 0.0)):
        if cycles:
            from ..render.extract import extract_scene  # pxr: the stage is open already

            b = extract_scene(stage, time=t, warnings=[]).computed_bounds()
            if b is None:
                continue
            lo, hi = np.minimum(lo, b[0]), np.maximum(hi, b[1])
            continue
        tc = Usd.TimeCode.Default() if t is None else Usd.TimeCode(t)
        cache = UsdGeom.BBoxCache(tc, purposes, useExtentsHint=False)
        with deep_stage_work(stage):
            rng = cache.ComputeWorldBound(stage.GetPseudoRoot()).ComputeAlignedRange()
        if rng.IsEmpty():
            continue
        lo = np.minimum(lo, np.array(rng.GetMin(), dtype=np.float64))
        hi = np.maximum(hi, np.array(rng.GetMax(), dtype=np.float64))
    if not np.all(np.isfinite(lo)):
        raise NothingToDraw(where, None, "nothing to render: the stage has no geometry with a bound")
    return np.stack([lo, hi])


def write_camera_layer(path: PathLike, stage_path: PathLike, cameras: Sequence, sample_times: Sequence[float],
                       **kw) -> Path:
    """Write :func:`camera_layer` to `path` (atomically, every write checked); keywords as there."""
    return export_layer(camera_layer(path, stage_path, cameras, sample_times, **kw), path)


def camera_layer(path: PathLike, stage_path: PathLike, cameras: Sequence, sample_times: Sequence[float],
                 *, up_axis: str, meters_per_unit: float, frame_numbers: Sequence[int],
                 asset_times: Sequence, default_prim: str | None = None):
    """
    The turntable overlay, in memory: a layer that sublayers the asset and defines the orbit camera.

    The asset file is only referenced (by a path relative to the overlay), never changed.
    The camera ``/HierusdTurntable/Camera`` has one ``xformOp:transform`` sample per frame
    at `sample_times`; lens and clipping follow :class:`hierusd.geometry.camera.Camera`.

    Parameters
    ----------
    path : path
      Where the ``.usda`` goes (the asset is named relative to its folder).
    stage_path : path
      The asset.
    cameras : sequence of Camera
    sample_times : sequence of float
      Time code of each frame's camera sample.
    up_axis, meters_per_unit : stage metrics copied from the asset.
    frame_numbers : frame number of each sample (recorded in customLayerData).
    asset_times : time the asset is shown at in each frame (None: default).
    default_prim : str, optional
      The asset's defaultPrim, repeated on the overlay.
    """
    from pxr import Sdf, Usd, UsdGeom, Vt

    path = Path(path)
    rel = os.path.relpath(os.path.abspath(stage_path), os.path.abspath(path.parent))
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up_axis == "Y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, float(meters_per_unit))
    stage.SetStartTimeCode(float(min(sample_times)))
    stage.SetEndTimeCode(float(max(sample_times)))
    UsdGeom.Xform.Define(stage, "/HierusdTurntable")
    cam = UsdGeom.Camera.Define(stage, CAMERA_PRIM)
    op = cam.AddTransformOp()
    for c, t in zip(cameras, sample_times):
        op.Set(to_gf(c.to_world), float(t))
    first = cameras[0]

    def put(attr, getter, conv=float):
        values = [getter(c) for c in cameras]
        if all(v == values[0] for v in values):
            attr.Set(conv(values[0]))
        else:
            for v, t in zip(values, sample_times):
                attr.Set(conv(v), float(t))

    cam.GetProjectionAttr().Set(first.projection)
    put(cam.GetFocalLengthAttr(), lambda c: c.focal_length)
    put(cam.GetHorizontalApertureAttr(), lambda c: c.horizontal_aperture)
    put(cam.GetVerticalApertureAttr(), lambda c: c.vertical_aperture)
    put(cam.GetHorizontalApertureOffsetAttr(), lambda c: c.horizontal_aperture_offset)
    put(cam.GetVerticalApertureOffsetAttr(), lambda c: c.vertical_aperture_offset)
    from pxr import Gf

    put(cam.GetClippingRangeAttr(), lambda c: (c.near, c.far), lambda v: Gf.Vec2f(*v))
    # a copy that no stage composes, so the relative sublayer is only resolved by readers of the file
    root = Sdf.Layer.CreateAnonymous(".usda")
    root.TransferContent(stage.GetRootLayer())
    root.subLayerPaths.append(Path(rel).as_posix())
    if default_prim:
        root.defaultPrim = default_prim
    root.customLayerData = {"hierusd": {
        "kind": "turntable camera",
        "camera": CAMERA_PRIM,
        "asset": Path(rel).as_posix(),
        "frames": Vt.IntArray([int(n) for n in frame_numbers]),
        "cameraTimes": Vt.DoubleArray([float(t) for t in sample_times]),
        "assetTimes": Vt.StringArray(["default" if t is None else repr(float(t)) for t in asset_times]),
        "version": __version__,
    }}
    root.comment = ("hierusd turntable camera: frame N is this layer's camera at time code "
                    "cameraTimes[N - first frame]; the asset is sublayered unchanged")
    return root
