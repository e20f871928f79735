"""
Flattening any stage into one layer, optionally de-instanced (``hierusd flatten``). L3.

``flatten_stage`` writes ``Usd.Stage.Flatten()``, which keeps scenegraph instancing, or
with ``deinstance`` makes every instance an independent copy first (a DCC's "make unique").
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._types import PathLike
from ..errors import STRICT, HierusdError, InputError
from ..usd.stageio import check_usd_output, export_layer, relative_asset_paths, stage_and_source


@dataclass(frozen=True)
class FlattenReport:
    """
    What ``flatten_stage`` wrote.

    Attributes
    ----------
    path : Path
      The output file.
    prims : int
      Prims on the written stage (instance proxies included).
    instances : int
      Instances on the written stage (0 with `deinstance`).
    made_unique : int
      Instances turned into independent copies (nested ones counted once per copy; instances inside
      abstract ``class`` prims are switched off too but not counted).
    """

    path: Path
    prims: int
    instances: int
    made_unique: int


def _deinstanced(stage):
    """A new stage on the same root layer whose session layer switches every instance off, nested ones too."""
    from pxr import Sdf, Usd

    session = Sdf.Layer.CreateAnonymous(".usda")
    if stage.GetSessionLayer():
        session.TransferContent(stage.GetSessionLayer())
    work = Usd.Stage.Open(stage.GetRootLayer(), session, stage.GetPathResolverContext(), Usd.Stage.LoadAll)
    work.SetEditTarget(Usd.EditTarget(session))
    made = 0
    for _ in range(64):  # nesting depth; each pass exposes the next level
        instances = [p for p in work.Traverse(Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate))
                     if p.IsInstance()]
        if not instances:
            break
        made += sum(1 for p in instances if not p.IsAbstract())  # those in class prims are switched off too
        instances = [p.GetPath() for p in instances]
        with Sdf.ChangeBlock():
            for path in instances:
                spec = Sdf.CreatePrimInLayer(session, path)
                spec.SetInfo("instanceable", False)
    return work, made


def _check_not_an_input(stage, out: Path) -> None:
    """InputError when `out` is one of the stage's own layers (writing it would destroy an input)."""
    if not out.exists():
        return
    for layer in stage.GetUsedLayers():
        real = layer.realPath
        if real and os.path.exists(real) and os.path.samefile(real, out):
            what = "the stage itself" if layer == stage.GetRootLayer() else "a layer the stage uses"
            raise InputError(out, None, f"is {what}; flattening onto it would destroy an input "
                                        "(give another -o)")


def flatten_stage(src, out: PathLike, *, deinstance: bool = False) -> FlattenReport:
    """
    Write the composed stage as one layer: ``Usd.Stage.Flatten``.

    Parameters
    ----------
    src : Usd.Stage or path
      The stage (not modified) or a USD file.
    out : path
      Output; the format follows the extension (.usda, .usdc, .usd, .usdz).
      Written atomically.
    deinstance : bool
      Make every scenegraph instance an independent copy first: the result has
      no instanceable prims and each former instance has its own specs.
      PointInstancers are left as they are.

    Returns
    -------
    FlattenReport

    Raises
    ------
    InputError
      Unreadable input or an output name without a USD extension.
    """
    from pxr import Usd

    out = check_usd_output(out)
    original, source = stage_and_source(src)
    _check_not_an_input(original, out)
    stage, made = _deinstanced(original) if deinstance else (original, 0)
    flat = stage.Flatten()  # its asset paths are absolute: written relative to the output's folder
    if out.suffix.lower() != ".usdz":
        relative_asset_paths(flat, out.resolve().parent)
    result = Usd.Stage.Open(flat)  # what the file will hold, checked before it is written
    prims = sum(1 for _ in Usd.PrimRange.Stage(result, Usd.TraverseInstanceProxies()))
    n_inst = sum(1 for p in Usd.PrimRange.Stage(result, Usd.TraverseInstanceProxies()) if p.IsInstance())
    if deinstance:
        if result.GetPrototypes() or n_inst:
            raise HierusdError(f"{out}: de-instancing left {n_inst} instances")
        if STRICT:
            _assert_same_worlds(original, result, source)
    del result
    export_layer(flat, out)
    return FlattenReport(out, prims, n_inst, made)


def _assert_same_worlds(a, b, source) -> None:
    from pxr import Usd, UsdGeom

    ca, cb = UsdGeom.XformCache(), UsdGeom.XformCache()
    for p in Usd.PrimRange.Stage(a, Usd.TraverseInstanceProxies()):
        q = b.GetPrimAtPath(p.GetPath())
        if not q:
            raise AssertionError(f"{source}: {p.GetPath()} missing after de-instancing")
        ma = np.array(ca.GetLocalToWorldTransform(p))
        mb = np.array(cb.GetLocalToWorldTransform(q))
        if np.abs(ma - mb).max() > 1e-9 * max(1.0, np.abs(ma).max()):
            raise AssertionError(f"{source}: world transform of {p.GetPath()} changed by de-instancing")
