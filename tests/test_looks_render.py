"""Rendered looks against independent references: ray casts, the specification's formulas, exact irradiance."""
import math

import numpy as np
import pytest
import trimesh
from pxr import Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdUtils
from trimesh.ray.ray_triangle import RayMeshIntersector

from hierusd.geometry.camera import Camera, look_at
from hierusd.images.srgb import srgb_encode
from hierusd.render.extract import extract_scene

from _preview import direct, unit
from _raycast import pixel_rays


def _cam(eye, target, fov_deg, near=0.1, far=20.0):
    """A perspective camera at `eye` looking at `target` with a vertical field of view (square images)."""
    vap = 20.0
    return Camera(to_world=look_at(eye, target, (0, 1, 0)), focal_length=vap / (2 * math.tan(math.radians(fov_deg) / 2)),
                  horizontal_aperture=vap, vertical_aperture=vap, near=near, far=far)


def _png(path, pixels):
    from PIL import Image

    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(path)


def _preview(stage, path, **inputs):
    mat = UsdShade.Material.Define(stage, path)
    ps = UsdShade.Shader.Define(stage, path + "/PS")
    ps.CreateIdAttr("UsdPreviewSurface")
    types = {3: Sdf.ValueTypeNames.Color3f, 1: Sdf.ValueTypeNames.Float}
    for k, v in inputs.items():
        t = Sdf.ValueTypeNames.Int if k == "useSpecularWorkflow" else types[np.size(v)]
        ps.CreateInput(k, t).Set(v)
    mat.CreateSurfaceOutput().ConnectToSource(ps.ConnectableAPI(), "surface")
    return mat, ps


def _textured(stage, path, file, **kw):
    mat, ps = _preview(stage, path, **kw)
    tex = UsdShade.Shader.Define(stage, path + "/Tex")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
    rd = UsdShade.Shader.Define(stage, path + "/St")
    rd.CreateIdAttr("UsdPrimvarReader_float2")
    rd.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(rd.ConnectableAPI(), "result")
    ps.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    return mat


def _bind(prim, mat):
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)


def _wavy_grid(stage, path, n=24):
    """A curved sheet (z = 0.15 sin x cos y) with st = its (x, y) spread over 0..1, per vertex."""
    xs = np.linspace(-1, 1, n + 1)
    X, Y = np.meshgrid(xs, xs)
    Z = 0.15 * np.sin(2 * X) * np.cos(2 * Y)
    pts = np.stack([X, Y, Z], -1).reshape(-1, 3)
    idx = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            idx += [a, a + 1, a + n + 2, a + n + 1]
    m = UsdGeom.Mesh.Define(stage, path)
    m.CreatePointsAttr(pts.tolist())
    m.CreateFaceVertexCountsAttr([4] * n * n)
    m.CreateFaceVertexIndicesAttr(idx)
    m.CreateSubdivisionSchemeAttr("none")
    st = (pts[:, :2] + 1) / 2
    UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                         UsdGeom.Tokens.vertex).Set(st.tolist())
    return m, pts, np.array(idx).reshape(-1, 4), st


def test_texture_lookup_matches_a_ray_cast_and_nearest_texels(tmp_path):
    """Oracle: a trimesh ray cast through each pixel centre, st interpolated from the hit's barycentrics in
    numpy, the texel whose centre is nearest (st (0, 0) = the image's bottom-left) -- >= 99 % of pixels within
    2/255. Unlit, so the pixel is the texture's colour."""
    size = 64
    yy, xx = np.mgrid[0:size, 0:size]
    # smooth, asymmetric in s and t (a flip or a swap of the axes fails): red follows s, green t (from the
    # bottom), blue both; at most ~3 levels per texel, so bilinear and nearest agree within 2; magnified (a
    # texel covers about two pixels), so no mip level blurs it
    t_img = (size - 1 - yy + 0.5) / size
    s_img = (xx + 0.5) / size
    img = np.stack([127 + 28 * np.sin(2 * np.pi * s_img), 127 + 28 * np.cos(2 * np.pi * t_img),
                    127 + 14 * np.sin(2 * np.pi * (s_img + 2 * t_img))], -1).round().astype(np.uint8)
    _png(tmp_path / "card.png", img)
    s = Usd.Stage.CreateNew(str(tmp_path / "a.usda"))
    m, pts, quads, st = _wavy_grid(s, "/Sheet")
    _bind(m.GetPrim(), _textured(s, "/Looks/Card", "./card.png"))
    dl = extract_scene(s)
    cam = _cam((0.4, -0.6, 2.6), (0, 0, 0), 45, 0.1, 10)
    w, h = 160, 160
    from hierusd.raster import render
    from hierusd.raster.lighting import Lighting

    frame = render(dl, cam, w, h, lights=Lighting("none"), background=(0, 0, 0, 0))
    got = srgb_encode(frame.rgba[..., :3])
    # the reference
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    mesh = trimesh.Trimesh(pts, tris, process=False)
    org, d = pixel_rays(cam, w, h)
    loc, iray, itri = RayMeshIntersector(mesh).intersects_location(org, d, multiple_hits=False)
    bary = trimesh.triangles.points_to_barycentric(mesh.triangles[itri], loc)
    st_hit = np.einsum("ij,ijk->ik", bary, st[tris[itri]])
    col = np.clip((st_hit[:, 0] * size).astype(int), 0, size - 1)
    row_from_bottom = np.clip((st_hit[:, 1] * size).astype(int), 0, size - 1)
    ref = img[size - 1 - row_from_bottom, col]
    covered = frame.prim_id.reshape(-1) >= 0
    assert covered[iray].mean() > 0.995 and len(iray) > 0.3 * w * h
    diff = np.abs(got.reshape(-1, 3)[iray].astype(int) - ref.astype(int)).max(axis=1)
    assert (diff <= 2).mean() >= 0.99, f"{(diff <= 2).mean():.4f} within 2/255, worst {diff.max()}"


def _unit_sphere_hits(cam, w, h):
    """Analytic ray cast of the unit sphere at the origin through each pixel centre: (unit ray directions, which
    rays hit well inside the silhouette, the hit points)."""
    org, d = pixel_rays(cam, w, h)
    dn = d / np.linalg.norm(d, axis=1, keepdims=True)
    b = np.einsum("ij,ij->i", org, dn)
    disc = b * b - (np.einsum("ij,ij->i", org, org) - 1.0)
    hit = disc > 0.05  # well inside the silhouette
    return dn, hit, org + (-b - np.sqrt(np.where(hit, disc, 0)))[:, None] * dn


def _sphere_stage(tmp_path, **material):
    s = Usd.Stage.CreateNew(str(tmp_path / "sphere.usda"))
    ico = trimesh.creation.icosphere(subdivisions=6, radius=1.0)
    m = UsdGeom.Mesh.Define(s, "/Ball")
    m.CreatePointsAttr(ico.vertices.tolist())
    m.CreateFaceVertexCountsAttr([3] * len(ico.faces))
    m.CreateFaceVertexIndicesAttr(ico.faces.reshape(-1).tolist())
    m.CreateNormalsAttr((ico.vertices / np.linalg.norm(ico.vertices, axis=1, keepdims=True)).tolist())
    m.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mat, _ = _preview(s, "/Looks/M", **material)
    _bind(m.GetPrim(), mat)
    light = UsdLux.DistantLight.Define(s, "/Sun")
    light.CreateIntensityAttr(2.5)
    light.CreateNormalizeAttr(True)  # irradiance = intensity
    light.AddRotateXYZOp().Set((-40.0, 30.0, 0.0))
    return s, light


@pytest.mark.parametrize("material", [
    dict(diffuseColor=(0.6, 0.3, 0.1), roughness=0.5),
    dict(diffuseColor=(0.8, 0.7, 0.2), metallic=1.0, roughness=0.35),
    dict(diffuseColor=(0.1, 0.3, 0.7), useSpecularWorkflow=1, specularColor=(0.3, 0.3, 0.3), roughness=0.6,
         clearcoat=0.7, clearcoatRoughness=0.3, ior=1.8, occlusion=0.8),
])
def test_preview_surface_on_an_analytic_sphere_under_a_distant_light(tmp_path, material):
    """Per pixel against the specification's formulas at the exact ray-sphere hit (normal, view and light
    directions computed analytically), within 1/255 in sRGB away from the silhouette."""
    from hierusd.raster import render
    from hierusd.raster.lighting import for_drawlist

    s, light = _sphere_stage(tmp_path, **material)
    dl = extract_scene(s)
    w = h = 96
    cam = _cam((0.0, 0.4, 3.2), (0, 0, 0), 45, 0.1, 10)
    frame = render(dl, cam, w, h, lights=for_drawlist("stage", dl), background=(0, 0, 0, 1))
    got = srgb_encode(frame.rgba[..., :3]).astype(int).reshape(-1, 3)
    dn, hit, p = _unit_sphere_hits(cam, w, h)
    from hierusd.usd.gf import from_gf

    m = from_gf(UsdGeom.Xformable(light.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    l = unit(-(m[:3, :3] @ np.array([0, 0, -1.0])))
    defaults = dict(diffuse=(0.18,) * 3, specular=(0, 0, 0), metallic=0.0, rough=0.5, cc=0.0, ccr=0.01, ior=1.5,
                    occ=1.0, use_spec=0)
    names = dict(diffuseColor="diffuse", specularColor="specular", metallic="metallic", roughness="rough",
                 clearcoat="cc", clearcoatRoughness="ccr", ior="ior", occlusion="occ", useSpecularWorkflow="use_spec")
    params = defaults | {names[k]: v for k, v in material.items()}
    ref = np.zeros((w * h, 3))
    for i in np.nonzero(hit)[0]:
        n = unit(p[i])
        ref[i] = direct(n, -dn[i], l, (2.5, 2.5, 2.5), **params)
    ref8 = srgb_encode(ref).astype(int)
    diff = np.abs(got[hit] - ref8[hit]).max(axis=1)
    assert hit.sum() > 2000
    assert diff.max() <= 1, f"worst {diff.max()} at {np.argmax(diff)}; {(diff > 1).sum()} pixels over"


def test_a_constant_dome_gives_its_exact_irradiance(tmp_path):
    """A dome of radiance L with its specular multiplier 0 and a diffuse material (specular workflow, F0 = 0):
    every pixel is diffuseColor x L (irradiance pi L, Lambert 1/pi), whatever the normal."""
    from hierusd.raster import render
    from hierusd.raster.lighting import for_drawlist

    s = Usd.Stage.CreateNew(str(tmp_path / "d.usda"))
    UsdGeom.Sphere.Define(s, "/Ball")
    mat, _ = _preview(s, "/Looks/M", diffuseColor=(0.5, 0.25, 0.8), useSpecularWorkflow=1,
                      specularColor=(0.0, 0.0, 0.0))
    _bind(s.GetPrimAtPath("/Ball"), mat)
    dome = UsdLux.DomeLight.Define(s, "/Sky")
    dome.CreateColorAttr((0.4, 0.8, 0.6))
    dome.CreateIntensityAttr(1.5)
    dome.CreateSpecularAttr(0.0)
    dl = extract_scene(s)
    cam = _cam((0, 0, 4), (0, 0, 0), 40, 0.1, 10)
    frame = render(dl, cam, 64, 64, lights=for_drawlist("auto", dl))
    inside = frame.prim_id >= 0
    want = np.array([0.5, 0.25, 0.8]) * np.array([0.4, 0.8, 0.6]) * 1.5
    np.testing.assert_allclose(frame.rgba[inside][:, :3], np.broadcast_to(want, (inside.sum(), 3)), rtol=1e-5)


def test_geom_subset_faces_render_their_own_material(tmp_path):
    from hierusd.raster import render
    from hierusd.raster.lighting import Lighting

    s = Usd.Stage.CreateNew(str(tmp_path / "g.usda"))
    m, pts, quads, st = _wavy_grid(s, "/Sheet", n=4)
    red, _ = _preview(s, "/Looks/Red", diffuseColor=(1, 0, 0))
    blue, _ = _preview(s, "/Looks/Blue", diffuseColor=(0, 0, 1))
    _bind(m.GetPrim(), red)
    right = [f for f in range(16) if f % 4 >= 2]
    sub = UsdShade.MaterialBindingAPI(m.GetPrim()).CreateMaterialBindSubset("right", right)
    _bind(sub.GetPrim(), blue)
    dl = extract_scene(s)
    cam = _cam((0, 0, 3), (0, 0, 0), 50, 0.1, 10)
    f = render(dl, cam, 80, 80, lights=Lighting("none"))
    # the oracle: the face each pixel's ray hits, from a ray cast
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    face = np.concatenate([np.arange(16), np.arange(16)])
    org, d = pixel_rays(cam, 80, 80)
    _loc, iray, itri = RayMeshIntersector(trimesh.Trimesh(pts, tris, process=False)).intersects_location(
        org, d, multiple_hits=False)
    want_blue = np.isin(face[itri], right)
    rgb = f.rgba.reshape(-1, 4)[iray, :3]
    is_blue = rgb[:, 2] > 0.5
    assert (is_blue == want_blue).mean() > 0.99
    assert set(np.unique(f.prim_id[f.prim_id >= 0])) == {0}  # one prim


def test_usdz_textures_load_and_render(tmp_path):
    from hierusd.raster import render
    from hierusd.raster.lighting import Lighting

    _png(tmp_path / "c.png", np.full((4, 4, 3), (0, 255, 0), np.uint8))
    s = Usd.Stage.CreateNew(str(tmp_path / "a.usda"))
    m, *_ = _wavy_grid(s, "/Sheet", n=2)
    _bind(m.GetPrim(), _textured(s, "/Looks/C", "./c.png"))
    s.SetDefaultPrim(s.GetPrimAtPath("/Sheet"))
    s.Save()
    assert UsdUtils.CreateNewUsdzPackage(str(tmp_path / "a.usda"), str(tmp_path / "pkg.usdz"))
    (tmp_path / "c.png").unlink()  # only the package holds it now
    z = Usd.Stage.Open(str(tmp_path / "pkg.usdz"))
    dl = extract_scene(z, warnings=(warn := []))
    assert warn == []
    cam = _cam((0, 0, 3), (0, 0, 0), 50, 0.1, 10)
    f = render(dl, cam, 32, 32, lights=Lighting("none"))
    inside = f.prim_id >= 0
    np.testing.assert_allclose(f.rgba[inside][:, :3], np.broadcast_to((0.0, 1.0, 0.0), (inside.sum(), 3)), atol=1e-3)


def test_cutouts_show_what_is_behind(tmp_path):
    """opacityThreshold 0.5: texels of opacity 0 are holes (the cube drawn before shows, with its depth and ids),
    1 is opaque."""
    from hierusd.raster import render
    from hierusd.raster.lighting import Lighting

    a = np.zeros((8, 8, 4), np.uint8)
    a[..., :3] = 255
    a[:, :4, 3] = 255  # left half opaque, right half a hole
    _png(tmp_path / "mask.png", a)
    s = Usd.Stage.CreateNew(str(tmp_path / "c.usda"))
    m, *_ = _wavy_grid(s, "/Sheet", n=2)
    mat = _textured(s, "/Looks/Leaf", "./mask.png", opacityThreshold=0.5)
    ps = UsdShade.Shader(s.GetPrimAtPath("/Looks/Leaf/PS"))
    tex = UsdShade.Shader(s.GetPrimAtPath("/Looks/Leaf/Tex"))
    tex.CreateOutput("a", Sdf.ValueTypeNames.Float)
    ps.CreateInput("opacity", Sdf.ValueTypeNames.Float).ConnectToSource(tex.ConnectableAPI(), "a")
    _bind(m.GetPrim(), mat)
    back = UsdGeom.Cube.Define(s, "/Back")
    back.AddTranslateOp().Set((0, 0, -2))
    back.CreateDisplayColorAttr([(1, 0, 0)])
    dl = extract_scene(s)
    cam = _cam((0, 0, 3), (0, 0, 0), 40, 0.1, 20)
    f = render(dl, cam, 64, 64, lights=Lighting("none"), background=(0, 0, 0, 1))
    names = dict(enumerate(dl.prim_paths))
    row = f.prim_id[32]
    left = [names.get(int(i)) for i in row[10:28]]
    right = [names.get(int(i)) for i in row[36:54]]
    assert set(left) == {"/Sheet"} and set(right) == {"/Back"}


def test_camera_light_is_storms_simple_lighting_on_display_colors(tmp_path):
    """The default look of a prim without a material, per pixel against the formula: 0.004 + n.l albedo +
    (n.h)^32 0.1 with l towards the eye and h = normalize(l + the camera's backward axis)."""
    from hierusd.raster import render
    from hierusd.raster.lighting import for_drawlist

    s, _light = _sphere_stage(tmp_path)
    s.RemovePrim("/Sun")
    UsdShade.MaterialBindingAPI(s.GetPrimAtPath("/Ball")).UnbindAllBindings()
    UsdGeom.Gprim(s.GetPrimAtPath("/Ball")).CreateDisplayColorAttr([(0.7, 0.4, 0.2)])
    dl = extract_scene(s)
    w = h = 96
    cam = _cam((0.0, 0.4, 3.2), (0, 0, 0), 45, 0.1, 10)
    frame = render(dl, cam, w, h, lights=for_drawlist("auto", dl), background=(0, 0, 0, 1))
    got = srgb_encode(frame.rgba[..., :3]).astype(int).reshape(-1, 3)
    dn, hit, p = _unit_sphere_hits(cam, w, h)
    n = p / np.linalg.norm(p, axis=1, keepdims=True)
    eye = cam.to_world[:3, 3]
    l = eye - p
    l /= np.linalg.norm(l, axis=1, keepdims=True)
    back = cam.to_world[:3, 2]
    hv = l + back
    hv /= np.linalg.norm(hv, axis=1, keepdims=True)
    nl = np.clip(np.einsum("ij,ij->i", n, l), 0, None)
    nh = np.clip(np.einsum("ij,ij->i", n, hv), 0, None)
    ref = 0.004 + nl[:, None] * np.array([0.7, 0.4, 0.2]) + (nh ** 32 * 0.1)[:, None]
    diff = np.abs(got[hit] - srgb_encode(ref[hit]).astype(int)).max(axis=1)
    assert diff.max() <= 1
