"""``hierusd xforms`` and ``hierusd flatten`` driven in-process: exact stdout, stderr and exit codes."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import hierusd

from _xfstages import build_big, write_features
from _stages import robot_arm, usd_worlds

from pxr import Usd, UsdGeom  # noqa: E402

HEADER = "matrices in USD row-vector form (p' = p * M), translation in the last row"


@pytest.fixture
def arm(tmp_path):
    stage = robot_arm((0.0, 90.0, 0.0))
    path = tmp_path / "arm.usda"
    stage.GetRootLayer().Export(str(path))
    return path


@pytest.fixture(scope="module")
def features(tmp_path_factory):
    return write_features(tmp_path_factory.mktemp("cli_features"))


def usd_lines(path, time=None):
    """The oracle: every prim's path and USD's own printing of its XformCache matrix."""
    stage = Usd.Stage.Open(str(path))
    cache = UsdGeom.XformCache(Usd.TimeCode.Default() if time is None else Usd.TimeCode(time))
    return [f"{str(p.GetPath()):<39} {cache.GetLocalToWorldTransform(p)}"
            for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies())]


def test_text_table_is_usds_own_printing(cli, arm):
    code, out, err = cli("xforms", arm)
    assert (code, err) == (0, "")
    assert out == f"# world transforms of {arm} at time default; {HEADER}\n" + "\n".join(usd_lines(arm)) + "\n"
    assert "(-5, 2.000000000000001, 0, 1)" in out  # the notes' FK golden, as USD computes it


def test_text_table_features_at_a_time(cli, features):
    code, out, err = cli("xforms", features, "--time", "7.3")
    assert (code, err) == (0, "")
    got, ref = out.splitlines()[1:], usd_lines(features, 7.3)
    assert [g.split()[0] for g in got] == [r.split()[0] for r in ref]
    for g, r in zip(got, ref):
        if "/Room_" in g.split()[0] and g.split()[0].count("/") > 3:
            # instance proxies come from the prototype evaluated once: the same numbers to ~1e-16, and
            # USD prints the shortest digits, so compare values
            num = lambda line: np.array([float(x) for x in line.split(None, 1)[1].replace("(", " ")
                                         .replace(")", " ").replace(",", " ").split()])
            assert np.abs(num(g) - num(r)).max() < 1e-12, (g, r)
        else:
            assert g == r
    assert out.splitlines()[0] == f"# world transforms of {features} at time 7.3; {HEADER}"


def test_json_is_one_document_in_usd_layout(cli, features):
    code, out, err = cli("xforms", features, "/World/Hotel", "/World/Ops/Anim", "--json", "--time", "13")
    assert (code, err) == (0, "")
    doc = json.loads(out)
    assert doc["layout"] == "usd" and doc["time"] == 13.0 and doc["stage"] == str(features)
    ref = usd_worlds(Usd.Stage.Open(str(features)), 13.0)
    paths = [e["path"] for e in doc["prims"]]
    assert paths == [p for p in ref if p.startswith("/World/Hotel")] + ["/World/Ops/Anim"]
    assert doc["count"] == len(paths)
    for e in doc["prims"]:
        assert np.abs(np.array(e["matrix"]).T - ref[e["path"]]).max() < 1e-9


def test_explain_text_exact(cli, arm):
    code, out, err = cli("xforms", arm, "--explain", "/Arm/Lower/Upper")
    assert (code, err) == (0, "")
    I = "( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) )"
    R = "( (0, 1, 0, 0), (-1, 0, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) )"
    assert out == f"""# how </Arm/Lower/Upper> gets its world transform at time default
# {HEADER}; ops are listed in xformOpOrder order
# (left to right = the column-vector product M = M1 * M2 * ..., the notes' order)
/Arm
  xformOp:rotateY = 0
      {I}
  local  {I}
  world  {I}
/Arm/Lower
  xformOp:translate = (0, 2, 0)
      ( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 2, 0, 1) )
  xformOp:rotateZ = 90
      {R}
  local  ( (0, 1, 0, 0), (-1, 0, 0, 0), (0, 0, 1, 0), (0, 2, 0, 1) )
  world  ( (0, 1, 0, 0), (-1, 0, 0, 0), (0, 0, 1, 0), (0, 2, 0, 1) )
/Arm/Lower/Upper
  xformOp:translate = (0, 5, 0)
      ( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 5, 0, 1) )
  xformOp:rotateZ = 0
      {I}
  local  ( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 5, 0, 1) )
  world  ( (0, 1, 0, 0), (-1, 0, 0, 0), (0, 0, 1, 0), (-5, 2, 0, 1) )
T·R·S of the world matrix: translate (-5, 2, 0), rotateXYZ (0, 0, 90), scale (1, 1, 1)
"""


def test_explain_json_and_shear(cli, features):
    code, out, err = cli("xforms", features, "--explain", "/World/Ops/Sheared", "--json")
    assert (code, err) == (0, "")
    doc = json.loads(out)
    assert doc["layout"] == "usd" and doc["path"] == "/World/Ops/Sheared" and doc["trs"] is None
    assert "shear" in doc["trs_note"]
    assert [s["path"] for s in doc["chain"]] == ["/World", "/World/Ops", "/World/Ops/Sheared"]
    assert doc["chain"][-1]["ops"][0]["type"] == "transform"


def test_instances_text_and_json(cli, features):
    code, out, err = cli("xforms", features, "--instances")
    assert (code, err) == (0, "")
    lines = out.splitlines()
    assert lines[0].startswith("# PointInstancer instance world transforms of ")
    assert [ln.split()[0] for ln in lines[1:]] == [f"/World/Crowd[{k}]" for k in range(4)]
    assert lines[2].endswith("  /World/Crowd/Protos/Block")
    code, out, err = cli("xforms", features, "--instances", "--json")
    doc = json.loads(out)
    assert doc["count"] == 4 and [e["id"] for e in doc["instances"]] == [10, 11, 12, 13]
    assert all(e["visible"] for e in doc["instances"])


@pytest.mark.parametrize("argv, message", [
    (["/World/Nope"], "{p}:</World/Nope>: no such prim"),
    (["World"], "{p}: 'World' is not an absolute prim path (e.g. /World/arm)"),
    (["--time", "soon"], "--time: time must be a number or 'default', got 'soon'"),
    (["--time", "nan"], "--time: time must be finite, got 'nan'"),
    (["--explain", "/Nope"], "{p}:</Nope>: no such prim"),
    (["/World/Ops", "--explain", "/World"], "--explain: takes one prim; give no other PRIM and no --instances"),
])
def test_bad_input_is_one_line_and_exit_2(cli, features, argv, message):
    code, out, err = cli("xforms", features, *argv)
    assert (code, out) == (2, "")
    assert err == "hierusd xforms: error: " + message.format(p=features) + "\n"


def test_missing_and_unreadable_files(cli, tmp_path):
    code, out, err = cli("xforms", tmp_path / "none.usda")
    assert (code, out, err) == (2, "", f"hierusd xforms: error: {tmp_path / 'none.usda'}: no such file\n")
    junk = tmp_path / "junk.usda"
    junk.write_text("#usda 1.0\ndef Xform \"A\" {\n  this is not usda\n}\n")
    code, out, err = cli("xforms", junk)
    assert (code, out) == (2, "")
    assert err.startswith(f"hierusd xforms: error: {junk}:3:3: cannot open as USD: ") and err.count("\n") == 1


def test_instances_needing_a_time(cli, tmp_path):
    """No time range authored: the default time (the one rule), where /P has no positions: a warning naming it,
    and the other instancer is still printed (exit 0)."""
    path = tmp_path / "pi.usda"
    path.write_text('#usda 1.0\ndef PointInstancer "P" {\n  int[] protoIndices = [0]\n'
                    '  point3f[] positions.timeSamples = { 1: [(0, 0, 0)] }\n  rel prototypes = </P/A>\n'
                    '  def Xform "A" {\n  }\n}\n'
                    'def PointInstancer "Q" {\n  int[] protoIndices = [0, 0]\n'
                    '  point3f[] positions = [(1, 2, 3), (4, 5, 6)]\n  rel prototypes = </Q/A>\n'
                    '  def Xform "A" {\n  }\n}\n')
    code, out, err = cli("xforms", path, "--instances")
    assert code == 0
    assert err == (f"hierusd xforms: warning: {path}:</P>: positions has no value at time default "
                   "(it has only time samples: pass --time); this PointInstancer is left out\n")
    assert [ln.split()[0] for ln in out.splitlines()[1:]] == ["/Q[0]", "/Q[1]"]
    assert out.splitlines()[2].startswith("/Q[1] ") and "(4, 5, 6, 1)" in out.splitlines()[2]
    code, out, err = cli("xforms", path, "--instances", "--time", "1")
    assert code == 0 and out.splitlines()[1].startswith("/P[0] ")
    # the library without on_warning keeps failing on the first one
    with pytest.raises(hierusd.InputError, match="positions has no value"):
        list(hierusd.instance_transforms(str(path), time=None))


def test_the_time_rule_is_the_start_time_code_when_authored(cli, tmp_path):
    """xforms, tree and render share one default: startTimeCode when a time range is authored."""
    path = tmp_path / "anim.usda"
    path.write_text('#usda 1.0\n(\n  startTimeCode = 5\n  endTimeCode = 10\n)\n'
                    'def Xform "X" {\n  double3 xformOp:translate = (0, 0, 0)\n'
                    '  double3 xformOp:translate.timeSamples = { 5: (1, 0, 0), 10: (2, 0, 0) }\n'
                    '  uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')
    code, out, err = cli("xforms", path, "--json")
    doc = json.loads(out)
    assert (code, err, doc["time"]) == (0, "", 5.0) and doc["prims"][0]["matrix"][3] == [1, 0, 0, 1]
    code, out, err = cli("xforms", path, "--json", "--time", "default")
    doc = json.loads(out)
    assert doc["time"] is None and doc["prims"][0]["matrix"][3] == [0, 0, 0, 1]
    code, out, err = cli("tree", path, "--json")
    assert json.loads(out)["time"] == 5.0
    for cmd in ("xforms", "tree", "render", "turntable"):
        code, out, err = cli(cmd, "--help")
        assert "startTimeCode when it authors a time range, else 'default'; the same rule in every command" \
            in " ".join(out.split()), cmd


def test_sigpipe_is_quiet(tmp_path):
    path = tmp_path / "big.usdc"
    build_big(path, 20000)
    code = "from hierusd.cli.main import entry; entry()"
    p = subprocess.run(f'"{sys.executable}" -c "{code}" xforms "{path}" --json | head -n 2', shell=True,
                       capture_output=True, text=True, timeout=120)
    assert p.stderr == ""
    assert p.stdout.splitlines()[1] == '{"path": "/World", "matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},'


# ----------------------------------------------------------------------------- flatten
def test_flatten_cli(cli, features, tmp_path):
    out = tmp_path / "flat.usdc"
    code, so, err = cli("flatten", features, "-o", out)
    assert (code, so) == (0, "")
    assert err == f"wrote {out}: 39 prims, 4 instance(s) kept\n"
    assert len(Usd.Stage.Open(str(out)).GetPrototypes()) == 2
    out2 = tmp_path / "unique.usda"
    code, so, err = cli("flatten", features, "-o", out2, "--deinstance")
    assert (code, so, err) == (0, "", f"wrote {out2}: 39 prims, 4 instance(s) made unique\n")
    assert Usd.Stage.Open(str(out2)).GetPrototypes() == []


def test_flatten_cli_bad_input(cli, features, tmp_path):
    code, so, err = cli("flatten", features, "-o", tmp_path / "flat.obj")
    assert (code, so, err) == (2, "", f"hierusd flatten: error: {tmp_path / 'flat.obj'}: output must end in one of "
                                      ".usda, .usdc, .usd, .usdz\n")
    code, so, err = cli("flatten", tmp_path / "nope.usda", "-o", tmp_path / "flat.usda")
    assert (code, so, err) == (2, "", f"hierusd flatten: error: {tmp_path / 'nope.usda'}: no such file\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("text, where, message", [
    ('#usda 1.0\nover "W" {\n    def Cube "C" { double size = 1 double x = 2 }\n}\n',
     ":3:20", "Expected }} at 'double size = 1 double x = 2 }}' in </W/C>"),
    ("not usd at all\n", "", "<{p}> is not a valid usda layer"),
    ("", "", "<{p}> is not a valid usda layer"),
], ids=["parse error", "garbage", "empty"])
def test_unreadable_layer_message_names_the_line(cli, tmp_path, text, where, message):
    """The Tf error's own message, on one line, at file:line:col (it used to be a lone quote)."""
    path = tmp_path / "bad.usda"
    path.write_text(text)
    code, out, err = cli("xforms", path)
    assert (code, out) == (2, "")
    assert err == f"hierusd xforms: error: {path}{where}: cannot open as USD: {message.format(p=path)}\n"


def test_unreadable_layer_is_named_as_the_user_named_it(cli, tmp_path, monkeypatch):
    """USD reports the absolute path; the message keeps the relative one the user typed."""
    (tmp_path / "bad.usda").write_text('#usda 1.0\ndef "W" {\n')
    monkeypatch.chdir(tmp_path)
    code, out, err = cli("xforms", "bad.usda")
    assert (code, out) == (2, "")
    assert err.startswith("hierusd xforms: error: bad.usda:") and str(tmp_path) not in err
