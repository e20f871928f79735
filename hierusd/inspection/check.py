"""
Flattening (optionally de-instancing) and validating any stage. L3.

``check_stage`` runs every ``pxr.UsdValidation`` validator the installed plugins
provide; a validator whose plugin cannot be loaded is reported apart from the
stage's own errors. ``flatten_stage`` writes ``Usd.Stage.Flatten()``, which keeps
scenegraph instancing, or with ``deinstance`` makes every instance an
independent copy first (a DCC's "make unique").
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._fs import atomic_path
from ._types import PathLike
from .errors import STRICT, HierusdError, InputError
from .stageio import check_usd_output
from .stagequery import _open


def _tf_text(exc) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    msg = lines[-1] if lines else str(exc)
    return msg.split(" : ", 1)[1].strip("'") if " : " in msg else msg


# ----------------------------------------------------------------------------- check
@dataclass(frozen=True)
class CheckIssue:
    """
    One finding of a validator.

    Attributes
    ----------
    severity : {"error", "warning", "info"}
    name : str
      The error's name, e.g. ``"MissingDefaultPrim"``.
    validator : str
      The validator that found it, e.g. ``"usdValidation:StageMetadataChecker"``.
    message : str
    sites : tuple of str
      Prim or property paths (``"/World/arm"``), or layer identifiers where the
      issue is about a layer; ``"/"`` for the stage as a whole.
    """

    severity: str
    name: str
    validator: str
    message: str
    sites: tuple

    def to_dict(self) -> dict:
        return {"severity": self.severity, "name": self.name, "validator": self.validator,
                "message": self.message, "sites": list(self.sites)}


@dataclass(frozen=True)
class CheckReport:
    """
    What ``check_stage`` found.

    Attributes
    ----------
    source : str
      The stage's root layer (or the path given).
    issues : tuple of CheckIssue
      Errors first, then warnings, then infos; each group in validator order.
    validators : tuple of str
      Names of the validators that ran.
    unavailable : tuple of (str, str)
      ``(validator, reason)`` for validators whose plugin could not be loaded:
      not errors in the stage, but checks that did not run.
    """

    source: str
    issues: tuple
    validators: tuple
    unavailable: tuple = ()

    @property
    def errors(self) -> tuple:
        return tuple(i for i in self.issues if i.severity == "error")

    @property
    def warnings(self) -> tuple:
        return tuple(i for i in self.issues if i.severity == "warning")

    @property
    def ok(self) -> bool:
        """No validation errors (warnings and unavailable validators allowed)."""
        return not self.errors

    def to_dict(self) -> dict:
        return {"stage": self.source, "ok": self.ok, "errors": len(self.errors), "warnings": len(self.warnings),
                "issues": [i.to_dict() for i in self.issues], "validators": list(self.validators),
                "unavailable": [{"validator": v, "reason": r} for v, r in self.unavailable]}

    def to_text(self) -> str:
        lines = []
        for i in self.issues:
            where = ", ".join(self.sites_text(i)) or "/"
            lines.append(f"{i.severity}: {where}: {i.name}: {i.message} [{i.validator}]")
        for v, r in self.unavailable:
            lines.append(f"not run: {v}: plugin unavailable: {r}")
        lines.append(f"{self.source}: {len(self.errors)} error(s), {len(self.warnings)} warning(s), "
                     f"{len(self.validators)} validators run"
                     + (f", {len(self.unavailable)} unavailable" if self.unavailable else ""))
        return "\n".join(lines) + "\n"

    @staticmethod
    def sites_text(issue) -> list:
        return [f"<{s}>" if s.startswith("/") else s for s in issue.sites]


_SEVERITY = {"Error": "error", "Warn": "warning", "Info": "info"}


def _load_validators():
    """(validators, unavailable): every validator that loads, and (name, reason) for those that do not."""
    from pxr import Tf, UsdValidation

    reg = UsdValidation.ValidationRegistry()
    try:
        return list(reg.GetOrLoadAllValidators()), []
    except Tf.ErrorException:
        pass  # some plugin failed to load: go one by one to tell which
    loaded, missing = [], []
    for md in reg.GetAllValidatorMetadata():
        if md.isSuite:
            continue
        try:
            v = reg.GetOrLoadValidatorByName(md.name)
        except Tf.ErrorException as exc:
            missing.append((md.name, _tf_text(exc)))
            continue
        if v is None:
            missing.append((md.name, "plugin registers no such validator"))
        else:
            loaded.append(v)
    return loaded, missing


def _site_text(site) -> str:
    if site.IsProperty():
        return str(site.GetPropertyPath() if hasattr(site, "GetPropertyPath") else site.GetProperty().GetPath())
    if site.IsPrim():
        return str(site.GetPrim().GetPath())
    layer = site.GetLayer()
    if layer:
        return layer.identifier
    return "/"


def check_stage(stage_or_path) -> CheckReport:
    """
    Run every ``pxr.UsdValidation`` validator on a stage.

    ``ValidationContext(ValidationRegistry().GetOrLoadAllValidators()).Validate(stage)``;
    if some plugin cannot be loaded, the validators that can be are run and the
    others are listed in ``unavailable``.

    Parameters
    ----------
    stage_or_path : Usd.Stage or path

    Returns
    -------
    CheckReport
      ``report.ok`` is False when there is at least one validation error.
    """
    from pxr import UsdValidation

    stage, source = _open(stage_or_path)
    validators, missing = _load_validators()
    found = UsdValidation.ValidationContext(validators).Validate(stage)
    issues = []
    for e in found:
        if e.HasNoError():
            continue
        sev = _SEVERITY.get(str(e.GetType()).rsplit(".", 1)[-1], "error")
        v = e.GetValidator()
        vname = v.GetMetadata().name if v else e.GetIdentifier().rsplit(".", 1)[0]
        sites = tuple(_site_text(s) for s in e.GetSites())
        issues.append(CheckIssue(sev, e.GetName(), vname, e.GetMessage(), sites))
    rank = {"error": 0, "warning": 1, "info": 2}
    issues.sort(key=lambda i: rank[i.severity])  # stable: keeps validator order within a group
    names = tuple(sorted(v.GetMetadata().name for v in validators))
    return CheckReport(source, tuple(issues), names, tuple(sorted(missing)))


# ----------------------------------------------------------------------------- flatten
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
    from pxr import Sdf, Usd, UsdUtils

    out = check_usd_output(out)
    original, source = _open(src)
    _check_not_an_input(original, out)
    stage, made = _deinstanced(original) if deinstance else (original, 0)
    flat = stage.Flatten()
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".usdz":
            layer = Sdf.Layer.CreateAnonymous(".usdc")
            layer.TransferContent(flat)
            tmp_usdc = tmp.with_suffix(".usdc")
            try:
                if not layer.Export(str(tmp_usdc)) or not UsdUtils.CreateNewUsdzPackage(str(tmp_usdc), str(tmp)):
                    raise OSError(f"cannot write {out}")
            finally:
                tmp_usdc.unlink(missing_ok=True)
        elif not flat.Export(str(tmp)):
            raise OSError(f"cannot write {out}")
        result = Usd.Stage.Open(str(tmp))
        prims = sum(1 for _ in Usd.PrimRange.Stage(result, Usd.TraverseInstanceProxies()))
        n_inst = sum(1 for p in Usd.PrimRange.Stage(result, Usd.TraverseInstanceProxies()) if p.IsInstance())
        if deinstance:
            if result.GetPrototypes() or n_inst:
                raise HierusdError(f"{out}: de-instancing left {n_inst} instances")
            if STRICT:
                _assert_same_worlds(original, result, source)
        del result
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
