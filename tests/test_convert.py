"""convert_table / `hierusd convert`: structure, metadata, validation, CLI, and every rejected input."""
import json

import numpy as np
import pytest

from hierusd import convert_table, read_table
from hierusd.errors import InputError

H = "symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz"
ORDER = ["xformOp:translate", "xformOp:rotateXYZ", "xformOp:scale"]


def _validate(path):
    from pxr import Usd, UsdValidation

    stage = Usd.Stage.Open(str(path))
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    errors = [e for e in ctx.Validate(stage) if e.GetType() == UsdValidation.ValidationErrorType.Error]
    assert errors == [], [e.GetMessage() for e in errors]
    return stage


def test_tray_sample_structure_and_world_transforms(samples, tmp_path):
    from pxr import Sdf, Usd, UsdGeom

    out = tmp_path / "tray.usda"
    rep = convert_table(samples / "tables" / "tray.csv", out, symbols=samples / "tables" / "symbols.csv")
    assert (rep["prims"], rep["instances"], rep["references"], rep["copies"], rep["prototypes"]) == (6, 3, 1, 1, 2)
    stage = _validate(out)
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    assert len(stage.GetPrototypes()) == rep["prototypes"]
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    from hierusd.geometry import xforms
    from hierusd.usd.gf import from_gf

    # cup2 sits on the tray (parent), rotated 45 about Y: world = tray · T·R·S
    cup2 = stage.GetPrimAtPath("/World/tray/cup2")
    assert list(UsdGeom.Xformable(cup2).GetXformOpOrderAttr().Get()) == ORDER
    want = xforms.trs((1.2, 0.2, 0.6), (0, 45, 0), (1, 1, 1))
    np.testing.assert_allclose(from_gf(cache.GetLocalToWorldTransform(cup2)), want, atol=1e-12)
    ring = stage.GetPrimAtPath("/World/ring")
    np.testing.assert_allclose(from_gf(cache.GetLocalToWorldTransform(ring)),
                               xforms.trs((0, 1.5, 0), (90, 0, 0), 1), atol=1e-12)
    # a row with children holds its symbol as Clone; the tray is a copy (no reference arc)
    assert stage.GetPrimAtPath("/World/tray/Clone").IsValid()
    assert not stage.GetPrimAtPath("/World/tray/Clone").HasAuthoredReferences()


def test_every_row_prim_has_exact_op_order(tmp_path):
    from pxr import Usd, UsdGeom

    rows = "\n".join(f"sphere,{1 + i},{2 + i},{3 + i},{i * 7},{i * 11},{i * 13},{i},{-i},{2 * i}" for i in range(20))
    (tmp_path / "t.csv").write_text(f"{H}\n{rows}\n")
    for mode in ("instance", "copy", "reference"):
        out = tmp_path / f"{mode}.usdc"
        convert_table(tmp_path / "t.csv", out, mode=mode)
        stage = _validate(out)
        prims = stage.GetPrimAtPath("/World").GetChildren()
        assert len(prims) == 20
        for i, p in enumerate(prims):
            x = UsdGeom.Xformable(p)
            assert list(x.GetXformOpOrderAttr().Get()) == ORDER
            assert [op.GetPrecision() for op in x.GetOrderedXformOps()] == [UsdGeom.XformOp.PrecisionDouble] * 3
            assert tuple(p.GetAttribute("xformOp:scale").Get()) == (1 + i, 2 + i, 3 + i)
            assert p.IsInstance() == (mode == "instance")


def test_up_axis_z_and_meters_per_unit(tmp_path, samples):
    from pxr import UsdGeom

    out = tmp_path / "z.usda"
    convert_table(samples / "tables" / "primitives.csv", out, up_axis="Z", meters_per_unit=0.01)
    stage = _validate(out)
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01


def test_solar_json_arrays_validate(samples, tmp_path):
    from pxr import UsdGeom

    out = tmp_path / "solar.usdc"
    rep = convert_table(samples / "tables" / "solar.json", out)
    assert rep["point_instancers"] == 1 and rep["point_instances"] == 2000
    stage = _validate(out)
    assert len(stage.GetPrimAtPath("/World/planets").GetChildren()) == 8
    pi = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/belt"))
    assert len(pi.GetPositionsAttr().Get()) == 2000
    assert len(stage.GetPrototypes()) == rep["prototypes"] == 3


def test_symbols_csv_and_json_give_the_same_stage(samples, tmp_path):
    a, b = tmp_path / "a.usda", tmp_path / "b.usda"
    convert_table(samples / "tables" / "tray.csv", a, symbols=samples / "tables" / "symbols.csv")
    convert_table(samples / "tables" / "tray.csv", b, symbols=samples / "tables" / "symbols.json")
    assert a.read_text() == b.read_text()


def test_cli_summary_and_json_report(cli, samples, tmp_path):
    out = tmp_path / "tray.usda"
    code, so, se = cli("convert", samples / "tables" / "tray.csv", "--symbols", samples / "tables" / "symbols.csv",
                       "-o", out)
    assert code == 0 and so == ""
    assert se == f"wrote {out}: 6 prims, 3 instances, 1 references, 1 copies, 2 prototypes, 4 symbols\n"
    code, so, se = cli("convert", samples / "tables" / "tray.csv", "--symbols", samples / "tables" / "symbols.csv",
                       "-o", out, "--json", "-q", "--mode", "copy", "--up-axis", "z")
    assert code == 0 and se == ""
    rep = json.loads(so)
    assert rep["output"] == str(out) and rep["up_axis"] == "Z" and rep["prims"] == 6


def test_cli_help_states_defaults(cli):
    code, so, _ = cli("convert", "--help")
    assert code == 0
    for text in ("(default: Y)", "(default: 1.0)", "(default: instance)", "10,000,000"):
        assert text in " ".join(so.split())


def test_mode_default_applies_to_rows_without_mode(tmp_path):
    (tmp_path / "m.csv").write_text(f"{H},mode\nbox,1,1,1,0,0,0,0,0,0,\nbox,1,1,1,0,0,0,1,0,0,instance\n")
    rep = convert_table(tmp_path / "m.csv", tmp_path / "m.usda", mode="reference")
    assert (rep["references"], rep["instances"]) == (1, 1)


# --------------------------------------------------------------------------- rejected inputs
BAD = [
    # (file name, content, extra args, exact stderr)
    ("missing.csv", "symbol,sx,sy,sz,ux,uy,uz,dx,dy\nbox,1,1,1,0,0,0,0,0\n", [],
     "missing.csv:1: header: missing column dz"),
    ("unknowncol.csv", f"{H},size\nbox,1,1,1,0,0,0,0,0,0,3\n", [],
     "unknowncol.csv:1: header: unknown column 'size' (columns: symbol, sx, sy, sz, ux, uy, uz, dx, dy, dz, "
     "name, mode, parent, color)"),
    ("nonnum.csv", f"{H}\nbox,1,1,1,0,0,0,0,0,0\nbox,1,abc,1,0,0,0,0,0,0\n", [],
     "nonnum.csv:3: sy: 'abc' is not a number"),
    ("nan.csv", f"{H}\nbox,1,1,1,0,nan,0,0,0,0\n", [], "nan.csv:2: uy: 'nan' is not finite"),
    ("inf.csv", f"{H}\nbox,1,1,1,0,0,0,-inf,0,0\n", [], "inf.csv:2: dx: '-inf' is not finite"),
    ("short.csv", f"{H}\nbox,1,1,1,0,0,0,0,0\n", [], "short.csv:2: row has 9 fields, the header has 10"),
    ("zero.csv", f"{H}\nbox,0,1,1,0,0,0,0,0,0\n", [], "zero.csv:2: sx: scale must not be zero"),
    ("unknown.csv", f"{H}\n7,1,1,1,0,0,0,0,0,0\n", [],
     "unknown.csv:2: symbol: '7' is not a primitive name (box, sphere, geosphere, cylinder, cone, tube, torus, "
     "teapot) and no symbols table was given (--symbols)"),
    ("unknown2.csv", f"{H}\n1,1,1,1,0,0,0,0,0,0\n# comment\n9,1,1,1,0,0,0,0,0,0\n", ["--symbols", "syms.csv"],
     "unknown2.csv:4: symbol: '9' is not in syms.csv (known: 1, 2) and is not a primitive name"),
    ("parent.csv", f"{H},name,parent\nbox,1,1,1,0,0,0,0,0,0,a,\nbox,1,1,1,0,0,0,0,0,0,b,car\n", [],
     "parent.csv:3: parent: no row is named 'car'"),
    ("cycle.csv", f"{H},name,parent\nbox,1,1,1,0,0,0,0,0,0,a,c\nbox,1,1,1,0,0,0,0,0,0,b,a\n"
                  "box,1,1,1,0,0,0,0,0,0,c,b\n", [], "cycle.csv:2: parent: cycle a -> c -> b -> a"),
    ("self.csv", f"{H},name,parent\nbox,1,1,1,0,0,0,0,0,0,a,a\n", [],
     "self.csv:2: parent: row 'a' cannot be its own parent"),
    ("dup.csv", f"{H},name\nbox,1,1,1,0,0,0,0,0,0,wheel\nbox,1,1,1,0,0,0,0,0,0,wheel\n", [],
     "dup.csv:3: name: 'wheel' is already used on line 2"),
    ("badname.csv", f"{H},name\nbox,1,1,1,0,0,0,0,0,0,2wheel\n", [],
     "badname.csv:2: name: '2wheel' is not a valid prim name (letters, digits and _, not starting with a digit)"),
    ("mode.csv", f"{H},mode\nbox,1,1,1,0,0,0,0,0,0,clone\n", [],
     "mode.csv:2: mode: 'clone' is not one of copy, instance, reference"),
    ("color.csv", f"{H},color\nbox,1,1,1,0,0,0,0,0,0,red\n", [],
     "color.csv:2: color: 'red' is not a colour (use #rrggbb or 'r g b' with values 0..1)"),
    ("mesh.csv", f"{H}\n1,1,1,1,0,0,0,0,0,0\n", ["--symbols", "meshsyms.csv"],
     "meshsyms.csv:2: source: cannot read mesh file {tmp}/broken.obj: contains no triangles"),
    ("mesh2.csv", f"{H}\n1,1,1,1,0,0,0,0,0,0\n", ["--symbols", "nomesh.csv"],
     "nomesh.csv:2: source: cannot read mesh file {tmp}/nothere.obj: no such file"),
    ("param.csv", f"{H}\n1,1,1,1,0,0,0,0,0,0\n", ["--symbols", "badparam.csv"],
     "badparam.csv:2: sphere: parameter 'radius' must be > 0, got -2"),
    ("symdup.csv", f"{H}\n1,1,1,1,0,0,0,0,0,0\n", ["--symbols", "dupsyms.csv"],
     "dupsyms.csv:3: symbol: '1' is already defined on line 2"),
    ("empty.csv", "# nothing\n", [], "empty.csv: empty table (needs a header: symbol, sx, sy, sz, ux, uy, uz, dx, dy, dz)"),
    ("nofile.csv", None, [], "nofile.csv: no such table file"),
    ("huge.json", '{"arrays": [{"symbol": "box", "type": "linear", "count": 10000001}]}', [],
     "huge.json:1: arrays[0]: count: 10000001 clones bring the table to 10000001 clones, more than 10000000; "
     "use --force (force=True) to convert anyway"),
    ("type.json", '{"instances": [{"symbol": "box", "sx": "a"}]}', [],
     "type.json:1: instances[0]: sx: 'a' is not of type 'number'"),
    ("extra.json", '{"instances": [{"symbol": "box"}, {"symbol": "box", "colour": [1, 0, 0]}]}', [],
     "extra.json:1: instances[1]: colour: unknown field"),
    ("req.json", '{"arrays": [{"symbol": "box", "count": 3}]}', [], "req.json:1: arrays[0]: type: required field is missing"),
    ("syntax.json", '{"instances": [{"symbol": "box"},\n', [],
     "syntax.json:2: not valid JSON: Expecting value (column 1)"),
    ("jsonparent.json", '{"instances": [{"symbol": "box", "name": "a"}], "arrays": [{"symbol": "box", '
                        '"type": "radial", "count": 3, "parent": "b"}]}', [],
     "jsonparent.json:1: arrays[0]: parent: no row is named 'b'"),
    ("jsonnan.json", '{"instances": [{"symbol": "box", "dz": NaN}]}', [], "jsonnan.json:1: instances[0]: dz: nan is not finite"),
    ("multiline.json", '{\n "instances": [\n  {"symbol": "box"},\n  {"symbol": "box",\n   "colour": [1, 0, 0]}\n ]\n}\n',
     [], "multiline.json:5: instances[1]: colour: unknown field"),
    ("symparam.json", '{"symbols": {\n "1": {"kind": "sphere", "params": {"radius": -1}}},\n "instances": [{"symbol": 1}]}\n',
     [], "symparam.json:2: symbols.1: sphere: parameter 'radius' must be > 0, got -1"),
    ("ext.txt.usd", f"{H}\n", [], "ext.txt.usd: table must be a .csv or .json file"),
    ("ok.csv", f"{H}\nbox,1,1,1,0,0,0,0,0,0\n", ["--output-override", "out.png"],
     "out.png: output must end in one of .usda, .usdc, .usd, .usdz"),
]


def _setup(tmp_path):
    (tmp_path / "syms.csv").write_text("symbol,kind,radius\n1,sphere,1\n2,sphere,2\n")
    (tmp_path / "meshsyms.csv").write_text("symbol,kind,source\n1,mesh,broken.obj\n")
    (tmp_path / "broken.obj").write_bytes(b"this is not an obj file\x00\x01")
    (tmp_path / "nomesh.csv").write_text("symbol,kind,source\n1,mesh,nothere.obj\n")
    (tmp_path / "badparam.csv").write_text("symbol,kind,radius\n1,sphere,-2\n")
    (tmp_path / "dupsyms.csv").write_text("symbol,kind\n1,box\n1,sphere\n")


@pytest.mark.parametrize("name, content, extra, message", BAD, ids=[b[0] for b in BAD])
def test_rejected_input_exact_message_and_output_untouched(cli, tmp_path, monkeypatch, name, content, extra, message):
    monkeypatch.chdir(tmp_path)
    _setup(tmp_path)
    if content is not None:
        (tmp_path / name).write_text(content)
    out = "out.usda"
    if "--output-override" in extra:
        out = extra[extra.index("--output-override") + 1]
        extra = []
    before = b"#usda 1.0\n# a pre-existing output that a failed convert must not touch\n"
    (tmp_path / out).write_bytes(before)
    listing = sorted(p.name for p in tmp_path.iterdir())
    code, so, se = cli("convert", name, "-o", out, *extra)
    assert (code, so) == (2, "")
    assert se == f"hierusd convert: error: {message.format(tmp=tmp_path)}\n"
    assert (tmp_path / out).read_bytes() == before  # byte-identical
    assert sorted(p.name for p in tmp_path.iterdir()) == listing  # no temporary left behind


def test_no_output_created_on_error(cli, tmp_path):
    (tmp_path / "bad.csv").write_text(f"{H}\nbox,x,1,1,0,0,0,0,0,0\n")
    code, _, se = cli("convert", tmp_path / "bad.csv", "-o", tmp_path / "new.usda")
    assert code == 2 and not (tmp_path / "new.usda").exists()
    assert se == f"hierusd convert: error: {tmp_path / 'bad.csv'}:2: sx: 'x' is not a number\n"


def test_force_lifts_the_clone_limit_check(tmp_path):
    from hierusd.inputs.tables import check_clone_count

    t = read_table({"arrays": [{"symbol": "box", "type": "linear", "count": 10_000_001}]})
    with pytest.raises(InputError) as exc:
        check_clone_count(t)
    assert str(exc.value).startswith("<data>:arrays[0]: count: 10000001 clones")
    check_clone_count(t, force=True)  # no error (not converted here: 10M prims take minutes)
    check_clone_count(t, limit=t.clone_count)


def test_api_errors_for_options(tmp_path, samples):
    with pytest.raises(InputError) as exc:
        convert_table(samples / "tables" / "primitives.csv", tmp_path / "x.usda", up_axis="X")
    assert str(exc.value) == "--up-axis must be Y or Z, got 'X'"
    with pytest.raises(InputError) as exc:
        convert_table(samples / "tables" / "primitives.csv", tmp_path / "x.usda", meters_per_unit=0)
    assert str(exc.value) == "--meters-per-unit must be a positive number, got 0"
    with pytest.raises(InputError) as exc:
        convert_table(samples / "tables" / "primitives.csv", tmp_path / "x.usda", mode="clone")
    assert str(exc.value) == "--mode must be one of copy, instance, reference, got 'clone'"
    assert not (tmp_path / "x.usda").exists()


def test_usd_file_symbol_array_under_a_row_and_usdz(tmp_path, samples):
    """A USD-file symbol (referenced), an array parented to a row, and a flattened .usdz output."""
    from pxr import Usd, UsdGeom

    from hierusd import stage_to_table

    convert_table(samples / "tables" / "primitives.csv", tmp_path / "part.usda")
    (tmp_path / "syms.csv").write_text("symbol,kind,source,prim\n1,usd,part.usda,/World\n2,sphere,,\n")
    doc = {"instances": [{"symbol": 1, "name": "a"}, {"symbol": 2, "name": "hub", "dy": 1}],
           "arrays": [{"symbol": 2, "type": "radial", "count": 4, "radius": 2, "parent": "hub", "name": "spokes",
                       "as": "reference"}]}
    (tmp_path / "t.json").write_text(json.dumps(doc))
    for ext in ("usda", "usdz"):
        out = tmp_path / f"r.{ext}"
        rep = convert_table(tmp_path / "t.json", out, symbols=tmp_path / "syms.csv")
        assert (rep["instances"], rep["references"]) == (2, 4)
        stage = _validate(out)
        cache = UsdGeom.XformCache(Usd.TimeCode.Default())
        spoke = stage.GetPrimAtPath("/World/hub/spokes/spokes_1")
        np.testing.assert_allclose(cache.GetLocalToWorldTransform(spoke).ExtractTranslation(), (0, 1, -2), atol=1e-12)
        rows = {r["name"]: r for r in stage_to_table(out)}
        assert rows["spokes_1"]["parent"] == "hub" and rows["a"]["symbol"] == "1"
        # usdz is flattened: the references become copies; instances stay instances
        assert rows["spokes_1"]["mode"] == ("reference" if ext == "usda" else "copy")
        assert rows["a"]["mode"] == "instance"


def test_all_eight_primitives_by_name_validate(tmp_path):
    from hierusd.inputs.tablevalues import PRIMITIVES

    rows = "\n".join(f"{p},1,1,1,0,0,0,{3 * i},0,0" for i, p in enumerate(PRIMITIVES))
    (tmp_path / "p.csv").write_text(f"{H}\n{rows}\n")
    rep = convert_table(tmp_path / "p.csv", tmp_path / "p.usda", up_axis="Z")
    assert rep["symbols"] == 8 and rep["prototypes"] == 8
    stage = _validate(tmp_path / "p.usda")
    assert len(stage.GetPrototypes()) == 8
