"""
Validating any stage: every ``pxr.UsdValidation`` validator (``hierusd check``). L3.

``check_stage`` runs every validator the installed plugins provide; a validator whose
plugin cannot be loaded is reported apart from the stage's own errors. ``only`` and
``skip`` choose validators and findings by glob (:func:`selects`), so that a CI gate can
leave out what a repository does not follow (``--skip 'Missing*'``).
"""
from __future__ import annotations

import fnmatch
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
    skipped : tuple of str
      Validators left out by ``only`` / ``skip``.
    suppressed : int
      Findings of the validators that ran, left out by ``only`` / ``skip`` (by their name).
    """

    source: str
    issues: tuple
    validators: tuple
    unavailable: tuple = ()
    skipped: tuple = ()
    suppressed: int = 0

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
                "skipped_validators": list(self.skipped), "suppressed": self.suppressed,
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
                     + (f", {len(self.skipped)} skipped" if self.skipped else "")
                     + (f", {self.suppressed} finding(s) left out" if self.suppressed else "")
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


def _short(name: str) -> str:
    return name.rsplit(":", 1)[-1]


def selects(patterns, *names: str) -> bool:
    """
    Whether a glob of `patterns` matches one of `names` (case-sensitive, ``fnmatch``).

    A validator is named both in full (``usdValidation:StageMetadataChecker``) and without its
    plugin (``StageMetadataChecker``); a finding by its name (``MissingDefaultPrim``) and by
    its validator's two names.
    """
    return any(fnmatch.fnmatchcase(n, p) for p in patterns for n in names if n)


def list_validators() -> list[dict]:
    """``{"name", "doc", "keywords"}`` of every validator the installed plugins provide, by name."""
    from pxr import UsdValidation

    out = []
    for md in UsdValidation.ValidationRegistry().GetAllValidatorMetadata():
        if md.isSuite:
            continue
        out.append({"name": md.name, "doc": " ".join(str(md.doc).split()),
                    "keywords": sorted(str(k) for k in md.GetKeywords())})
    return sorted(out, key=lambda d: d["name"])


def check_stage(stage_or_path, *, only=(), skip=()) -> CheckReport:
    """
    Run every ``pxr.UsdValidation`` validator on a stage (or those `only` and `skip` choose).

    ``ValidationContext(ValidationRegistry().GetOrLoadAllValidators()).Validate(stage)``;
    if some plugin cannot be loaded, the validators that can be are run and the
    others are listed in ``unavailable``.

    Parameters
    ----------
    stage_or_path : Usd.Stage or path
    only : sequence of str
      Globs (see :func:`selects`). A validator runs when its name matches one; a pattern that
      matches no validator's name is about findings: then every validator runs and only the
      findings whose name (``MissingDefaultPrim``) or validator matches a pattern are kept.
    skip : sequence of str
      Globs: validators whose name matches do not run; findings whose name or validator
      matches are left out (``"Missing*"`` leaves out MissingDefaultPrim,
      MissingMetersPerUnitMetadata, MissingUpAxisMetadata, ...).

    Returns
    -------
    CheckReport
      ``report.ok`` is False when there is at least one validation error.
    """
    from pxr import UsdValidation

    only, skip = tuple(only), tuple(skip)
    stage, source = stage_and_source(stage_or_path)
    validators, missing = _load_validators()
    everyone = [v.GetMetadata().name for v in validators]
    by_name = [p for p in only if any(selects([p], n, _short(n)) for n in everyone)]
    all_if_findings = len(by_name) < len(only)  # some --only pattern is about findings

    def runs(name: str) -> bool:
        if selects(skip, name, _short(name)):
            return False
        return not only or all_if_findings or selects(by_name, name, _short(name))

    chosen = [v for v in validators if runs(v.GetMetadata().name)]
    skipped = tuple(sorted(n for n in everyone if not runs(n)))
    found = UsdValidation.ValidationContext(chosen).Validate(stage) if chosen else []
    issues, suppressed = [], 0
    for e in found:
        if e.HasNoError():
            continue
        sev = _SEVERITY.get(str(e.GetType()).rsplit(".", 1)[-1], "error")
        v = e.GetValidator()
        vname = v.GetMetadata().name if v else e.GetIdentifier().rsplit(".", 1)[0]
        names = (e.GetName(), vname, _short(vname))
        if selects(skip, *names) or (only and not selects(only, *names)):
            suppressed += 1
            continue
        sites = tuple(_site_text(s) for s in e.GetSites())
        issues.append(CheckIssue(sev, e.GetName(), vname, e.GetMessage(), sites))
    rank = {"error": 0, "warning": 1, "info": 2}
    issues.sort(key=lambda i: rank[i.severity])  # stable: keeps validator order within a group
    names = tuple(sorted(v.GetMetadata().name for v in chosen))
    return CheckReport(source, tuple(issues), names, tuple(sorted(missing)), skipped, suppressed)
