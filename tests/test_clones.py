"""Copy, instance, reference: edit propagation demonstrated on the composed stage."""
import numpy as np
import pytest

from hierusd import convert_table

DOC = {
    "symbols": {"ball": {"kind": "sphere", "params": {"radius": 1.0}, "color": [0.1, 0.2, 0.3]}},
    "instances": [
        {"symbol": "ball", "name": "inst_a", "mode": "instance", "dx": 0},
        {"symbol": "ball", "name": "inst_b", "mode": "instance", "dx": 3},
        {"symbol": "ball", "name": "ref_a", "mode": "reference", "dx": 6},
        {"symbol": "ball", "name": "copy_a", "mode": "copy", "dx": 9},
    ],
}


@pytest.fixture
def stage(tmp_path):
    from pxr import Usd

    out = tmp_path / "clones.usda"
    report = convert_table(DOC, out)
    assert report["instances"] == 2 and report["references"] == 1 and report["copies"] == 1
    return Usd.Stage.Open(str(out))


def _gprim(stage, root):
    """The clone's Sphere (through instance proxies)."""
    from pxr import Usd, UsdGeom

    prim = stage.GetPrimAtPath(root)
    for p in Usd.PrimRange(prim, Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)):
        if p.IsA(UsdGeom.Sphere):
            return p
    raise AssertionError(f"no Sphere under {root}")


def _radius(stage, root):
    from pxr import UsdGeom

    return UsdGeom.Sphere(_gprim(stage, root)).GetRadiusAttr().Get()


def _color(stage, root):
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(_gprim(stage, root)).FindPrimvarWithInheritance("displayColor")
    return tuple(round(float(x), 5) for x in pv.Get()[0])


CLONES = ["/World/inst_a", "/World/inst_b", "/World/ref_a", "/World/copy_a"]


def test_structure(stage):
    from pxr import Sdf, UsdValidation

    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    assert [e.GetMessage() for e in ctx.Validate(stage)] == []

    sym = stage.GetPrimAtPath("/Symbols/ball")
    assert sym.GetSpecifier() == Sdf.SpecifierClass and sym.IsAbstract()
    assert stage.GetPrimAtPath("/Symbols").GetSpecifier() == Sdf.SpecifierClass
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    a, b, r, c = (stage.GetPrimAtPath(p) for p in CLONES)
    assert a.IsInstance() and b.IsInstance() and not r.IsInstance() and not c.IsInstance()
    assert a.GetPrototype() == b.GetPrototype()
    assert len(stage.GetPrototypes()) == 1
    assert not c.HasAuthoredReferences() and r.HasAuthoredReferences()


def test_symbol_edit_reaches_instances_and_references_not_copies(stage):
    from pxr import Gf, UsdGeom

    assert [_radius(stage, p) for p in CLONES] == [1.0] * 4
    assert {_color(stage, p) for p in CLONES} == {(0.1, 0.2, 0.3)}
    sym_geom = _gprim(stage, "/Symbols/ball")
    UsdGeom.Sphere(sym_geom).GetRadiusAttr().Set(2.5)
    UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Symbols/ball")).GetPrimvar("displayColor").Set([Gf.Vec3f(1, 0, 0)])
    assert [_radius(stage, p) for p in CLONES] == [2.5, 2.5, 2.5, 1.0]
    assert [_color(stage, p) for p in CLONES] == [(1, 0, 0)] * 3 + [(0.1, 0.2, 0.3)]


def test_copy_edit_does_not_touch_the_symbol(stage):
    from pxr import UsdGeom

    UsdGeom.Sphere(_gprim(stage, "/World/copy_a")).GetRadiusAttr().Set(7.0)
    assert [_radius(stage, p) for p in CLONES] == [1.0, 1.0, 1.0, 7.0]
    assert _radius(stage, "/Symbols/ball") == 1.0


def test_reference_carries_local_override_instance_cannot(stage):
    from pxr import UsdGeom

    ref_geom = _gprim(stage, "/World/ref_a")
    assert not ref_geom.IsInstanceProxy()
    UsdGeom.Sphere(ref_geom).GetRadiusAttr().Set(0.25)  # local opinion, stronger than the reference
    UsdGeom.Sphere(_gprim(stage, "/Symbols/ball")).GetRadiusAttr().Set(3.0)
    assert [_radius(stage, p) for p in CLONES] == [3.0, 3.0, 0.25, 1.0]
    inst_geom = _gprim(stage, "/World/inst_a")
    assert inst_geom.IsInstanceProxy()  # not editable: USD refuses local opinions on instance proxies
    with pytest.raises(Exception):
        UsdGeom.Sphere(inst_geom).GetRadiusAttr().Set(9.0)
    assert _radius(stage, "/World/inst_a") == 3.0


def test_row_color_overrides_on_every_mode(tmp_path):
    from pxr import Usd

    doc = {"symbols": DOC["symbols"], "instances": [dict(r, color="#ff0000") for r in DOC["instances"]]}
    out = tmp_path / "c.usda"
    convert_table(doc, out)
    stage = Usd.Stage.Open(str(out))
    assert [_color(stage, p) for p in CLONES] == [(1, 0, 0)] * 4
    assert len(stage.GetPrototypes()) == 1  # a colour on the instance root keeps the prototype shared


def test_instance_transforms_are_per_instance(stage):
    from pxr import Usd, UsdGeom

    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    xs = [cache.GetLocalToWorldTransform(_gprim(stage, p)).ExtractTranslation()[0] for p in CLONES]
    np.testing.assert_allclose(xs, [0, 3, 6, 9])
