"""``hierusd check`` / ``check_stage``: pxr.UsdValidation findings with prim paths, exit codes, missing plugins."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import hierusd
from hierusd.inspection.check import CheckIssue, CheckReport

from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdValidation  # noqa: E402


def n_validators() -> int:
    return len(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())


@pytest.fixture
def clean(tmp_path):
    stage = hierusd.new_stage()
    UsdGeom.Cube.Define(stage, "/World/Box")
    path = tmp_path / "clean.usda"
    stage.GetRootLayer().Export(str(path))
    return path


@pytest.fixture
def broken(tmp_path):
    """No stage metadata, a gprim under a gprim, a material binding without MaterialBindingAPI."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    stage = Usd.Stage.Open(layer)
    UsdGeom.Xform.Define(stage, "/World")
    UsdGeom.Cube.Define(stage, "/World/Box")
    UsdGeom.Sphere.Define(stage, "/World/Box/Ball")
    UsdShade.Material.Define(stage, "/World/Mat")
    stage.GetPrimAtPath("/World/Box").CreateRelationship("material:binding").SetTargets(["/World/Mat"])
    path = tmp_path / "broken.usda"
    layer.Export(str(path))
    return path


def test_clean_stage(cli, clean):
    report = hierusd.check_stage(clean)
    assert report.ok and report.issues == () and report.unavailable == ()
    assert len(report.validators) == n_validators() > 0
    code, out, err = cli("check", clean)
    assert (code, err) == (0, "")
    assert out == f"{clean}: 0 error(s), 0 warning(s), {n_validators()} validators run\n"


def test_errors_name_prims_and_validators(cli, broken):
    report = hierusd.check_stage(broken)
    assert not report.ok
    got = {(i.name, i.validator, i.sites) for i in report.errors}
    assert ("InvalidNestedGprims", "usdGeomValidators:EncapsulationChecker", ("/World/Box/Ball",)) in got
    assert ("MissingMaterialBindingAPI", "usdShadeValidators:MaterialBindingApiAppliedValidator",
            ("/World/Box",)) in got
    names = {i.name for i in report.errors}
    assert {"MissingDefaultPrim", "MissingUpAxisMetadata", "MissingMetersPerUnitMetadata"} <= names
    code, out, err = cli("check", broken)
    assert (code, err) == (1, "")
    lines = out.splitlines()
    assert ("error: </World/Box/Ball>: InvalidNestedGprims: Gprim </World/Box/Ball> has an ancestor prim that "
            "is also a Gprim, which is not allowed. [usdGeomValidators:EncapsulationChecker]") in lines
    assert lines[-1] == f"{broken}: {len(report.errors)} error(s), 0 warning(s), {n_validators()} validators run"


def test_json(cli, broken):
    code, out, err = cli("check", broken, "--json")
    assert (code, err) == (1, "")
    doc = json.loads(out)
    assert doc["stage"] == str(broken) and doc["ok"] is False and doc["errors"] == len(doc["issues"])
    assert {"severity": "error", "name": "MissingMaterialBindingAPI",
            "validator": "usdShadeValidators:MaterialBindingApiAppliedValidator",
            "message": "Found material bindings but no MaterialBindingAPI applied on the prim </World/Box>.",
            "sites": ["/World/Box"]} in doc["issues"]
    assert doc["unavailable"] == []


def test_check_accepts_an_open_stage():
    stage = hierusd.new_stage()
    assert hierusd.check_stage(stage).ok
    bare = Usd.Stage.CreateInMemory()
    assert {i.name for i in hierusd.check_stage(bare).errors} == {
        "MissingDefaultPrim", "MissingUpAxisMetadata", "MissingMetersPerUnitMetadata"}


def test_report_text_orders_and_labels_severities():
    rep = CheckReport("s.usda", (CheckIssue("error", "E", "v:a", "bad.", ("/A",)),
                                 CheckIssue("warning", "W", "v:b", "hmm.", ("/A/B", "/A/C"))),
                      ("v:a", "v:b"), (("x:gone", "Failed to load plugin 'x'"),))
    assert rep.ok is False and len(rep.warnings) == 1
    assert rep.to_text() == ("error: </A>: E: bad. [v:a]\n"
                             "warning: </A/B>, </A/C>: W: hmm. [v:b]\n"
                             "not run: x:gone: plugin unavailable: Failed to load plugin 'x'\n"
                             "s.usda: 1 error(s), 1 warning(s), 2 validators run, 1 unavailable\n")


@pytest.mark.parametrize("make", ["missing", "junk"])
def test_bad_input_exit_2(cli, tmp_path, make):
    path = tmp_path / "in.usda"
    if make == "junk":
        path.write_text("not usda at all")
    code, out, err = cli("check", path)
    assert (code, out) == (2, "")
    assert err.startswith(f"hierusd check: error: {path}: ") and err.count("\n") == 1


PLUGINFO = """{
  "Plugins": [{
    "Info": {"Validators": {"keywords": ["FakeValidators"],
                            "FakeChecker": {"doc": "A validator whose library is missing."}}},
    "LibraryPath": "libfakeValidators.so", "Name": "fakeValidators", "Root": ".", "Type": "library"
  }]
}
"""


def test_missing_plugin_is_reported_apart(tmp_path, clean):
    """In a child process: the fake plugin would stay registered in this one."""
    plug = tmp_path / "fakeplug"
    plug.mkdir()
    (plug / "plugInfo.json").write_text(PLUGINFO)
    env = dict(os.environ, PXR_PLUGINPATH_NAME=str(plug))
    code = "from hierusd.cli.main import entry; entry()"
    p = subprocess.run([sys.executable, "-c", code, "check", str(clean), "--json"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr  # a check that could not run is not an error in the stage
    doc = json.loads(p.stdout)
    assert doc["ok"] is True and doc["issues"] == []
    (missing,) = doc["unavailable"]
    assert missing["validator"] == "fakeValidators:FakeChecker"
    assert missing["reason"].startswith("Failed to load plugin 'fakeValidators'")
    assert len(doc["validators"]) == n_validators()
    p = subprocess.run([sys.executable, "-c", code, "check", str(clean)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0
    lines = p.stdout.splitlines()
    assert lines[0].startswith("not run: fakeValidators:FakeChecker: plugin unavailable: Failed to load plugin")
    assert lines[1] == f"{clean}: 0 error(s), 0 warning(s), {n_validators()} validators run, 1 unavailable"


# ----------------------------------------------------------------------------- check as a CI gate
@pytest.fixture
def no_meters(tmp_path):
    """A stage that is fine but for its missing metersPerUnit."""
    path = tmp_path / "nompu.usda"
    path.write_text('#usda 1.0\n(\n    defaultPrim = "W"\n    upAxis = "Y"\n)\ndef Xform "W" {\n    def Cube "C" {}\n}\n')
    return path


def test_skip_missing_star_passes_a_stage_without_meters_per_unit(cli, no_meters):
    code, out, err = cli("check", no_meters)
    assert (code, err) == (1, "")
    assert "MissingMetersPerUnitMetadata" in out
    code, out, err = cli("check", "--skip", "Missing*", no_meters)
    assert (code, err) == (0, "")
    assert "MissingMetersPerUnitMetadata" not in out
    # the one finding left out, and the one validator whose short name is Missing* not run
    assert out == (f"{no_meters}: 0 error(s), 0 warning(s), {n_validators() - 1} validators run, 1 skipped, "
                   f"1 finding(s) left out\n")
    doc = json.loads(cli("check", "--skip", "Missing*", no_meters, "--json")[1])
    assert doc["skipped_validators"] == ["usdUtilsValidators:MissingReferenceValidator"]
    assert doc["suppressed"] == 1 and doc["ok"] is True


def test_only_runs_the_named_validators(cli, no_meters, broken):
    code, out, err = cli("check", "--only", "StageMetadataChecker", broken, "--json")
    doc = json.loads(out)
    assert code == 1 and doc["validators"] == ["usdGeomValidators:StageMetadataChecker",
                                               "usdValidation:StageMetadataChecker"]
    assert {i["name"] for i in doc["issues"]} == {"MissingDefaultPrim", "MissingUpAxisMetadata",
                                                   "MissingMetersPerUnitMetadata"}
    assert len(doc["skipped_validators"]) == n_validators() - 2
    # a pattern naming no validator chooses findings: every validator runs, one kind of finding is kept
    code, out, err = cli("check", "--only", "InvalidNestedGprims", broken, "--json")
    doc = json.loads(out)
    assert code == 1 and len(doc["validators"]) == n_validators()
    assert [i["name"] for i in doc["issues"]] == ["InvalidNestedGprims"] and doc["suppressed"] >= 4
    # comma lists and repeats add up; --skip wins over --only
    code, out, err = cli("check", "--only", "StageMetadataChecker,EncapsulationChecker", "--skip",
                         "usdGeomValidators:StageMetadataChecker", broken, "--json")
    doc = json.loads(out)
    assert doc["validators"] == ["usdGeomValidators:EncapsulationChecker", "usdValidation:StageMetadataChecker"]
    assert {i["name"] for i in doc["issues"]} == {"InvalidNestedGprims", "MissingDefaultPrim"}


def test_warn_only_reports_and_exits_0(cli, broken):
    code, out, err = cli("check", "--warn-only", broken)
    assert code == 0 and "error: </World/Box/Ball>: InvalidNestedGprims" in out
    assert err.startswith("hierusd check: warning: ") and err.endswith("validation error(s) reported, not failing "
                                                                      "(--warn-only)\n")
    assert json.loads(cli("check", "--warn-only", broken, "--json")[1])["warn_only"] is True


def test_list_validators_names_every_validator(cli):
    code, out, err = cli("check", "--list-validators", "--json")
    names = [v["name"] for v in json.loads(out)["validators"]]
    assert (code, err) == (0, "") and len(names) == n_validators() and names == sorted(names)
    assert "usdGeomValidators:StageMetadataChecker" in names
    code, out, err = cli("check", "--list-validators")
    assert out.splitlines()[0].split("\t")[0] == names[0]
    code, out, err = cli("check")
    assert (code, out) == (2, "") and "give the USD file to check" in err
