"""Stage -> table -> stage reproduces every world transform (UsdGeom.XformCache, 1e-9); hypothesis drives it."""
import io
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hierusd import convert_table, format_table, stage_symbols, stage_to_table
from hierusd.errors import InputError


def _worlds(path):
    """name -> world matrix of every row prim (a wrapper's Clone counts as its row), from USD itself."""
    from pxr import Usd, UsdGeom

    from hierusd.usd.gf import from_gf

    stage = Usd.Stage.Open(str(path))
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    out = {}
    for p in stage.Traverse():  # stops at instances: their roots are the rows
        if p.GetPath().pathString.startswith("/Symbols") or p.GetName() == "Clone":
            continue
        if p.HasAuthoredReferences() or p.GetCustomDataByKey("hierusd") is not None:
            out[p.GetName()] = from_gf(cache.GetLocalToWorldTransform(p))
    return out


def _assert_valid(path):
    from pxr import Usd, UsdValidation

    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    assert [e.GetMessage() for e in ctx.Validate(Usd.Stage.Open(str(path)))] == []


finite = dict(allow_nan=False, allow_infinity=False)
scale = st.one_of(st.floats(0.2, 3, **finite), st.floats(-3, -0.2, **finite))
angle = st.floats(-400, 400, **finite)
offset = st.floats(-100, 100, **finite)


@st.composite
def tables(draw):
    n = draw(st.integers(1, 8))
    rows, depth = [], {}
    for i in range(n):
        name = f"r{i}"
        candidates = [f"r{j}" for j in range(i) if depth[f"r{j}"] < 3]
        parent = draw(st.one_of(st.none(), st.sampled_from(candidates))) if candidates else None
        depth[name] = 0 if parent is None else depth[parent] + 1
        row = {"symbol": draw(st.sampled_from(["box", "sphere", "1"])), "name": name,
               "mode": draw(st.sampled_from(["copy", "instance", "reference"]))}
        for k in ("sx", "sy", "sz"):
            row[k] = draw(scale)
        for k in ("ux", "uy", "uz"):
            row[k] = draw(st.one_of(angle, st.sampled_from([90.0, -90.0, 180.0, 0.0])))
        for k in ("dx", "dy", "dz"):
            row[k] = draw(offset)
        if parent:
            row["parent"] = parent
        rows.append(row)
    arrays = []
    if draw(st.booleans()):
        arrays.append({"symbol": "sphere", "type": draw(st.sampled_from(["linear", "radial"])), "name": "arr",
                       "count": draw(st.integers(1, 5)), "rotate": [draw(angle), draw(angle), 0],
                       "as": draw(st.sampled_from(["copy", "instance", "reference"])),
                       "ux": draw(angle), "sx": draw(scale)})
    return {"symbols": {"1": {"kind": "cylinder", "params": {"radius": 0.5}, "color": [0.5, 0.5, 0.5]}},
            "instances": rows, "arrays": arrays}


def _row(name, parent=None, **kw):
    row = dict({"symbol": "box", "name": name, "mode": "copy", "sx": 1.0, "sy": 1.0, "sz": 1.0,
                "ux": 0.0, "uy": 0.0, "uz": 0.0, "dx": 0.0, "dy": 0.0, "dz": 0.0}, **kw)
    return dict(row, parent=parent) if parent else row


# found by hypothesis: the table's angles were snapped to 9 decimals up to 1e-12 relative (-178.5337108338614
# -> -178.533710834), which the 46-unit offset under two scales of 3 turned into 1.0e-9 of world error
GIMBAL_LEVER = {"symbols": {}, "arrays": [], "instances": [
    _row("r1", sy=3.0), _row("r3", "r1", sz=3.0, uy=91.0, uz=1.4662891661386084), _row("r6", "r3", dz=46.0)]}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=tables())
@example(doc=GIMBAL_LEVER)
def test_round_trip_reproduces_world_transforms(tmp_path, doc):
    import tempfile
    from pathlib import Path

    # a fresh folder per example: USD's layer registry would hand back a still-loaded layer of the same path
    tmp_path = Path(tempfile.mkdtemp(dir=tmp_path))
    a, b, c = tmp_path / "a.usda", tmp_path / "b.usdc", tmp_path / "c.usda"
    convert_table(doc, a)
    _assert_valid(a)
    rows = stage_to_table(a)
    assert len(rows) == len(doc["instances"]) + sum(x["count"] for x in doc["arrays"])
    # via the JSON document (symbols included) and via CSV text with the symbols given again
    convert_table(json.loads(format_table(rows, "json", symbols=stage_symbols(a))), b)
    (tmp_path / "t.csv").write_text(format_table(rows, "csv"))
    (tmp_path / "s.json").write_text(json.dumps({"symbols": doc["symbols"]}))
    convert_table(tmp_path / "t.csv", c, symbols=tmp_path / "s.json")
    wa, wb, wc = _worlds(a), _worlds(b), _worlds(c)
    assert set(wa) == set(wb) == set(wc) == {r["name"] for r in rows}
    for name in wa:
        np.testing.assert_allclose(wb[name], wa[name], rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(wc[name], wa[name], rtol=0, atol=1e-9, err_msg=name)
    modes = {r["name"]: r["mode"] for r in rows}
    for r in doc["instances"]:
        assert modes[r["name"]] == r["mode"]
        assert next(x for x in rows if x["name"] == r["name"]).get("parent") == r.get("parent")


def test_sample_round_trip_through_the_cli(cli, samples, tmp_path):
    a = tmp_path / "tray.usda"
    assert cli("convert", samples / "tables" / "tray.csv", "--symbols", samples / "tables" / "symbols.csv",
               "-o", a)[0] == 0
    code, so, se = cli("table", a)
    assert code == 0 and se == ""
    assert so.splitlines()[:3] == [
        "name,symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz,mode,parent,color",
        "tray,1,1.0,1.0,1.0,0.0,0.0,0.0,0.0,0.0,0.0,copy,,",
        "cup,2,1.0,1.0,1.0,0.0,0.0,0.0,-1.2,0.2,0.6,instance,tray,",
    ]
    assert so.splitlines()[3] == "cup2,2,1.0,1.0,1.0,0.0,45.0,0.0,1.2,0.2,0.6,instance,tray,0.9 0.2 0.2"
    code, so, se = cli("table", a, "-o", tmp_path / "t.csv")
    assert (code, so, se) == (0, "", f"wrote {tmp_path / 't.csv'}: 5 rows\n")
    code, so, _ = cli("table", a, "--json")
    doc = json.loads(so)
    assert set(doc) == {"symbols", "instances"} and doc["symbols"]["2"]["kind"] == "cylinder"
    assert cli("table", a, "-o", tmp_path / "t.json", "-q")[0] == 0
    for table, extra in ((tmp_path / "t.csv", ["--symbols", samples / "tables" / "symbols.csv"]),
                         (tmp_path / "t.json", [])):
        b = tmp_path / (table.stem + table.suffix[1:] + ".usda")
        assert cli("convert", table, "-o", b, *extra)[0] == 0
        wa, wb = _worlds(a), _worlds(b)
        assert set(wa) == set(wb) and len(wa) == 5
        for k in wa:
            np.testing.assert_allclose(wb[k], wa[k], atol=1e-9)


def test_pointinstancer_points_become_rows(samples, tmp_path):
    from pxr import Usd, UsdGeom

    from hierusd.usd.gf import from_gf, from_gf_array

    a = tmp_path / "solar.usda"
    convert_table(samples / "tables" / "solar.json", a)
    rows = stage_to_table(a)
    belt = [r for r in rows if r["name"].startswith("belt_")]
    assert len(belt) == 2000
    b = tmp_path / "back.usda"
    convert_table(json.loads(format_table(rows, "json", symbols=stage_symbols(a))), b)
    _assert_valid(b)
    stage = Usd.Stage.Open(str(a))
    pi = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/belt"))
    want = from_gf_array(pi.ComputeInstanceTransformsAtTime(Usd.TimeCode.Default(), Usd.TimeCode.Default()))
    back = Usd.Stage.Open(str(b))
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    got = np.array([from_gf(cache.GetLocalToWorldTransform(back.GetPrimAtPath(f"/World/belt_{i}")))
                    for i in range(2000)])
    # USD's instance transforms from float32 quaternions are orthogonal only to ~1e-7
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_shear_is_an_error_naming_the_prim(tmp_path):
    from pxr import Gf, Sdf, Usd, UsdGeom

    path = tmp_path / "shear.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/World").AddScaleOp().Set(Gf.Vec3f(1, 3, 1))
    UsdGeom.Xform.Define(stage, "/World/g").AddRotateZOp().Set(30.0)
    UsdGeom.Xform.Define(stage, "/Symbols/box")
    stage.GetPrimAtPath("/Symbols").SetSpecifier(Sdf.SpecifierClass)
    p = UsdGeom.Xform.Define(stage, "/World/g/thing").GetPrim()
    p.GetReferences().AddInternalReference("/Symbols/box")
    stage.GetRootLayer().Save()
    with pytest.raises(InputError) as exc:
        stage_to_table(path)
    assert str(exc.value).startswith(f"{path}:</World/g/thing>: matrix has shear (columns not orthogonal, error ")
    assert str(exc.value).endswith("T·R·S cannot express it; a table row (T·R·S) cannot express this transform")


def test_table_cli_errors(cli, tmp_path, samples):
    from pxr import Gf, Sdf, Usd, UsdGeom

    path = tmp_path / "shear.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/World").AddScaleOp().Set(Gf.Vec3f(1, 3, 1))
    UsdGeom.Xform.Define(stage, "/World/g").AddRotateZOp().Set(30.0)
    UsdGeom.Xform.Define(stage, "/Symbols/box")
    stage.GetPrimAtPath("/Symbols").SetSpecifier(Sdf.SpecifierClass)
    UsdGeom.Xform.Define(stage, "/World/g/thing").GetPrim().GetReferences().AddInternalReference("/Symbols/box")
    stage.GetRootLayer().Save()
    code, so, se = cli("table", path, "-o", tmp_path / "t.csv")
    assert (code, so) == (2, "") and not (tmp_path / "t.csv").exists()
    assert se.startswith(f"hierusd table: error: {path}:</World/g/thing>: matrix has shear") and se.count("\n") == 1
    assert cli("table", path, "-o", tmp_path / "t.txt") == \
        (2, "", f"hierusd table: error: {tmp_path / 't.txt'}: table output must end in .csv or .json\n")
    assert cli("table", tmp_path / "none.usda") == (2, "", f"hierusd table: error: {tmp_path / 'none.usda'}: no such file\n")


def test_foreign_stage_groups_fold_into_rows(tmp_path):
    """Prims between rows (plain Xforms) are folded into the row transforms."""
    from pxr import Gf, Sdf, Usd, UsdGeom

    path = tmp_path / "foreign.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/World/g").AddTranslateOp().Set(Gf.Vec3d(5, 0, 0))
    UsdGeom.Xform.Define(stage, "/Symbols/box")
    stage.GetPrimAtPath("/Symbols").SetSpecifier(Sdf.SpecifierClass)
    x = UsdGeom.Xform.Define(stage, "/World/g/a")
    x.AddRotateYOp().Set(90.0)
    x.GetPrim().GetReferences().AddInternalReference("/Symbols/box")
    stage.GetRootLayer().Save()
    rows = stage_to_table(path)
    assert [(r["name"], r["symbol"], r["mode"], r["dx"], r["uy"]) for r in rows] == [("a", "box", "reference", 5.0, 90.0)]
