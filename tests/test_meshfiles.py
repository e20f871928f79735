"""Mesh-file symbols keep what the file holds: normals, node trees, colours, UVs, materials, axes, units."""
import base64
import json
import shutil
import struct

import numpy as np
import pytest
import trimesh

import hierusd
from hierusd import InputError, convert_table
from hierusd.cli.main import main


# ------------------------------------------------------------------------------------------ helpers
def _stage(path):
    from pxr import Usd

    return Usd.Stage.Open(str(path))


def _convert(tmp_path, source, out="out/scene.usda", up="Y", mpu=1.0, extra="", name="s.csv"):
    syms = tmp_path / name
    syms.write_text(f"symbol,kind,source{',' + extra.split('=')[0] if extra else ''}\n"
                    f"1,mesh,{source}{',' + extra.split('=')[1] if extra else ''}\n")
    rows = tmp_path / "rows.csv"
    rows.write_text("symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\n1,1,1,1,0,0,0,0,0,0\n")
    target = tmp_path / out
    convert_table(rows, target, symbols=syms, up_axis=up, meters_per_unit=mpu)
    return target


def _meshes(stage):
    from pxr import Usd, UsdGeom

    return [p for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies())
            if p.IsA(UsdGeom.Mesh) and str(p.GetPath()).startswith("/World")]


def _gltf(path, nodes, positions, indices, normals=None, extra=None):
    """A .gltf with one triangle mesh (embedded buffer) and the given nodes (dicts, glTF form)."""
    blobs, views, accs = [], [], []

    def add(arr, ctype, typ, target=None):
        data = arr.tobytes()
        off = sum(len(b) for b in blobs)
        blobs.append(data + b"\0" * (-len(data) % 4))
        views.append({"buffer": 0, "byteOffset": off, "byteLength": len(data)})
        acc = {"bufferView": len(views) - 1, "componentType": ctype, "count": len(arr), "type": typ}
        if typ == "VEC3" and ctype == 5126:
            acc["min"], acc["max"] = arr.min(0).tolist(), arr.max(0).tolist()
        accs.append(acc)
        return len(accs) - 1

    attrs = {"POSITION": add(np.asarray(positions, np.float32), 5126, "VEC3")}
    if normals is not None:
        attrs["NORMAL"] = add(np.asarray(normals, np.float32), 5126, "VEC3")
    ind = add(np.asarray(indices, np.uint32).reshape(-1), 5125, "SCALAR")
    buf = b"".join(blobs)
    doc = {"asset": {"version": "2.0"}, "scene": 0,
           "scenes": [{"nodes": [i for i, n in enumerate(nodes) if not any(i in m.get("children", []) for m in nodes)]}],
           "nodes": nodes, "meshes": [{"name": "tri", "primitives": [{"attributes": attrs, "indices": ind}]}],
           "accessors": accs, "bufferViews": views,
           "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64,"
                        + base64.b64encode(buf).decode()}]}
    doc.update(extra or {})
    path.write_text(json.dumps(doc))
    return path


# ------------------------------------------------------------------------------------------ normals
def test_smooth_gltf_keeps_its_normals(tmp_path):
    from pxr import UsdGeom

    sphere = trimesh.creation.uv_sphere(radius=1.0, count=[24, 24])
    sphere.vertex_normals  # noqa: B018  (computed, so trimesh writes NORMAL)
    sphere.export(tmp_path / "ball.glb")
    ref = trimesh.load(tmp_path / "ball.glb", process=False, force="scene")
    ref_mesh = next(iter(ref.geometry.values()))
    want = np.asarray(ref_mesh.vertex_normals)
    stage = _stage(_convert(tmp_path, "ball.glb"))
    (mesh,) = _meshes(stage)
    m = UsdGeom.Mesh(mesh)
    assert m.GetNormalsInterpolation() == UsdGeom.Tokens.vertex
    got = np.asarray(m.GetNormalsAttr().Get())
    assert got.shape == want.shape and np.abs(got - want).max() < 1e-6
    assert np.abs(np.asarray(m.GetPointsAttr().Get()) - ref_mesh.vertices).max() < 1e-6
    # smooth: neighbouring faces share their corners' normals (one normal per point, not per face)
    assert len(got) == len(ref_mesh.vertices) < 3 * len(ref_mesh.faces)


def test_load_mesh_file_keeps_gltf_normals(tmp_path):
    sphere = trimesh.creation.icosphere(2)
    sphere.vertex_normals  # noqa: B018
    sphere.export(tmp_path / "ico.glb")
    m = hierusd.load_mesh_file(tmp_path / "ico.glb")
    assert m.normals is not None and m.normals_interpolation == "vertex"
    assert np.abs(m.normals - sphere.vertex_normals).max() < 1e-6


# ------------------------------------------------------------------------------------------ node trees
def _random_tree(rng, n):
    nodes = []
    for i in range(n):
        node = {"name": f"part {i}" if i % 3 else f"Part-{i}"}
        if i % 2:
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            node.update(translation=rng.uniform(-2, 2, 3).tolist(), rotation=q.tolist(),
                        scale=rng.uniform(0.5, 2, 3).tolist())
        else:
            t = trimesh.transformations.random_rotation_matrix(rng.random(3))
            t[:3, 3] = rng.uniform(-2, 2, 3)
            node["matrix"] = t.T.reshape(-1).tolist()
        if i % 4 != 1:
            node["mesh"] = 0
        nodes.append(node)
    for i in range(1, n):  # parents before children: a random earlier node
        nodes[int(rng.integers(0, i))].setdefault("children", []).append(i)
    return nodes


@pytest.mark.parametrize("up,mpu", [("Y", 1.0), ("Z", 0.01)])
def test_node_tree_is_named_xforms_equal_to_trimesh(tmp_path, up, mpu):
    from pxr import Usd, UsdGeom

    from hierusd.usd.gf import from_gf

    rng = np.random.default_rng(5)
    n = 23
    nodes = _random_tree(rng, n)
    path = _gltf(tmp_path / "tree.gltf", nodes, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [0, 1, 2])
    ref = trimesh.load(path, process=False, force="scene")
    stage = _stage(_convert(tmp_path, "tree.gltf", up=up, mpu=mpu))
    geom = next(p for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies())
                if p.GetName() == "Geom" and str(p.GetPath()).startswith("/World"))
    xforms = [p for p in Usd.PrimRange(geom, Usd.TraverseInstanceProxies())
              if p.GetTypeName() == "Xform" and p != geom and p.GetParent().GetName() != "Prototypes"
              and not p.IsInstance()]
    names = {p.GetName(): p for p in xforms}
    assert len(xforms) == n and len(names) == n
    conv = np.eye(4)  # the symbol's Geom: glTF (Y-up, metres) to the stage
    if up == "Z":
        conv = np.diag([1.0, 1.0, 1.0, 1.0])
        conv[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    conv = conv @ np.diag([1 / mpu, 1 / mpu, 1 / mpu, 1.0])
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    for i, node in enumerate(nodes):
        prim = names[node["name"].replace(" ", "_").replace("-", "_")]
        want = conv @ ref.graph.get(node["name"])[0]
        got = from_gf(cache.GetLocalToWorldTransform(prim))
        assert np.abs(got - want).max() < 1e-9 * max(1.0, 1 / mpu), node["name"]


def test_shared_mesh_is_authored_once_and_instanced(tmp_path):
    from pxr import Usd

    rng = np.random.default_rng(1)
    nodes = _random_tree(rng, 6)
    path = _gltf(tmp_path / "tree.gltf", nodes, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [0, 1, 2])
    stage = _stage(_convert(tmp_path, "tree.gltf"))
    protos = stage.GetPrimAtPath("/Symbols/sym_1/Geom/Prototypes")
    assert protos and protos.IsAbstract() and len(protos.GetAllChildren()) == 1
    users = [p for p in Usd.PrimRange.AllPrims(stage.GetPrimAtPath("/Symbols/sym_1/Geom"))
             if p.IsInstanceable() and p.HasAuthoredReferences()]
    assert len(users) == sum("mesh" in n for n in nodes) >= 2
    assert "def Mesh" in stage.GetRootLayer().ExportToString() and \
        stage.GetRootLayer().ExportToString().count("def Mesh") == 1
    del path


# ------------------------------------------------------------------------------------------ looks
def _textured_glb(path):
    from PIL import Image

    rng = np.random.default_rng(3)
    img = Image.fromarray((rng.random((8, 16, 3)) * 255).astype(np.uint8))
    ball = trimesh.creation.icosphere(2)
    uv = rng.random((len(ball.vertices), 2))
    mat = trimesh.visual.material.PBRMaterial(baseColorFactor=[0.5, 0.7, 0.9, 1.0], baseColorTexture=img,
                                              metallicFactor=0.25, roughnessFactor=0.75)
    ball.visual = trimesh.visual.TextureVisuals(uv=uv, material=mat)
    box = trimesh.creation.box((1, 2, 3))
    box.visual.vertex_colors = (rng.random((len(box.vertices), 4)) * 255).astype(np.uint8)
    sc = trimesh.Scene()
    sc.add_geometry(ball, node_name="ball", geom_name="ball")
    sc.add_geometry(box, node_name="box", geom_name="box",
                    transform=trimesh.transformations.translation_matrix([3, 0, 0]))
    sc.export(path)
    return img, uv, box.visual.vertex_colors


def test_gltf_texture_and_vertex_colours(tmp_path):
    from pxr import Sdf, UsdGeom, UsdShade

    img, uv, vc = _textured_glb(tmp_path / "looks.glb")
    out = _convert(tmp_path, "looks.glb")
    stage = _stage(out)
    by_name = {p.GetName(): p for p in _meshes(stage)}
    ball, box = by_name["ball"], by_name["box"]
    # texture coordinates: the file's (trimesh flips glTF's top-left v to USD's bottom-left)
    ref = trimesh.load(tmp_path / "looks.glb", process=False, force="scene")
    st = np.asarray(UsdGeom.PrimvarsAPI(ball).GetPrimvar("st").Get())
    assert np.abs(st - np.asarray(ref.geometry["ball"].visual.uv)).max() < 1e-6
    mat, _ = UsdShade.MaterialBindingAPI(ball).ComputeBoundMaterial()
    surf = mat.ComputeSurfaceSource()[0]
    assert surf.GetShaderId() == "UsdPreviewSurface"
    assert surf.GetInput("metallic").Get() == pytest.approx(0.25)
    assert surf.GetInput("roughness").Get() == pytest.approx(0.75)
    src = surf.GetInput("diffuseColor").GetConnectedSources()[0][0]
    tex = UsdShade.Shader(src.source.GetPrim())
    assert tex.GetShaderId() == "UsdUVTexture" and src.sourceName == "rgb"
    assert tex.GetInput("sourceColorSpace").Get() == "sRGB"
    chunk = (tmp_path / "looks.glb").read_bytes()
    (jlen,) = struct.unpack_from("<I", chunk, 12)
    factor = json.loads(chunk[20:20 + jlen])["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"]
    assert np.allclose(tex.GetInput("scale").Get(), factor, atol=1e-7)  # the file's factor, float32
    file = tex.GetInput("file").Get()
    assert file.path.startswith("./textures/") and file.path.endswith(".png")
    written = (out.parent / file.path).read_bytes()
    from PIL import Image
    import io

    assert np.array_equal(np.asarray(Image.open(io.BytesIO(written))), np.asarray(img))
    reader = UsdShade.Shader(tex.GetInput("st").GetConnectedSources()[0][0].source.GetPrim())
    assert reader.GetShaderId() == "UsdPrimvarReader_float2" and reader.GetInput("varname").Get() == "st"
    # vertex colours: displayColor per vertex, COLOR_0 (8-bit, normalised)
    pv = UsdGeom.PrimvarsAPI(box).GetPrimvar("displayColor")
    assert pv.GetInterpolation() == UsdGeom.Tokens.vertex
    assert np.abs(np.asarray(pv.Get()) - vc[:, :3] / 255.0).max() < 1e-6
    assert Sdf.Layer.FindOrOpen(str(out)) is not None


def test_obj_mtl_colour_texture_opacity(tmp_path):
    from pxr import UsdGeom, UsdShade

    from PIL import Image

    Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(tmp_path / "wood.png")
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 0.8 0.1 0.1\nd 0.5\nnewmtl wood\nKd 1 1 1\nmap_Kd wood.png\n")
    (tmp_path / "m.obj").write_text(
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
        "o top\nusemtl red\nf 1/1/1 2/2/1 3/3/1 4/4/1\no side\nusemtl wood\nf 1/1/1 2/2/1 5/3/1\n")
    out = _convert(tmp_path, "m.obj")
    stage = _stage(out)
    looks = {}
    for p in _meshes(stage):
        mat, _ = UsdShade.MaterialBindingAPI(p).ComputeBoundMaterial()
        looks[mat.GetPrim().GetName()] = (p, mat.ComputeSurfaceSource()[0])
    red = looks["red"][1]
    assert np.allclose(red.GetInput("diffuseColor").Get(), (0.8, 0.1, 0.1))
    assert red.GetInput("opacity").Get() == pytest.approx(0.5)
    wood_mesh, wood = looks["wood"]
    src = wood.GetInput("diffuseColor").GetConnectedSources()[0][0]
    tex = UsdShade.Shader(src.source.GetPrim())
    assert tex.GetInput("file").Get().path == "../wood.png"  # relative to out/, the file itself
    st = np.asarray(UsdGeom.PrimvarsAPI(wood_mesh).GetPrimvar("st").Get())
    assert {tuple(x) for x in st.tolist()} == {(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)}


def test_constant_base_colour_reaches_the_render(tmp_path):
    box = trimesh.creation.box((1, 1, 1))
    box.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[0.9, 0.2, 0.1, 1.0], metallicFactor=0.0))
    box.export(tmp_path / "red.glb")
    out = _convert(tmp_path, "red.glb")
    from hierusd import read_image, render_stage

    frame = render_stage(out, size=(64, 64), lights="none")  # unlit: the base colour itself (lit, the
    # UsdPreviewSurface's uncoloured specular adds to it: tests/test_looks_render.py checks that)
    centre = frame.rgba[32, 32, :3].astype(np.float64)
    assert centre.max() > 0.05
    assert np.allclose(centre / centre[0], np.array([0.9, 0.2, 0.1]) / 0.9, atol=2e-3), centre
    del read_image


# ------------------------------------------------------------------------------------------ moving
def test_moved_folder_renders_the_same_bytes(tmp_path):
    from hierusd import render_stage

    a = tmp_path / "a"
    (a / "assets").mkdir(parents=True)
    _textured_glb(a / "assets" / "looks.glb")
    sub = a / "assets" / "part.usda"
    st = hierusd.new_stage("Y", 1.0)
    from pxr import UsdGeom

    UsdGeom.Cube.Define(st, "/World/Cube").CreateSizeAttr(0.5)
    hierusd.save_stage(st, sub)
    (a / "s.csv").write_text("symbol,kind,source\n1,mesh,assets/looks.glb\n2,usd,assets/part.usda\n")
    (a / "rows.csv").write_text("symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\n1,1,1,1,0,0,0,0,0,0\n2,1,1,1,0,0,0,0,2,0\n")
    convert_table(a / "rows.csv", a / "out" / "scene.usda", symbols=a / "s.csv")
    text = (a / "out" / "scene.usda").read_text()
    assert str(tmp_path) not in text and "@../assets/part.usda@" in text
    b = tmp_path / "elsewhere" / "b"
    shutil.copytree(a, b)
    shutil.rmtree(a)
    fb = render_stage(b / "out" / "scene.usda", size=(96, 64))
    shutil.copytree(b, a)
    fa = render_stage(a / "out" / "scene.usda", size=(96, 64))
    assert fa.rgba.tobytes() == fb.rgba.tobytes() and fa.depth.tobytes() == fb.depth.tobytes()
    assert (fa.rgba[..., 3] > 0).sum() > 200  # both symbols drawn (the GLB and the referenced USD file)


# ------------------------------------------------------------------------------------------ axes and units
def _bounds(stage):
    from pxr import Usd, UsdGeom

    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    r = cache.ComputeWorldBound(stage.GetPrimAtPath("/World")).ComputeAlignedRange()
    return np.array(r.GetMin()), np.array(r.GetMax())


def test_gltf_in_a_z_up_centimetre_stage(tmp_path):
    box = trimesh.creation.box((1, 2, 3))
    box.apply_translation((0.5, 1.0, 0.25))
    box.export(tmp_path / "b.glb")
    lo_y, hi_y = _bounds(_stage(_convert(tmp_path, "b.glb", out="y.usda")))
    lo_z, hi_z = _bounds(_stage(_convert(tmp_path, "b.glb", out="z.usda", up="Z", mpu=0.01)))
    assert np.allclose(hi_y - lo_y, (1, 2, 3)) and np.allclose(lo_y, (0, 0, -1.25))
    # +Y up (metres) -> +Z up (centimetres): (x, y, z) -> 100 (x, -z, y)
    corners = np.array([[x, y, z] for x in (lo_y[0], hi_y[0]) for y in (lo_y[1], hi_y[1]) for z in (lo_y[2], hi_y[2])])
    turned = 100 * np.stack([corners[:, 0], -corners[:, 2], corners[:, 1]], axis=1)
    assert np.allclose(lo_z, turned.min(0), atol=1e-9) and np.allclose(hi_z, turned.max(0), atol=1e-9)


def test_z_up_stl_stands_upright_in_a_y_up_stage(tmp_path):
    tall = trimesh.creation.box((1, 1, 5))
    tall.apply_translation((0, 0, 2.5))  # standing on z = 0 in its Z-up file
    tall.export(tmp_path / "tall.stl")
    lo, hi = _bounds(_stage(_convert(tmp_path, "tall.stl", extra="up_axis=Z")))
    assert np.allclose(lo, (-0.5, 0, -0.5)) and np.allclose(hi, (0.5, 5, 0.5))
    lo, hi = _bounds(_stage(_convert(tmp_path, "tall.stl", out="lying.usda")))  # as the stage: no turn
    assert np.allclose(hi - lo, (1, 1, 5))
    lo, hi = _bounds(_stage(_convert(tmp_path, "tall.stl", out="mm.usda", extra="units=mm")))
    assert np.allclose(hi - lo, (0.001, 0.001, 0.005))


def test_mesh_parameters_are_checked(tmp_path):
    trimesh.creation.box().export(tmp_path / "b.glb")
    trimesh.creation.box().export(tmp_path / "b.stl")
    with pytest.raises(InputError, match="glTF specification"):
        _convert(tmp_path, "b.glb", extra="up_axis=Z")
    with pytest.raises(InputError, match="units must be one of m, cm, mm, km, in, ft, got 'parsec'"):
        _convert(tmp_path, "b.stl", extra="units=parsec")
    with pytest.raises(InputError, match="up_axis must be Y or Z"):
        _convert(tmp_path, "b.stl", extra="up_axis=X")


def test_what_is_not_kept_is_one_warning_per_kind(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    extra = {"animations": [{"channels": [], "samplers": []}, {"channels": [], "samplers": []}],
             "cameras": [{"type": "perspective", "perspective": {"yfov": 1, "znear": 0.1}}],
             "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_sheen"]}
    _gltf(tmp_path / "anim.gltf", [{"name": "a", "mesh": 0}, {"name": "b", "mesh": 0}],
          [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [0, 1, 2], extra=extra)
    (tmp_path / "s.csv").write_text("symbol,kind,source\n1,mesh,anim.gltf\n")
    (tmp_path / "r.csv").write_text("symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\n1,1,1,1,0,0,0,0,0,0\n")
    assert main(["convert", "r.csv", "--symbols", "s.csv", "-o", "o.usda"]) == 0
    err = capsys.readouterr().err.splitlines()
    warns = [e for e in err if ": warning: " in e]
    src = str(tmp_path / "anim.gltf")
    assert warns == [f"hierusd convert: warning: {src}: not kept: 2 animation(s)",
                     f"hierusd convert: warning: {src}: not kept: 1 camera(s)",
                     f"hierusd convert: warning: {src}: not kept: lights (KHR_lights_punctual)",
                     f"hierusd convert: warning: {src}: not kept: extension(s) KHR_materials_sheen"]


def test_compressed_gltf_is_an_input_error(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _gltf(tmp_path / "d.gltf", [{"name": "a", "mesh": 0}], [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [0, 1, 2],
          extra={"extensionsUsed": ["KHR_draco_mesh_compression"],
                 "extensionsRequired": ["KHR_draco_mesh_compression"]})
    (tmp_path / "s.csv").write_text("symbol,kind,source\n1,mesh,d.gltf\n")
    (tmp_path / "r.csv").write_text("symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\n1,1,1,1,0,0,0,0,0,0\n")
    assert main(["convert", "r.csv", "--symbols", "s.csv", "-o", "o.usda"]) == 2
    err = capsys.readouterr().err
    assert "uses KHR_draco_mesh_compression (compressed geometry), which is not read" in err
    assert err.count("\n") == 1 and not (tmp_path / "o.usda").exists()


def test_usd_symbol_is_referenced_relatively(tmp_path):
    from pxr import UsdGeom

    st = hierusd.new_stage("Y", 1.0)
    UsdGeom.Sphere.Define(st, "/World/Ball")
    hierusd.save_stage(st, tmp_path / "lib" / "ball.usda")
    (tmp_path / "s.csv").write_text("symbol,kind,source\n1,usd,lib/ball.usda\n")
    (tmp_path / "r.csv").write_text("symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\n1,1,1,1,0,0,0,0,0,0\n")
    convert_table(tmp_path / "r.csv", tmp_path / "deep" / "out" / "o.usda", symbols=tmp_path / "s.csv")
    text = (tmp_path / "deep" / "out" / "o.usda").read_text()
    assert "@../../lib/ball.usda@" in text and str(tmp_path) not in text
    assert "hierusd:absoluteAssetPaths" not in text  # save_stage's note to itself is not written


def test_materials_pass_usd_validation(tmp_path):
    """USD's own validators (Sdr types of UsdPreviewSurface, UsdUVTexture, the primvar readers) accept them."""
    from hierusd import check_stage

    _textured_glb(tmp_path / "looks.glb")
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 0.8 0.1 0.1\nd 0.5\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                                    "usemtl red\nf 1/1 2/2 3/3\n")
    for src in ("looks.glb", "m.obj"):
        report = check_stage(_convert(tmp_path, src, out=f"{src}.usda"))
        assert report.ok, report


def test_gltf_material_inputs_follow_the_preview_surface_spec(tmp_path):
    """Every pbrMetallicRoughness input as the UsdPreviewSurface spec wires it; images in files stay files."""
    from pxr import UsdShade

    from PIL import Image

    for name in ("base", "mr", "nrm", "emit"):
        Image.fromarray(np.full((2, 2, 3), 128, np.uint8)).save(tmp_path / f"{name}.png")
    path = _gltf(tmp_path / "m.gltf", [{"name": "a", "mesh": 0}], [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [0, 1, 2])
    doc = json.loads(path.read_text())
    doc["meshes"][0]["primitives"][0]["material"] = 0
    doc["images"] = [{"uri": f"{n}.png"} for n in ("base", "mr", "nrm", "emit")]
    doc["samplers"] = [{"wrapS": 33071, "wrapT": 33648}]
    doc["textures"] = [{"source": i, "sampler": 0} for i in range(4)]
    doc["materials"] = [{"name": "mat", "alphaMode": "MASK", "alphaCutoff": 0.3, "doubleSided": True,
                         "emissiveFactor": [0.5, 0.25, 1.0], "emissiveTexture": {"index": 3},
                         "normalTexture": {"index": 2, "scale": 0.5},
                         "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.2, 0.3, 0.4],
                                                  "baseColorTexture": {"index": 0},
                                                  "metallicFactor": 0.6, "roughnessFactor": 0.7,
                                                  "metallicRoughnessTexture": {"index": 1}}}]
    path.write_text(json.dumps(doc))
    with pytest.warns(UserWarning, match="m.gltf: a textured material on a mesh without texture coordinates"):
        stage = _stage(_convert(tmp_path, "m.gltf"))
    (mesh,) = _meshes(stage)
    from pxr import UsdGeom

    assert UsdGeom.Mesh(mesh).GetDoubleSidedAttr().Get() is True
    mat, _ = UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial()
    surf = mat.ComputeSurfaceSource()[0]

    def source(inp):
        (src,), _ = surf.GetInput(inp).GetConnectedSources()
        return UsdShade.Shader(src.source.GetPrim()), src.sourceName

    tex, out = source("diffuseColor")
    assert out == "rgb" and tex.GetInput("file").Get().path == "../base.png"
    assert tex.GetInput("wrapS").Get() == "clamp" and tex.GetInput("wrapT").Get() == "mirror"
    assert np.allclose(tex.GetInput("scale").Get(), (0.1, 0.2, 0.3, 0.4))
    assert np.allclose(tex.GetInput("fallback").Get(), (0.1, 0.2, 0.3, 0.4))  # the factor, for an unreadable file
    assert source("opacity")[1] == "a" and source("opacity")[0].GetPath() == tex.GetPath()
    assert surf.GetInput("opacityThreshold").Get() == pytest.approx(0.3)
    mr, out = source("metallic")
    assert out == "b" and source("roughness")[1] == "g" and mr.GetInput("sourceColorSpace").Get() == "raw"
    assert np.allclose(mr.GetInput("scale").Get(), (1.0, 0.7, 0.6, 1.0))
    nt, out = source("normal")
    assert out == "rgb" and nt.GetInput("sourceColorSpace").Get() == "raw"
    assert np.allclose(nt.GetInput("scale").Get(), (1.0, 1.0, 2.0, 1.0))
    assert np.allclose(nt.GetInput("bias").Get(), (-0.5, -0.5, -1.0, 0.0))
    assert np.allclose(nt.GetInput("fallback").Get(), (0.0, 0.0, 1.0, 1.0))  # the unperturbed normal
    em, out = source("emissiveColor")
    assert out == "rgb" and em.GetInput("sourceColorSpace").Get() == "sRGB"
    assert np.allclose(em.GetInput("scale").Get(), (0.5, 0.25, 1.0, 1.0))


def test_written_elsewhere_the_paths_are_re_anchored(tmp_path, monkeypatch):
    """pose -o / flatten into another folder: every asset path still names the same file, relatively."""
    import re

    from pxr import Sdf

    monkeypatch.chdir(tmp_path)
    _textured_glb(tmp_path / "looks.glb")
    out = _convert(tmp_path, "looks.glb")
    tex = next((out.parent / "textures").iterdir())
    for argv, target in ((["flatten", str(out), "-o", "flat/deeper/f.usda"], tmp_path / "flat" / "deeper" / "f.usda"),
                         (["animate", str(out), "--key", "0:x=0", "-o", "a/b.usda"], None)):
        code = main(argv)
        if target is None:
            assert code == 2  # no DOF named x: nothing written
            continue
        assert code == 0
        text = target.read_text()
        paths = set(re.findall(r"@([^@]+)@", text))
        assert paths and all(p.startswith(".") for p in paths), paths
        for p in paths:
            assert (target.parent / p).resolve() == tex.resolve()
    st = _stage(out)
    hierusd.save_stage(st, tmp_path / "other" / "copy.usda")
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "other" / "copy.usda"))
    text = layer.ExportToString()
    (p,) = set(re.findall(r"@([^@]+)@", text))
    assert p.startswith("../out/textures/") and (tmp_path / "other" / p).resolve() == tex.resolve()
    assert str(tmp_path) not in _stage(out).GetRootLayer().ExportToString()  # the source stage is unchanged


def test_ply_keeps_vertex_colours_and_normals(tmp_path):
    from pxr import UsdGeom

    ball = trimesh.creation.icosphere(2)
    ball.visual.vertex_colors = (np.random.default_rng(4).random((len(ball.vertices), 4)) * 255).astype(np.uint8)
    ball.vertex_normals  # noqa: B018  (written to the file)
    ball.export(tmp_path / "ball.ply")
    ref = trimesh.load(tmp_path / "ball.ply", process=False)
    stage = _stage(_convert(tmp_path, "ball.ply"))
    (mesh,) = _meshes(stage)
    m = UsdGeom.Mesh(mesh)
    assert np.abs(np.asarray(m.GetNormalsAttr().Get()) - ref.vertex_normals).max() < 1e-6
    colors = np.asarray(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("displayColor").Get())
    assert np.abs(colors - ref.visual.vertex_colors[:, :3] / 255.0).max() < 1e-6
    opacity = np.asarray(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("displayOpacity").Get())
    assert np.abs(opacity - ref.visual.vertex_colors[:, 3] / 255.0).max() < 1e-6


def test_gltf_with_an_external_buffer_and_a_sparse_accessor(tmp_path):
    """The glTF container read by hand: a .bin beside the .gltf, and a sparse accessor moving one point
    (the expected points are the specification's: sparse values replace the base ones; trimesh 5.2
    reads only the base view, so it is no oracle here)."""
    from pxr import UsdGeom

    path = _gltf(tmp_path / "ext.gltf", [{"name": "a", "mesh": 0}], [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [0, 1, 2])
    doc = json.loads(path.read_text())
    data = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    extra = struct.pack("<I", 2) + struct.pack("<3f", 0.0, 2.0, 0.5)  # index 2 -> (0, 2, 0.5)
    (tmp_path / "ext.bin").write_bytes(data + extra)
    doc["buffers"] = [{"byteLength": len(data) + len(extra), "uri": "ext.bin"}]
    doc["bufferViews"] += [{"buffer": 0, "byteOffset": len(data), "byteLength": 4},
                           {"buffer": 0, "byteOffset": len(data) + 4, "byteLength": 12}]
    n = len(doc["bufferViews"])
    doc["accessors"][0]["sparse"] = {"count": 1, "indices": {"bufferView": n - 2, "componentType": 5125},
                                     "values": {"bufferView": n - 1}}
    del doc["accessors"][0]["min"], doc["accessors"][0]["max"]
    path.write_text(json.dumps(doc))
    stage = _stage(_convert(tmp_path, "ext.gltf"))
    (mesh,) = _meshes(stage)
    pts = np.asarray(UsdGeom.Mesh(mesh).GetPointsAttr().Get())
    assert np.array_equal(pts, np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0.5]], np.float32))
