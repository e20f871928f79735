"""Symbols authored on USD stages: gprim choice, pivot convention, extents, validation, files."""
from pathlib import Path

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Gf, Sdf, Usd, UsdGeom, UsdValidation  # noqa: E402

from hierusd.errors import InputError  # noqa: E402
from hierusd.geometry.primitives import PRIMITIVE_NAMES, build_primitive
from hierusd.geometry.meshscene import load_mesh_file
from hierusd.usd.stageio import new_stage, save_stage  # noqa: E402
from hierusd.authoring.symbols import SymbolSpec, define_mesh, define_symbol, symbol_spec  # noqa: E402

SAMPLE_OBJ = Path(__file__).resolve().parent.parent / "samples" / "meshes" / "pyramid.obj"
UP = {"Y": 1, "Z": 2}

# name, params, expected gprim type, expected bounds in Z-up terms (min, max)
CASES = [
    ("box", {"length": 2, "width": 3, "height": 4}, "Cube", ((-1.5, -1, 0), (1.5, 1, 4))),
    ("box", {"length": 2, "width": 3, "height": 4, "segments": 2}, "Mesh", ((-1.5, -1, 0), (1.5, 1, 4))),
    ("sphere", {"radius": 1.5}, "Sphere", ((-1.5, -1.5, -1.5), (1.5, 1.5, 1.5))),
    ("geosphere", {"radius": 1.5, "segments": 2, "base": "octa"}, "Mesh", ((-1.5, -1.5, -1.5), (1.5, 1.5, 1.5))),
    ("cylinder", {"radius": 0.5, "height": 3}, "Cylinder", ((-0.5, -0.5, 0), (0.5, 0.5, 3))),
    ("cone", {"radius1": 0.5, "height": 3}, "Cone", ((-0.5, -0.5, 0), (0.5, 0.5, 3))),
    ("cone", {"radius1": 0.5, "radius2": 0.25, "height": 3, "sides": 16}, "Mesh", ((-0.5, -0.5, 0), (0.5, 0.5, 3))),
    ("tube", {"radius1": 1, "radius2": 0.5, "height": 2, "sides": 16}, "Mesh", ((-1, -1, 0), (1, 1, 2))),
    ("torus", {"radius1": 1, "radius2": 0.25}, "Mesh", ((-1.25, -1.25, -0.25), (1.25, 1.25, 0.25))),
    ("teapot", {"radius": 1}, "Mesh", None),
]


def z_to_stage(lo, hi, up):
    """Bounds given Z up -> the stage's axes (Y up: (x, y, z) -> (x, z, -y))."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if up == "Z":
        return lo, hi
    return np.array([lo[0], lo[2], -hi[1]]), np.array([hi[0], hi[2], -lo[1]])


def world_range(prim):
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    r = cache.ComputeWorldBound(prim).ComputeAlignedRange()
    return np.array(r.GetMin()), np.array(r.GetMax())


def validation_errors(stage):
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    errors = ctx.Validate(stage)
    return [e for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]


@pytest.mark.parametrize("up", ["Y", "Z"])
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[2]}")
def test_pivot_convention_and_gprim_choice(up, case):
    name, params, gtype, bounds = case
    stage = new_stage(up)
    root = define_symbol(stage, "/World/S", symbol_spec(name, params), up_axis=up)
    assert root.GetTypeName() == "Xform"
    assert not UsdGeom.Xformable(root).GetOrderedXformOps()  # instances author their own ops
    geom = stage.GetPrimAtPath("/World/S/Geom")
    assert geom.GetTypeName() == gtype
    lo, hi = world_range(root)
    if bounds is None:  # teapot: base at 0 on the up axis, body radius 1, lid knob at 1.575
        assert lo[UP[up]] == pytest.approx(0, abs=1e-6)
        assert hi[UP[up]] == pytest.approx(1.575, abs=1e-6)
        return
    want_lo, want_hi = z_to_stage(*bounds, up)
    tol = 0 if gtype != "Mesh" else 1e-6  # meshes store float32 points
    assert np.allclose(lo, want_lo, atol=tol + 1e-12) and np.allclose(hi, want_hi, atol=tol + 1e-12)


@pytest.mark.parametrize("up", ["Y", "Z"])
def test_authored_extent_is_computed_extent(up):
    stage = _all_symbols_stage(up)
    n = 0
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Boundable):
            b = UsdGeom.Boundable(prim)
            authored = b.GetExtentAttr().Get()
            assert authored is not None, prim.GetPath()
            computed = UsdGeom.Boundable.ComputeExtentFromPlugins(b, Usd.TimeCode.Default())
            assert np.array_equal(np.array(authored), np.array(computed)), prim.GetPath()
            n += 1
    assert n >= 12


def _all_symbols_stage(up, tmp=None):
    stage = new_stage(up)
    for name in PRIMITIVE_NAMES:
        define_symbol(stage, f"/World/{name}", symbol_spec(name, color=(0.8, 0.2, 0.1)), up_axis=up)
    define_symbol(stage, "/World/frustum", symbol_spec("cone", {"radius2": 0.2}), up_axis=up)
    define_symbol(stage, "/World/boxseg", symbol_spec("box", {"segments": 2}), up_axis=up)
    define_symbol(stage, "/World/pyramid", symbol_spec(str(SAMPLE_OBJ)), up_axis=up)
    define_symbol(stage, "/World/allmesh", symbol_spec("cylinder"), up_axis=up, as_mesh=True)
    return stage


@pytest.mark.parametrize("up", ["Y", "Z"])
def test_stage_of_all_symbols_validates(up, tmp_path):
    stage = _all_symbols_stage(up)
    other = new_stage(up, default_prim="Asset")
    define_symbol(other, "/Asset/Ball", symbol_spec("sphere"), up_axis=up)
    save_stage(other, tmp_path / "asset.usda")
    define_symbol(stage, "/World/ref", symbol_spec(str(tmp_path / "asset.usda")), up_axis=up)
    assert validation_errors(stage) == []
    out = save_stage(stage, tmp_path / "all.usda")
    reopened = Usd.Stage.Open(str(out))
    assert validation_errors(reopened) == []


def test_native_types_and_as_mesh():
    stage = new_stage("Y")
    for name in PRIMITIVE_NAMES:
        define_symbol(stage, f"/World/{name}", symbol_spec(name), as_mesh=True)
        geom = stage.GetPrimAtPath(f"/World/{name}/Geom")
        assert geom.GetTypeName() == "Mesh"
        m = UsdGeom.Mesh(geom)
        assert m.GetSubdivisionSchemeAttr().Get() == "none"
        want = build_primitive(name, up_axis="Y")
        assert np.allclose(np.array(m.GetPointsAttr().Get()), want.points, atol=1e-6)
        assert list(m.GetFaceVertexIndicesAttr().Get()) == want.face_vertex_indices.tolist()
        assert m.GetNormalsInterpolation() == want.normals_interpolation
        assert len(m.GetNormalsAttr().Get()) == len(want.normals)


def test_cube_scale_and_lift_on_both_axes():
    for up, translate, scale in (("Y", (0, 2, 0), (3, 4, 2)), ("Z", (0, 0, 2), (3, 2, 4))):
        stage = new_stage(up)
        define_symbol(stage, "/World/B", symbol_spec("box", {"length": 2, "width": 3, "height": 4}), up_axis=up)
        cube = UsdGeom.Cube(stage.GetPrimAtPath("/World/B/Geom"))
        assert cube.GetSizeAttr().Get() == 1.0
        ops = {op.GetOpName(): op.Get() for op in cube.GetOrderedXformOps()}
        assert ops["xformOp:translate"] == Gf.Vec3d(*translate)
        assert ops["xformOp:scale"] == Gf.Vec3f(*scale)
    stage = new_stage("Z")
    define_symbol(stage, "/World/C", symbol_spec("cone", {"height": 3}), up_axis="Z")
    cone = UsdGeom.Cone(stage.GetPrimAtPath("/World/C/Geom"))
    assert cone.GetAxisAttr().Get() == "Z" and cone.GetHeightAttr().Get() == 3


def test_display_color_on_geometry():
    stage = new_stage("Y")
    define_symbol(stage, "/World/S", symbol_spec("sphere", color=(0.25, 0.5, 1.0)))
    define_symbol(stage, "/World/T", symbol_spec("torus", color=[1, 0, 0]))
    for p in ("/World/S/Geom", "/World/T/Geom"):
        pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(p)).GetPrimvar("displayColor")
        assert pv.GetInterpolation() == "constant"
    assert tuple(UsdGeom.Gprim(stage.GetPrimAtPath("/World/S/Geom")).GetDisplayColorAttr().Get()[0]) == (0.25, 0.5, 1.0)


def test_class_specifier_kept_and_instances_follow_the_pivot():
    stage = new_stage("Y")
    stage.CreateClassPrim("/Symbols")
    stage.CreateClassPrim("/Symbols/Cyl")
    root = define_symbol(stage, "/Symbols/Cyl", symbol_spec("cylinder", {"radius": 1, "height": 2}))
    assert root.GetSpecifier() == Sdf.SpecifierClass and root.GetTypeName() == "Xform"
    inst = UsdGeom.Xform.Define(stage, "/World/I")
    inst.GetPrim().GetReferences().AddInternalReference("/Symbols/Cyl")
    inst.GetPrim().SetInstanceable(True)
    inst.AddTranslateOp().Set(Gf.Vec3d(5, 1, 0))
    inst.AddScaleOp().Set(Gf.Vec3f(1, 3, 1))
    assert inst.GetPrim().IsInstance()
    lo, hi = world_range(inst.GetPrim())
    assert np.allclose(lo, (4, 1, -1)) and np.allclose(hi, (6, 7, 1))  # base at the instance's origin
    assert validation_errors(stage) == []


# ---------------------------------------------------------------- mesh files
def test_mesh_file_round_trip(tmp_path):
    import trimesh

    src = trimesh.creation.annulus(r_min=0.5, r_max=1.0, height=0.5, sections=12)
    path = tmp_path / "ring.obj"
    src.export(path)
    stage = new_stage("Z")
    define_symbol(stage, "/World/R", symbol_spec(str(path)), up_axis="Z")
    m = UsdGeom.Mesh(stage.GetPrimAtPath("/World/R/Geom"))
    pts = np.array(m.GetPointsAttr().Get())
    read = load_mesh_file(path)
    assert np.allclose(pts, read.points, atol=1e-6)
    assert np.allclose(np.sort(pts, axis=0), np.sort(src.vertices, axis=0), atol=1e-6)
    assert len(m.GetFaceVertexCountsAttr().Get()) == len(src.faces)
    assert m.GetExtentAttr().Get() is not None


def test_mesh_file_normals_are_copied(tmp_path):
    import trimesh

    src = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    path = tmp_path / "ball.obj"
    src.export(path, include_normals=True)
    stage = new_stage("Y")
    define_symbol(stage, "/World/B", symbol_spec(str(path)))
    m = UsdGeom.Mesh(stage.GetPrimAtPath("/World/B/Geom"))
    assert m.GetNormalsInterpolation() == "vertex"
    n = np.array(m.GetNormalsAttr().Get())
    p = np.array(m.GetPointsAttr().Get())
    assert np.allclose(n, p, atol=1e-3)


def test_sample_mesh_relative_to_its_table(tmp_path):
    spec = symbol_spec("meshes/pyramid.obj", source=SAMPLE_OBJ.parent.parent / "symbols.csv", where=3)
    assert spec.kind == "mesh" and Path(spec.source) == SAMPLE_OBJ
    stage = new_stage("Y")
    lo, hi = world_range(define_symbol(stage, "/World/P", spec))
    assert np.allclose(lo, (-0.5, 0, -0.5)) and np.allclose(hi, (0.5, 1, 0.5))


# ---------------------------------------------------------------- USD files
def _asset(tmp_path, up="Y", mpu=1.0, default=True):
    other = new_stage(up, meters_per_unit=mpu, default_prim="Asset" if default else None)
    if not default:
        UsdGeom.Xform.Define(other, "/Asset")
    define_symbol(other, "/Asset/Post", symbol_spec("cylinder", {"radius": 0.1, "height": 2}), up_axis=up)
    UsdGeom.Xform.Define(other, "/Other")
    define_symbol(other, "/Other/Ball", symbol_spec("sphere", {"radius": 0.5}), up_axis=up)
    return save_stage(other, tmp_path / f"asset_{up}_{mpu}_{default}.usda")


def test_usd_file_is_referenced_not_copied(tmp_path):
    path = _asset(tmp_path)
    stage = new_stage("Y")
    define_symbol(stage, "/World/A", symbol_spec(str(path), color=(0, 1, 0)))
    geom = stage.GetPrimAtPath("/World/A/Geom")
    assert geom.HasAuthoredReferences()
    spec = stage.GetRootLayer().GetPrimAtPath("/World/A/Geom")
    assert not spec.nameChildren  # nothing copied into our layer
    assert stage.GetPrimAtPath("/World/A/Geom/Post/Geom").GetTypeName() == "Cylinder"
    lo, hi = world_range(stage.GetPrimAtPath("/World/A"))
    assert np.allclose(lo, (-0.1, 0, -0.1)) and np.allclose(hi, (0.1, 2, 0.1))
    # an edit of the file shows through the reference
    layer = Sdf.Layer.FindOrOpen(str(path))
    layer.GetAttributeAtPath("/Asset/Post/Geom.height").default = 4.0
    assert stage.GetPrimAtPath("/World/A/Geom/Post/Geom").GetAttribute("height").Get() == 4.0


def test_usd_prim_path_and_missing_default_prim(tmp_path):
    path = _asset(tmp_path, default=False)
    with pytest.raises(InputError) as exc:
        define_symbol(new_stage("Y"), "/World/A", symbol_spec(str(path)))
    assert str(exc.value) == f"{path}: has no defaultPrim; name the prim (file.usda</Prim>)"
    stage = new_stage("Y")
    define_symbol(stage, "/World/A", symbol_spec(f"{path}</Other/Ball>"))
    refs = stage.GetRootLayer().GetPrimAtPath("/World/A/Geom").referenceList.prependedItems
    assert refs[0].primPath == "/Other/Ball"
    assert stage.GetPrimAtPath("/World/A/Geom/Geom").GetTypeName() == "Sphere"
    with pytest.raises(InputError) as exc:
        define_symbol(stage, "/World/B", symbol_spec(str(path), {"prim_path": "/Nope"}))
    assert str(exc.value) == f"{path}:</Nope>: no such prim"


def test_usd_file_with_other_up_axis_and_units_is_fitted(tmp_path):
    path = _asset(tmp_path, up="Z", mpu=0.01)  # a Z-up centimetre asset: a 2 cm post
    stage = new_stage("Y")  # metres
    define_symbol(stage, "/World/A", symbol_spec(str(path)))
    assert stage.GetPrimAtPath("/World/A/Geom/Asset").HasAuthoredReferences()
    lo, hi = world_range(stage.GetPrimAtPath("/World/A"))
    assert np.allclose(lo, (-0.001, 0, -0.001)) and np.allclose(hi, (0.001, 0.02, 0.001))
    assert validation_errors(stage) == []


def test_usd_reference_is_relative_on_a_saved_layer(tmp_path):
    path = _asset(tmp_path)
    stage = Usd.Stage.CreateNew(str(tmp_path / "sub" / "scene.usda"))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    define_symbol(stage, "/S", symbol_spec(str(path)))
    refs = stage.GetRootLayer().GetPrimAtPath("/S/Geom").referenceList.prependedItems
    assert refs[0].assetPath == "../" + path.name
    assert stage.GetPrimAtPath("/S/Geom/Post").IsValid()


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("name,params,message", [
    ("Pyramid", None, "symbols.csv:7: unknown symbol 'Pyramid' (known: box, sphere, geosphere, cylinder, cone, "
                      "tube, torus, teapot, or a mesh file .obj/.stl/.ply/.off/.glb/.gltf or USD file "
                      ".usda/.usdc/.usd/.usdz)"),
    ("cylinder", {"radius": "-1"}, "symbols.csv:7: cylinder: parameter 'radius' must be > 0, got -1"),
    ("cylinder", {"radios": 1}, "symbols.csv:7: cylinder: unknown parameter 'radios' (allowed: radius, height, "
                                "sides, height_segments, cap_segments)"),
    ("SPHERE", {"segments": "x"}, "symbols.csv:7: sphere: parameter 'segments' must be a number, got 'x'"),
    ("torus", {"radius2": float("inf")}, "symbols.csv:7: torus: parameter 'radius2' must be finite, got inf"),
    ("missing.obj", None, "symbols.csv:7: mesh file 'missing.obj' not found (missing.obj)"),
    ("mesh", None, "symbols.csv:7: mesh symbol needs a 'file' parameter"),
])
def test_symbol_spec_errors(name, params, message):
    with pytest.raises(InputError) as exc:
        symbol_spec(name, params, source="symbols.csv", where=7)
    assert str(exc.value) == message


def test_symbol_spec_more_errors(tmp_path):
    with pytest.raises(InputError) as exc:
        symbol_spec(str(SAMPLE_OBJ), {"scale": 2}, source="t.json", where="symbols[2]")
    assert str(exc.value) == "t.json:symbols[2]: mesh symbol: unknown parameter 'scale' (allowed: up_axis, units, meters_per_unit)"
    with pytest.raises(InputError) as exc:
        symbol_spec("box", color=(1, 0), source="t.csv", where=2)
    assert str(exc.value) == "t.csv:2: color must be three finite numbers >= 0, got (1, 0)"
    with pytest.raises(InputError) as exc:
        symbol_spec("a.usda</World>", source=tmp_path / "t.csv", where=2)
    assert str(exc.value) == f"{tmp_path / 't.csv'}:2: usd file 'a.usda' not found ({tmp_path / 'a.usda'})"
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\nthis is not usd {\n")
    with pytest.raises(InputError) as exc:
        define_symbol(new_stage("Y"), "/World/X", symbol_spec(str(bad)))
    assert str(exc.value).startswith(f"{bad}: cannot open as USD")
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"not a ply")
    with pytest.raises(InputError) as exc:
        define_symbol(new_stage("Y"), "/World/X", symbol_spec(str(junk)))
    assert str(exc.value).startswith(f"{junk}: ")


def test_symbol_spec_fills_defaults():
    s = symbol_spec("Teapot")
    assert s == SymbolSpec("teapot", {"radius": 0.5, "segments": 4, "body": True, "handle": True,
                                      "spout": True, "lid": True})
    assert symbol_spec("tube", {"radius1": "2", "radius2": 1}).params["radius1"] == 2.0
    # a hand-made spec is validated when it is authored
    with pytest.raises(ValueError, match="unknown parameter 'radius'"):
        define_symbol(new_stage("Y"), "/World/X", SymbolSpec("box", {"radius": 1}))


# ---------------------------------------------------------------- generic builders vs USD's own extents
@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_generic_builders_match_usd_gprim_extents(axis):
    from hierusd.geometry import primitives as P

    stage = Usd.Stage.CreateInMemory()

    def usd_extent(typ, **attrs):
        prim = stage.DefinePrim(f"/G{len(list(stage.Traverse()))}", typ)
        for k, v in attrs.items():
            prim.GetAttribute(k).Set(v)
        return np.array(UsdGeom.Boundable.ComputeExtentFromPlugins(UsdGeom.Boundable(prim), Usd.TimeCode.Default()))

    checks = [
        (P.cylinder_mesh(0.7, 0.7, 3.0, 32, axis=axis), usd_extent("Cylinder", radius=0.7, height=3.0, axis=axis)),
        (P.cylinder_mesh(0.7, 0.0, 3.0, 32, axis=axis), usd_extent("Cone", radius=0.7, height=3.0, axis=axis)),
        (P.cylinder_mesh(0.7, 0.2, 3.0, 32, axis=axis),
         usd_extent("Cylinder_1", radiusBottom=0.7, radiusTop=0.2, height=3.0, axis=axis)),
        (P.capsule_mesh(0.4, 1.5, 32, 8, axis=axis), usd_extent("Capsule", radius=0.4, height=1.5, axis=axis)),
        (P.capsule_mesh(0.5, 1.0, 32, 8, axis=axis, radius_top=0.3),
         usd_extent("Capsule_1", radiusBottom=0.5, radiusTop=0.3, height=1.0, axis=axis)),
        (P.plane_mesh(2.0, 5.0, axis), usd_extent("Plane", width=2.0, length=5.0, axis=axis)),
        (P.uv_sphere(1.2, 32), usd_extent("Sphere", radius=1.2)),
        (P.cube_mesh(3.0), usd_extent("Cube", size=3.0)),
    ]
    for mesh, want in checks:
        assert np.allclose(mesh.extent, want, atol=1e-6), (mesh.extent, want)
