"""
Interactive posing: a local web page that drags the DOFs of an articulated stage. L4.

``hierusd poser STAGE`` serves one page and a small JSON API from the standard library's
``ThreadingHTTPServer``, bound to 127.0.0.1 only. Every change re-renders the stage with the
bundled rasteriser. Edits go to an edit layer over the stage (``<stem>.pose.usda``, which
sublayers the stage, so the asset itself is untouched) or, with ``edit="stage"``, to the
stage's own root layer; a pose can also be saved as the pose JSON that ``hierusd pose`` reads.

API (all JSON unless noted; errors are ``{"error": message}`` with a 4xx status and change nothing):

=======================  ==============================================================
``GET /``                the page
``GET /api/dofs``        DOFs with limits, defaults and current values; save targets
``GET /api/frame``       PNG; query ``az``, ``el`` (degrees), ``w``, ``h`` (pixels), ``zoom``, ``t``
``POST /api/pose``       ``{dof: value, ...}``: set those DOFs (all or nothing)
``POST /api/save``       ``{"to": "layer"|"stage"|"json", "path": optional}``
``POST /api/keyframe``   ``{"time": t}``: time samples of every DOF at `t`
=======================  ==============================================================

No file outside the stage's folder is ever served or written: the page is the only file
served, and save paths must resolve inside the stage's folder. A save never replaces a layer the
stage uses (its sublayers, references, payloads; the stage itself only with ``edit="stage"``), nor
a file this session did not write, unless the request says ``"overwrite": true`` (the page asks
first). A save that the disk refuses (full, read-only, no permission) is an error message naming
the file, and changes nothing. The HTTP side (routes, request checks, the server, :func:`make_poser`)
is ``hierusd.poser.http``; this module is the session.
"""
from __future__ import annotations

import dataclasses
import errno
import json
import math
import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import os_reason
from .._types import PathLike
from ..authoring import articulation
from ..authoring.articulation import MAX_TIME
from ..errors import InputError
from ..geometry import camera as cam
from ..geometry.looks import LIGHTING_MODES
from ..images import srgb
from ..render.extract import extract_scene
from ..usd import stageio
from ..usd.stageio import up_axis

HOST = "127.0.0.1"
MAX_BODY = 64 * 1024
MAX_SIDE = 4096
PAGE = Path(__file__).with_name("page.html")
EDIT_MODES = ("layer", "stage")


class RequestError(Exception):
    """A bad request: answered with `status` and a JSON message; nothing was changed."""

    def __init__(self, status: int, message: str, details: dict | None = None):
        super().__init__(message)
        self.status = int(status)
        self.message = message
        self.details = dict(details or {})


@dataclasses.dataclass(frozen=True)
class Dof:
    """One DOF as the page shows it."""

    name: str
    prim: str
    op: str
    kind: str
    lower: float
    upper: float
    default: float
    driven_by: str = ""

    @property
    def unit(self) -> str:
        return "deg" if self.kind == "revolute" else "units"

    @property
    def step(self) -> float:
        if self.kind == "revolute":
            return 1.0
        span = self.upper - self.lower
        return 0.1 if not math.isfinite(span) else max(span / 100.0, 1e-6)


# ---------------------------------------------------------------------------------------
# the session: one stage, one lock, the current view
# ---------------------------------------------------------------------------------------
class PoserSession:
    """
    A stage opened for posing, safe to share between request threads.

    Parameters
    ----------
    stage_path : path
      The USD stage to pose.
    edit : {"layer", "stage"}
      Where edits are authored: ``"layer"`` (default) an edit layer ``<stem>.pose.usda`` beside
      the stage that sublayers it (loaded again if it exists, so posing continues); ``"stage"``
      the stage's own root layer, saved back in place.
    size : (int, int)
      Default image size for the page, in pixels.
    lights : {"auto", "stage", "camera", "studio", "none"}
      How the stage is lit (see :mod:`hierusd.raster.lighting`).
    """

    def __init__(self, stage_path: PathLike, *, edit: str = "layer", size: tuple[int, int] = (640, 480),
                 lights: str = "auto"):
        from pxr import Sdf, Usd


        if edit not in EDIT_MODES:
            raise ValueError(f"edit must be one of {EDIT_MODES}, got {edit!r}")
        if lights not in LIGHTING_MODES:
            raise InputError(None, None, f"--lights must be one of {', '.join(LIGHTING_MODES)}, got {lights!r}")
        self.lights = lights
        self._lighting = (None, None)  # (the drawlist, its Lighting)
        base = stageio.open_stage(stage_path)  # InputError naming the file as given
        self.path = Path(stage_path).resolve()
        self.folder = self.path.parent
        self.edit = edit
        self.size = (int(size[0]), int(size[1]))
        self.lock = threading.RLock()
        self.layer_path = self.folder / f"{self.path.stem}.pose.usda"
        self.json_path = self.folder / f"{self.path.stem}.pose.json"
        self.continued = False
        self.written: set[Path] = set()  # files this session wrote (or continues): saving may replace them
        if edit == "stage":
            if self.path.suffix.lower() == ".usdz":
                raise InputError(stage_path, None, "a .usdz package cannot be edited in place; "
                                                   "use --edit layer (the default)")
            self.stage = base
        else:
            root = Sdf.Layer.CreateAnonymous(f"{self.path.stem}.pose.usda")
            if self.layer_path.exists():
                self._load_pose_layer(root)
            root.subLayerPaths = [str(self.path)]
            _copy_stage_metadata(base.GetRootLayer(), root, overwrite=not self.continued)
            self.stage = Usd.Stage.Open(root)
        self.stage.SetEditTarget(self.stage.GetRootLayer())
        try:
            self.dofs: list[Dof] = _list_dofs(self.stage)
        except InputError as exc:  # named after the stage as the user gave it (the edit layer is in memory)
            raise InputError(stage_path, exc.where, exc.message) from None
        if not self.dofs:
            raise InputError(self.path, None, "has no DOFs to pose (no prim applies HierusdDofAPI); "
                                              "build an articulated model with `hierusd build`")
        self.by_name = {d.name: d for d in self.dofs}
        self.version = 0
        self.dirty = False
        self.keyframes: set[float] = set(self._authored_keyframes())
        self._frame_cache: tuple | None = None
        self._noted: set[str] = set()
        self._scene = _SceneCache(self.stage)
        self.depth = stageio.stage_depth(self.stage, stop_at=stageio.SERIAL_WORK_DEPTH)
        self.cycles = stageio.instancer_cycles(self.stage)
        self.center, self.radius = self._reach()

    # -- files ---------------------------------------------------------------------------
    def _load_pose_layer(self, root) -> None:
        from pxr import Sdf

        src = Sdf.Layer.OpenAsAnonymous(str(self.layer_path))
        if src is None:
            raise InputError(self.layer_path, None, "cannot open the existing pose layer as USD")
        subs = [str((self.folder / p).resolve()) if not os.path.isabs(p) else p for p in src.subLayerPaths]
        if subs != [str(self.path)]:
            raise InputError(self.layer_path, None,
                             f"exists but does not sublayer {self.path.name} alone; move it away or use --edit stage")
        root.TransferContent(src)
        self.continued = True
        self.written.add(self.layer_path)  # this session continues it: its saves go back there

    def resolve_target(self, relpath: str | None, to: str) -> Path:
        """
        Where a save goes: the default for `to`, or `relpath` checked to stay in the stage's folder.

        Raises
        ------
        RequestError
          403 for a path outside the folder or a layer the stage uses, 400 for a bad name or extension.
        """
        try:
            return self._resolve_target(relpath, to)
        except OSError as exc:  # a name the file system refuses (too long, ...)
            raise RequestError(400, f"'path' {str(relpath)[:80]!r}{'...' if len(str(relpath)) > 80 else ''} "
                                    f"cannot be used: {os_reason(exc)}") from None

    def default_target(self, to: str) -> Path:
        """Where a save `to` goes without a path: the edit layer, the pose JSON or the stage itself."""
        return {"layer": self.layer_path, "json": self.json_path, "stage": self.path}[to]

    def _resolve_target(self, relpath: str | None, to: str) -> Path:
        if relpath is None:
            target = self.default_target(to)
            if to != "stage" and target in self._used_layers():
                raise RequestError(403, f"{self._rel(target)} is a layer the stage uses; it is never overwritten "
                                        "by a pose save (give another path)")
            return target
        if to == "stage":
            raise RequestError(400, "'path' is not allowed with to=stage: the stage is saved in place")
        if not isinstance(relpath, str) or not relpath.strip() or "\0" in relpath:
            raise RequestError(400, "'path' must be a non-empty file name relative to the stage's folder")
        if os.path.isabs(relpath) or relpath.startswith(("\\", "~")) or ":" in relpath:
            raise RequestError(403, f"'path' must be relative to the stage's folder, got {relpath!r}")
        target = (self.folder / relpath).resolve()
        if not target.is_relative_to(self.folder) or target == self.folder:
            raise RequestError(403, f"'path' {relpath!r} leaves the stage's folder")
        want = (".usda", ".usdc", ".usd") if to == "layer" else (".json",)
        if target.suffix.lower() not in want:
            raise RequestError(400, f"a {to} save must end in {' or '.join(want)}, got {relpath!r}")
        if target.is_dir():
            raise RequestError(400, f"{relpath!r} is a folder")
        protected = self._used_layers() | {self.path}
        if target in protected:
            raise RequestError(403, f"{relpath!r} is one of the stage's own layers; it is never overwritten "
                                    "by a pose save (start with --edit stage to edit the stage itself)")
        if not target.parent.is_dir():
            raise RequestError(400, f"folder of {relpath!r} does not exist")
        return target

    def _used_layers(self) -> set[Path]:
        """Every file the stage reads (its layer stack, references, payloads), resolved."""
        out = set()
        for layer in self.stage.GetUsedLayers():
            if not layer.anonymous and layer.realPath:
                out.add(Path(layer.realPath).resolve())
        return out | {Path(p).resolve() for p in _layer_paths(self.stage)}

    def save(self, to: str | None = None, relpath: str | None = None, *, overwrite: bool = False) -> Path:
        """
        Write the current edits; return the path written.

        Parameters
        ----------
        to : {"layer", "stage", "json"} or None
          ``None`` is the edit mode's own target.
        relpath : str or None
          Target inside the stage's folder (``layer`` and ``json`` only).
        overwrite : bool
          Replace an existing file that this session did not write (never a layer the stage uses).

        Raises
        ------
        RequestError
          400/403 for a bad target, 409 for an existing file without `overwrite` (details
          ``{"exists": true}``), 403/507 when the disk refuses the file (nothing is changed).
        """
        to = self.edit if to is None else to
        if to not in ("layer", "stage", "json"):
            raise RequestError(400, f"'to' must be layer, stage or json, got {to!r}")
        if to in EDIT_MODES and to != self.edit:
            raise RequestError(409, f"this poser edits the {self.edit} (started with --edit {self.edit}); "
                                    f"save to {self.edit} or json")
        with self.lock:
            target = self.resolve_target(relpath, to)
            if to != "stage" and not overwrite and target not in self.written and os.path.lexists(target):
                raise RequestError(409, f"{self._rel(target)} exists and this poser did not write it; "
                                        "save again with overwrite to replace it", {"exists": True})
            try:
                self._write(to, target)
            except InputError as exc:  # the disk said no: full, read-only, no permission
                code = getattr(exc, "errno", None)
                status = 507 if code in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)) else \
                    403 if code in (errno.EACCES, errno.EPERM, errno.EROFS) else 400
                raise RequestError(status, f"cannot write {self._rel(target)}: {exc.message.split(': ', 1)[-1]}") \
                    from None
            self.written.add(target)
            return target

    def _write(self, to: str, target: Path) -> None:
        from pxr import Sdf

        if to == "json":

            articulation.save_pose(target, self.free_pose())
            return
        if to == "stage":
            layer = self.stage.GetRootLayer()
        else:  # the edit layer, sublayering the stage by a path relative to where it is written
            layer = Sdf.Layer.CreateAnonymous(target.suffix)
            layer.TransferContent(self.stage.GetRootLayer())
            layer.subLayerPaths = [Path(os.path.relpath(self.path, target.parent)).as_posix()]
        stageio.export_layer(layer, target)
        self.dirty = False

    def free_pose(self) -> dict[str, float]:
        """The current values of the DOFs that are not driven by another (what a pose file holds)."""
        return {k: v for k, v in self.read_pose().items() if not self.by_name[k].driven_by}

    # -- pose ----------------------------------------------------------------------------
    def read_pose(self, time: float | None = None) -> dict[str, float]:

        with self.lock:
            pose = articulation.read_pose(self.stage, time=time)
        return {d.name: float(pose[d.name]) for d in self.dofs if d.name in pose}

    def check_values(self, values: Any) -> dict[str, float]:
        """Validate a ``{dof: value}`` request body; RequestError (400) for anything wrong."""
        if not isinstance(values, dict):
            raise RequestError(400, f"pose must be a JSON object {{dof: value}}, got {type(values).__name__}")
        if not values:
            raise RequestError(400, "pose is empty: send {dof: value, ...}")
        out = {}
        for name, v in values.items():
            d = self.by_name.get(name)
            if d is None:
                known = ", ".join(sorted(self.by_name))
                raise RequestError(400, f"unknown DOF {name!r} (known: {known})")
            if d.driven_by:
                raise RequestError(400, f"DOF {name!r} is driven by {d.driven_by!r}; set that one instead")
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise RequestError(400, f"DOF {name!r}: value must be a number, got {json.dumps(v)}")
            v = float(v)
            if not math.isfinite(v):
                raise RequestError(400, f"DOF {name!r}: value must be finite, got {v}")
            if not (d.lower <= v <= d.upper):
                raise RequestError(400, f"DOF {name!r}: {fmt(v)} is outside its limits "
                                        f"[{fmt(d.lower)}, {fmt(d.upper)}]")
            out[name] = v
        return out

    def set_pose(self, values: Any, time: float | None = None, warnings: list | None = None) -> dict[str, float]:
        """
        Set DOFs (all or nothing); return the whole current pose.

        `warnings` receives the library's notes, e.g. that an animated DOF's default was set.
        """

        values = self.check_values(values)
        notes: list[str] = []
        with self.lock:
            try:
                articulation.set_pose(self.stage, values, time=time, on_warning=notes.append)
            except InputError as exc:  # the library's own checks: report, nothing kept
                raise RequestError(400, exc.message) from None
            for msg in notes:  # each note once per session, not on every slider step
                key = msg.split(":", 1)[0]
                if key not in self._noted:
                    self._noted.add(key)
                    if warnings is not None:
                        warnings.append(msg)
            self.version += 1
            self.dirty = True
            self._scene.invalidate()
            return self.read_pose()

    def keyframe(self, time_code: Any) -> float:
        """Author the current pose as time samples at `time_code`; widen the stage's time range."""
        if isinstance(time_code, bool) or not isinstance(time_code, (int, float)):
            raise RequestError(400, f"'time' must be a number, got {json.dumps(time_code)}")
        t = float(time_code)
        if not math.isfinite(t):
            raise RequestError(400, f"'time' must be finite, got {t}")
        if abs(t) > MAX_TIME:
            raise RequestError(400, f"'time' must be in [{fmt(-MAX_TIME)}, {fmt(MAX_TIME)}], got {fmt(t)}")

        with self.lock:
            pose = self.free_pose()
            try:
                articulation.set_pose(self.stage, pose, time=t, on_warning=lambda _msg: None)
            except InputError as exc:
                raise RequestError(400, exc.message) from None
            self.keyframes.add(t)
            root = self.stage.GetRootLayer()
            lo, hi = min(self.keyframes), max(self.keyframes)
            if self.stage.HasAuthoredTimeCodeRange():
                lo = min(lo, self.stage.GetStartTimeCode())
                hi = max(hi, self.stage.GetEndTimeCode())
            root.startTimeCode, root.endTimeCode = lo, hi
            if not root.HasTimeCodesPerSecond():
                root.timeCodesPerSecond = self.stage.GetTimeCodesPerSecond()
            self.version += 1
            self.dirty = True
            self._scene.invalidate()
        return t

    def _authored_keyframes(self):
        from pxr import Usd

        for d in self.dofs:
            prim = self.stage.GetPrimAtPath(d.prim)
            attr = prim.GetAttribute(d.op) if prim else None
            if attr:
                q = Usd.AttributeQuery(attr)
                yield from (float(t) for t in q.GetTimeSamples())

    def info(self) -> dict:
        """What ``GET /api/dofs`` answers."""
        with self.lock:
            pose = self.read_pose()
            targets = [{"to": self.edit, "path": self._rel(self.default_target(self.edit))},
                       {"to": "json", "path": self._rel(self.json_path)}]
            return {
                "stage": self.path.name,
                "edit": self.edit,
                "size": list(self.size),
                "dirty": self.dirty,
                "keyframes": sorted(self.keyframes),
                "fit_zoom": self.fit_zoom(),
                "save_targets": targets,
                "dofs": [{"name": d.name, "prim": d.prim, "op": d.op, "type": d.kind, "unit": d.unit,
                          "lower": _json_num(d.lower), "upper": _json_num(d.upper), "default": d.default,
                          "step": d.step, "driven_by": d.driven_by,
                          "value": _json_num(pose.get(d.name, d.default))}
                         for d in self.dofs],
            }

    def fit_zoom(self) -> float:
        """The `zoom` at which the current pose fills the view (the camera target stays put)."""
        from pxr import Usd, UsdGeom

        with self.lock:
            b = self._bound(self.stage, UsdGeom.BBoxCache(Usd.TimeCode.Default(),
                                                          [UsdGeom.Tokens.default_, UsdGeom.Tokens.render]))
        if b is None:
            return 1.0
        lo, hi = b
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        d = float(np.max(np.linalg.norm(corners - self.center, axis=1)))
        return float(np.clip(self.radius / max(d, 1e-9), 1.0, 20.0))

    def _rel(self, p: Path) -> str:
        return p.relative_to(self.folder).as_posix()

    # -- rendering -----------------------------------------------------------------------
    def _reach(self) -> tuple[np.ndarray, float]:
        """
        A sphere holding the model in every pose we can sample, so the camera never jumps.

        The stage is left untouched: the samples are authored on a throw-away layer above it.
        """
        from pxr import Sdf, Usd, UsdGeom


        tmp_root = Sdf.Layer.CreateAnonymous("reach.usda")
        tmp_root.subLayerPaths = [self.stage.GetRootLayer().identifier]
        probe = Usd.Stage.Open(tmp_root, self.stage.GetSessionLayer())
        free = [d for d in self.dofs if not d.driven_by]
        rng = np.random.default_rng(7)
        poses = [{}]
        for d in free:
            for v in (d.lower, d.upper, 0.5 * (d.lower + d.upper)):
                if math.isfinite(v):
                    poses.append({d.name: v})
        for _ in range(24):
            pose = {}
            for d in free:
                lo = d.lower if math.isfinite(d.lower) else d.default - 180.0
                hi = d.upper if math.isfinite(d.upper) else d.default + 180.0
                pose[d.name] = float(rng.uniform(lo, hi))
            poses.append(pose)
        cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_, UsdGeom.Tokens.render])
        corners = []
        base = articulation.read_pose(self.stage)
        for pose in poses:
            if pose:
                articulation.set_pose(probe, {**{k: base[k] for k in pose if k in base}, **pose}, clamp=True,
                                      on_warning=lambda _msg: None)
            cache.Clear()
            b = self._bound(probe, cache)
            if b is None:
                continue
            lo, hi = b
            corners += [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        if not corners:
            return np.zeros(3), 1.0
        corners = np.array(corners)
        centre = 0.5 * (corners.min(0) + corners.max(0))
        radius = float(np.max(np.linalg.norm(corners - centre, axis=1)))
        return centre, max(radius, 1e-6)

    def _bound(self, stage, cache):
        """The world bound of `stage` (min, max), or None: USD's bounding boxes, or for a stage whose
        instancer holds itself (which they recurse on forever) the drawn geometry's."""
        if self.cycles:
            b = extract_scene(stage, warnings=[]).computed_bounds()
            return None if b is None else (b[0], b[1])
        with stageio.deep_stage_work(stage, self.depth):
            r = cache.ComputeWorldBound(stage.GetPseudoRoot()).ComputeAlignedRange()
        return None if r.IsEmpty() else (np.array(r.GetMin()), np.array(r.GetMax()))

    def camera(self, az: float, el: float, w: int, h: int, zoom: float = 1.0):
        """
        The orbit camera around the reach sphere (see `_reach`).

        Azimuth about the stage's up axis and elevation above the horizon, in degrees, as in
        :func:`hierusd.geometry.camera.orbit_direction`; `zoom` > 1 moves closer.
        """

        half = self.radius / zoom / math.sqrt(3.0)  # a cube whose half diagonal is the sphere's radius
        bounds = np.stack([self.center - half, self.center + half])
        c = cam.frame_bounds(bounds, up_axis(self.stage), az, el, aspect=w / h, margin=1.0, fit="sphere")
        # zoomed in, the model may reach past the fitted sphere: clip against the whole reach
        dist = float(np.linalg.norm(c.position - self.center))
        near = max(dist - self.radius, dist * 1e-3)
        return dataclasses.replace(c, near=near, far=max(dist + self.radius, near * 1.001))

    def frame(self, az: float, el: float, w: int, h: int, zoom: float = 1.0,
              time_code: float | None = None) -> tuple[bytes, float]:
        """
        Render the stage; return (PNG bytes, render milliseconds).

        Parameters
        ----------
        az, el : float
          Orbit azimuth and elevation, degrees.
        w, h : int
          Image size in pixels.
        zoom : float
          Magnification of the orbit view (> 1 is closer).
        time_code : float or None
          None renders the pose being edited (the default values); a number renders the
          stage at that time code, e.g. to look at the keyframes blocked out so far.

        The last frame is cached, so a repeated request costs nothing.
        """
        key = (az, el, w, h, zoom, time_code)
        with self.lock:
            c = self._frame_cache
            if c is not None and c[0] == (self.version, key):
                return c[1], 0.0
            t0 = time.perf_counter()
            png = self._render(az, el, w, h, zoom, time_code)
            ms = (time.perf_counter() - t0) * 1e3
            self._frame_cache = ((self.version, key), png)
            return png, ms

    def _render(self, az, el, w, h, zoom, time_code=None) -> bytes:
        from .. import raster  # numba: loaded with the first frame

        from ..raster.lighting import for_drawlist  # (numba, as above)

        drawlist = self._scene.get(time_code)
        if self._lighting[0] is not drawlist:
            self._lighting = (drawlist, for_drawlist(self.lights, drawlist))
        frame = raster.render(drawlist, self.camera(az, el, w, h, zoom), w, h, lights=self._lighting[1])
        return srgb.encode_png(srgb.encode8(frame.rgba))


class _SceneCache:
    """Extracted draw lists by time code, re-extracted only after an edit."""

    SIZE = 4

    def __init__(self, stage):
        self.stage = stage
        self._lists: dict = {}

    def invalidate(self) -> None:
        self._lists.clear()

    def get(self, time_code: float | None = None):

        dl = self._lists.get(time_code)
        if dl is None:
            dl = extract_scene(self.stage, time=time_code)
            while len(self._lists) >= self.SIZE:
                self._lists.pop(next(iter(self._lists)))
            self._lists[time_code] = dl
        return dl


# ---------------------------------------------------------------------------------------
# helpers that read the stage
# ---------------------------------------------------------------------------------------
def _list_dofs(stage) -> list[Dof]:

    return [Dof(name=d.name, prim=d.prim_path, op=d.op, kind=d.type, lower=d.lower, upper=d.upper,
                default=d.default, driven_by=d.driven_by or "")
            for d in articulation.stage_dofs(stage).values()]


def _layer_paths(stage) -> list[str]:
    out = []
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        if not layer.anonymous and layer.realPath:
            out.append(layer.realPath)
    return out


def _copy_stage_metadata(src, dst, overwrite: bool = True) -> None:
    """Stage metadata is read from the root layer only: carry it onto the edit layer."""
    for key in ("upAxis", "metersPerUnit", "defaultPrim", "startTimeCode", "endTimeCode",
                "timeCodesPerSecond", "framesPerSecond", "kilogramsPerUnit"):
        if src.pseudoRoot.HasInfo(key) and (overwrite or not dst.pseudoRoot.HasInfo(key)):
            dst.pseudoRoot.SetInfo(key, src.pseudoRoot.GetInfo(key))


def fmt(v: float) -> str:
    return f"{v:g}"


def _json_num(v: float):
    """JSON has no infinity or NaN: unbounded limits (and a value that is not a number) go out as null."""
    return v if math.isfinite(v) else None
