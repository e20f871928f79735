"""The eight 3ds Max primitives and the generic gprim tessellators, checked against geometry."""
import math
from pathlib import Path

import numpy as np
import pytest

from hierusd.geometry import meshes, meshscene, primitives as P
from hierusd.errors import InputError
from hierusd.geometry.primitives import build_primitive, primitive_params
from hierusd.geometry.meshes import MeshData
from hierusd.geometry.meshes import to_trimesh

SAMPLE_OBJ = Path(__file__).resolve().parent.parent / "samples" / "meshes" / "pyramid.obj"


def ngon_area(r, n):
    """Area of the regular n-gon inscribed in a circle of radius r."""
    return 0.5 * n * r * r * math.sin(2 * math.pi / n)


def ngon_perimeter(r, n):
    return 2 * n * r * math.sin(math.pi / n)


def face_normals(mesh):
    tris, corners = mesh.triangulate()
    p = mesh.points
    fn = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])
    ln = np.linalg.norm(fn, axis=1)
    ok = ln > 1e-12 * max(1.0, float(np.abs(p).max())) ** 2
    return tris[ok], corners[ok], fn[ok] / ln[ok, None]


def corner_normals(mesh, tris, corners):
    if mesh.normals_interpolation == "vertex":
        return mesh.normals[tris]
    return mesh.normals[corners]


# name, mesh, exact volume of the tessellation (or None), (analytic volume, rel tol) or None
R, H = 1.3, 2.1
CLOSED = {
    "box": (P.box(2.0, 3.0, 4.0, 2, 3, 4), 24.0, None),
    "box_defaults": (build_primitive("box"), 1.0, None),
    "sphere": (P.sphere(R, 64), None, (4 / 3 * math.pi * R**3, 0.01)),
    "geosphere_tetra": (P.geosphere(R, 16, "tetra"), None, (4 / 3 * math.pi * R**3, 0.02)),
    "geosphere_octa": (P.geosphere(R, 12, "octa"), None, (4 / 3 * math.pi * R**3, 0.02)),
    "geosphere_icosa": (P.geosphere(R, 10, "icosa"), None, (4 / 3 * math.pi * R**3, 0.01)),
    "cylinder": (P.cylinder(R, H, 24, 3, 2), ngon_area(R, 24) * H, None),
    "cone": (P.cone(R, 0.0, H, 24, 3, 2), ngon_area(R, 24) * H / 3, None),
    "cone_frustum": (P.cone(R, 0.4, H, 24, 2, 1),
                     H / 3 * (ngon_area(R, 24) + ngon_area(0.4, 24) + math.sqrt(ngon_area(R, 24) * ngon_area(0.4, 24))),
                     None),
    "cone_inverted": (P.cone(0.0, R, H, 24), ngon_area(R, 24) * H / 3, None),
    "tube": (P.tube(R, 0.6, H, 18, 2, 2), (ngon_area(R, 18) - ngon_area(0.6, 18)) * H, None),
    "torus": (P.torus(R, 0.3, 64, 32), None, (2 * math.pi**2 * R * 0.3**2, 0.01)),
    "uv_sphere": (P.uv_sphere(R, 48, 24), None, (4 / 3 * math.pi * R**3, 0.01)),
    "cylinder_mesh_x": (P.cylinder_mesh(R, R, H, 20, axis="X"), ngon_area(R, 20) * H, None),
    "cylinder_mesh_y": (P.cylinder_mesh(R, 0.0, H, 20, axis="Y"), ngon_area(R, 20) * H / 3, None),
    "capsule": (P.capsule_mesh(0.5, 1.0, 64, 16), None, (math.pi * 0.25 + 4 / 3 * math.pi * 0.125, 0.01)),
    "capsule_1": (P.capsule_mesh(0.5, 1.0, 64, 16, radius_top=0.3), None, None),
    "capsule_1_x": (P.capsule_mesh(0.3, 2.0, 32, 8, axis="X", radius_top=0.6), None, None),
    "cube_mesh": (P.cube_mesh(3.0), 27.0, None),
}


@pytest.mark.parametrize("name", sorted(CLOSED))
def test_closed_outward_and_volume(name):
    mesh, exact, approx = CLOSED[name]
    t = to_trimesh(mesh)
    assert t.is_watertight, name
    assert t.is_winding_consistent, name
    assert t.volume > 0, f"{name} faces inward"
    if exact is not None:
        assert t.volume == pytest.approx(exact, rel=1e-9)
    if approx is not None:
        value, tol = approx
        assert t.volume == pytest.approx(value, rel=tol)
        assert t.volume < value  # inscribed tessellations are smaller than the solid


@pytest.mark.parametrize("name", sorted(CLOSED))
def test_normals_unit_and_agree_with_faces(name):
    mesh = CLOSED[name][0]
    assert mesh.normals is not None and np.isfinite(mesh.normals).all()
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-9)
    tris, corners, fn = face_normals(mesh)
    cn = corner_normals(mesh, tris, corners)
    dots = np.einsum("tj,tkj->tk", fn, cn)
    assert dots.min() > 0.3, f"{name}: an analytic normal disagrees with its face ({dots.min():.3f})"


def test_smooth_shapes_use_vertex_normals_and_hard_edges_face_varying():
    assert P.sphere(1, 16).normals_interpolation == "vertex"
    assert P.geosphere(1, 2).normals_interpolation == "vertex"
    assert P.torus(1, 0.2, 12, 8).normals_interpolation == "vertex"
    for m in (P.box(), P.cylinder(), P.cone(), P.tube(), P.teapot()):
        assert m.normals_interpolation == "faceVarying"
        assert len(m.normals) == len(m.face_vertex_indices)


@pytest.mark.parametrize("mesh,centre", [
    (P.sphere(R, 32), (0, 0, 0)), (P.uv_sphere(R, 32), (0, 0, 0)),
    (P.geosphere(R, 3, "icosa"), (0, 0, 0)), (P.geosphere(R, 3, "tetra"), (0, 0, 0)),
    (P.capsule_mesh(0.5, 0.0, 16, 4), (0, 0, 0)),
])
def test_sphere_normals_are_radial(mesh, centre):
    d = mesh.points - np.asarray(centre, float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert np.allclose(mesh.normals, d, atol=1e-12)
    assert np.allclose(np.linalg.norm(mesh.points, axis=1), R if mesh.extent[1, 0] > 1 else 0.5)


def test_torus_normals_point_away_from_the_ring():
    m = P.torus(2.0, 0.5, 24, 12)
    ring = m.points.copy()
    ring[:, 2] = 0
    ring = 2.0 * ring / np.linalg.norm(ring, axis=1, keepdims=True)
    d = m.points - ring
    assert np.allclose(np.linalg.norm(d, axis=1), 0.5)
    assert np.allclose(m.normals, d / 0.5, atol=1e-12)


def test_capsule_1_is_closed_by_tangent_spheres():
    rb, rt, h = 0.5, 0.3, 1.0
    m = P.capsule_mesh(rb, h, 32, 8, radius_top=rt)
    assert m.normals_interpolation == "vertex"  # tangent: smooth everywhere
    t = math.atan2(rb - rt, h)
    Rb, Rt = rb / math.cos(t), rt / math.cos(t)
    zb, zt = -h / 2 - Rb * math.sin(t), h / 2 - Rt * math.sin(t)
    assert m.extent[0, 2] == pytest.approx(zb - Rb) and m.extent[1, 2] == pytest.approx(zt + Rt)
    assert m.extent[1, 0] == pytest.approx(Rb)
    # every point lies on the bottom sphere, the cone, or the top sphere
    p = m.points
    on_b = np.isclose(np.linalg.norm(p - [0, 0, zb], axis=1), Rb)
    on_t = np.isclose(np.linalg.norm(p - [0, 0, zt], axis=1), Rt)
    assert np.all(on_b | on_t)


def test_cone_side_normal_is_the_slant_normal():
    m = P.cone(1.0, 0.0, 2.0, 8, 1, 1)
    # the slant normal at angle 0: (h, 0, r) / |.|
    want = np.array([2.0, 0.0, 1.0]) / math.sqrt(5)
    assert np.isclose(np.einsum("ij,j->i", m.normals, want), 1.0).any()
    apex = np.flatnonzero(np.all(np.isclose(m.points, [0, 0, 2]), axis=1))
    assert len(apex) == 1  # one welded apex point
    # the apex corner of each side triangle leans towards the middle of its face
    # (the two collapsed corners' normals averaged), between the slant and the axis
    corners = np.flatnonzero(m.face_vertex_indices == apex[0])
    nrm = m.normals[corners]
    assert len(corners) == 8
    assert np.all((nrm[:, 2] > 1 / math.sqrt(5)) & (nrm[:, 2] < 1 / math.sqrt(5) / math.cos(math.pi / 8) + 1e-9))
    ang = np.sort(np.degrees(np.arctan2(nrm[:, 1], nrm[:, 0])) % 360)
    assert np.allclose(ang, 22.5 + 45 * np.arange(8))


def test_extents_exact():
    assert np.array_equal(P.box(2, 3, 4).extent, [[-1.5, -1, 0], [1.5, 1, 4]])
    assert np.array_equal(P.sphere(R, 32).extent, [[-R, -R, -R], [R, R, R]])
    assert np.array_equal(P.cylinder(R, H, 24).extent, [[-R, -R, 0], [R, R, H]])
    assert np.array_equal(P.cone(R, 0, H, 24).extent, [[-R, -R, 0], [R, R, H]])
    assert np.array_equal(P.tube(R, 0.5, H, 16).extent, [[-R, -R, 0], [R, R, H]])
    assert np.array_equal(P.torus(R, 0.3, 24, 12).extent, [[-R - 0.3, -R - 0.3, -0.3], [R + 0.3, R + 0.3, 0.3]])
    assert np.array_equal(P.geosphere(R, 2, "octa").extent, [[-R, -R, -R], [R, R, R]])
    assert np.array_equal(P.cube_mesh(3).extent, [[-1.5] * 3, [1.5] * 3])
    assert np.array_equal(P.plane_mesh(2, 4, "Z").extent, [[-1, -2, 0], [1, 2, 0]])
    assert np.array_equal(P.plane_mesh(2, 4, "Y").extent, [[-1, 0, -2], [1, 0, 2]])
    assert np.array_equal(P.plane_mesh(2, 4, "X").extent, [[0, -2, -1], [0, 2, 1]])
    assert np.array_equal(P.capsule_mesh(0.5, 1.0, 16, 4).extent, [[-0.5, -0.5, -1.0], [0.5, 0.5, 1.0]])
    assert np.array_equal(P.cylinder_mesh(1, 1, 2, 16, axis="Y").extent, [[-1, -1, -1], [1, 1, 1]])
    assert np.array_equal(P.cylinder_mesh(1, 1, 2, 16, centred=False).extent, [[-1, -1, 0], [1, 1, 2]])
    for m in CLOSED.values():
        assert np.array_equal(m[0].extent, [m[0].points.min(0), m[0].points.max(0)])


def test_areas():
    t = to_trimesh(P.box(2, 3, 4, 2, 2, 2))
    assert t.area == pytest.approx(2 * (6 + 8 + 12), rel=1e-12)
    n = 24
    t = to_trimesh(P.cylinder(R, H, n, 4, 3))
    assert t.area == pytest.approx(ngon_perimeter(R, n) * H + 2 * ngon_area(R, n), rel=1e-9)
    t = to_trimesh(P.sphere(R, 128))
    assert t.area == pytest.approx(4 * math.pi * R**2, rel=1e-3)
    t = to_trimesh(P.torus(R, 0.3, 128, 64))
    assert t.area == pytest.approx(4 * math.pi**2 * R * 0.3, rel=1e-3)


def test_segment_counts():
    assert P.box(1, 1, 1, 2, 3, 4).n_faces == 2 * (2 * 3 + 2 * 4 + 3 * 4)
    # cylinder: sides * (height segments + 2 * cap segments) polygons; fans at the cap centres
    m = P.cylinder(1, 1, 18, 5, 2)
    assert m.n_faces == 18 * (5 + 2 * 2)
    assert np.sum(m.face_vertex_counts == 3) == 2 * 18
    assert P.sphere(1, 32).n_faces == 32 * 16
    assert P.geosphere(1, 4, "icosa").n_faces == 20 * 16
    assert P.geosphere(1, 1, "tetra").n_faces == 4
    assert P.torus(1, 0.2, 24, 12).n_faces == 24 * 12
    assert P.tube(1, 0.5, 1, 18, 5, 1).n_faces == 18 * (2 * 5 + 2)


def test_up_axis_y_is_a_turn_about_x():
    for name in P.PRIMITIVE_NAMES:
        z = build_primitive(name)
        y = build_primitive(name, up_axis="Y")
        assert np.allclose(y.points, z.points @ np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]]).T)
        assert np.array_equal(y.face_vertex_indices, z.face_vertex_indices)
        assert to_trimesh(y).volume == pytest.approx(to_trimesh(z).volume)
    y = build_primitive("cylinder", {"height": 3}, up_axis="Y")
    assert y.extent[0, 1] == 0 and y.extent[1, 1] == pytest.approx(3)
    with pytest.raises(ValueError, match="up_axis must be Y or Z"):
        build_primitive("box", up_axis="X")


def test_mirror_transform_keeps_faces_outward():
    m = P.cylinder(1, 2, 12).transformed(np.diag([-1.0, 1, 1, 1]))
    t = to_trimesh(m)
    assert t.is_winding_consistent and t.volume > 0
    tris, corners, fn = face_normals(m)
    assert np.einsum("tj,tkj->tk", fn, corner_normals(m, tris, corners)).min() > 0.3


# ---------------------------------------------------------------- teapot
def test_teapot_data_is_newell():
    v, p = P._teapot_data()
    assert v.shape == (306, 3) and p.shape == (32, 4, 4)
    assert p.min() == 0 and p.max() == 305
    assert np.array_equal(v[203], [0, 0, 3.15]) and np.array_equal(v[269], [0, 0, 0])
    # the body is a surface of revolution sampled at 4 quarter patches: the rim's corners
    assert np.array_equal(v[0], [1.4, 0, 2.4]) and np.array_equal(v[305], [1.425, -0.798, 0])


@pytest.mark.parametrize("segments", [1, 4, 7])
def test_teapot_normals_and_bounds(segments):
    m = P.teapot(2.0, segments)
    assert np.isfinite(m.normals).all()
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0)
    s = 2.0 / 2.0  # body radius 2 in the Newell data
    lo, hi = m.extent
    assert lo[2] == 0 and hi[2] == pytest.approx(3.15 * s)
    assert lo[0] == pytest.approx(-3.0 * s) and 3.3 * s <= hi[0] < 3.525 * s
    assert lo[1] == pytest.approx(-2.0 * s) and hi[1] == pytest.approx(2.0 * s)
    t = to_trimesh(m)
    assert t.is_winding_consistent
    assert t.volume > 0
    if segments >= 7:
        tris, corners, fn = face_normals(m)
        dots = np.einsum("tj,tkj->tk", fn, corner_normals(m, tris, corners))
        assert np.percentile(dots, 1) > 0.6 and dots.min() > 0


def test_teapot_pole_normals():
    m = P.teapot(1.0, 6)
    fv = m.face_vertex_indices
    top = np.flatnonzero(np.all(np.isclose(m.points, [0, 0, 3.15 / 2]), axis=1))
    bottom = np.flatnonzero(np.all(np.isclose(m.points, [0, 0, 0]), axis=1))
    assert len(top) == 1 and len(bottom) == 1
    assert np.allclose(m.normals[fv == top[0]], [0, 0, 1], atol=1e-9)
    assert np.allclose(m.normals[fv == bottom[0]], [0, 0, -1], atol=1e-9)


def test_bezier_normals_match_finite_differences():
    v, p = P._teapot_data()
    n = 5
    for k in (4, 13, 17, 25):
        C = v[p[k]]
        pts, nrm = P._bezier_patch(C, n)

        def ev(u, w):
            b = lambda t: np.array([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t * t * (1 - t), t**3])
            return np.einsum("i,j,ijk->k", b(u), b(w), C)

        for i in range(1, n):
            for j in range(1, n):
                u, w, h = i / n, j / n, 1e-6
                du = (ev(u + h, w) - ev(u - h, w)) / (2 * h)
                dv = (ev(u, w + h) - ev(u, w - h)) / (2 * h)
                fd = np.cross(du, dv)
                fd /= np.linalg.norm(fd)
                assert np.allclose(pts[i, j], ev(u, w), atol=1e-12)
                assert np.allclose(nrm[i, j], fd, atol=1e-6)


def test_teapot_parts():
    full = P.teapot(1.0, 3)
    no_lid = P.teapot(1.0, 3, lid=False)
    assert 2.4 / 2 < no_lid.extent[1, 2] < 2.53125 / 2  # the rim's lip
    lid = P.teapot(1.0, 3, body=False, handle=False, spout=False)
    assert lid.extent[0, 2] == pytest.approx(2.4 / 2) and lid.extent[1, 2] == pytest.approx(3.15 / 2)
    assert no_lid.n_faces + lid.n_faces == full.n_faces


# ---------------------------------------------------------------- parameters
def test_defaults_and_names():
    assert P.PRIMITIVE_NAMES == ("box", "sphere", "geosphere", "cylinder", "cone", "tube", "torus", "teapot")
    assert set(P.PRIMITIVE_DEFAULTS) == set(P.PRIMITIVE_NAMES)
    assert primitive_params("Cylinder") == {"radius": 0.5, "height": 1.0, "sides": 18,
                                            "height_segments": 5, "cap_segments": 1}
    assert primitive_params("box", {"segments": 3, "height_segments": "2"}) == {
        "length": 1.0, "width": 1.0, "height": 1.0, "length_segments": 3, "width_segments": 3,
        "height_segments": 2}
    assert primitive_params("cone", {"heightSegs": 2.0, "radius2": "0.25"})["height_segments"] == 2
    assert primitive_params("teapot", {"size": 2, "lid": "false"})["radius"] == 2.0
    assert primitive_params("geosphere", {"base": "OCTA"})["base"] == "octa"
    for name in P.PRIMITIVE_NAMES:  # every default builds
        assert build_primitive(name).n_faces > 0


@pytest.mark.parametrize("name,params,message", [
    ("pyramid", {}, "unknown primitive 'pyramid' (known: box, sphere, geosphere, cylinder, cone, tube, torus, teapot)"),
    ("box", {"radius": 1}, "box: unknown parameter 'radius' (allowed: length, width, height, length_segments, "
                           "width_segments, height_segments, segments)"),
    ("sphere", {"radius": -1}, "sphere: parameter 'radius' must be > 0, got -1"),
    ("sphere", {"radius": 0}, "sphere: parameter 'radius' must be > 0, got 0"),
    ("sphere", {"radius": float("nan")}, "sphere: parameter 'radius' must be finite, got nan"),
    ("sphere", {"radius": "inf"}, "sphere: parameter 'radius' must be finite, got 'inf'"),
    ("sphere", {"radius": "big"}, "sphere: parameter 'radius' must be a number, got 'big'"),
    ("sphere", {"radius": True}, "sphere: parameter 'radius' must be a number, got True"),
    ("sphere", {"segments": 3}, "sphere: parameter 'segments' must be >= 4, got 3"),
    ("cylinder", {"sides": 2.5}, "cylinder: parameter 'sides' must be a whole number, got 2.5"),
    ("cylinder", {"sides": 100000}, "cylinder: parameter 'sides' must be <= 1024, got 100000"),
    ("cone", {"radius1": -0.5}, "cone: parameter 'radius1' must be >= 0, got -0.5"),
    ("cone", {"radius1": 0}, "cone: parameters 'radius1' and 'radius2' cannot both be 0"),
    ("tube", {"radius1": 1, "radius2": 1}, "tube: parameter 'radius2' (inner, 1) must be < 'radius1' (outer, 1)"),
    ("torus", {"radius1": 1, "radius2": 2}, "torus: parameter 'radius2' (tube, 2) must be < 'radius1' (centre to tube, 1)"),
    ("geosphere", {"base": "cube"}, "geosphere: parameter 'base' must be one of tetra, octa, icosa, got 'cube'"),
    ("teapot", {"lid": "maybe"}, "teapot: parameter 'lid' must be true or false, got 'maybe'"),
    ("teapot", {"body": 0, "handle": 0, "spout": 0, "lid": 0},
     "teapot: at least one of 'body', 'handle', 'spout', 'lid' must be true"),
])
def test_bad_parameters(name, params, message):
    with pytest.raises(ValueError) as exc:
        primitive_params(name, params)
    assert str(exc.value) == message


def test_generic_builders_validate():
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        P.uv_sphere(-1)
    with pytest.raises(ValueError, match="radius_bottom and radius_top cannot both be 0"):
        P.cylinder_mesh(0, 0, 1)
    with pytest.raises(ValueError, match="axis must be X, Y or Z"):
        P.cylinder_mesh(1, 1, 1, axis="W")
    with pytest.raises(ValueError, match="sides must be a whole number >= 3"):
        P.capsule_mesh(1, 1, sides=2)


def test_plane_faces_its_axis():
    for axis, normal in (("X", [1, 0, 0]), ("Y", [0, 1, 0]), ("Z", [0, 0, 1])):
        m = P.plane_mesh(2, 3, axis)
        _, _, fn = face_normals(m)
        assert np.allclose(fn, normal) and np.allclose(m.normals, normal)


def test_meshdata_validates():
    with pytest.raises(ValueError, match="points must be"):
        MeshData(np.zeros((3, 2)), [3], [0, 1, 2])
    with pytest.raises(ValueError, match="out of range"):
        MeshData(np.zeros((3, 3)), [3], [0, 1, 3])
    with pytest.raises(ValueError, match="counts sum"):
        MeshData(np.zeros((3, 3)), [4], [0, 1, 2])
    with pytest.raises(ValueError, match="faceVarying normals must be"):
        MeshData(np.eye(3), [3], [0, 1, 2], np.eye(3)[:2], "faceVarying")
    m = P.box()
    with pytest.raises(ValueError):
        m.points[0, 0] = 5.0  # read-only


# ---------------------------------------------------------------- mesh files
def test_load_sample_obj():
    m = meshscene.load_mesh_file(SAMPLE_OBJ)
    t = to_trimesh(m)
    assert t.is_watertight and t.volume == pytest.approx(1 / 3)
    assert np.array_equal(m.extent, [[-0.5, 0, -0.5], [0.5, 1, 0.5]])


def test_load_mesh_round_trip_with_normals(tmp_path):
    import trimesh

    src = trimesh.creation.icosphere(subdivisions=1, radius=2.0)
    path = tmp_path / "ball.obj"
    src.export(path, include_normals=True)
    m = meshscene.load_mesh_file(path)
    assert m.n_faces == len(src.faces)
    assert np.allclose(np.sort(m.points, axis=0), np.sort(src.vertices, axis=0), atol=1e-6)
    assert m.normals_interpolation == "vertex"
    assert np.allclose(m.normals, m.points / 2.0, atol=1e-4)
    stl = tmp_path / "ball.stl"
    src.export(stl)
    assert meshscene.load_mesh_file(stl).n_faces == len(src.faces)


def test_load_mesh_errors(tmp_path):
    with pytest.raises(InputError) as exc:
        meshscene.load_mesh_file(tmp_path / "nope.obj")
    assert str(exc.value) == f"{tmp_path / 'nope.obj'}: no such file"
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00\x01garbage")
    with pytest.raises(InputError) as exc:
        meshscene.load_mesh_file(bad)
    assert str(exc.value).startswith(f"{bad}: ")
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(InputError) as exc:
        meshscene.load_mesh_file(empty)
    assert str(exc.value).startswith(f"{empty}: ")
    with pytest.raises(InputError) as exc:
        meshscene.load_mesh_file(tmp_path / "x.docx")
    assert "not a mesh file" in str(exc.value)


# ---------------------------------------------------------------- property: any valid parameters
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_len = st.floats(0.01, 100.0)
_seg = st.integers(1, 12)
_PARAM_STRATEGIES = {
    "box": st.fixed_dictionaries({"length": _len, "width": _len, "height": _len, "length_segments": _seg,
                                  "width_segments": _seg, "height_segments": _seg}),
    "sphere": st.fixed_dictionaries({"radius": _len, "segments": st.integers(4, 40)}),
    "geosphere": st.fixed_dictionaries({"radius": _len, "segments": st.integers(1, 6),
                                        "base": st.sampled_from(["tetra", "octa", "icosa"])}),
    "cylinder": st.fixed_dictionaries({"radius": _len, "height": _len, "sides": st.integers(3, 40),
                                       "height_segments": _seg, "cap_segments": _seg}),
    "cone": st.fixed_dictionaries({"radius1": _len, "radius2": st.floats(0.0, 100.0), "height": _len,
                                   "sides": st.integers(3, 40), "height_segments": _seg, "cap_segments": _seg}),
    "tube": st.tuples(_len, st.floats(0.05, 0.95), _len, st.integers(3, 40), _seg, _seg).map(
        lambda t: {"radius1": t[0], "radius2": t[0] * t[1], "height": t[2], "sides": t[3],
                   "height_segments": t[4], "cap_segments": t[5]}),
    "torus": st.tuples(_len, st.floats(0.05, 0.95), st.integers(3, 40), st.integers(3, 24)).map(
        lambda t: {"radius1": t[0], "radius2": t[0] * t[1], "segments": t[2], "sides": t[3]}),
}


def test_a_nearly_zero_cone_radius_is_an_apex():
    """Found by the property test below: radius2 = 1.2e-7 on a 54-high cone left cap rings closer
    than the welding tolerance, and the mesh tore. Under 1e-5 of the size, a radius is an apex."""
    tiny = build_primitive("cone", {"radius1": 1.0, "radius2": 1.192092896e-07, "height": 54.0, "sides": 14,
                                    "height_segments": 1, "cap_segments": 3})
    apex = build_primitive("cone", {"radius1": 1.0, "radius2": 0.0, "height": 54.0, "sides": 14,
                                    "height_segments": 1, "cap_segments": 3})
    t = to_trimesh(tiny)
    assert t.is_watertight and t.is_winding_consistent and t.volume > 0
    assert np.array_equal(tiny.points, apex.points) and np.array_equal(tiny.face_vertex_indices, apex.face_vertex_indices)
    small = build_primitive("cone", {"radius1": 1.0, "radius2": 1e-3, "height": 54.0, "cap_segments": 3})
    assert to_trimesh(small).is_watertight and len(small.points) > len(apex.points)  # a real (small) top cap
    from hierusd.geometry.primitives import cylinder_mesh
    hair = cylinder_mesh(2e-6, 2e-6, height=1.0, cap_segments=4)  # both ends thin: one cap ring each
    t = to_trimesh(hair)
    assert t.is_watertight and t.volume > 0


@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_any_valid_parameters_give_a_closed_outward_mesh(data):
    name = data.draw(st.sampled_from(sorted(_PARAM_STRATEGIES)))
    params = data.draw(_PARAM_STRATEGIES[name])
    up = data.draw(st.sampled_from(["Y", "Z"]))
    mesh = build_primitive(name, params, up_axis=up)
    t = to_trimesh(mesh)
    assert t.is_watertight and t.is_winding_consistent and t.volume > 0, (name, params)
    tris, corners, fn = face_normals(mesh)
    assert np.einsum("tj,tkj->tk", fn, corner_normals(mesh, tris, corners)).min() > 0, (name, params)
    k = 1 if up == "Y" else 2
    if name in ("sphere", "geosphere", "torus"):
        assert mesh.extent[0, k] == pytest.approx(-mesh.extent[1, k])  # centred
    else:
        assert mesh.extent[0, k] == 0.0  # base on the ground
