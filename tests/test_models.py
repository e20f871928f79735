"""The sample models of the notes: each builds, validates with pxr.UsdValidation, and has its structure."""
import importlib.util
import json
from pathlib import Path

import jsonschema
import pytest

from hierusd.authoring.hierarchy import build_model

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "samples" / "models"
SAMPLES = ["robot_arm", "humanoid", "solar_system", "car", "tray", "hotel"]


def _validate(stage):
    from pxr import UsdValidation

    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    return [f"{e.GetType()}: {e.GetMessage()}" for e in ctx.Validate(stage)]


def _build_samples_module():
    spec = importlib.util.spec_from_file_location("build_samples", ROOT / "samples" / "build_samples.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_sample_is_listed():
    assert sorted(p.stem for p in MODELS.glob("*.json")) == sorted(SAMPLES)
    assert tuple(SAMPLES) == _build_samples_module().SAMPLES


@pytest.mark.parametrize("name", SAMPLES)
def test_sample_matches_the_json_schema(name):
    schema = json.loads((ROOT / "schemas" / "model.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.Draft202012Validator(schema).validate(json.loads((MODELS / f"{name}.json").read_text()))


@pytest.mark.parametrize("name", SAMPLES)
@pytest.mark.parametrize("instancing", [True, False], ids=["instanced", "copies"])
def test_sample_builds_and_validates(name, instancing, tmp_path):
    from pxr import Usd

    out = tmp_path / f"{name}.usda"
    build_model(MODELS / f"{name}.json", out, instancing=instancing)
    stage = Usd.Stage.Open(str(out))
    assert _validate(stage) == []
    keys = stage.GetRootLayer().pseudoRoot.ListInfoKeys()
    assert stage.GetDefaultPrim() and "upAxis" in keys and "metersPerUnit" in keys


def test_physics_variant_validates():
    assert _validate(build_model(MODELS / "robot_arm.json", physics=True)) == []
    assert _validate(build_model(MODELS / "car.json", physics=True)) == []


def test_animated_samples_author_time_metadata():
    for name, rng in (("solar_system", (0, 240)), ("car", (0, 96))):
        stage = build_model(MODELS / f"{name}.json")
        layer = stage.GetRootLayer()
        assert layer.HasStartTimeCode() and layer.HasEndTimeCode() and layer.HasTimeCodesPerSecond()
        assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (*rng, 24)


def test_structures():
    from hierusd.authoring.articulation import stage_dofs

    def count(stage, pred):
        from pxr import Usd

        return sum(1 for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()) if pred(p))

    arm = build_model(MODELS / "robot_arm.json")
    assert list(stage_dofs(arm)) == ["theta", "phi", "psi"]
    hum = build_model(MODELS / "humanoid.json")
    assert len(stage_dofs(hum)) == 11
    solar = build_model(MODELS / "solar_system.json")
    assert count(solar, lambda p: p.GetTypeName() == "Sphere") == 7
    car = build_model(MODELS / "car.json")
    assert count(car, lambda p: p.IsInstance()) == 4
    tray = build_model(MODELS / "tray.json")
    assert set(stage_dofs(tray)) == {"slide", "tilt"}
    hotel = build_model(MODELS / "hotel.json")
    assert count(hotel, lambda p: p.GetName() == "Bed") == 200
    assert count(hotel, lambda p: p.GetName() == "Table") == 200
    assert count(hotel, lambda p: p.GetName().startswith("Chair_") and p.GetTypeName() == "Xform") == 400


def test_tray_items_move_with_the_tray():
    import numpy as np
    from pxr import UsdGeom

    from hierusd.authoring.articulation import set_pose

    tray = build_model(MODELS / "tray.json")
    apple = tray.GetPrimAtPath("/Tray/Plate/Apple")
    before = np.array(UsdGeom.XformCache().GetLocalToWorldTransform(apple)).T
    set_pose(tray, {"slide": 2.0})
    after = np.array(UsdGeom.XformCache().GetLocalToWorldTransform(apple)).T
    np.testing.assert_allclose(after[:3, 3] - before[:3, 3], (2, 0, 0), atol=1e-12)


def test_build_samples_script(tmp_path):
    mod = _build_samples_module()
    paths = mod.build_samples(tmp_path)
    assert sorted(paths) == sorted(SAMPLES + ["hotel_copies", "sample_arm"])
    assert all(p.exists() for p in paths.values())
    assert paths["hotel_copies"].stat().st_size > 10 * paths["hotel"].stat().st_size


def test_posed_and_animated_outputs_still_validate(tmp_path, cli):
    from pxr import Usd

    src = tmp_path / "hum.usda"
    build_model(MODELS / "humanoid.json", src)
    assert cli("pose", src, "--set", "head1=30", "--set", "head2=-20", "-o", tmp_path / "p.usda")[0] == 0
    assert cli("animate", src, "--key", "0:torso=-90", "--key", "24:torso=90", "-o", tmp_path / "a.usda")[0] == 0
    for name in ("p.usda", "a.usda"):
        assert _validate(Usd.Stage.Open(str(tmp_path / name))) == []


def test_node_color_is_inherited_like_a_pushed_attribute():
    from pxr import UsdGeom

    hotel = build_model(MODELS / "hotel.json")
    back = hotel.GetPrimAtPath("/Hotel/Floor_4/Room_11/Chair_1/Back/Geom")
    assert back.IsInstanceProxy()
    assert not UsdGeom.PrimvarsAPI(back).GetPrimvar("displayColor").HasAuthoredValue()
    pv = UsdGeom.PrimvarsAPI(back).FindPrimvarWithInheritance("displayColor")
    assert pv.GetAttr().GetPrim().GetName() == "Chair_1"
    assert tuple(pv.Get()[0]) == pytest.approx((0.4, 0.25, 0.1))
    bed = UsdGeom.PrimvarsAPI(hotel.GetPrimAtPath("/Hotel/Floor_4/Room_11/Bed/Geom"))
    assert tuple(bed.FindPrimvarWithInheritance("displayColor").Get()[0]) == pytest.approx((0.9, 0.9, 1.0))
