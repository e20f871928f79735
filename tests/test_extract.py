"""Stage -> DrawList, checked against USD itself (XformCache, BBoxCache, ComputeInstanceTransformsAtTime)."""
import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from hierusd.errors import InputError
from hierusd.render.extract import camera_from_usd, extract_scene
from hierusd.render._walker import SEGMENTS
from hierusd.geometry.tessellate import face_normals, smooth_normals, triangulate
from hierusd.usd.gf import from_gf, from_gf_array

@pytest.fixture
def stages(samples):
    return samples / "stages"


def _stage(text: str):
    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().ImportFromString("#usda 1.0\n" + text)
    return stage


def _world_points(batch):
    p = np.c_[batch.points.astype(np.float64), np.ones(len(batch.points))]
    return np.einsum("kij,nj->kni", batch.instances, p)[..., :3]


def _signed_volume(points, tris):
    p = points.astype(np.float64)
    a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


# ----------------------------------------------------------------------------- tessellate


def test_triangulate_fans_ngons_skips_holes_and_flips_left_handed():
    counts = [3, 4, 5, 2]
    idx = [0, 1, 2, 0, 2, 3, 4, 0, 4, 5, 6, 7, 1, 2]
    t = triangulate(counts, idx, 8, holes=[1])
    assert t.skipped_faces == 1
    assert t.triangles.tolist() == [[0, 1, 2], [0, 4, 5], [0, 5, 6], [0, 6, 7]]
    assert t.faces.tolist() == [0, 2, 2, 2]
    assert t.corners.tolist() == [[0, 1, 2], [7, 8, 9], [7, 9, 10], [7, 10, 11]]
    lh = triangulate(counts, idx, 8, holes=[1], left_handed=True)
    assert lh.triangles.tolist() == [[0, 2, 1], [0, 5, 4], [0, 6, 5], [0, 7, 6]]


@pytest.mark.parametrize("counts, idx, n, message", [
    ([3], [0, 1, 5], 3, "face vertex index 5 is out of range 0..2"),
    ([3], [0, -1, 2], 3, "face vertex index -1 is out of range 0..2"),
    ([4], [0, 1, 2], 3, "faceVertexCounts sum to 4 but faceVertexIndices has 3 entries"),
    ([-1, 4], [0, 1, 2], 3, "faceVertexCounts has a negative count"),
])
def test_triangulate_rejects_bad_topology(counts, idx, n, message):
    with pytest.raises(ValueError) as e:
        triangulate(counts, idx, n)
    assert str(e.value) == message


def test_smooth_normals_of_a_tetrahedron_point_outwards():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    t = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    n = smooth_normals(p, t)
    centre = p.mean(0)
    assert np.all(np.einsum("ij,ij->i", n, p - centre) > 0)
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-6)
    fn, area = face_normals(p, t)
    assert np.isclose(area.sum(), 1.5 + math.sqrt(3) / 2)


# ----------------------------------------------------------------------------- gprims


def test_every_gprim_matches_bboxcache_and_is_closed_outward(stages):
    stage = Usd.Stage.Open(str(stages / "gprims.usda"))
    warnings = []
    dl = extract_scene(stage, warnings=warnings)
    assert warnings == []
    by_name = {b.name: b for b in dl.batches}
    assert set(by_name) == {"/World/" + n for n in ("Cube", "Sphere", "Cylinder", "Cone", "Capsule", "Plane",
                                                     "Frustum", "TaperedCapsule", "Quads", "NgonWithHole",
                                                     "Triangles")}
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_, UsdGeom.Tokens.render])
    xc = UsdGeom.XformCache()
    # chord error of the round gprims' tessellation, relative to their radius
    chord = 1 - math.cos(math.pi / SEGMENTS)
    for name, b in by_name.items():
        prim = stage.GetPrimAtPath(name)
        assert len(b.instances) == 1
        assert np.allclose(b.instances[0], from_gf(xc.GetLocalToWorldTransform(prim)), atol=1e-9)
        bbox = cache.ComputeWorldBound(prim)
        box = bbox.GetRange()
        inv = np.linalg.inv(from_gf(bbox.GetMatrix()))
        w = _world_points(b)[0]
        local = (np.c_[w, np.ones(len(w))] @ inv.T)[:, :3]
        lo, hi = np.array(box.GetMin()), np.array(box.GetMax())
        size = float(np.max(hi - lo))
        # segments are a multiple of 4, so the extreme vertices lie on the extent
        assert np.allclose(local.min(0), lo, atol=1e-5 * size), name
        assert np.allclose(local.max(0), hi, atol=1e-5 * size), name
        if name in ("/World/Plane", "/World/NgonWithHole"):
            continue
        vol = _signed_volume(w, b.triangles)
        assert vol > 0, f"{name}: triangles face inwards"
    # an inscribed tessellation contains the sphere through its face centres: the volume
    # lies within 1 - cos(half the face diagonal)^3 of the analytic one
    round_tol = 1 - math.cos(math.sqrt(2) * math.pi / SEGMENTS) ** 3
    r = 0.9
    expect = {
        "/World/Cube": (1.5 ** 3, 1e-6),
        "/World/Sphere": (4 / 3 * math.pi * r ** 3, round_tol),
        "/World/Cylinder": (math.pi * 0.6 ** 2 * 1.8, round_tol),
        "/World/Cone": (math.pi * 0.8 ** 2 * 1.6 / 3, round_tol),
        "/World/Capsule": (math.pi * 0.5 ** 2 * 1.2 + 4 / 3 * math.pi * 0.5 ** 3, round_tol),
        "/World/Frustum": (math.pi * 1.6 / 3 * (0.81 + 0.36 + 0.16), round_tol),
        "/World/Quads": (1.4 ** 3, 1e-6),
        "/World/Triangles": (1.4 ** 3 / 6, 1e-6),
    }
    for name, (v, tol) in expect.items():
        got = _signed_volume(_world_points(by_name[name])[0], by_name[name].triangles)
        assert got == pytest.approx(v, rel=tol + 1e-6), name
    # counts: cube 6 quads, cylinder side + 2 fan caps, cone side + 1 cap, quads cube 12,
    # hexagon (4) + quad (2) with the triangle face a hole
    assert len(by_name["/World/Cube"].triangles) == 12
    assert len(by_name["/World/Cylinder"].triangles) == 4 * SEGMENTS
    assert len(by_name["/World/Cone"].triangles) == 2 * SEGMENTS
    assert len(by_name["/World/Quads"].triangles) == 12
    assert len(by_name["/World/NgonWithHole"].triangles) == 6
    assert len(by_name["/World/Triangles"].triangles) == 4
    # the plane faces +Z (its axis), is double-sided by schema fallback, area w * l
    pl = by_name["/World/Plane"]
    n, area = face_normals(pl.points, pl.triangles)
    assert np.allclose(n, [0, 0, 1]) and area.sum() == pytest.approx(3.0)
    assert pl.double_sided and not by_name["/World/Cube"].double_sided


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
@pytest.mark.parametrize("kind", ["Cylinder", "Cone", "Capsule", "Plane", "Cylinder_1", "Capsule_1"])
def test_gprim_axes_follow_the_schema_extent(kind, axis):
    attrs = {
        "Cylinder": "double radius = 0.5\n double height = 3",
        "Cone": "double radius = 0.5\n double height = 3",
        "Capsule": "double radius = 0.5\n double height = 2",
        "Plane": "double width = 3\n double length = 1",
        "Cylinder_1": "double radiusBottom = 0.5\n double radiusTop = 0.25\n double height = 3",
        "Capsule_1": "double radiusBottom = 0.5\n double radiusTop = 0.25\n double height = 2",
    }[kind]
    stage = _stage(f'def {kind} "G" {{\n {attrs}\n uniform token axis = "{axis}"\n}}\n')
    dl = extract_scene(stage)
    (b,) = dl.batches
    ext = UsdGeom.Boundable(stage.GetPrimAtPath("/G")).ComputeExtent(Usd.TimeCode.Default())
    lo, hi = np.array(ext[0]), np.array(ext[1])
    pts = b.points.astype(np.float64)
    assert np.allclose(pts.min(0), lo, atol=1e-6) and np.allclose(pts.max(0), hi, atol=1e-6), (pts.min(0), lo)
    assert np.allclose(dl.bounds, [lo, hi], atol=1e-6)
    if kind != "Plane":
        assert _signed_volume(pts, b.triangles) > 0


def test_left_handed_mesh_is_flipped_to_face_outwards():
    cube = """
    point3f[] points = [(-1,-1,-1), (1,-1,-1), (-1,1,-1), (1,1,-1), (-1,-1,1), (1,-1,1), (-1,1,1), (1,1,1)]
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = [0, 1, 3, 2, 4, 6, 7, 5, 0, 4, 5, 1, 2, 3, 7, 6, 0, 2, 6, 4, 1, 5, 7, 3]
    """
    stage = _stage(f'def Mesh "L" {{\n{cube}\n uniform token orientation = "leftHanded"\n}}\n'
                   f'def Mesh "R" {{\n{cube}\n}}\n')
    left, right = extract_scene(stage).batches
    assert _signed_volume(left.points, left.triangles) == pytest.approx(8.0)
    assert _signed_volume(right.points, right.triangles) == pytest.approx(-8.0)  # authored inside-out
    assert not left.left_handed  # the winding is flipped here, not by the rasteriser


# ----------------------------------------------------------------------------- colours


def test_display_color_interpolations_are_laid_out_per_vertex(stages):
    stage = Usd.Stage.Open(str(stages / "displaycolor.usda"))
    b = {x.name: x for x in extract_scene(stage).batches}
    assert b["/World/Constant"].color == (1.0, 1.0, 1.0) and b["/World/Constant"].colors is None
    # uniform: unwelded, each face's corners carry the face colour
    u = b["/World/Uniform"]
    assert len(u.points) == 8
    assert u.colors[u.triangles[0]].tolist() == [[1, 0, 0]] * 3
    assert u.colors[u.triangles[-1]].tolist() == [[0, 0, 1]] * 3
    ui = b["/World/UniformIndexed"]
    assert ui.colors[ui.triangles[0]].tolist() == [[1, 1, 0]] * 3
    assert b["/World/Inherited/Child"].color == (1.0, 0.0, 1.0)
    v = b["/World/Vertex"]
    assert len(v.points) == 3 and v.colors.tolist() == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    fv = b["/World/FaceVarying"]
    assert len(fv.points) == 6  # shared points are unwelded into face-vertex corners
    assert np.allclose(fv.colors[fv.triangles].mean(1), [[1 / 3, 1 / 3, 0], [0, 0, 1]])
    fvi = b["/World/FaceVaryingIndexed"]
    assert fvi.colors[fvi.triangles[0]].mean(0) == pytest.approx([0, 1 / 3, 2 / 3])
    uo = b["/World/UniformOpacity"]
    assert sorted(set(uo.opacity.tolist())) == [0.25, 1.0]
    assert b["/World/ConstantOpacity"].opacity.tolist() == [0.5] * 4
    assert len(b["/World/Hole"].triangles) == 2


def test_wrong_primvar_size_is_ignored_with_a_warning():
    stage = _stage("""def Mesh "M" {
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    color3f[] primvars:displayColor = [(1,0,0), (0,1,0)] (interpolation = "vertex")
}
""")
    w = []
    (b,) = extract_scene(stage, warnings=w).batches
    assert w == ["</M>: primvars:displayColor (vertex) has 2 values, expected 3; ignored"]
    assert b.colors is None


# ----------------------------------------------------------------------------- visibility, purpose


def test_visibility_and_purpose():
    stage = _stage("""def Xform "Hidden" {
    token visibility = "invisible"
    def Sphere "S" {}
}
def Xform "Shown" {
    def Sphere "S" {}
    def Cube "Guide" {
        uniform token purpose = "guide"
    }
    def Cube "Proxy" {
        uniform token purpose = "proxy"
    }
    def Cube "Render" {
        uniform token purpose = "render"
    }
    def Xform "ProxyGroup" {
        uniform token purpose = "proxy"
        def Cone "C" {}
    }
}
""")
    names = lambda **kw: sorted(b.name for b in extract_scene(stage, **kw).batches)  # noqa: E731
    assert names() == ["/Shown/Render", "/Shown/S"]
    assert names(purposes=("default", "render", "proxy", "guide")) == [
        "/Shown/Guide", "/Shown/Proxy", "/Shown/ProxyGroup/C", "/Shown/Render", "/Shown/S"]
    assert names(purposes=("proxy",)) == ["/Shown/Proxy", "/Shown/ProxyGroup/C"]
    with pytest.raises(InputError) as e:
        extract_scene(stage, purposes=("default", "preview"))
    assert str(e.value) == "unknown purpose 'preview' (known: default, render, proxy, guide)"


# ----------------------------------------------------------------------------- instancing


def test_hundred_instances_are_one_batch_with_hundred_matrices():
    stage = Usd.Stage.CreateInMemory()
    proto = stage.CreateClassPrim("/Proto")
    cube = UsdGeom.Cube.Define(stage, "/Proto/Box")
    cube.AddTranslateOp().Set(Gf.Vec3d(0, 0.5, 0))
    UsdGeom.Sphere.Define(stage, "/Proto/Ball").CreateDisplayColorAttr([(0, 0, 1)])
    rng = np.random.default_rng(3)
    for i in range(100):
        x = UsdGeom.Xform.Define(stage, f"/World/I{i:03d}")
        x.AddTranslateOp().Set(Gf.Vec3d(*rng.uniform(-50, 50, 3)))
        x.AddRotateXYZOp().Set(Gf.Vec3f(*rng.uniform(-180, 180, 3)))
        x.AddScaleOp().Set(Gf.Vec3f(*rng.uniform(0.5, 2, 3)))
        p = x.GetPrim()
        p.GetReferences().AddInternalReference(proto.GetPath())
        p.SetInstanceable(True)
        UsdGeom.PrimvarsAPI(p).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                             UsdGeom.Tokens.constant).Set(
            [Gf.Vec3f(i / 100, 0.5, 1 - i / 100)])
    dl = extract_scene(stage)
    assert len(dl.batches) == 2
    box, ball = dl.batches
    assert len(box.instances) == 100 and len(ball.instances) == 100
    xc = UsdGeom.XformCache()
    for i in range(100):
        proxy = stage.GetPrimAtPath(f"/World/I{i:03d}/Box")
        assert proxy.IsInstanceProxy()
        assert np.allclose(box.instances[i], from_gf(xc.GetLocalToWorldTransform(proxy)), atol=1e-9)
    # per-instance colours come from the instance roots; the Ball keeps its own colour
    assert box.instance_colors.shape == (100, 3)
    assert np.allclose(box.instance_colors[:, 0], np.arange(100) / 100, atol=1e-6)
    assert ball.instance_colors is None and ball.color == (0.0, 0.0, 1.0)
    # the prototype was tessellated once: the batches share nothing but one geometry each
    assert box.points.shape == (24, 3)


def test_sample_instancing_colours_and_nesting(stages):
    stage = Usd.Stage.Open(str(stages / "instancing.usda"))
    dl = extract_scene(stage)
    b = {x.name: x for x in dl.batches}
    assert dl.up_axis == "Z"
    seat = b["/World/Red/Seat"]
    # Red, Green, Group/Yellow (inherited from Group), Table/ChairA (from Table), Table/ChairB (own); Hidden not drawn
    assert len(seat.instances) == 5
    assert np.allclose(seat.instance_colors, [[0.85, 0.15, 0.1], [0.2, 0.7, 0.25], [0.9, 0.75, 0.1],
                                              [0.6, 0.3, 0.7], [0.2, 0.5, 0.9]], atol=1e-6)
    assert b["/World/Red/Back"].instance_colors is None
    xc = UsdGeom.XformCache()
    for k, path in enumerate(["/World/Red/Seat", "/World/Green/Seat", "/World/Group/Yellow/Seat",
                              "/World/Table/ChairA/Seat", "/World/Table/ChairB/Seat"]):
        assert np.allclose(seat.instances[k], from_gf(xc.GetLocalToWorldTransform(stage.GetPrimAtPath(path))),
                           atol=1e-9)


def test_point_instancer_matches_compute_instance_transforms(stages):
    stage = Usd.Stage.Open(str(stages / "pointinstancer.usda"))
    for time in (1.0, 2.0, 1.5):
        t = Usd.TimeCode(time)
        dl = extract_scene(stage, time=time)
        pi = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Instancer"))
        world = from_gf(UsdGeom.XformCache(t).GetLocalToWorldTransform(pi.GetPrim()))
        xf = from_gf_array(pi.ComputeInstanceTransformsAtTime(t, t))  # mask applied: 7 of 8
        idx = np.asarray(pi.GetProtoIndicesAttr().Get(t))
        mask = np.asarray(pi.ComputeMaskAtTime(t), bool)
        idx = idx[mask]
        assert len(xf) == 7
        b = {x.name: x for x in dl.batches}
        assert set(b) == {"/World/Instancer/Prototypes/Ball", "/World/Instancer/Prototypes/Box",
                          "/World/Instancer/Prototypes/Ring/Bead"}
        for j, name in enumerate(["/World/Instancer/Prototypes/Ball", "/World/Instancer/Prototypes/Box"]):
            want = world @ xf[idx == j]
            assert np.allclose(b[name].instances, want, atol=1e-9)
        # per-instance colours (vertex primvar on the instancer) follow the instances; id 7 is invisible
        assert np.allclose(b["/World/Instancer/Prototypes/Ball"].instance_colors,
                           [[0.9, 0.2, 0.2], [0.2, 0.4, 0.9], [0.8, 0.3, 0.8]], atol=1e-6)
        # nested: the ring is instance 4 of the outer instancer, its beads 6 instances of the inner one
        ring = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Instancer/Prototypes/Ring"))
        inner = from_gf_array(ring.ComputeInstanceTransformsAtTime(t, t))
        outer = world @ xf[idx == 2]
        assert np.allclose(b["/World/Instancer/Prototypes/Ring/Bead"].instances, outer[0] @ inner, atol=1e-9)
        assert b["/World/Instancer/Prototypes/Ring/Bead"].color == pytest.approx((0.95, 0.55, 0.1))
    # time codes: positions are sampled, so frames 1 and 2 differ by (0, 1, 0)
    a = extract_scene(stage, time=1).batches[0].instances[:, :3, 3]
    c = extract_scene(stage, time=2).batches[0].instances[:, :3, 3]
    assert np.allclose(c - a, [0, 1, 0], atol=1e-6)


def test_prototypes_outside_the_instancer_are_not_drawn_on_their_own():
    stage = _stage("""def Xform "Protos" {
    def Sphere "Ball" {}
}
def PointInstancer "PI" {
    rel prototypes = [</Protos/Ball>]
    int[] protoIndices = [0, 0]
    point3f[] positions = [(0, 0, 0), (3, 0, 0)]
}
def Cube "Other" {}
""")
    dl = extract_scene(stage)
    assert [(b.name, len(b.instances)) for b in dl.batches] == [("/Protos/Ball", 2), ("/Other", 1)]


# ----------------------------------------------------------------------------- bad geometry


def test_bad_prims_are_skipped_with_a_warning_naming_them(tmp_path):
    path = tmp_path / "bad.usda"
    path.write_text("""#usda 1.0
def Mesh "OutOfRange" {
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 7]
}
def Mesh "NotFinite" {
    point3f[] points = [(0,0,0), (nan,0,0), (0,1,0)]
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
}
def Mesh "Flat" {
    point3f[] points = [(0,0,0), (1,0,0), (2,0,0)]
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
}
def Mesh "Counts" {
    point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2]
}
def Mesh "Empty" {
}
def Sphere "Zero" {
    double radius = 0
}
def Cube "Inf" {
    double size = inf
}
def BasisCurves "Curve" {
}
def Cube "Good" {
}
""")
    stage = Usd.Stage.Open(str(path))
    w = []
    dl = extract_scene(stage, warnings=w)
    assert [b.name for b in dl.batches] == ["/Good"]
    src = str(path)
    assert w == [
        f"{src}:</OutOfRange>: skipped: face vertex index 7 is out of range 0..2",
        f"{src}:</NotFinite>: skipped: 1 points are not finite",
        f"{src}:</Flat>: skipped: the geometry is degenerate (zero area)",
        f"{src}:</Counts>: skipped: faceVertexCounts sum to 4 but faceVertexIndices has 3 entries",
        f"{src}:</Empty>: skipped: the mesh has no points",
        f"{src}:</Zero>: skipped: radius must be > 0, got 0",
        f"{src}:</Inf>: skipped: size = inf is not finite",
        f"{src}:</Curve>: not drawn: BasisCurves is not supported by the rasteriser",
    ]


# ----------------------------------------------------------------------------- cameras and time


def test_camera_from_usd_matches_gf_camera():
    stage = _stage("""def Xform "Rig" {
    double3 xformOp:translate = (1, 2, 3)
    float xformOp:rotateY = 30
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]
    def Camera "Cam" {
        float focalLength = 35
        float horizontalAperture = 36
        float verticalAperture = 24
        float horizontalApertureOffset = 1.5
        float verticalApertureOffset = -0.5
        float2 clippingRange = (0.1, 500)
        double3 xformOp:translate = (0, 0, 10)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Camera "Ortho" {
        token projection = "orthographic"
    }
}
""")
    cam = camera_from_usd(stage, "/Rig/Cam")
    gc = UsdGeom.Camera(stage.GetPrimAtPath("/Rig/Cam")).GetCamera(Usd.TimeCode.Default())
    assert np.allclose(cam.to_world, from_gf(gc.transform), atol=1e-9)
    assert (cam.focal_length, cam.horizontal_aperture, cam.vertical_aperture) == (35, 36, 24)
    assert (cam.horizontal_aperture_offset, cam.vertical_aperture_offset) == (1.5, -0.5)
    assert (cam.near, cam.far) == pytest.approx((0.1, 500))
    assert cam.projection == "perspective"
    assert camera_from_usd(stage, "/Rig/Ortho").projection == "orthographic"


@pytest.mark.parametrize("path, message", [
    ("/Rig/Nope", "</Rig/Nope>: no camera at this path (cameras: /Rig/Cam)"),
    ("/Rig", "</Rig>: a Xform, not a Camera at this path (cameras: /Rig/Cam)"),
    ("Rig/Cam", "<Rig/Cam>: no camera at this path (cameras: /Rig/Cam)"),
])
def test_unknown_camera_is_an_input_error(path, message):
    stage = _stage('def Xform "Rig" {\n def Camera "Cam" {}\n}\n')
    with pytest.raises(InputError) as e:
        camera_from_usd(stage, path)
    assert str(e.value) == message
    with pytest.raises(InputError):
        extract_scene(stage, camera_path=path)


@pytest.mark.parametrize("time, message", [
    ("abc", "time must be a number, got 'abc'"),
    (float("nan"), "time must be finite, got nan"),
    (float("inf"), "time must be finite, got inf"),
])
def test_bad_time_is_an_input_error(time, message):
    with pytest.raises(InputError) as e:
        extract_scene(_stage('def Cube "C" {}\n'), time=time)
    assert str(e.value) == message


def test_point_instancer_inside_an_instance_with_instanced_prototypes():
    """Instance -> PointInstancer -> instanceable prototype: transforms compose as USD computes them."""
    stage = _stage('''class Xform "Tree" {
    def Cone "Crown" {
        double3 xformOp:translate = (0, 0, 1)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
class Xform "Forest" {
    def PointInstancer "PI" {
        rel prototypes = [</Forest/PI/Protos/T>]
        int[] protoIndices = [0, 0, 0]
        point3f[] positions = [(0, 0, 0), (5, 0, 0), (10, 0, 0)]
        quath[] orientations = [(1, 0, 0, 0), (0.7071, 0, 0, 0.7071), (0, 1, 0, 0)]
        def Scope "Protos" {
            def Xform "T" (
                instanceable = true
                references = </Tree>
            ) {
                float3 xformOp:scale = (2, 2, 2)
                uniform token[] xformOpOrder = ["xformOp:scale"]
            }
        }
    }
}
def Xform "A" (
    instanceable = true
    references = </Forest>
) {
    double3 xformOp:translate = (0, 100, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "B" (
    instanceable = true
    references = </Forest>
) {
    double3 xformOp:translate = (0, 200, 0)
    float xformOp:rotateX = 90
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
}
''')
    (b,) = extract_scene(stage).batches
    t = Usd.TimeCode.Default()
    xc = UsdGeom.XformCache()
    want = []
    for inst in ("/A", "/B"):
        pi = UsdGeom.PointInstancer(stage.GetPrimAtPath(inst + "/PI"))
        world = from_gf(xc.GetLocalToWorldTransform(pi.GetPrim()))
        crown, proto = stage.GetPrimAtPath(inst + "/PI/Protos/T/Crown"), stage.GetPrimAtPath(inst + "/PI/Protos/T")
        local = from_gf(xc.ComputeRelativeTransform(crown, proto)[0])
        want.append(world @ from_gf_array(pi.ComputeInstanceTransformsAtTime(t, t)) @ local)
    assert np.allclose(b.instances, np.concatenate(want), atol=1e-9)


def test_visibility_matches_compute_visibility_on_a_random_tree():
    rng = np.random.default_rng(11)
    stage = Usd.Stage.CreateInMemory()
    paths = ["/R"]
    UsdGeom.Xform.Define(stage, "/R")
    for i in range(120):
        parent = paths[rng.integers(len(paths))]
        path = f"{parent}/N{i}"
        prim = (UsdGeom.Sphere if rng.random() < 0.5 else UsdGeom.Xform).Define(stage, path)
        if rng.random() < 0.15:
            prim.CreateVisibilityAttr(UsdGeom.Tokens.invisible)
        elif rng.random() < 0.2:
            prim.CreateVisibilityAttr(UsdGeom.Tokens.inherited)
        paths.append(path)
    drawn = {b.name for b in extract_scene(stage).batches}
    want = {str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdGeom.Sphere)
            and UsdGeom.Imageable(p).ComputeVisibility() == UsdGeom.Tokens.inherited}
    assert drawn == want and 0 < len(want) < sum(p.IsA(UsdGeom.Sphere) for p in stage.Traverse())


def test_instance_root_opacity_splits_the_batch_by_value():
    stage = _stage('''class Xform "P" {
    def Cube "Box" {
    }
}
def Xform "A" (
    instanceable = true
    references = </P>
) {
    float[] primvars:displayOpacity = [0.5]
    color3f[] primvars:displayColor = [(1, 0, 0)]
}
def Xform "B" (
    instanceable = true
    references = </P>
) {
    color3f[] primvars:displayColor = [(0, 1, 0)]
}
def Xform "C" (
    instanceable = true
    references = </P>
) {
    float[] primvars:displayOpacity = [0.5]
    color3f[] primvars:displayColor = [(0, 0, 1)]
}
''')
    half, opaque = extract_scene(stage).batches
    assert len(half.instances) == 2 and np.all(half.opacity == 0.5)
    assert half.instance_colors.tolist() == [[1, 0, 0], [0, 0, 1]]
    assert len(opaque.instances) == 1 and opaque.opacity is None and opaque.color == (0.0, 1.0, 0.0)
    assert np.shares_memory(half.points, opaque.points)  # one tessellation of the prototype


# --------------------------------------------------------------------------- materials

_LOOKS = '''
def Scope "Looks"
{
    def Material "Red"
    {
        token outputs:surface.connect = </Looks/Red/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0.8, 0.1, 0.05)
            float inputs:opacity = 0.5
            token outputs:surface
        }
    }
    def Material "Iface"
    {
        color3f inputs:tint = (0.1, 0.6, 0.2)
        token outputs:surface.connect = </Looks/Iface/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/Iface.inputs:tint>
            token outputs:surface
        }
    }
    def Material "Plain"
    {
        token outputs:surface.connect = </Looks/Plain/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            token outputs:surface
        }
    }
    def Material "FromPrimvar"
    {
        token outputs:surface.connect = </Looks/FromPrimvar/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/FromPrimvar/P.outputs:result>
            token outputs:surface
        }
        def Shader "P"
        {
            uniform token info:id = "UsdPrimvarReader_float3"
            string inputs:varname = "displayColor"
            float3 outputs:result
        }
    }
    def Material "Textured"
    {
        token outputs:surface.connect = </Looks/Textured/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/Textured/T.outputs:rgb>
            token outputs:surface
        }
        def Shader "T"
        {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @wood.png@
            float3 outputs:rgb
        }
    }
}
'''


def _bound(name, material, extra=""):
    return (f'    def Cube "{name}" (prepend apiSchemas = ["MaterialBindingAPI"])\n    {{\n'
            f'        rel material:binding = </Looks/{material}>\n{extra}    }}\n')


def _looks(batches):
    """{prim name: (constant colour, first vertex opacity or None)}"""
    return {b.name.rsplit("/", 1)[-1]: (tuple(round(float(x), 6) for x in b.color),
                                        None if b.opacity is None else round(float(b.opacity[0]), 6))
            for b in batches}


def test_bound_preview_surface_gives_the_colour_and_opacity():
    """UsdPreviewSurface constants win over displayColor (as in usdview); an interface input is followed;
    the shader's fallback is 0.18 grey; a primvar reader of displayColor reads the prim's constant displayColor;
    a texture whose file is missing is its node's fallback (0, 0, 0), with one warning naming the material and
    the file."""
    dc = "        color3f[] primvars:displayColor = [(0.3, 0.3, 0.9)]\n"
    s = _stage("#usda 1.0\n" + _LOOKS + 'def Xform "W"\n{\n'
               + _bound("Red", "Red", dc) + _bound("Iface", "Iface") + _bound("Plain", "Plain", dc)
               + _bound("Reader", "FromPrimvar", dc) + _bound("Tex", "Textured", dc)
               + '    def Xform "G" (prepend apiSchemas = ["MaterialBindingAPI"])\n    {\n'
                 '        rel material:binding = </Looks/Iface>\n        def Sphere "Kid" {\n        }\n    }\n'
               + "}\n")
    dl = extract_scene(s, warnings=(warn := []))
    got = _looks(dl.batches)
    assert got["Red"] == ((0.8, 0.1, 0.05), 0.5)
    assert got["Iface"][0] == (0.1, 0.6, 0.2) and got["Kid"][0] == (0.1, 0.6, 0.2)  # inherited binding
    assert got["Plain"][0] == (0.18, 0.18, 0.18)
    assert got["Reader"][0] == (0.3, 0.3, 0.9) and got["Tex"][0] == (0.0, 0.0, 0.0)
    assert warn == ["</Looks/Textured>: texture 'wood.png' is not found (relative to the layer that authors it); "
                    "the fallback is used"], warn


def test_a_material_bound_on_an_instance_colours_its_prototype_per_instance():
    """Two instances of one prototype, bound to different materials: one tessellation, two colours."""
    s = _stage(_LOOKS + 'class Xform "Proto"\n{\n    def Cube "Box" {\n    }\n}\n'
               + "".join(f'def Xform "I{k}" (instanceable = true\n    prepend references = </Proto>\n'
                         f'    prepend apiSchemas = ["MaterialBindingAPI"])\n{{\n'
                         f'    rel material:binding = </Looks/{m}>\n    double3 xformOp:translate = ({3 * k}, 0, 0)\n'
                         f'    uniform token[] xformOpOrder = ["xformOp:translate"]\n}}\n'
                         for k, m in enumerate(("Red", "Iface"))))
    dl = extract_scene(s)
    got = {b.name: b for b in dl.batches}
    assert sorted(got) == ["/I0/Box", "/I1/Box"]
    assert got["/I0/Box"].points is got["/I1/Box"].points  # the prototype, tessellated once
    assert _looks([got["/I0/Box"]])["Box"] == ((0.8, 0.1, 0.05), 0.5)
    assert _looks([got["/I1/Box"]])["Box"] == ((0.1, 0.6, 0.2), None)


def test_material_colours_render_as_the_same_display_colours(tmp_path):
    """Oracle: unlit (``--lights none``: base colours), a stage coloured by materials renders to the very pixels
    of the same stage coloured by displayColor/displayOpacity with the materials' values (lit, materials follow
    the UsdPreviewSurface specification instead: tests/test_looks_render.py)."""
    from hierusd.geometry.camera import frame_bounds
    from hierusd.raster import render

    with_mat = _stage(_LOOKS + 'def Xform "W"\n{\n' + _bound("Red", "Red") + _bound("Iface", "Iface",
                      "        double3 xformOp:translate = (1.5, 0, 0)\n"
                      '        uniform token[] xformOpOrder = ["xformOp:translate"]\n') + "}\n")
    plain = _stage('def Xform "W"\n{\n    def Cube "Red"\n    {\n'
                   "        color3f[] primvars:displayColor = [(0.8, 0.1, 0.05)]\n"
                   "        float[] primvars:displayOpacity = [0.5]\n    }\n"
                   '    def Cube "Iface"\n    {\n        color3f[] primvars:displayColor = [(0.1, 0.6, 0.2)]\n'
                   "        double3 xformOp:translate = (1.5, 0, 0)\n"
                   '        uniform token[] xformOpOrder = ["xformOp:translate"]\n    }\n}\n')
    from hierusd.raster.lighting import Lighting

    a, b = extract_scene(with_mat), extract_scene(plain)
    cam = frame_bounds(b.bounds, "Y", 30, 20)
    fa, fb = render(a, cam, 96, 64, lights=Lighting("none")), render(b, cam, 96, 64, lights=Lighting("none"))
    assert (fa.prim_id >= 0).mean() > 0.1
    assert np.array_equal(fa.rgba, fb.rgba)


@pytest.mark.parametrize("name", ["hotel_copies", "hotel", "gprims", "instancing", "pointinstancer", "displaycolor"])
def test_copies_of_one_tessellation_draw_as_one_batch_with_their_own_ids(tmp_path, monkeypatch, name):
    # copies of a gprim with the same parameters share the extractor's arrays: the rasteriser draws
    # them as one instanced batch (one raster pass, not one per copy) whose instances keep their prim
    # and instance ids; the frame, its depth, normals and both id AOVs are the same bytes as drawn apart
    from pathlib import Path

    from hierusd.geometry.camera import frame_bounds
    from hierusd.raster import pipeline, render

    root = Path(__file__).resolve().parent.parent / "samples"
    if name.startswith("hotel"):
        from hierusd.authoring.hierarchy import build_model

        build_model(root / "models" / "hotel.json", tmp_path / "h.usda", instancing=name == "hotel")
        path = tmp_path / "h.usda"
    else:
        path = root / "stages" / f"{name}.usda"
    dl = extract_scene(Usd.Stage.Open(str(path)), time=1)
    drawn = pipeline._drawn_batches(dl)
    if name == "hotel_copies":
        assert len(dl.batches) >= 1000 and len(drawn) <= 10
    cam = frame_bounds(dl.bounds if dl.bounds is not None else dl.computed_bounds(), dl.up_axis, 30, 20, aspect=1.4)
    b = render(dl, cam, 140, 100, aovs=("normal",))
    monkeypatch.setattr(pipeline, "_drawn_batches", lambda drawlist: drawlist.batches)
    a = render(dl, cam, 140, 100, aovs=("normal",))
    for k in ("rgba", "depth", "normal", "prim_id", "instance_id"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert len(np.unique(a.prim_id[a.prim_id >= 0])) > 1
