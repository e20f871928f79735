"""
The lit passes' kernel variants draw what the full pass draws, and the screen derivatives that pick
a texture's mip level are those of the ray-plane barycentrics (checked by finite differences).
"""
import numpy as np
import pytest
import trimesh
from numba import njit

from hierusd.geometry import looks
from hierusd.geometry.camera import Camera, look_at, projection_matrix
from hierusd.geometry.drawlist import DrawList, MeshBatch
from hierusd.raster import materialpass as mp
from hierusd.raster import render
from hierusd.raster import shading, surface
from hierusd.raster.lighting import Lighting


@njit
def _bary(tri, rays, x, y):
    o = shading.ray(rays, x, y)
    return surface.plane_bary(tri, o[0], o[1], o[2], o[3], o[4], o[5])


@njit
def _grad(tri, rays, x, y):
    o = shading.ray(rays, x, y)
    return surface.bary_gradient(tri, rays, o[0], o[1], o[2], o[3], o[4], o[5])


@njit
def _setup(inst, points, tri):
    surface.triangle_setup(inst, 0, points, np.int64(0), np.int64(1), np.int64(2), tri)


def _camera(eye, projection="perspective"):
    ap = 40.0 if projection == "orthographic" else 20.0  # tenths of a unit for orthographic cameras
    return Camera(to_world=look_at(eye, (0, 0, 0), (0, 1, 0)), projection=projection, focal_length=35.0,
                  horizontal_aperture=ap, vertical_aperture=ap, near=0.1, far=50.0)


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_barycentric_derivatives_are_the_finite_differences_of_the_ray_plane_barycentrics(projection):
    rng = np.random.default_rng(7)
    cam = _camera((1.5, 2.0, 6.0), projection=projection)
    W = H = 256
    rays = mp.ray_constants(cam.view, projection_matrix(cam, 1.0), W, H)
    for _ in range(20):
        pts = rng.uniform(-1.5, 1.5, (3, 3))
        tri = np.empty(16)
        _setup(np.eye(4)[None], pts, tri)
        x, y = rng.uniform(20, 236, 2)
        g = np.array(_grad(tri, rays, x, y))
        h = 1e-3  # central differences: error O(h^2) of a smooth rational function
        fx = (np.array(_bary(tri, rays, x + h, y)[:3]) - np.array(_bary(tri, rays, x - h, y)[:3])) / (2 * h)
        fy = (np.array(_bary(tri, rays, x, y + h)[:3]) - np.array(_bary(tri, rays, x, y - h)[:3])) / (2 * h)
        scale = max(np.abs(fx).max(), np.abs(fy).max())
        assert np.allclose(g[:3], fx, rtol=1e-5, atol=1e-7 * scale)
        assert np.allclose(g[3:], fy, rtol=1e-5, atol=1e-7 * scale)
        assert abs(g[:3].sum()) < 1e-12 and abs(g[3:].sum()) < 1e-12  # the barycentrics sum to one
        if projection == "orthographic":  # barycentrics are affine in the screen: the derivative is constant
            assert np.allclose(_grad(tri, rays, x + 37.0, y - 11.0), g, rtol=1e-9, atol=1e-12)


def _scene():
    m = trimesh.creation.icosphere(4)
    v = np.asarray(m.vertices, np.float32)
    n = (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)
    st = np.stack([np.arctan2(v[:, 0], v[:, 2]) / (2 * np.pi) + 0.5, np.arccos(np.clip(v[:, 1], -1, 1)) / np.pi], 1)
    var = np.zeros((1, len(v), 4), np.float32)
    var[0, :, :2] = st
    yy, xx = np.mgrid[0:128, 0:128] / 128.0
    img = np.stack([0.5 + 0.5 * np.sin(20 * xx), 0.5 + 0.5 * np.sin(14 * yy), 0.5 + 0.0 * xx], -1).astype(np.float32)
    ts = looks.TextureSet.build([("t", img)], [[0]])
    table = looks.default_table()
    row = looks.constant_row(0.0)
    row[looks.C_KIND], row[looks.C_SLOT], row[looks.C_WIDTH], row[looks.C_TEX] = looks.K_TEXTURE, 0, 3, 0
    row[looks.C_WRAP_S] = row[looks.C_WRAP_T] = looks.WRAP_REPEAT
    table[looks.I_DIFFUSE] = row
    table[looks.I_ROUGHNESS, looks.C_VALUE] = 0.3
    textured = looks.Material(table=table, primvars=("st",), name="/t", st_slot=0)
    plain = looks.Material(table=looks.default_table(), primvars=(), name="/p")
    left = np.eye(4)
    left[0, 3] = -1.1
    right = np.eye(4)
    right[0, 3] = 1.1
    f = np.asarray(m.faces, np.int32)
    return DrawList([MeshBatch(points=v, triangles=f, normals=n, instances=left[None], material=plain),
                     MeshBatch(points=v, triangles=f, normals=n, instances=right[None], material=textured,
                               varyings=var)], textures=ts)


@pytest.mark.parametrize("dome", [False, True])
def test_each_lit_variant_draws_the_bytes_of_the_full_pass(monkeypatch, dome):
    mixed = _scene()
    plain_only = DrawList([mixed.batches[0]])
    sun = looks.light_row(looks.L_DISTANT, (0, 0, 0), (-0.3, -1, -0.5), (2.0,) * 3, falloff=0)
    env = looks.Environment.constant((0.3, 0.35, 0.4)) if dome else None
    lights = Lighting("stage", scene=looks.SceneLights(lights=[sun], dome=env, names=("/sun", "/sky")[:1 + dome]))
    cam = _camera((0.0, 0.5, 6.0))
    used = []
    chosen = mp.pass_for

    def spy(batch, has_dome, textured):
        used.append(chosen(batch, has_dome, textured))
        return used[-1]

    def draw(dl, name=None):
        monkeypatch.setattr(mp, "pass_for", spy if name is None else (lambda b, d, t: name))
        return render(dl, cam, 96, 96, lights=lights, aovs=("albedo", "st"))

    def same(a, b):
        return a.rgba.tobytes() == b.rgba.tobytes() and a.albedo.tobytes() == b.albedo.tobytes() \
            and a.st.tobytes() == b.st.tobytes()

    chosen_mixed = draw(mixed)
    # one material pass per frame: the untextured sphere takes the textured sphere's pass
    assert used == (["full", "full"] if dome else ["textured", "textured"])
    assert same(chosen_mixed, draw(mixed, "full"))
    used.clear()
    chosen_plain = draw(plain_only)
    assert used == (["plaindome"] if dome else ["plain"])
    for name in (("plaindome", "full") if dome else ("plain", "textured", "full")):
        assert same(chosen_plain, draw(plain_only, name)), name
    # the frames are not blank: both spheres drawn, the textured one varies across its face
    hit = np.isfinite(chosen_mixed.depth)
    assert hit[:, :48].sum() > 1000 and hit[:, 48:].sum() > 1000
    assert chosen_mixed.albedo[40:56, 60:80].std() > 0.05
    hit = np.isfinite(chosen_plain.depth)
    assert not hit[:, 48:].any() and hit[:, :48].sum() > 1000
