"""
Validating any stage: every ``pxr.UsdValidation`` validator (``hierusd check``). L3.

``check_stage`` runs every validator the installed plugins provide; a validator whose
plugin cannot be loaded is reported apart from the stage's own errors.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..usd.stageio import stage_and_source


def _tf_text(exc) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    msg = lines[-1] if lines else str(exc)
    return msg.split(" : ", 1)[1].strip("'") if " : " in msg else msg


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

    stage, source = stage_and_source(stage_or_path)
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
