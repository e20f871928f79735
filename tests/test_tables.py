"""Reading and validating tables and symbols tables (L1, no pxr)."""
import json

import pytest

from hierusd import read_symbols, read_table
from hierusd.errors import InputError
from hierusd.inputs.tables import parse_color
from hierusd.inputs.jsondocs import validate_json
from hierusd.inputs.tablevalues import PRIMITIVES
from hierusd.inputs.jsondocs import schema

H = "symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz"


def test_primitive_names_match_symbols_module():
    from hierusd.geometry.primitives import PRIMITIVE_NAMES

    assert tuple(PRIMITIVES) == tuple(PRIMITIVE_NAMES)


def test_schemas_are_valid_json_schemas():
    import jsonschema

    for name in ("table", "symbols"):
        cls = jsonschema.validators.validator_for(schema(name))
        cls.check_schema(schema(name))


def test_sample_json_documents_validate(samples):
    for f in ("solar.json",):
        validate_json(json.loads((samples / "tables" / f).read_text()), "table", f)
    validate_json(json.loads((samples / "tables" / "symbols.json").read_text()), "symbols", "symbols.json")


def test_csv_rows(samples):
    t = read_table(samples / "tables" / "tray.csv", symbols=samples / "tables" / "symbols.csv")
    assert [r.name for r in t.rows] == ["tray", "cup", "cup2", "ball", "ring"]
    cup2 = t.rows[2]
    assert (cup2.where, cup2.symbol, cup2.s, cup2.u, cup2.d) == (5, "2", (1, 1, 1), (0, 45, 0), (1.2, 0.2, 0.6))
    assert (cup2.mode, cup2.parent, cup2.color) == ("instance", "tray", (0.9, 0.2, 0.2))
    assert t.symbols["2"].kind == "cylinder" and t.symbols["2"].params == {"radius": 0.3, "height": 0.5}
    assert t.symbols["1"].color == pytest.approx((0x8c / 255, 0x6a / 255, 0x4a / 255))
    assert t.clone_count == 5 and t.children() == {"tray"}


def test_csv_whitespace_comments_case_and_defaults(tmp_path):
    (tmp_path / "t.csv").write_text(
        "# a comment\n\n SYMBOL , sx,sy,sz,ux,uy,uz,dx,dy,dz\n Sphere , 1 ,1,1, 0,0,0, 1e2,0,-0.5\n\nbox,2,2,2,0,0,0,0,0,0\n")
    t = read_table(tmp_path / "t.csv")
    assert [(r.where, r.symbol, r.name, r.d) for r in t.rows] == [
        (4, "sphere", "sphere_1", (100.0, 0.0, -0.5)), (6, "box", "box_2", (0.0, 0.0, 0.0))]
    assert set(t.symbols) == {"sphere", "box"}
    assert t.rows[0].mode is None


def test_generated_names_avoid_explicit_ones(tmp_path):
    (tmp_path / "t.csv").write_text(f"{H},name\nbox,1,1,1,0,0,0,0,0,0,box_2\nbox,1,1,1,0,0,0,0,0,0,\n")
    assert [r.name for r in read_table(tmp_path / "t.csv").rows] == ["box_2", "box_2_2"]


def test_forward_parents_are_ordered_parent_first(tmp_path):
    (tmp_path / "t.csv").write_text(f"{H},name,parent\nbox,1,1,1,0,0,0,0,0,0,wheel,car\n"
                                    "box,1,1,1,0,0,0,0,0,0,car,\n")
    assert [r.name for r in read_table(tmp_path / "t.csv").rows] == ["car", "wheel"]


def test_json_defaults_and_arrays():
    t = read_table({"instances": [{"symbol": "box"}, {"symbol": 3, "dx": 2}],
                    "symbols": {"3": {"kind": "torus"}},
                    "arrays": [{"symbol": "3", "type": "radial", "count": 6, "radius": 2, "as": "pointinstancer"}]})
    r0, r1 = t.rows
    assert (r0.s, r0.u, r0.d, r0.where) == ((1, 1, 1), (0, 0, 0), (0, 0, 0), "instances[0]")
    assert r1.symbol == "3" and r1.name == "sym_3_2"
    a = t.arrays[0]
    assert (a.type, a.count, a.axis, a.as_, a.name) == ("radial", 6, "Y", "pointinstancer", "radial_array_1")
    assert len(a.parts()) == 6 and t.clone_count == 8


def test_symbols_csv_param_types(tmp_path):
    (tmp_path / "s.csv").write_text("symbol,kind,radius,segments,base,color\n1,geosphere,0.5,3,octa,0 0.5 1\n"
                                    "2,box,,,,\n")
    s = read_symbols(tmp_path / "s.csv")
    assert s["1"].params == {"radius": 0.5, "segments": 3, "base": "octa"}
    assert isinstance(s["1"].params["segments"], int) and s["1"].color == (0, 0.5, 1)
    assert s["2"].params == {} and s["2"].prim_name == "sym_2"


def test_symbol_defined_twice_across_files(tmp_path):
    (tmp_path / "s.csv").write_text("symbol,kind\n1,box\n")
    with pytest.raises(InputError) as exc:
        read_table({"symbols": {"1": {"kind": "sphere"}}}, symbols=tmp_path / "s.csv")
    assert str(exc.value) == f"<data>:symbols.1: symbol: '1' is also defined in {tmp_path / 's.csv'}"


@pytest.mark.parametrize("text, want", [("#ff0000", (1.0, 0.0, 0.0)), ("0.5 0.25 1", (0.5, 0.25, 1.0)),
                                        ("0.5;0.25;1", (0.5, 0.25, 1.0)), ([0, 1, 0], (0.0, 1.0, 0.0))])
def test_parse_color(text, want):
    assert parse_color(text) == want


@pytest.mark.parametrize("text", ["red", "#ff00", "1 2 3", "0.1 0.2", "nan 0 0"])
def test_parse_color_rejects(text):
    with pytest.raises(InputError) as exc:
        parse_color(text, "t.csv", 4)
    assert str(exc.value) == f"t.csv:4: color: {text!r} is not a colour (use #rrggbb or 'r g b' with values 0..1)"


def test_csv_checks_agree_with_the_json_schema(tmp_path):
    """A row the CSV reader accepts is a schema-valid JSON row and reads back identically."""
    (tmp_path / "t.csv").write_text(f"{H},name,mode,parent,color\nbox,1,2,3,4,5,6,7,8,9,a,copy,,#00ff00\n"
                                    "sphere,1,1,1,0,0,0,0,0,0,b,reference,a,0.1 0.2 0.3\n")
    t = read_table(tmp_path / "t.csv")
    doc = {"instances": [dict(symbol=r.symbol, sx=r.s[0], sy=r.s[1], sz=r.s[2], ux=r.u[0], uy=r.u[1], uz=r.u[2],
                              dx=r.d[0], dy=r.d[1], dz=r.d[2], name=r.name, mode=r.mode,
                              **({"parent": r.parent} if r.parent else {}), color=list(r.color)) for r in t.rows]}
    validate_json(doc, "table", "t.json")
    t2 = read_table(doc)
    assert [(r.symbol, r.s, r.u, r.d, r.name, r.mode, r.parent, r.color) for r in t2.rows] == \
        [(r.symbol, r.s, r.u, r.d, r.name, r.mode, r.parent, r.color) for r in t.rows]


def test_tables_module_does_not_import_pxr():
    import subprocess
    import sys

    # `import hierusd` registers the DOF schema when USD is installed; tables must work without it
    code = ("import sys\n"
            "class Block:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'pxr' or name.startswith('pxr.'):\n"
            "            raise ImportError('pxr blocked')\n"
            "sys.meta_path.insert(0, Block())\n"
            "import hierusd.inputs.tables, hierusd.geometry.arrays\n"
            "hierusd.inputs.tables.read_table({'instances': [{'symbol': 'box'}]})\n"
            "print('pxr' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "False", r.stderr


def test_quoted_csv_cells_and_line_numbers(tmp_path):
    """Quoted cells (a colour with commas) take the csv module's own line numbers."""
    (tmp_path / "t.csv").write_text(f'{H},color\nbox,1,1,1,0,0,0,0,0,0,"0.1, 0.2, 0.3"\n\n'
                                    f'box,1,1,1,0,0,0,0,0,0,"#ffffff"\nbox,1,1,1,0,0,0,0,0,x,\n')
    with pytest.raises(InputError) as exc:
        read_table(tmp_path / "t.csv")
    assert str(exc.value) == f"{tmp_path / 't.csv'}:5: dz: 'x' is not a number"
    (tmp_path / "t.csv").write_text(f'{H},color\nbox,1,1,1,0,0,0,0,0,0,"0.1, 0.2, 0.3"\n')
    assert read_table(tmp_path / "t.csv").rows[0].color == (0.1, 0.2, 0.3)


def test_json_lines_locates_every_value():
    from hierusd.inputs.jsondocs import json_lines

    text = '{\n "symbols": {"1": {"kind": "box"}},\n "instances": [\n  {"symbol": 1},\n\n  {"symbol": "box",\n' \
           '   "sx": [2, "a\\n"]}\n ],\n "x": NaN\n}\n'
    lines = json_lines(text)
    assert json.loads(text.replace("NaN", "0")) is not None
    assert (lines[("symbols", "1")], lines[("instances", 0)], lines[("instances", 1)]) == (2, 4, 6)
    assert (lines[("instances", 1, "sx")], lines[("instances", 1, "sx", 1)], lines[("x",)]) == (7, 7, 9)
