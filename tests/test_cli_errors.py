"""User mistakes on the command line, one test per rejected input: each is one line naming the file, row or prim, exit code 2, nothing written."""
import json
import os
import sys
from pathlib import Path

import pytest

from conftest import SAMPLES

OK_CSV = "symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\nbox,1,1,1,0,0,0,0,0,0\n"


def _outputs(tmp_path, blocker):
    return [
        ("convert", [tmp_path / "t.csv", "-o", blocker / "x.usda"]),
        ("table", [SAMPLES / "stages" / "gprims.usda", "-o", blocker / "x.csv"]),
        ("flatten", [SAMPLES / "stages" / "gprims.usda", "-o", blocker / "x.usda"]),
        ("build", [SAMPLES / "models" / "robot_arm.json", "-o", blocker / "x.usda"]),
    ]


@pytest.mark.parametrize("i", range(4), ids=["convert", "table", "flatten", "build"])
def test_output_under_a_file_is_one_line(cli, tmp_path, i):
    (tmp_path / "t.csv").write_text(OK_CSV)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    name, argv = _outputs(tmp_path, blocker)[i]
    code, out, err = cli(name, *argv)
    target = argv[-1]
    assert (code, out) == (2, "")
    assert err.endswith(f"hierusd {name}: error: {target}: cannot write: {blocker} is a file, not a folder\n")
    assert err.count("error:") == 1 and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ["afile", "t.csv"]


def test_output_that_is_a_folder_is_one_line(cli, tmp_path):
    (tmp_path / "t.csv").write_text(OK_CSV)
    folder = tmp_path / "x.usda"
    folder.mkdir()
    code, out, err = cli("convert", tmp_path / "t.csv", "-o", folder)
    assert (code, out, err) == (2, "", f"hierusd convert: error: {folder}: is a folder; give a file name\n")
    assert os.listdir(folder) == []


@pytest.fixture
def arm(cli, tmp_path):
    path = tmp_path / "arm.usda"
    code, _, err = cli("build", SAMPLES / "models" / "robot_arm.json", "-o", path, "-q")
    assert code == 0, err
    return path


def test_pose_file_that_is_binary_or_a_folder(cli, arm, tmp_path):
    junk = tmp_path / "junk.json"
    junk.write_bytes(b"\x00\xb1\xff{")
    code, out, err = cli("pose", arm, "--pose", junk)
    assert (code, out, err) == (2, "", f"hierusd pose: error: {junk}: not UTF-8 text (byte 1)\n")
    code, out, err = cli("pose", arm, "--pose", tmp_path)
    assert (code, out, err) == (2, "", f"hierusd pose: error: {tmp_path}: is a folder, not a pose file\n")


def test_model_file_that_is_binary_or_a_folder(cli, tmp_path):
    junk = tmp_path / "junk.json"
    junk.write_bytes(b"{\xb1")
    code, out, err = cli("build", junk, "-o", tmp_path / "m.usda")
    assert (code, out, err) == (2, "", f"hierusd build: error: {junk}: not UTF-8 text (byte 1)\n")
    code, out, err = cli("build", tmp_path, "-o", tmp_path / "m.usda")
    assert (code, out, err) == (2, "", f"hierusd build: error: {tmp_path}: is a folder, not a model file\n")
    assert sorted(os.listdir(tmp_path)) == ["junk.json"]


@pytest.mark.parametrize("extra, message", [
    (["--start", "10", "--end", "1"], "start time 10 is after end time 1"),
    (["--start", "50"], "start time 50 is after end time 48 (the samples run 0..48)"),
    (["--fps", "0"], "fps must be > 0, got 0.0"),
])
def test_animate_time_range_must_run_forwards(cli, arm, tmp_path, extra, message):
    out = tmp_path / "spin.usda"
    code, stdout, err = cli("animate", arm, "--key", "0:theta=0", "--key", "48:theta=90", "-o", out, *extra)
    assert (code, stdout, err) == (2, "", f"hierusd animate: error: {arm}: {message}\n")
    assert not out.exists()


def test_flatten_refuses_to_overwrite_its_own_layers(cli, tmp_path):
    sub = tmp_path / "sub.usda"
    sub.write_text('#usda 1.0\ndef Cube "C" {\n}\n')
    root = tmp_path / "root.usda"
    root.write_text('#usda 1.0\n(\n    subLayers = [@./sub.usda@]\n)\ndef Sphere "S" {\n}\n')
    before = {p.name: p.read_text() for p in tmp_path.iterdir()}
    code, out, err = cli("flatten", root, "-o", root)
    assert (code, out) == (2, "")
    assert err == (f"hierusd flatten: error: {root}: is the stage itself; flattening onto it would destroy "
                   "an input (give another -o)\n")
    code, out, err = cli("flatten", root, "-o", sub)
    assert err == (f"hierusd flatten: error: {sub}: is a layer the stage uses; flattening onto it would "
                   "destroy an input (give another -o)\n")
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == before
    code, out, err = cli("flatten", root, "-o", tmp_path / "flat.usda")
    assert code == 0 and "def Cube" in (tmp_path / "flat.usda").read_text()


BAD_GEOMETRY = '''#usda 1.0
def Cube "Big" {
    double size = 1e300
}

def Cube "Ok" {
}
def PointInstancer "PI" {
    rel prototypes = </Proto>
    int[] protoIndices = [0, 5]
    point3f[] positions = [(0, 0, 0), (1, 1, 1)]
}
def PointInstancer "Later" {
    rel prototypes = </Proto>
    int[] protoIndices = [0]
    point3f[] positions.timeSamples = { 3: [(0, 0, 0)] }
}
def Cube "Proto" {
}
'''


def test_render_warns_once_per_bad_prim_without_numpy_noise(cli, tmp_path, capsys):
    stage = tmp_path / "bad.usda"
    stage.write_text(BAD_GEOMETRY)
    code, out, err = cli("render", stage, "-o", tmp_path / "b.png", "--size", "16x16", "--time", "default")
    assert code == 0
    assert err.splitlines()[:-1] == [
        f"hierusd render: warning: {stage}:</Big>: skipped: size = 1e+300 is too large to draw (more than 1e30)",
        f"hierusd render: warning: {stage}:</PI>: not drawn: protoIndices[1] = 5 is not a prototype index "
        "(1 prototypes)",
        f"hierusd render: warning: {stage}:</Later>: not drawn: positions has no value at the default time "
        "(it has time samples 3..3: give a time)",
    ]
    assert "RuntimeWarning" not in capsys.readouterr().err  # and no second, unprefixed copy via logging
    assert stage.name not in capsys.readouterr().err


def test_xforms_instances_names_a_bad_prototype_index(cli, tmp_path):
    stage = tmp_path / "bad.usda"
    stage.write_text(BAD_GEOMETRY.replace('def PointInstancer "Later"', 'def Xform "Later"'))
    code, out, err = cli("xforms", stage, "/PI", "--instances")
    assert (code, out.splitlines()[1:]) == (0, [])  # the header, and no instance of the malformed instancer
    assert err == (f"hierusd xforms: warning: {stage}:</PI>: protoIndices[1] = 5 is not a prototype index "
                   f"(1 prototypes); this PointInstancer is left out\n")


@pytest.mark.parametrize("symbol, message", [
    ('{"kind": "box", "file": "x.obj"}', "symbols.a: file: unknown field"),
    ('{"kind": "mesh", "source": "."}', "symbols.a: source: cannot read mesh file {d}: is a folder"),
    ('{"kind": "mesh", "source": "junk.obj"}',
     "symbols.a: source: cannot read mesh file {d}/junk.obj: cannot read as a mesh: binary data or an unknown "
     "text encoding"),
    ('{"kind": "usd", "source": "a.usda", "prim": "/Nope"}',
     "symbols.a: source: cannot read usd file {d}/a.usda: </Nope>: no such prim"),
], ids=["unknown field", "folder", "binary mesh", "missing prim"])
def test_json_symbol_mistakes_name_the_symbol(cli, tmp_path, symbol, message):
    (tmp_path / "junk.obj").write_bytes(bytes(range(256)) * 8)
    (tmp_path / "a.usda").write_text('#usda 1.0\ndef Cube "C" {\n}\n')
    table = tmp_path / "t.json"
    table.write_text('{"symbols": {"a": %s},\n "instances": [{"symbol": "a"}]}' % symbol)
    code, out, err = cli("convert", table, "-o", tmp_path / "t.usda")
    assert (code, out) == (2, "")
    assert err == f"hierusd convert: error: {table}:1: {message.format(d=tmp_path)}\n"
    assert not (tmp_path / "t.usda").exists()


def test_convert_refuses_to_overwrite_a_usd_symbol_source(cli, tmp_path):
    src = tmp_path / "a.usda"
    src.write_text('#usda 1.0\n(\n    defaultPrim = "C"\n)\ndef Cube "C" {\n}\n')
    table = tmp_path / "t.json"
    table.write_text('{"symbols": {"a": {"kind": "usd", "source": "a.usda"}}, "instances": [{"symbol": "a"}]}')
    before = src.read_text()
    code, out, err = cli("convert", table, "-o", src)
    assert (code, out) == (2, "")
    assert err == (f"hierusd convert: error: {src}: is the source of symbol a (symbols.a); writing it would "
                   "destroy that input (give another -o)\n")
    assert src.read_text() == before


def test_build_and_flatten_json_are_one_document(cli, tmp_path):
    import json

    arm = tmp_path / "arm.usda"
    code, out, err = cli("build", SAMPLES / "models" / "robot_arm.json", "-o", arm, "--json", "--up-axis", "z")
    assert code == 0, err
    assert json.loads(out) == {"output": str(arm), "model": str(SAMPLES / "models" / "robot_arm.json"),
                               "nodes": 3, "dofs": ["theta", "phi", "psi"], "prototypes": 0}
    flat = tmp_path / "flat.usda"
    code, out, err = cli("flatten", arm, "-o", flat, "--json")
    assert code == 0, err
    assert json.loads(out) == {"output": str(flat), "stage": str(arm), "prims": 6, "instances": 0,
                               "made_unique": 0}


def test_table_of_a_stage_without_rows_warns(cli):
    stage = SAMPLES / "stages" / "gprims.usda"
    code, out, err = cli("table", stage)
    assert (code, out) == (0, "name,symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz,mode,parent,color\n")
    assert err == (f"hierusd table: warning: {stage}: no prim was placed by `hierusd convert` (no symbol "
                   "instances, references, copies or PointInstancer points): the table is empty\n")


COMMANDS = ["convert", "table", "build", "pose", "animate", "tree", "xforms", "flatten", "check", "render",
            "poser"]


@pytest.mark.parametrize("name", COMMANDS)
def test_help_is_consistent(cli, name):
    from hierusd.cli.main import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command").choices[name]
    flags = {s: a for a in sub._actions for s in a.option_strings}
    assert "-q" in flags and "-v" in flags
    if "-o" in flags:
        assert "--output" in flags["-o"].option_strings  # never --out
    if name not in ("poser",):
        assert "--json" in flags
    for a in sub._actions:  # every option and positional says what it is
        assert a.help, f"{name}: {a.dest} has no help"
    code, out, _ = cli(name, "--help")
    assert code == 0 and "example" in out


def test_pose_checks_every_output_before_writing_any(cli, arm, tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    out = tmp_path / "posed.usda"
    code, stdout, err = cli("pose", arm, "--set", "theta=10", "-o", out, "--save-pose", blocker / "p.json")
    assert (code, stdout) == (2, "")
    assert err == f"hierusd pose: error: {blocker / 'p.json'}: cannot write: {blocker} is a file, not a folder\n"
    assert not out.exists()


def test_pose_of_a_stage_without_dofs_warns(cli):
    stage = SAMPLES / "stages" / "gprims.usda"
    code, out, err = cli("pose", stage)
    assert (code, out) == (0, "")
    assert err == (f"hierusd pose: warning: {stage}: no DOFs (no prim has HierusdDofAPI; stages from "
                   "`hierusd build` have them)\n")


def test_semicolon_csv_says_why_the_columns_are_missing(cli, tmp_path):
    table = tmp_path / "t.csv"
    table.write_text(OK_CSV.replace(",", ";"))
    code, out, err = cli("convert", table, "-o", tmp_path / "t.usda")
    assert (code, out) == (2, "")
    assert err == (f"hierusd convert: error: {table}:1: header: missing columns symbol, sx, sy, sz, ux, uy, uz, "
                   "dx, dy, dz (the header is one column: are the fields separated by semicolons? use commas)\n")


def test_xforms_without_a_stage_asks_only_for_the_stage(cli):
    code, out, err = cli("xforms")
    assert (code, out) == (2, "")
    assert err == "hierusd xforms: error: the following arguments are required: STAGE (see 'hierusd xforms --help')\n"


def test_model_errors_name_the_json_line(cli, tmp_path):
    import json

    doc = json.loads((SAMPLES / "models" / "robot_arm.json").read_text())
    doc["nodes"][1]["parent"] = "Nope"
    src = tmp_path / "m.json"
    src.write_text(json.dumps(doc, indent=1))
    line = 1 + next(i for i, t in enumerate(src.read_text().splitlines()) if '"Nope"' in t)
    code, out, err = cli("build", src, "-o", tmp_path / "m.usda")
    assert (code, out) == (2, "")
    assert err == (f"hierusd build: error: {src}:{line}: #/nodes/1/parent: node 'Lower' has unknown parent 'Nope' "
                   "(nodes: Arm, Lower, Upper)\n")


NONFINITE = '''#usda 1.0
def Xform "Big" {
    double3 xformOp:translate = (inf, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "Ok" {
}
'''


def _strict_json(text):
    import json

    def refuse(name):
        raise ValueError(f"not standard JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_xforms_json_is_standard_json_with_nonfinite_matrices(cli, tmp_path):
    stage = tmp_path / "inf.usda"
    stage.write_text(NONFINITE)
    code, out, err = cli("xforms", stage, "--json")
    assert code == 0, err
    doc = _strict_json(out)
    assert doc["prims"][0]["matrix"][3] == [None, None, None, None]  # USD: (inf, nan, nan, nan)
    assert doc["prims"][1]["matrix"][3] == [0, 0, 0, 1]
    code, out, err = cli("xforms", stage, "--json", "--explain", "/Big")
    assert code == 0, err
    assert _strict_json(out)["world"][3][0] is None


def test_xforms_prim_paths_may_follow_options(cli, tmp_path):
    stage = tmp_path / "inf.usda"
    stage.write_text(NONFINITE)
    code, out, err = cli("xforms", stage, "--time", "3", "/Ok", "--json")
    assert code == 0, err
    assert [p["path"] for p in _strict_json(out)["prims"]] == ["/Ok"]


@pytest.mark.parametrize("argv, message", [
    (["render", "x.usda", "-o", "a.png", "--aa", "x"],
     "hierusd render: error: argument --aa: invalid int value: 'x' (see 'hierusd render --help')\n"),
    (["render", "x.usda", "-o", "a.png", "--sise", "5"],
     "hierusd render: error: unrecognized arguments: --sise 5 (see 'hierusd render --help')\n"),
    (["convert"], "hierusd convert: error: the following arguments are required: TABLE, -o/--output "
                  "(see 'hierusd convert --help')\n"),
], ids=["bad value", "typo", "missing"])
def test_usage_mistakes_are_one_line_naming_the_subcommand(cli, argv, message):
    code, out, err = cli(*argv)
    assert (code, out, err) == (2, "", message)


LEAVE = """
import atexit, sys, threading, time
from hierusd.cli.main import leave
atexit.register(lambda: print("handler ran", flush=True))
print("out")
sys.stderr.write("err\\n")
if sys.argv[1] == "thread":
    threading.Thread(target=lambda: (time.sleep(0.3), print("thread done", flush=True))).start()
leave(3)
"""


@pytest.mark.parametrize("mode", ["plain", "thread"])
def test_leave_runs_exit_handlers_flushes_and_keeps_the_code(mode):
    """`leave` skips the interpreter's teardown only: output, exit handlers, the code, running threads stay."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", LEAVE, mode], capture_output=True, text=True, timeout=60)
    assert r.returncode == 3
    assert r.stderr == "err\n"
    want = ["out", "thread done", "handler ran"] if mode == "thread" else ["out", "handler ran"]
    assert r.stdout.split("\n")[:-1] == want


def test_console_script_output_is_complete_through_a_pipe(tmp_path):
    """The installed command leaves early: everything it printed still reaches a pipe, with its exit code."""
    import shutil
    import subprocess

    exe = shutil.which("hierusd") or str(Path(sys.executable).parent / "hierusd")
    stage = Path(__file__).resolve().parent.parent / "samples" / "stages" / "gprims.usda"
    r = subprocess.run([exe, "xforms", str(stage), "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    json.loads(r.stdout)  # the whole document arrived
    bad = subprocess.run([exe, "xforms", str(tmp_path / "missing.usda")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "missing.usda" in bad.stderr
