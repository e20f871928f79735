"""Opening, creating and saving stages: every stage gets upAxis, metersPerUnit, defaultPrim. L3."""
from __future__ import annotations

import contextlib
import os
import re
import warnings
from pathlib import Path
from typing import Callable

from .._fs import WRITE_ERRNOS, atomic_path, write_error, write_text_atomic
from .._inputs import check_input_file
from .._types import PathLike
from ..errors import InputError
from . import diagnostics
from . import schema as _schema  # noqa: F401  (registers the hierusd schemas with USD)

USD_EXTENSIONS = (".usda", ".usdc", ".usd", ".usdz")
#: The time every command shows when none is given: see `resolve_time`.
AUTO_TIME = "auto"
#: How each command's ``--help`` states that rule.
TIME_RULE = "the stage's startTimeCode when it authors a time range, else 'default'; the same rule in every command"


def check_usd_output(path: PathLike) -> Path:
    """Raise InputError unless `path` has a USD extension."""
    path = Path(path)
    if path.suffix.lower() not in USD_EXTENSIONS:
        raise InputError(path, None, f"output must end in one of {', '.join(USD_EXTENSIONS)}")
    return path


def new_stage(up_axis: str = "Y", meters_per_unit: float = 1.0, default_prim: str | None = "World"):
    """
    An in-memory stage with ``upAxis``, ``metersPerUnit`` and (optionally) a default prim.

    Parameters
    ----------
    up_axis : {"Y", "Z"}
      Stage up axis.
    meters_per_unit : float
      Stage linear unit in metres (1.0: one unit is one metre).
    default_prim : str or None
      Name of a root ``Xform`` to define and make the default prim.
    """
    from pxr import Usd, UsdGeom

    up_axis = up_axis.upper()
    if up_axis not in ("Y", "Z"):
        raise ValueError(f"up_axis must be Y or Z, got {up_axis!r}")
    if not meters_per_unit > 0:
        raise ValueError(f"meters_per_unit must be > 0, got {meters_per_unit}")
    diagnostics.capture()
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up_axis == "Y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, float(meters_per_unit))
    if default_prim:
        prim = UsdGeom.Xform.Define(stage, "/" + default_prim).GetPrim()
        stage.SetDefaultPrim(prim)
    return stage


def open_stage(path: PathLike, *, load_all: bool = True):
    """
    Open a stage from disk, turning every failure into an InputError naming the file.

    Parameters
    ----------
    path : path
      A USD layer (.usda/.usdc/.usd/.usdz).
    """
    from pxr import Tf, Usd

    path = check_input_file(path, "a USD file")
    # USD prints what it does not raise (a reference it cannot open...) as C++ warnings on
    # stderr; caught by the process's diagnostic delegate instead, each is said once as one
    # hierusd line naming the layer and prim when the command ends (hierusd.usd.diagnostics)
    diagnostics.capture()
    diagnostics.collect()  # anything said before this stage: not about it
    stage = None
    try:
        load = Usd.Stage.LoadAll if load_all else Usd.Stage.LoadNone
        stage = Usd.Stage.Open(str(path), load)
    except Tf.ErrorException as exc:
        where, msg = _located(_tf_message(exc), path)
        raise InputError(path, where, f"cannot open as USD: {msg}") from None
    finally:
        diagnostics.collect(context=str(path), stage=stage)
    if stage is None:
        raise InputError(path, None, "cannot open as USD")
    return stage


def _located(msg: str, path: Path) -> tuple[str | None, str]:
    """
    Split USD's ``/abs/path/file.usda:4:1: message`` into (``"4:1"``, ``message``) for `path`.

    USD names the layer by its absolute path; the error should name the file the way the
    user did (and the same way on every machine of a render farm).
    """
    import re

    for name in sorted({str(path), os.path.abspath(path), str(path.resolve())}, key=len, reverse=True):
        if msg.startswith(name + ":"):
            m = re.match(r"(\d+(?::\d+)?):\s*(.*)", msg[len(name) + 1:], re.S)
            if m:
                return m.group(1), m.group(2)
        msg = msg.replace(name, str(path))
    return None, msg


def _tf_message(exc) -> str:
    """The first message of a Tf error, on one line (a parse error keeps its ``file:line:col:``)."""
    import re

    text = str(exc).strip()
    # Tf errors read "Error in 'fn' at line N in file F : 'message'", one per error; a message may span lines
    msgs = re.findall(r"Error in '.*?' at line \d+ in file .*? : '(.*?)'\s*(?=Error in '|\Z)", text, re.S)
    msg = msgs[0] if msgs else text
    msg = " ".join(msg.split())
    return (msg[:397] + "...") if len(msg) > 400 else msg


ABSOLUTE_ASSETS = "hierusd:absoluteAssetPaths"
"""customLayerData key of an in-memory layer that names files by absolute paths for ``save_stage`` to make
relative (set by :func:`mark_absolute_assets`); it is not written out."""


def mark_absolute_assets(layer) -> None:
    """Note on an in-memory `layer` that it names files by absolute paths (see ``save_stage``)."""
    if not layer.customLayerData.get(ABSOLUTE_ASSETS):
        data = dict(layer.customLayerData)
        data[ABSOLUTE_ASSETS] = True
        layer.customLayerData = data


def relative_asset_path(path: str, folder: PathLike, *, told: set | None = None,
                        on_warning: Callable[[str], None] | None = None) -> str | None:
    """
    Absolute `path` relative to `folder` (``./textures/x.png``, ``../lib/y.usda``), as a layer
    in `folder` should name it; None when `path` is on another volume (another drive or mount),
    which is warned about once per path (through `on_warning`, default ``warnings.warn``).
    """
    folder = Path(folder)
    try:
        base = next((p for p in (folder, *folder.parents) if p.exists()), folder)
        other = Path(path).exists() and Path(path).stat().st_dev != base.stat().st_dev
        rel = None if other else os.path.relpath(path, folder)
    except (ValueError, OSError):  # another drive
        rel = None
    if rel is None:
        if told is None or path not in told:
            if told is not None:
                told.add(path)
            (on_warning or (lambda m: warnings.warn(m, stacklevel=4)))(
                f"{path}: on another volume than the output folder {folder}; referenced by its absolute path, "
                "so the stage works only where that path exists")
        return None
    rel = rel.replace(os.sep, "/")
    return rel if rel.startswith(".") else "./" + rel


def relative_asset_paths(layer, folder: PathLike, *, source_folder: PathLike | None = None, apply: bool = True,
                         on_warning: Callable[[str], None] | None = None) -> int:
    """
    Make the asset paths of `layer` (references, payloads, sublayers, texture files, every
    asset-valued attribute) relative to `folder`, the folder the layer is written to.

    Absolute paths become relative; with `source_folder` (where the layer was read from), relative
    ones are re-anchored from there. A path on another volume stays absolute, with a warning;
    URIs (``scheme:...``) are left alone.

    Parameters
    ----------
    layer : Sdf.Layer
      Edited in place (unless `apply` is False, which only counts).
    folder : path
    source_folder : path, optional

    Returns
    -------
    count : int
      Paths that change (that changed, with `apply`).
    """
    from pxr import UsdUtils

    folder = Path(folder).resolve()
    src = None if source_folder is None else Path(source_folder).resolve()
    told: set = set()
    changed = [0]

    def fix(p: str) -> str:
        if not p or re.match(r"^[A-Za-z][A-Za-z0-9+.-]+:", p):  # empty, or a URI (anon:, http:, ...)
            return p
        if os.path.isabs(p):
            absolute = p
        elif src is not None and src != folder:
            absolute = os.path.normpath(os.path.join(src, p))
        else:
            return p
        rel = relative_asset_path(absolute, folder, told=told, on_warning=on_warning)
        out = absolute if rel is None else rel
        if out != p:
            changed[0] += 1
        return out if apply else p

    UsdUtils.ModifyAssetPaths(layer, fix)
    return changed[0]


def save_stage(stage, path: PathLike, *, flatten: bool = False) -> Path:
    """
    Write the stage's root layer (or its flattening) to `path` atomically.

    The format follows the extension; nothing is left behind under `path` on failure
    (see :func:`export_layer`). Asset paths are written relative to `path`'s folder
    (:func:`relative_asset_paths`: absolute ones, and relative ones of a layer read from another
    folder, re-anchored), so the output folder can be moved or committed; the stage in memory is not
    changed. A ``.usdz`` package carries its assets itself.

    Parameters
    ----------
    stage : Usd.Stage
    path : path
      Target with a USD extension.
    flatten : bool
      Write ``stage.Flatten()`` instead of the root layer (composes away sublayers).

    Raises
    ------
    InputError
      A non-USD extension, or the file cannot be written (a full disk, no permission...):
      one line naming `path` and the reason; the previous file is untouched.
    """
    from pxr import Sdf

    path = check_usd_output(path)
    layer = stage.Flatten() if flatten or path.suffix.lower() == ".usdz" else stage.GetRootLayer()
    if path.suffix.lower() != ".usdz":
        folder = path.resolve().parent
        source = None if layer.anonymous or not layer.realPath else Path(layer.realPath).resolve().parent
        marked = bool(layer.customLayerData.get(ABSOLUTE_ASSETS))
        # the pass costs a Python call per reference: done only where paths can change
        if marked or flatten or (source is not None and source != folder):
            if marked or relative_asset_paths(layer, folder, source_folder=source, apply=False):
                if not flatten:  # a copy: the stage keeps its own paths
                    copy = Sdf.Layer.CreateAnonymous(path.suffix)
                    copy.TransferContent(layer)
                    layer = copy
                relative_asset_paths(layer, folder, source_folder=source)
                if marked:
                    layer.customLayerData = {k: v for k, v in layer.customLayerData.items() if k != ABSOLUTE_ASSETS}
    return export_layer(layer, path)


#: extensions written as text (everything else USD writes as crate, or as a package)
TEXT_EXTENSIONS = (".usda",)


def export_layer(layer, path: PathLike) -> Path:
    """
    Write `layer` to `path` (format from the extension) so that only a complete file appears there.

    ``.usda``: exported to a string and written by :func:`hierusd._fs.write_text_atomic` (every byte
    checked, flushed, renamed into place). Crate (``.usdc``, ``.usd``): USD writes a temporary beside
    `path`; its result and errors are checked, the first error ends it. ``.usdz``: `layer` (flattened
    by the caller) is written as crate and packaged.

    Raises
    ------
    InputError
      ``PATH: cannot write: REASON`` (no space, a quota, an I/O error, no permission...).
    """
    from pxr import Sdf, Tf

    path = Path(path)
    ext = path.suffix.lower()
    if ext in TEXT_EXTENSIONS:
        try:
            text = layer.ExportToString()
        except Tf.ErrorException as exc:
            raise InputError(path, None, f"cannot write: {_tf_message(exc)}") from None
        return write_text_atomic(path, text)
    with atomic_path(path) as tmp:
        try:
            if ext == ".usdz":
                from pxr import UsdUtils

                flat = Sdf.Layer.CreateAnonymous(".usdc")
                flat.TransferContent(layer)
                tmp_usdc = tmp.with_suffix(".usdc")
                try:
                    ok = flat.Export(str(tmp_usdc)) and UsdUtils.CreateNewUsdzPackage(str(tmp_usdc), str(tmp))
                finally:
                    tmp_usdc.unlink(missing_ok=True)
            else:
                ok = layer.Export(str(tmp))
        except Tf.ErrorException as exc:
            raise _write_failure(path, exc) from None
        if not ok:
            raise InputError(path, None, "cannot write: USD could not write the layer")
    return path


def _write_failure(path: Path, exc) -> InputError:
    """A USD write error as ``PATH: cannot write: REASON`` (the system's reason when USD names one)."""
    msg = _tf_message(exc)
    for code in sorted(WRITE_ERRNOS):
        reason = os.strerror(code)
        if reason in msg:
            return write_error(path, OSError(code, reason))
    return InputError(path, None, f"cannot write: {msg}")


# --------------------------------------------------------------------------- deep stages
#: nesting (levels) from which USD's parallel work (bounding boxes) runs on the calling thread: its worker
#: threads have small stacks, and a bound recurses once per level (they overflow near 1,500 levels)
SERIAL_WORK_DEPTH = 1000


def stage_depth(stage, *, stop_at: int | None = None) -> int:
    """The deepest prim of `stage` in levels (a root prim is 1); stops counting past `stop_at`."""
    deepest = 0
    for prim in stage.TraverseAll():
        n = prim.GetPath().pathElementCount
        if n > deepest:
            deepest = n
            if stop_at is not None and n > stop_at:
                break
    return deepest


@contextlib.contextmanager
def deep_stage_work(stage, depth: int | None = None):
    """
    Run USD's parallel work in this block on the calling thread when `stage` is nested
    :data:`SERIAL_WORK_DEPTH` levels or more (`depth`, when known, spares counting).
    The command line gives its main thread a deep stack (``hierusd.cli.main.STACK_BYTES``).
    """
    from pxr import Work

    if depth is None:
        depth = stage_depth(stage, stop_at=SERIAL_WORK_DEPTH)
    if depth < SERIAL_WORK_DEPTH:
        yield
        return
    old = Work.GetConcurrencyLimit()
    Work.SetConcurrencyLimit(1)
    try:
        yield
    finally:
        Work.SetConcurrencyLimit(old)


def instancer_cycles(stage) -> dict[str, str]:
    """
    PointInstancers that reach themselves through their prototypes: path -> the prototype that leads
    back (the instancer itself, an ancestor of it, or a prototype holding an instancer that does).

    USD's bounding-box cache recurses forever on them (a crash), so bounds are then taken from the
    drawn geometry instead; rendering draws the rest and warns naming them.
    """
    from pxr import Usd, UsdGeom

    pis: dict = {}
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)):
        if prim.GetTypeName() == "PointInstancer":
            pis[prim.GetPath()] = list(UsdGeom.PointInstancer(prim).GetPrototypesRel().GetForwardedTargets())
    if not pis:
        return {}
    paths = list(pis)
    edges = {p: [(q, t) for t in targets for q in paths if q.HasPrefix(t)] for p, targets in pis.items()}
    out: dict[str, str] = {}
    state: dict = {}  # 1 on the current path, 2 done
    leave: dict = {}  # instancer on the path -> the prototype through which the path goes on
    for start in paths:
        if start in state:
            continue
        path, stack = [start], [iter(edges[start])]
        state[start] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                stack.pop()
                state[path.pop()] = 2
                continue
            q, via = nxt
            leave[path[-1]] = via
            if state.get(q) == 1:  # back on the path: everything from q on is a cycle
                for k in path[path.index(q):]:
                    out.setdefault(str(k), str(leave[k]))
                continue
            if q not in state:
                state[q] = 1
                path.append(q)
                stack.append(iter(edges[q]))
    return out


# --------------------------------------------------------------------------- small stage facts
def stage_and_source(stage_or_path):
    """
    ``(stage, source)``: `stage_or_path` opened when it is a path, and the name messages give it.

    The source is the path as given, or for a stage its root layer's file (its identifier when
    it has no file, e.g. an anonymous layer).
    """
    if isinstance(stage_or_path, (str, bytes)) or hasattr(stage_or_path, "__fspath__"):
        path = os.fspath(stage_or_path)
        return open_stage(path), str(path)
    diagnostics.capture()  # a stage made elsewhere: USD is loaded; its diagnostics are said once too
    layer = stage_or_path.GetRootLayer()
    return stage_or_path, (layer.realPath or layer.identifier)


def stage_files(stage) -> list[tuple[str, str]]:
    """
    ``(file, what)`` for every layer on disk that `stage` reads -- its root layer (``"the stage"``),
    its sublayers, references and payloads (``"a layer the stage uses"``) -- for
    :func:`hierusd.check_not_input`: no output may replace one of them.
    """
    root = stage.GetRootLayer()
    out = []
    for layer in stage.GetUsedLayers():
        if layer.anonymous or not layer.realPath:
            continue
        out.append((layer.realPath, "the stage" if layer == root else "a layer the stage uses"))
    return out


def stage_source(stage) -> str | None:
    """The stage's file as the user named it (its root layer's identifier); None for an in-memory stage."""
    layer = stage.GetRootLayer()
    return None if layer.anonymous else layer.identifier


def up_axis(stage) -> str:
    """The stage's up axis, ``"Y"`` or ``"Z"`` (USD's fallback Y when none is authored)."""
    from pxr import UsdGeom

    return "Z" if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else "Y"


def time_code(time, source=None, where: str | None = "--time"):
    """
    `time` as a ``Usd.TimeCode``: None is the default time; a number must be finite.

    Raises
    ------
    InputError
      At `source`, `where` when `time` is not a finite number.
    """
    import math

    from pxr import Usd

    if time is None:
        return Usd.TimeCode.Default()
    if isinstance(time, Usd.TimeCode):
        return time
    try:
        t = float(time)
    except (TypeError, ValueError):
        raise InputError(source, where, f"time must be a number, got {time!r}") from None
    if not math.isfinite(t):
        raise InputError(source, where, f"time must be finite, got {time!r}")
    return Usd.TimeCode(t)


def resolve_time(stage, time=AUTO_TIME) -> float | None:
    """
    The one time rule of every command: the time code a command shows when given `time`.

    Parameters
    ----------
    stage : Usd.Stage
    time : float, None or "auto"
      A time code is kept; None is the default time (``Usd.TimeCode.Default()``);
      ``"auto"`` is the stage's startTimeCode when the stage authors a time range
      (``stage.HasAuthoredTimeCodeRange()``), else the default time -- so a stage
      whose geometry exists only as time samples is not shown empty, and one that authors no
      time range shows its default values (see :data:`TIME_RULE`).

    Returns
    -------
    time : float or None
      None for the default time.
    """
    if isinstance(time, str):
        if time != AUTO_TIME:
            raise InputError(None, None, f"time must be a number, None or 'auto', got {time!r}")
        if stage.HasAuthoredTimeCodeRange():
            return float(stage.GetStartTimeCode())
        return None
    return time
