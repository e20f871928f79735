"""Material binding and UsdPreviewSurface networks as USD resolves them; textures found and decoded."""
import math

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdUtils

from hierusd.geometry import looks
from hierusd.images.srgb import srgb_decode
from hierusd.images.textures import read_texture
from hierusd.render.extract import extract_scene


def _write_png(path, pixels):
    import OpenImageIO as oiio

    a = np.asarray(pixels)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(a.shape[1], a.shape[0], a.shape[2], "uint8" if a.dtype == np.uint8 else
                                       "uint16" if a.dtype == np.uint16 else "float"))
    out.write_image(a)
    out.close()


def _grid_mesh(stage, path, n=2):
    """A square of n x n quads in z = 0 with st = (x, y) per vertex (0..1)."""
    m = UsdGeom.Mesh.Define(stage, path)
    xs = np.linspace(0, 1, n + 1)
    pts = [(x, y, 0.0) for y in xs for x in xs]
    m.CreatePointsAttr(pts)
    m.CreateFaceVertexCountsAttr([4] * n * n)
    idx = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            idx += [a, a + 1, a + n + 2, a + n + 1]
    m.CreateFaceVertexIndicesAttr(idx)
    pv = UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
    pv.Set([(p[0], p[1]) for p in pts])
    return m


def _material(stage, path, diffuse=None):
    mat = UsdShade.Material.Define(stage, path)
    ps = UsdShade.Shader.Define(stage, path + "/PS")
    ps.CreateIdAttr("UsdPreviewSurface")
    if diffuse is not None:
        ps.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(diffuse)
    mat.CreateSurfaceOutput().ConnectToSource(ps.ConnectableAPI(), "surface")
    return mat, ps


def _texture(stage, path, file, st_reader="st", output="rgb"):
    tex = UsdShade.Shader.Define(stage, path)
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
    rd = UsdShade.Shader.Define(stage, path + "Reader")
    rd.CreateIdAttr("UsdPrimvarReader_float2")
    rd.CreateInput("varname", Sdf.ValueTypeNames.String).Set(st_reader)
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(rd.ConnectableAPI(), "result")
    tex.CreateOutput(output, Sdf.ValueTypeNames.Float3 if output == "rgb" else Sdf.ValueTypeNames.Float)
    return tex, rd


def _bind(prim, mat, strength=None, purpose=None):
    api = UsdShade.MaterialBindingAPI.Apply(prim)
    kw = {}
    if strength is not None:
        kw["bindingStrength"] = strength
    if purpose is not None:
        kw["materialPurpose"] = purpose
    api.Bind(mat, **kw)


def _colors(dl):
    return {b.name: tuple(round(float(x), 6) for x in b.material.value("diffuseColor")) if b.material else None
            for b in dl.batches}


# ----------------------------------------------------------------------------- binding


def test_preview_purpose_strength_and_collections_resolve_as_usd_does():
    s = Usd.Stage.CreateInMemory()
    red, _ = _material(s, "/Looks/Red", (1, 0, 0))
    green, _ = _material(s, "/Looks/Green", (0, 1, 0))
    blue, _ = _material(s, "/Looks/Blue", (0, 0, 1))
    UsdGeom.Xform.Define(s, "/W")
    for name in ("A", "B", "C", "D"):
        UsdGeom.Cube.Define(s, f"/W/{name}").AddTranslateOp().Set((3 * "ABCD".index(name), 0, 0))
    _bind(s.GetPrimAtPath("/W/A"), red)
    _bind(s.GetPrimAtPath("/W/A"), green, purpose="preview")  # preview wins over allPurpose
    _bind(s.GetPrimAtPath("/W"), blue, strength=UsdShade.Tokens.strongerThanDescendants)
    _bind(s.GetPrimAtPath("/W/B"), red)  # weaker than the parent's strongerThanDescendants
    _bind(s.GetPrimAtPath("/W/C"), red, purpose="full")  # a purpose the rasteriser does not draw
    coll = Usd.CollectionAPI.Apply(s.GetPrimAtPath("/W"), "reds")
    coll.CreateIncludesRel().AddTarget("/W/D")
    UsdShade.MaterialBindingAPI(s.GetPrimAtPath("/W")).Bind(coll, red, "reds",
                                                             UsdShade.Tokens.strongerThanDescendants)
    dl = extract_scene(s)
    got = _colors(dl)
    want = {}
    for b in dl.batches:  # the oracle: USD's own resolution for the preview purpose
        m, _ = UsdShade.MaterialBindingAPI(s.GetPrimAtPath(b.name)).ComputeBoundMaterial("preview")
        want[b.name] = {"/Looks/Red": (1, 0, 0), "/Looks/Green": (0, 1, 0), "/Looks/Blue": (0, 0, 1)}[
            str(m.GetPath())]
    assert got == {k: tuple(float(x) for x in v) for k, v in want.items()}
    assert set(got.values()) >= {(1.0, 0.0, 0.0), (0.0, 0.0, 1.0)}


def test_geom_subsets_take_their_own_material_per_face():
    s = Usd.Stage.CreateInMemory()
    m = _grid_mesh(s, "/Grid", n=2)  # 4 faces
    red, _ = _material(s, "/Looks/Red", (1, 0, 0))
    blue, _ = _material(s, "/Looks/Blue", (0, 0, 1))
    _bind(m.GetPrim(), red)
    api = UsdShade.MaterialBindingAPI(m.GetPrim())
    sub = api.CreateMaterialBindSubset("right", [1, 3])
    _bind(sub.GetPrim(), blue)
    dl = extract_scene(s)
    by = {tuple(b.material.value("diffuseColor")): b for b in dl.batches}
    assert set(by) == {(1.0, 0.0, 0.0), (0.0, 0.0, 1.0)}
    # the triangles of each batch are the faces of its subset (x > 0.5 for the right column)
    right = by[(0.0, 0.0, 1.0)]
    left = by[(1.0, 0.0, 0.0)]
    assert right.points is left.points  # one tessellation
    cx = lambda b: b.points[b.triangles].mean(axis=1)[:, 0]  # noqa: E731
    assert np.all(cx(right) > 0.5) and np.all(cx(left) < 0.5)
    assert len(right.triangles) == len(left.triangles) == 4
    assert {b.prim_id for b in dl.batches} == {0} and dl.prim_paths == ("/Grid",)


def test_instances_bound_to_different_materials_share_the_prototype_tessellation():
    s = Usd.Stage.CreateInMemory()
    red, _ = _material(s, "/Looks/Red", (1, 0, 0))
    blue, _ = _material(s, "/Looks/Blue", (0, 0, 1))
    proto = s.CreateClassPrim("/Proto")
    UsdGeom.Cube.Define(s, "/Proto/Box")
    for k, mat in enumerate((red, blue, red)):
        p = s.DefinePrim(f"/I{k}", "Xform")
        p.GetReferences().AddInternalReference(proto.GetPath())
        p.SetInstanceable(True)
        _bind(p, mat)
    dl = extract_scene(s)
    assert {tuple(b.material.value("diffuseColor")): len(b.instances) for b in dl.batches} == {
        (1.0, 0.0, 0.0): 2, (0.0, 0.0, 1.0): 1}
    assert dl.batches[0].points is dl.batches[1].points


def test_materialx_only_material_warns_once_and_draws_display_color():
    s = Usd.Stage.CreateInMemory()
    mat = UsdShade.Material.Define(s, "/Looks/X")
    sh = UsdShade.Shader.Define(s, "/Looks/X/S")
    sh.CreateIdAttr("ND_standard_surface_surfaceshader")
    mat.CreateSurfaceOutput("mtlx").ConnectToSource(sh.ConnectableAPI(), "out")
    for k in range(2):
        c = UsdGeom.Cube.Define(s, f"/C{k}")
        c.CreateDisplayColorAttr([(0.2, 0.4, 0.6)])
        _bind(c.GetPrim(), mat)
    dl = extract_scene(s, warnings=(warn := []))
    assert all(b.material is None for b in dl.batches)
    assert [tuple(round(x, 6) for x in b.color) for b in dl.batches] == [(0.2, 0.4, 0.6)] * 2
    assert warn == ["</Looks/X>: the material has no UsdPreviewSurface surface (only mtlx:surface), which the "
                    "rasteriser does not read (MaterialX, glslfx, MDL and OSL networks are not evaluated); its "
                    "prims are drawn with their displayColor"]


# ----------------------------------------------------------------------------- networks


def test_inputs_follow_interface_inputs_and_node_graph_outputs(tmp_path):
    _write_png(tmp_path / "t.png", np.full((2, 2, 3), 200, np.uint8))
    s = Usd.Stage.CreateNew(str(tmp_path / "a.usda"))
    mat, ps = _material(s, "/Looks/M")
    ng = UsdShade.NodeGraph.Define(s, "/Looks/M/Graph")
    tex, rd = _texture(s, "/Looks/M/Graph/Tex", "./t.png")
    ng.CreateOutput("color", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    ps.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(ng.ConnectableAPI(), "color")
    # roughness from a material interface input, through a NodeGraph interface input
    mat.CreateInput("rough", Sdf.ValueTypeNames.Float).Set(0.25)
    ng.CreateInput("rough", Sdf.ValueTypeNames.Float).ConnectToSource(mat.ConnectableAPI(), "rough",
                                                                       UsdShade.AttributeType.Input)
    ng.CreateOutput("rough", Sdf.ValueTypeNames.Float).ConnectToSource(ng.ConnectableAPI(), "rough",
                                                                        UsdShade.AttributeType.Input)
    ps.CreateInput("roughness", Sdf.ValueTypeNames.Float).ConnectToSource(ng.ConnectableAPI(), "rough")
    # the reader's varname from the interface
    mat.CreateInput("stName", Sdf.ValueTypeNames.String).Set("uv")
    rd.GetInput("varname").ConnectToSource(mat.ConnectableAPI(), "stName", UsdShade.AttributeType.Input)
    m = _grid_mesh(s, "/Grid")
    UsdGeom.PrimvarsAPI(m).CreatePrimvar("uv", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying).Set(
        [(0.5, 0.5)] * 16)
    _bind(m.GetPrim(), mat)
    (b,) = extract_scene(s).batches
    t = b.material.table
    assert t[looks.I_DIFFUSE, looks.C_KIND] == looks.K_TEXTURE
    assert t[looks.I_ROUGHNESS, looks.C_KIND] == looks.K_CONST and t[looks.I_ROUGHNESS, looks.C_VALUE] == 0.25
    assert b.material.primvars == ("uv",) and b.material.st_slot == 0
    assert b.varyings.shape == (1, len(b.points), 4)  # faceVarying uv: unwelded with the mesh
    np.testing.assert_array_equal(b.varyings[0, :, :2], 0.5)


def test_transform2d_chain_folds_into_the_spec_formula(tmp_path):
    """result = in x scale, rotated counter-clockwise by rotation degrees, then translated; two in a chain compose."""
    _write_png(tmp_path / "t.png", np.full((2, 2, 3), 128, np.uint8))
    s = Usd.Stage.CreateNew(str(tmp_path / "a.usda"))
    mat, ps = _material(s, "/Looks/M")
    tex, rd = _texture(s, "/Looks/M/Tex", "./t.png")
    params = [((2.0, 0.5), 30.0, (0.25, -1.0)), ((1.5, 1.5), -75.0, (3.0, 0.5))]
    src = rd
    for k, (sc, rot, tr) in enumerate(params):
        t2 = UsdShade.Shader.Define(s, f"/Looks/M/T2d{k}")
        t2.CreateIdAttr("UsdTransform2d")
        t2.CreateInput("in", Sdf.ValueTypeNames.Float2).ConnectToSource(src.ConnectableAPI(), "result")
        t2.CreateInput("scale", Sdf.ValueTypeNames.Float2).Set(sc)
        t2.CreateInput("rotation", Sdf.ValueTypeNames.Float).Set(rot)
        t2.CreateInput("translation", Sdf.ValueTypeNames.Float2).Set(tr)
        t2.CreateOutput("result", Sdf.ValueTypeNames.Float2)
        src = t2
    tex.GetInput("st").ConnectToSource(src.ConnectableAPI(), "result")
    ps.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    _bind(_grid_mesh(s, "/Grid").GetPrim(), mat)
    (b,) = extract_scene(s).batches
    a, bb, c, d, e, f = b.material.table[looks.I_DIFFUSE, looks.C_XF:looks.C_XF + 6]
    rng = np.random.default_rng(0)
    for st in rng.uniform(-2, 2, size=(20, 2)):
        want = np.array(st, dtype=np.float64)
        for sc, rot, tr in params:
            want = want * sc
            r = math.radians(rot)
            want = np.array([want[0] * math.cos(r) - want[1] * math.sin(r),
                             want[0] * math.sin(r) + want[1] * math.cos(r)]) + tr
        got = (a * st[0] + bb * st[1] + c, d * st[0] + e * st[1] + f)
        np.testing.assert_allclose(got, want, atol=1e-6)


def test_scale_bias_fallback_wrap_and_outputs_reach_the_table(tmp_path):
    _write_png(tmp_path / "t.png", np.full((2, 2, 4), 100, np.uint8))
    s = Usd.Stage.CreateNew(str(tmp_path / "a.usda"))
    mat, ps = _material(s, "/Looks/M")
    tex, _rd = _texture(s, "/Looks/M/Tex", "./t.png", output="a")
    tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set((2, 2, 2, 0.5))
    tex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set((-1, -1, -1, 0.25))
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("mirror")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
    ps.CreateInput("opacity", Sdf.ValueTypeNames.Float).ConnectToSource(tex.ConnectableAPI(), "a")
    _bind(_grid_mesh(s, "/Grid").GetPrim(), mat)
    dl = extract_scene(s)
    row = dl.batches[0].material.table[looks.I_OPACITY]
    assert row[looks.C_KIND] == looks.K_TEXTURE and (row[looks.C_CHAN], row[looks.C_WIDTH]) == (3, 1)
    assert tuple(row[looks.C_SCALE:looks.C_SCALE + 4]) == (2, 2, 2, 0.5)
    assert tuple(row[looks.C_BIAS:looks.C_BIAS + 4]) == (-1, -1, -1, 0.25)
    assert (row[looks.C_WRAP_S], row[looks.C_WRAP_T]) == (looks.WRAP_MIRROR, looks.WRAP_CLAMP)
    assert tuple(row[looks.C_FALLBACK:looks.C_FALLBACK + 4]) == (0, 0, 0, 1)
    assert dl.textures is not None and dl.textures.levels[0, 0, 3] == 4


def test_missing_texture_warns_once_naming_material_and_file_then_uses_the_fallback(tmp_path):
    s = Usd.Stage.CreateNew(str(tmp_path / "a.usda"))
    mat, ps = _material(s, "/Looks/M")
    tex, _rd = _texture(s, "/Looks/M/Tex", "./nope.png")
    tex.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set((0.1, 0.2, 0.3, 1.0))
    ps.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    for k in range(3):
        _bind(_grid_mesh(s, f"/G{k}").GetPrim(), mat)
    dl = extract_scene(s, warnings=(warn := []))
    assert warn == [f"{tmp_path / 'a.usda'}:</Looks/M>: texture './nope.png' is not found (relative to the layer "
                    "that authors it); the fallback is used"]
    assert {tuple(np.round(b.material.value("diffuseColor"), 6)) for b in dl.batches} == {(0.1, 0.2, 0.3)}
    (tmp_path / "bad.png").write_bytes(b"not a png")
    tex.GetInput("file").Set("./bad.png")
    extract_scene(s, warnings=(warn := []))
    assert len(warn) == 1 and warn[0].startswith(f"{tmp_path / 'a.usda'}:</Looks/M>: texture './bad.png' cannot be read (")


# ----------------------------------------------------------------------------- files


def test_textures_resolve_relative_to_the_authoring_layer_inside_usdz_and_udim(tmp_path):
    (tmp_path / "sub" / "tex").mkdir(parents=True)
    _write_png(tmp_path / "sub" / "tex" / "c.png", np.full((2, 2, 3), (255, 0, 0), np.uint8))
    for tile, val in ((1001, 50), (1012, 150)):
        _write_png(tmp_path / "sub" / "tex" / f"u.{tile}.png", np.full((2, 2, 3), val, np.uint8))
    asset = Usd.Stage.CreateNew(str(tmp_path / "sub" / "asset.usda"))
    mat, ps = _material(asset, "/Asset/Looks/M")
    tex, _ = _texture(asset, "/Asset/Looks/M/Tex", "./tex/c.png")
    ps.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    utex, _ = _texture(asset, "/Asset/Looks/M/UTex", "./tex/u.<UDIM>.png", output="r")
    ps.CreateInput("roughness", Sdf.ValueTypeNames.Float).ConnectToSource(utex.ConnectableAPI(), "r")
    g = _grid_mesh(asset, "/Asset/Grid")
    _bind(g.GetPrim(), mat)
    asset.SetDefaultPrim(asset.GetPrimAtPath("/Asset"))
    asset.Save()
    assert UsdUtils.CreateNewUsdzPackage(str(tmp_path / "sub" / "asset.usda"), str(tmp_path / "asset.usdz"))
    for source in ("sub/asset.usda", "asset.usdz"):
        top = Usd.Stage.CreateNew(str(tmp_path / f"top_{source.replace('/', '_')}.usda"))
        top.DefinePrim("/World").GetReferences().AddReference("./" + source)
        dl = extract_scene(top, warnings=(warn := []))
        assert warn == [], (source, warn)
        ts = dl.textures
        assert len(ts.names) == 3, ts.names
        assert ts.slots[1, 0] == 1 and ts.slots[1, 1] >= 0 and ts.slots[1, 1 + 11] >= 0  # 1001, 1012
        assert (ts.slots[1, 1:] >= 0).sum() == 2
        half = looks.half_table()
        first = half[ts.texels[ts.levels[ts.slots[0, 1], 0, 0]:][:3]]
        np.testing.assert_allclose(first, (1.0, 0.0, 0.0), atol=1e-3)
        if source.endswith(".usdz"):
            assert all(".usdz[" in n for n in ts.names)


@pytest.mark.parametrize("space", ["auto", "raw", "sRGB"])
def test_color_spaces_decode_by_their_formula(tmp_path, space):
    from PIL import Image

    v = np.arange(0, 256, 5, dtype=np.uint8)
    rgb = np.stack([v, v[::-1], np.full_like(v, 64)], axis=-1)[None].repeat(2, axis=0)
    Image.fromarray(rgb, "RGB").save(tmp_path / "c.png")
    Image.fromarray(rgb[..., 0], "L").save(tmp_path / "g.png")
    Image.fromarray(np.dstack([rgb, np.full(rgb.shape[:2], 128, np.uint8)]), "RGBA").save(tmp_path / "a.png")
    lin = srgb_decode(rgb)
    raw = rgb / 255.0
    got = read_texture(tmp_path / "c.png", color_space=space).pixels
    np.testing.assert_allclose(got, raw if space == "raw" else lin, atol=1e-6)
    g = read_texture(tmp_path / "g.png", color_space=space).pixels[..., 0]
    np.testing.assert_allclose(g, lin[..., 0] if space == "sRGB" else raw[..., 0], atol=1e-6)  # auto: 1 channel raw
    a = read_texture(tmp_path / "a.png", color_space=space).pixels
    assert np.allclose(a[..., 3], 128 / 255.0)  # alpha is never decoded


def test_sixteen_bit_cmyk_jpeg_exr_and_tx_read(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from PIL import Image

    v16 = (np.arange(12, dtype=np.uint16).reshape(2, 2, 3) * 5000)
    _write_png(tmp_path / "h.png", v16)
    got = read_texture(tmp_path / "h.png").pixels  # 16-bit: raw under auto
    np.testing.assert_allclose(got, v16 / 65535.0, atol=1e-6)
    cmyk = np.zeros((4, 6, 4), np.uint8)
    cmyk[..., 0] = 200
    cmyk[..., 3] = 10
    Image.fromarray(cmyk, "CMYK").save(tmp_path / "c.jpg", quality=100)
    want = np.asarray(Image.open(tmp_path / "c.jpg").convert("RGB"), dtype=np.float64)  # PIL's conversion: the oracle
    got = read_texture(tmp_path / "c.jpg", color_space="raw").pixels
    assert got.shape == (4, 6, 3)
    assert np.abs(got * 255 - want).max() <= 2.0
    f = np.random.default_rng(1).random((3, 5, 3)).astype(np.float32) * 4
    _write_png(tmp_path / "f.exr", f)
    np.testing.assert_array_equal(read_texture(tmp_path / "f.exr").pixels, f)  # float: raw
    maketx = Path(sys.executable).with_name("maketx")
    if maketx.exists():
        subprocess.run([str(maketx), str(tmp_path / "f.exr"), "-o", str(tmp_path / "f.tx"), "--wrap", "periodic"],
                       check=True, capture_output=True)
        tx = read_texture(tmp_path / "f.tx")
        np.testing.assert_allclose(tx.pixels, f, atol=1e-6)
        assert tx.wrap == ("repeat", "repeat")  # useMetadata reads the file's wrap modes
