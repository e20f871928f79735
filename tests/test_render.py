"""Stage -> image: checked against a trimesh ray cast, face-centre colours, goldens; the CLI."""
import json
import os

import numpy as np
import pytest
from pxr import Usd

import hierusd
from hierusd.images import imageio
from hierusd.geometry.camera import projection_matrix
from hierusd.render.extract import camera_from_usd, extract_scene
from hierusd.raster import Lights, render
from hierusd.render.stage import render_stage, stage_camera

from make_goldens import GOLDEN, GOLDENS, THRESHOLDS, render_golden

UNLIT = Lights(ambient=1.0, headlight=0.0, key=0.0)  # rgb = albedo exactly


@pytest.fixture
def stages(samples):
    return samples / "stages"


# ----------------------------------------------------------------------------- the oracle


def _world_triangles(drawlist):
    """All triangles in world space, and the prim id of each (instances expanded here, for the oracle only)."""
    tris, ids = [], []
    for b in drawlist.batches:
        p = np.c_[b.points.astype(np.float64), np.ones(len(b.points))]
        w = np.einsum("kij,nj->kni", b.instances, p)[..., :3]  # (k, n, 3)
        tris.append(w[:, b.triangles].reshape(-1, 3, 3))
        ids.append(np.full(len(b.instances) * len(b.triangles), b.prim_id))
    return np.concatenate(tris), np.concatenate(ids)


def _ray_cast(drawlist, camera, width, height):
    """trimesh ray cast through every pixel centre: (hit mask, view depth, prim id)."""
    import trimesh

    tris, ids = _world_triangles(drawlist)
    mesh = trimesh.Trimesh(vertices=tris.reshape(-1, 3), faces=np.arange(len(tris) * 3).reshape(-1, 3),
                           process=False)
    proj = projection_matrix(camera, width / height)
    inv = np.linalg.inv(proj @ camera.view)
    py, px = np.mgrid[0:height, 0:width]
    x = (px.ravel() + 0.5) / width * 2 - 1
    y = 1 - (py.ravel() + 0.5) / height * 2

    def unproject(z):
        c = inv @ np.stack([x, y, np.full_like(x, z), np.ones_like(x)])
        return (c[:3] / c[3]).T

    near, far = unproject(-1.0), unproject(1.0)
    d = far - near
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    loc, ray, tri = mesh.ray.intersects_location(near, d, multiple_hits=False)
    hit = np.zeros(width * height, bool)
    depth = np.full(width * height, np.inf)
    pid = np.full(width * height, -1)
    hit[ray] = True
    view = camera.view
    depth[ray] = -(np.c_[loc, np.ones(len(loc))] @ view.T)[:, 2]
    pid[ray] = ids[tri]
    return hit.reshape(height, width), depth.reshape(height, width), pid.reshape(height, width)


def _generated_mesh_stage(tmp_path):
    """A bumpy, non-convex closed mesh (displaced icosphere) and a torus, as USD Meshes."""
    import trimesh

    stage = Usd.Stage.CreateNew(str(tmp_path / "generated.usda"))
    from pxr import UsdGeom

    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    ico = trimesh.creation.icosphere(3)
    v = ico.vertices * (1 + 0.25 * np.sin(5 * ico.vertices[:, [0]]) * np.cos(4 * ico.vertices[:, [1]]))
    tor = trimesh.creation.torus(1.6, 0.35, 32, 16)
    for name, verts, faces, t in (("Blob", v, ico.faces, (0, 0, 0)), ("Torus", tor.vertices, tor.faces, (0, 0, 0))):
        m = UsdGeom.Mesh.Define(stage, f"/World/{name}")
        m.CreatePointsAttr(verts.tolist())
        m.CreateFaceVertexCountsAttr([3] * len(faces))
        m.CreateFaceVertexIndicesAttr(faces.ravel().tolist())
        m.CreateSubdivisionSchemeAttr("none")
        m.AddRotateXOp().Set(60.0 if name == "Torus" else 0.0)
    stage.Save()
    return stage


CASES = [
    ("gprims.usda", None, None),
    ("instancing.usda", "/World/Cam", 12.0),
    ("instancing.usda", None, None),
    ("pointinstancer.usda", None, 1.0),
    ("displaycolor.usda", "/World/Camera", None),
    ("generated", None, None),
]


@pytest.mark.parametrize("name, camera, time", CASES, ids=[f"{c[0]}-{c[1] or 'auto'}" for c in CASES])
def test_coverage_and_depth_match_a_trimesh_ray_cast(stages, tmp_path, name, camera, time):
    stage = _generated_mesh_stage(tmp_path) if name == "generated" else Usd.Stage.Open(str(stages / name))
    w, h = 96, 80
    dl = extract_scene(stage, time=time)
    cam, _ = stage_camera(stage, dl, camera, time, w, h)
    frame = render(dl, cam, w, h)
    hit, depth, pid = _ray_cast(dl, cam, w, h)
    cov = frame.coverage
    agree = float(np.mean(cov == hit))
    assert hit.sum() > 0.03 * w * h, "the oracle sees almost nothing: a bad test"
    assert agree >= 0.995, f"coverage agrees on {agree:.4%} of pixels"
    # stricter: of the pixels either one covers, at most 0.5% are covered by only one
    union = cov | hit
    assert np.mean(cov[union] == hit[union]) >= 0.995
    both = cov & hit
    rel = np.abs(frame.depth[both] - depth[both]) / depth[both]
    # at silhouettes a pixel centre can hit different surfaces in the two; everywhere else depth agrees
    ok = float(np.mean(rel <= 1e-3))
    assert ok >= 0.995, f"depth within 1e-3 on {ok:.4%} of shared pixels (max rel {rel.max():.2e})"
    same = both & (frame.prim_id == pid)
    assert np.mean(same[both]) >= 0.995
    assert np.all(np.abs(frame.depth[same] - depth[same]) <= 1e-3 * depth[same] + 1e-6) or \
        np.mean(np.abs(frame.depth[same] - depth[same]) <= 1e-3 * depth[same]) >= 0.999


def test_the_ray_cast_oracle_catches_a_small_error(tmp_path):
    """Negative control: the same comparison fails for a camera moved by 1% of the view."""
    stage = _generated_mesh_stage(tmp_path)
    w, h = 96, 80
    dl = extract_scene(stage)
    cam, _ = stage_camera(stage, dl, None, None, w, h)
    moved = np.array(cam.to_world)
    moved[:3, 3] += moved[:3, 0] * 0.01 * np.linalg.norm(cam.to_world[:3, 3])
    from hierusd.geometry.camera import Camera

    frame = render(dl, Camera(moved, near=cam.near, far=cam.far, focal_length=cam.focal_length,
                              horizontal_aperture=cam.horizontal_aperture,
                              vertical_aperture=cam.vertical_aperture), w, h)
    hit, _, _ = _ray_cast(dl, cam, w, h)
    union = frame.coverage | hit
    assert np.mean(frame.coverage[union] == hit[union]) < 0.995


# ----------------------------------------------------------------------------- colours


def _pixel(camera, world_xyz, w, h):
    p = projection_matrix(camera, w / h) @ camera.view @ np.r_[world_xyz, 1.0]
    ndc = p[:3] / p[3]
    return int((1 - ndc[1]) / 2 * h), int((ndc[0] + 1) / 2 * w)


def _pixel_centre_world(camera, r, c, w, h):
    """World point under the centre of pixel (r, c) on the z = 0 plane (orthographic camera)."""
    inv = np.linalg.inv(projection_matrix(camera, w / h) @ camera.view)
    x, y = (c + 0.5) / w * 2 - 1, 1 - (r + 0.5) / h * 2
    a = inv @ [x, y, -1, 1]
    b = inv @ [x, y, 1, 1]
    a, b = a[:3] / a[3], b[:3] / b[3]
    return a + (b - a) * (-a[2] / (b[2] - a[2]))


TRI = ((-0.9, -0.8), (0.9, -0.8), (0, 0.9))  # the authored triangle of Vertex, Varying, FaceVaryingIndexed
HALF = ((-0.9, -0.9), (0.9, -0.9), (0.9, 0.9))  # FaceVarying's first triangle


def _bary(corners, p):
    a, b, c = (np.array(x, float) for x in corners)
    m = np.array([b - a, c - a]).T
    u, v = np.linalg.solve(m, np.asarray(p[:2], float) - a)
    return np.array([1 - u - v, u, v])


# (prim, local point at a face centre, expected linear rgb: a colour, or (corners, corner colours)
#  interpolated at the pixel centre, as authored; expected alpha)
FACE_CENTRES = [
    ("/World/Constant", (0, 0), (1, 1, 1), 1),
    ("/World/Uniform", (-0.45, 0), (1, 0, 0), 1),
    ("/World/Uniform", (0.45, 0), (0, 0, 1), 1),
    ("/World/UniformIndexed", (-0.45, 0), (1, 1, 0), 1),
    ("/World/UniformIndexed", (0.45, 0), (0, 1, 0), 1),
    ("/World/Inherited/Child", (0, 0), (1, 0, 1), 1),
    ("/World/Vertex", (0, -0.7 / 3), (TRI, [(1, 0, 0), (0, 1, 0), (0, 0, 1)]), 1),
    ("/World/Varying", (0, -0.7 / 3), (TRI, [(1, 1, 0), (0, 1, 1), (1, 0, 1)]), 1),
    ("/World/FaceVarying", (0.3, -0.3), (HALF, [(1, 0, 0), (0, 1, 0), (0, 0, 0)]), 1),
    ("/World/FaceVarying", (-0.3, 0.3), (0, 0, 1), 1),
    ("/World/FaceVaryingIndexed", (0, -0.7 / 3), (TRI, [(0, 0, 1), (0, 0, 1), (0, 1, 0)]), 1),
    ("/World/UniformOpacity", (-0.45, 0), (1, 1, 1), 1),
    ("/World/UniformOpacity", (0.45, 0), (1, 1, 1), 0.25),
    ("/World/ConstantOpacity", (0, 0), (0, 1, 0), 0.5),
    ("/World/LeftHanded", (0, 0), (1, 0.5, 0), 1),
    ("/World/Hole", (-0.45, 0), (0, 1, 1), 1),
    ("/World/Hole", (0.45, 0), None, 0),
]


def test_display_color_at_face_centres(stages):
    from pxr import UsdGeom

    from hierusd.usd.gf import from_gf

    stage = Usd.Stage.Open(str(stages / "displaycolor.usda"))
    w = h = 200
    frame = render_stage(stage, size=(w, h), camera="/World/Camera", background=(0, 0, 0, 0), lights=UNLIT)
    cam = camera_from_usd(stage, "/World/Camera")
    xc = UsdGeom.XformCache()
    for path, (x, y), rgb, alpha in FACE_CENTRES:
        m = from_gf(xc.GetLocalToWorldTransform(stage.GetPrimAtPath(path)))
        r, c = _pixel(cam, (m @ np.array([x, y, 0, 1.0]))[:3], w, h)
        px = frame.rgba[r, c]
        assert px[3] == pytest.approx(alpha, abs=1e-3), (path, x, y, px)
        if rgb is None:
            assert frame.prim_id[r, c] == -1
            continue
        if len(rgb) == 2:  # interpolated: barycentric weights of the pixel centre in the authored triangle
            local = np.linalg.inv(m) @ np.r_[_pixel_centre_world(cam, r, c, w, h), 1.0]
            rgb = _bary(rgb[0], local) @ np.array(rgb[1], float)
        assert np.allclose(px[:3], rgb, atol=2e-3), (path, x, y, px, rgb)


# ----------------------------------------------------------------------------- goldens


@pytest.mark.parametrize("name", sorted(GOLDENS))
def test_golden_images(name, tmp_path):
    out = tmp_path / f"{name}.png"
    render_golden(name, out)
    res = imageio.compare_images(out, GOLDEN / f"{name}.png", **THRESHOLDS)
    assert res.passed, f"{name}: {res.reason} (max error {res.maxerror:.3f} at {res.maxx},{res.maxy})"


# ----------------------------------------------------------------------------- render_stage and the CLI


def test_render_stage_writes_metadata_and_aovs(stages, tmp_path):
    out = tmp_path / "chairs.exr"
    frame = render_stage(stages / "instancing.usda", out, size=(64, 48), camera="/World/Cam", time=12,
                         aovs=("depth", "normal", "id"))
    meta = imageio.read_metadata(out)
    assert meta["hierusd:stage"] == str(stages / "instancing.usda")
    assert meta["hierusd:camera"] == "/World/Cam"
    assert meta["hierusd:time"] == "12"
    ch = imageio.read_channels(out)
    assert {"R", "G", "B", "A", "Z", "N.x", "N.y", "N.z", "id", "instanceId"} <= set(ch)
    assert np.array_equal(ch["Z"], frame.depth)
    assert np.array_equal(ch["id"].astype(int), frame.prim_id)
    # time codes move the camera: time 1 and 24 are different images
    a = render_stage(stages / "instancing.usda", size=(64, 48), camera="/World/Cam", time=1)
    b = render_stage(stages / "instancing.usda", size=(64, 48), camera="/World/Cam", time=24)
    assert not np.array_equal(a.rgba, b.rgba)


def test_auto_camera_metadata_and_default_time(stages, tmp_path):
    out = tmp_path / "g.png"
    render_stage(stages / "gprims.usda", out, size=(32, 32))
    meta = imageio.read_metadata(out)
    assert meta["hierusd:camera"] == "auto (azimuth 30, elevation 20, fov 40)"
    assert meta["hierusd:time"] == "default"


def test_cli_render_png_with_metadata(cli, stages, tmp_path):
    out = tmp_path / "dc.png"
    code, stdout, err = cli("render", stages / "displaycolor.usda", "-o", out, "--size", "64x64",
                            "--camera", "/World/Camera", "--background", "transparent", "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc["width"] == 64 and doc["camera"] == "/World/Camera" and doc["warnings"] == []
    assert err.startswith(f"wrote {out} (64x64, ")
    img = imageio.read_image(out)
    assert img.shape == (64, 64, 4) and img[0, 0, 3] == 0.0
    meta = imageio.read_metadata(out)
    assert meta["hierusd:camera"] == "/World/Camera" and meta["hierusd:time"] == "default"


def test_cli_render_prints_warnings_for_skipped_prims(cli, tmp_path):
    stage = tmp_path / "bad.usda"
    stage.write_text('#usda 1.0\ndef Cube "Good" {\n}\ndef Sphere "Zero" {\n    double radius = 0\n}\n')
    code, _, err = cli("render", stage, "-o", tmp_path / "bad.png", "--size", "16x16")
    assert code == 0
    assert err.splitlines()[0] == f"hierusd render: warning: {stage}:</Zero>: skipped: radius must be > 0, got 0"


def test_cli_render_names_the_prim_of_a_missing_reference(cli, tmp_path, capfd):
    """A reference that cannot be opened: one warning naming the prim and the asset, the rest
    renders, exit 0; USD's own C++ warning is not sprayed on stderr as well."""
    stage = tmp_path / "miss.usda"
    stage.write_text('#usda 1.0\ndef Xform "World" {\n    def "Chair" (prepend references = @./nope/chair.usda@)\n'
                     '    {\n    }\n    def Cube "Box" {\n    }\n}\n')
    capfd.readouterr()
    code, _, err = cli("render", stage, "-o", tmp_path / "m.png", "--size", "16x16")
    raw = capfd.readouterr().err
    assert code == 0 and (tmp_path / "m.png").exists()
    assert err.splitlines()[0] == (f"hierusd render: warning: {stage}:</World/Chair>: could not open asset "
                                   f"@{tmp_path / 'nope' / 'chair.usda'}@ for reference; drawn without it")
    assert "_ReportErrors" not in raw and "Could not open asset" not in raw


def _uniform(img):
    return bool(np.all(img == img[0, 0]))


def test_cli_purpose_flag(cli, tmp_path):
    stage = tmp_path / "p.usda"
    stage.write_text('#usda 1.0\ndef Cube "Guide" {\n    uniform token purpose = "guide"\n}\n')
    code, _, _ = cli("render", stage, "-o", tmp_path / "a.png", "--size", "16x16")
    assert code == 0 and _uniform(imageio.read_image(tmp_path / "a.png"))  # nothing drawn
    code, _, _ = cli("render", stage, "-o", tmp_path / "b.png", "--size", "16x16", "--purpose", "guide")
    assert code == 0 and not _uniform(imageio.read_image(tmp_path / "b.png"))


BAD = [
    (["--camera", "/World/Nope"], "{stage}:</World/Nope>: no camera at this path (cameras: /World/Cam)"),
    (["--camera", "/World/Red"], "{stage}:</World/Red>: a Xform, not a Camera at this path (cameras: /World/Cam)"),
    (["--size", "0x0"], "--size: size must be at least 1x1, got '0x0'"),
    (["--size", "16385x10"], "--size: size must be at most 16384 per side, got '16385x10'"),
    (["--size", "big"], "--size: size must be WIDTHxHEIGHT, e.g. 512x512, got 'big'"),
    (["--time", "abc"], "--time: time must be a number or 'default', got 'abc'"),
    (["--time", "nan"], "--time: time must be finite, got 'nan'"),
    (["--aov", "depth,alpha"], "--aov: unknown value 'alpha' (known: depth, normal, id, albedo, st)"),
    (["--aov", "depth"], "{out}: AOVs (depth) need a float format: .exr or .tif"),
    (["--background", "2,0,0"], "--background: background must be R,G,B or R,G,B,A with values in 0..1, "
                                "or 'transparent', got '2,0,0'"),
    (["--purpose", "preview"], "--purpose: unknown value 'preview' (known: proxy, guide)"),
    (["--aa", "0"], "--aa: must be in 1..16, got 0"),
    (["--elevation", "120"], "elevation must be in -90..90 degrees, got 120"),
]


@pytest.mark.parametrize("extra, message", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_cli_bad_input_exits_2_without_an_image(cli, stages, tmp_path, extra, message):
    stage = stages / "instancing.usda"
    out = tmp_path / "out.png"
    code, stdout, err = cli("render", stage, "-o", out, "--size", "32x32", *extra)
    assert code == 2
    assert err == f"hierusd render: error: {message.format(stage=stage, out=out)}\n"
    assert stdout == ""
    assert os.listdir(tmp_path) == []  # no image, no temporary file


def test_cli_bad_stage_and_output(cli, stages, tmp_path):
    code, _, err = cli("render", tmp_path / "missing.usda", "-o", tmp_path / "x.png")
    assert (code, err) == (2, f"hierusd render: error: {tmp_path / 'missing.usda'}: no such file\n")
    out = tmp_path / "x.bmp"
    code, _, err = cli("render", stages / "gprims.usda", "-o", out)
    assert code == 2
    assert err == (f"hierusd render: error: {out}: unsupported image format '.bmp'; use one of "
                   ".exr, .tif, .tiff, .png, .jpg, .jpeg, .webp, .gif\n")
    garbage = tmp_path / "garbage.usda"
    garbage.write_text("not usd at all")
    code, _, err = cli("render", garbage, "-o", tmp_path / "y.png")
    assert code == 2 and err.startswith(f"hierusd render: error: {garbage}: cannot open as USD")
    assert sorted(os.listdir(tmp_path)) == ["garbage.usda"]


def test_auto_camera_respects_up_axis_and_frames_the_bbox(stages):
    for name, up in (("instancing.usda", [0, 0, 1]), ("gprims.usda", [0, 1, 0])):
        stage = Usd.Stage.Open(str(stages / name))
        dl = extract_scene(stage)
        cam, desc = stage_camera(stage, dl, None, None, 64, 64)
        assert desc == "auto (azimuth 30, elevation 20, fov 40)"
        assert np.dot(cam.to_world[:3, 1], up) > 0.9  # camera +Y is the stage's up
        # every corner of the BBoxCache bound is in front of the camera, inside the clipping range
        corners = np.array([[x, y, z, 1] for x in dl.bounds[:, 0] for y in dl.bounds[:, 1] for z in dl.bounds[:, 2]])
        depth = -(corners @ cam.view.T)[:, 2]
        assert np.all(depth > cam.near) and np.all(depth < cam.far)
        clip = corners @ (projection_matrix(cam, 1.0) @ cam.view).T
        assert np.all(np.abs(clip[:, :2] / clip[:, 3:]) <= 1)


@pytest.mark.parametrize("kw, message", [
    ({"size": (0, 10)}, "size must be at least 1x1, got 0x10"),
    ({"size": (10, 16385)}, "size must be at most 16384 per side, got 10x16385"),
    ({"size": (10.5, 10)}, "size must be (width, height) in pixels, got (10.5, 10)"),
    ({"aa": 0}, "aa must be a whole number in 1..16, got 0"),
    ({"aovs": ("alpha",)}, "unknown AOV 'alpha' (known: depth, normal, id, albedo, st)"),
    ({"time": float("nan")}, "time must be finite, got nan"),
    ({"camera": "/Nope"}, "</Nope>: no camera at this path (the stage has no cameras)"),
    ({"purposes": ("default", "preview")}, "unknown purpose 'preview' (known: default, render, proxy, guide)"),
    ({"size": (16384, 8), "aa": 5}, "16384x8 with aa 5 is too many samples (at most 65536 per side after "
                                    "anti-aliasing)"),
])
def test_render_stage_rejects_bad_options(kw, message, tmp_path):
    stage = Usd.Stage.CreateInMemory()
    stage.DefinePrim("/C", "Cube")
    out = tmp_path / "x.png"
    with pytest.raises(Exception) as e:
        render_stage(stage, out, **kw)
    from hierusd.errors import InputError

    assert isinstance(e.value, InputError) and str(e.value) == message
    assert not out.exists()


def test_render_stage_output_errors(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    stage.DefinePrim("/C", "Cube")
    from hierusd.errors import InputError

    (tmp_path / "file").write_text("x")
    bad = tmp_path / "file" / "x.png"  # a file where a folder should be
    with pytest.raises(InputError) as e:
        render_stage(stage, bad, size=(8, 8))
    assert str(e.value) == f"{bad}: cannot write the image: {tmp_path / 'file'} is not a writable folder"
    with pytest.raises(InputError) as e:
        render_stage(stage, tmp_path, size=(8, 8))
    assert str(e.value) == f"{tmp_path}: is a folder; give an image file name"
    out = tmp_path / "new" / "deeper" / "x.png"  # missing folders are created
    render_stage(stage, out, size=(8, 8))
    assert out.exists() and sorted(os.listdir(out.parent)) == ["x.png"]


def test_cli_render_defaults_to_the_start_time_of_an_animated_stage(cli, stages, tmp_path):
    """Like usdview: no --time and an authored time range -> startTimeCode (the points exist only as samples)."""
    stage = stages / "pointinstancer.usda"
    out = tmp_path / "pi.png"
    code, stdout, err = cli("render", stage, "-o", out, "--size", "32x32", "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    assert (doc["time"], doc["time_source"], doc["warnings"]) == (1.0, "startTimeCode", [])
    assert err.startswith(f"wrote {out} (32x32, time 1 (the stage's startTimeCode), ")
    assert imageio.read_metadata(out)["hierusd:time"] == "1"
    assert doc["coverage"] > 0.01
    same = render_stage(stage, size=(32, 32), time=1)
    assert np.array_equal(render_stage(stage, size=(32, 32)).rgba, same.rgba)  # library default is "auto" too
    # --time default still means the default (unanimated) values: nothing to draw here, said so
    code, stdout, err = cli("render", stage, "-o", tmp_path / "d.png", "--size", "32x32", "--time", "default")
    assert code == 0
    assert f"wrote {tmp_path / 'd.png'} (32x32, time default, 0.0% covered, " in err
    assert imageio.read_metadata(tmp_path / "d.png")["hierusd:time"] == "default"


def test_render_time_picks_the_start_time_code_only_when_authored(stages):
    from pxr import Usd

    from hierusd import InputError
    from hierusd.render.stage import render_time

    animated = Usd.Stage.Open(str(stages / "pointinstancer.usda"))
    still = Usd.Stage.Open(str(stages / "gprims.usda"))
    assert render_time(animated) == 1.0 and render_time(still) is None
    assert render_time(animated, None) is None and render_time(animated, 2.0) == 2.0
    with pytest.raises(InputError, match="time must be a number, None or 'auto', got 'start'"):
        render_time(animated, "start")


def test_id_table_in_exr_metadata_and_json(cli, tmp_path):
    """ids[N] names the prim whose pixels hold N: a cube left of the origin fills the left of a front view."""
    from pxr import UsdGeom

    stage = hierusd.new_stage()
    for name, x in (("Left", -2.0), ("Right", 2.0)):
        UsdGeom.Cube.Define(stage, f"/World/{name}").AddTranslateOp().Set((x, 0.0, 0.0))
    path = tmp_path / "two.usda"
    stage.GetRootLayer().Export(str(path))
    out = tmp_path / "two.exr"
    code, stdout, err = cli("render", path, "-o", out, "--size", "64x32", "--azimuth", "0", "--elevation", "0",
                            "--aov", "id", "--json")
    assert code == 0, err
    ids = json.loads(stdout)["ids"]
    assert json.loads(imageio.read_metadata(out)["hierusd:ids"]) == ids
    plane = imageio.read_channels(out)["id"].astype(int)
    left, right = plane[16, 8:24], plane[16, 40:56]  # the middle row, inside each cube's half
    assert {ids[i] for i in np.unique(left)} == {"/World/Left"}
    assert {ids[i] for i in np.unique(right)} == {"/World/Right"}
    # a PNG carries no id channel, and no table
    code, stdout, err = cli("render", path, "-o", tmp_path / "two.png", "--size", "16x16", "--json")
    assert "hierusd:ids" not in imageio.read_metadata(tmp_path / "two.png") and json.loads(stdout)["ids"] == ids
