"""The walk's visibility, inherited colours and warning paths, checked against USD's own rules."""
import numpy as np
import pytest
from pxr import Usd, UsdGeom

from hierusd.render.extract import extract_scene


def _stage(text: str):
    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().ImportFromString("#usda 1.0\n" + text)
    return stage


def _instances(dl) -> dict:
    out: dict = {}
    for b in dl.batches:
        out[b.name] = out.get(b.name, 0) + len(b.instances)
    return out


# ----------------------------------------------------------------------------- PointInstancer prototypes


def test_prototypes_under_an_invisible_scope_are_still_drawn(samples):
    """UsdImaging computes a prototype's visibility from the prototype root down, ignoring its ancestors
    (pointInstancerAdapter.cpp, _ComputeProtoVisibility): hiding the Prototypes scope hides nothing."""
    path = samples / "stages" / "pointinstancer.usda"
    plain = Usd.Stage.Open(str(path))
    hidden = Usd.Stage.Open(str(path))
    hidden.SetEditTarget(hidden.GetSessionLayer())
    UsdGeom.Imageable(hidden.GetPrimAtPath("/World/Instancer/Prototypes")).MakeInvisible()
    assert UsdGeom.Imageable(hidden.GetPrimAtPath("/World/Instancer/Prototypes/Ball")).ComputeVisibility() \
        == UsdGeom.Tokens.invisible  # what a namespace walk would conclude
    want = _instances(extract_scene(plain, time=1.0))
    # the oracle: USD's instance count per prototype (invisibleIds masked out), times the nested ring's six
    pi = UsdGeom.PointInstancer(plain.GetPrimAtPath("/World/Instancer"))
    idx = np.asarray(pi.GetProtoIndicesAttr().Get(1.0))
    mask = np.asarray(pi.ComputeMaskAtTime(1.0))
    assert want == {"/World/Instancer/Prototypes/Ball": int(np.sum(mask & (idx == 0))),
                    "/World/Instancer/Prototypes/Box": int(np.sum(mask & (idx == 1))),
                    "/World/Instancer/Prototypes/Ring/Bead": 6 * int(np.sum(mask & (idx == 2)))}
    assert _instances(extract_scene(hidden, time=1.0)) == want


def test_an_invisible_prototype_root_or_prim_inside_it_is_not_drawn(samples):
    """From the prototype root down, visibility still counts (the root itself included)."""
    stage = Usd.Stage.Open(str(samples / "stages" / "pointinstancer.usda"))
    stage.SetEditTarget(stage.GetSessionLayer())
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Instancer/Prototypes")).MakeInvisible()
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Instancer/Prototypes/Box")).MakeInvisible()
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Instancer/Prototypes/Ring/Bead")).MakeInvisible()
    got = _instances(extract_scene(stage, time=1.0))
    assert sorted(got) == ["/World/Instancer/Prototypes/Ball"]
    UsdGeom.Imageable(stage.GetPrimAtPath("/World/Instancer")).MakeInvisible()
    assert extract_scene(stage, time=1.0).batches == ()


# ----------------------------------------------------------------------------- scalar primvars


@pytest.mark.parametrize("where", ["ancestor", "instance root", "gprim", "point instancer"])
def test_a_scalar_display_color_is_the_whole_colour_wherever_it_is_authored(where):
    """A non-array ``color3f primvars:displayColor`` is one colour (r, g, b); the oracle is USD's own
    value of the primvar found with inheritance."""
    rgb = "(0.25, 0.5, 0.75)"
    own = f"color3f primvars:displayColor = {rgb}\n"
    if where == "ancestor":
        text = f'def Xform "G" {{\n {own} def Xform "H" {{\n  def Cube "C" {{\n  }}\n }}\n}}\n'
    elif where == "gprim":
        text = f'def Xform "G" {{\n def Cube "C" {{\n  {own} }}\n}}\n'
    elif where == "instance root":
        text = ('class Xform "P" {\n def Cube "C" {\n }\n}\n'
                f'def Xform "G" (instanceable = true\n prepend references = </P>) {{\n {own}}}\n')
    else:
        text = ('def PointInstancer "G" {\n rel prototypes = [</G/Protos/C>]\n int[] protoIndices = [0, 0]\n'
                f' point3f[] positions = [(0, 0, 0), (3, 0, 0)]\n {own}'
                ' def Scope "Protos" {\n  def Cube "C" {\n  }\n }\n}\n')
    stage = _stage(text)
    dl = extract_scene(stage, warnings=(warn := []))
    assert warn == []
    (b,) = dl.batches
    where_authored = "/G/C" if where == "gprim" else "/G"
    usd = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(where_authored)).GetPrimvar("displayColor").Get()
    want = tuple(float(x) for x in usd)
    assert want == (0.25, 0.5, 0.75)
    if b.instance_colors is not None:
        got = {tuple(float(x) for x in c) for c in b.instance_colors}
        assert got == {want}
    else:
        assert b.colors is None
        assert tuple(float(x) for x in np.asarray(b.color, dtype=np.float32)) == want


def test_a_scalar_display_opacity_on_an_ancestor_is_its_value():
    stage = _stage('def Xform "G" {\n float primvars:displayOpacity = 0.25\n def Cube "C" {\n }\n}\n')
    (b,) = extract_scene(stage).batches
    assert b.opacity is not None and np.all(b.opacity == np.float32(0.25))


# ----------------------------------------------------------------------------- warning paths


def test_warnings_inside_a_prototype_name_an_instance_path_the_user_can_find():
    """A bad gprim inside a scenegraph prototype: the warning names it under an instance, not
    ``/__Prototype_N`` (a runtime path that is in no file)."""
    stage = _stage('class Xform "P" {\n def Mesh "Bad" {\n }\n def BasisCurves "Hair" {\n }\n'
                   ' def Cube "C" {\n }\n}\n'
                   'def Xform "A" (instanceable = true\n prepend references = </P>) {\n}\n'
                   'def Xform "B" (instanceable = true\n prepend references = </P>) {\n}\n')
    assert stage.GetPrimAtPath("/A").IsInstance()
    dl = extract_scene(stage, warnings=(warn := []))
    assert _instances(dl) == {"/A/C": 2}  # one tessellation, two instances
    assert warn and not [w for w in warn if "__Prototype" in w], warn
    assert [w for w in warn if w.startswith("</A/Bad>: skipped: the mesh has no points")], warn
    assert [w for w in warn if w.startswith("</A/Hair>: not drawn: BasisCurves")], warn
    for w in warn:  # every path named is a prim the user can open (an instance proxy)
        path = w[1:w.index(">")]
        assert stage.GetPrimAtPath(path).IsValid(), w


def test_warnings_in_nested_prototypes_name_nested_instance_paths():
    stage = _stage('class Xform "Inner" {\n def Mesh "Bad" {\n }\n}\n'
                   'class Xform "Outer" {\n def Xform "I" (instanceable = true\n prepend references = </Inner>) {\n }\n}\n'
                   'def Xform "X" (instanceable = true\n prepend references = </Outer>) {\n}\n')
    extract_scene(stage, warnings=(warn := []))
    assert warn == ["</X/I/Bad>: skipped: the mesh has no points"], warn
    assert stage.GetPrimAtPath("/X/I/Bad").IsValid()
