"""The rasteriser against an independent oracle: trimesh ray casts on the same triangles."""
import numpy as np
import pytest
import trimesh
from trimesh.ray.ray_triangle import RayMeshIntersector

from hierusd.geometry.camera import Camera, frame_bounds, look_at
from hierusd.geometry.drawlist import DrawList, MeshBatch
from hierusd.raster import Lights, render
from hierusd.geometry.xforms import rotate_x, rotate_y, rotate_z, scale, translate

from _raycast import H, W, check_against_raycast, pixel_rays, raycast_depth, world_mesh


def batch(mesh, instances=None, **kw):
    return MeshBatch(points=mesh.vertices, triangles=mesh.faces,
                     instances=np.eye(4)[None] if instances is None else instances, **kw)


def test_sphere_perspective_matches_raycast():
    s = trimesh.creation.icosphere(3, radius=1.3)
    dl = DrawList([batch(s, translate((0.2, -0.1, 0.3))[None], normals=s.vertex_normals)])
    cam = frame_bounds(dl.computed_bounds(), "Y", 35, 25, aspect=W / H)
    check_against_raycast(dl, cam)


def test_box_with_aperture_offset_matches_raycast():
    box = trimesh.creation.box((2, 1, 1.5))
    M = rotate_y(30) @ rotate_x(20)
    dl = DrawList([batch(box, M[None])])
    cam = Camera(look_at((2, 2, 6), (0, 0, 0)), focal_length=35, horizontal_aperture_offset=3.0,
                 vertical_aperture_offset=-2.0, near=0.1, far=100)
    check_against_raycast(dl, cam, shading="flat")


def test_orthographic_matches_raycast():
    s = trimesh.creation.icosphere(2)
    box = trimesh.creation.box((1, 1, 1))
    dl = DrawList([batch(s), batch(box, translate((1.5, 0.5, -1))[None], prim_id=1)], prim_paths=("/a", "/b"))
    cam = Camera(look_at((3, 4, 5), (0.5, 0, 0)), projection="orthographic",
                 horizontal_aperture=50, vertical_aperture=40, near=0.5, far=50)
    f, ref = check_against_raycast(dl, cam)
    assert set(np.unique(f.prim_id)) == {-1, 0, 1}


def test_near_plane_crossing_is_clipped_not_dropped():
    # a large double-sided terrain-like grid the camera stands in, and a sphere cut by the near plane
    g = trimesh.creation.box((20, 0.2, 20))
    s = trimesh.creation.icosphere(3, radius=1.0)
    cam = Camera(look_at((0, 1.0, 0.5), (0, 0.0, -4)), focal_length=18, near=0.8, far=100)
    dl = DrawList([batch(g, translate((0, -0.5, 0))[None], double_sided=True),
                   batch(s, translate((0.4, 0.8, -0.3))[None], double_sided=True, prim_id=1)])
    # the near plane really cuts triangles here
    v = (np.c_[s.vertices + (0.4, 0.8, -0.3), np.ones(len(s.vertices))] @ cam.view.T)
    d = -v[:, 2][s.faces]
    assert ((d.min(1) < cam.near) & (d.max(1) > cam.near)).sum() > 10
    f, ref = check_against_raycast(dl, cam)
    assert (f.prim_id == 1).mean() > 0.05  # the cut sphere is visible (seen from inside)


def test_instances_with_mirror_match_raycast():
    cyl = trimesh.creation.cylinder(radius=0.3, height=1.0, sections=24)
    rng = np.random.default_rng(3)
    mats = []
    for i in range(24):
        s = rng.uniform(0.5, 1.2, 3) * (-1 if i % 5 == 0 else 1)  # some mirrored instances
        mats.append(translate(rng.uniform(-3, 3, 3)) @ rotate_z(rng.uniform(0, 360)) @
                    rotate_x(rng.uniform(0, 360)) @ scale(s))
    dl = DrawList([batch(cyl, np.array(mats))])
    cam = frame_bounds(dl.computed_bounds(), "Z", 20, 30, aspect=W / H)
    f, _ = check_against_raycast(dl, cam, shading="flat")
    assert len(np.unique(f.instance_id[f.instance_id >= 0])) >= 15


def test_chunked_instances_equal_unchunked(monkeypatch):
    import hierusd.raster.pipeline as pl
    tet = trimesh.creation.icosphere(0, radius=0.2)
    rng = np.random.default_rng(1)
    mats = np.array([translate(rng.uniform(-2, 2, 3)) for _ in range(300)])
    dl = DrawList([batch(tet, mats)])
    cam = frame_bounds(dl.computed_bounds(), "Y", 0, 0)
    a = render(dl, cam, 64, 48)
    monkeypatch.setattr(pl, "CHUNK_TRIANGLES", 100)  # 5 instances per chunk
    b = render(dl, cam, 64, 48)
    # a stack of more than CHUNK_INSTANCES: normal matrices per chunk, not kept on the batch
    monkeypatch.setattr(pl, "CHUNK_INSTANCES", 7)
    dl2 = DrawList([batch(tet, mats, normals=tet.vertex_normals)])
    c = render(dl2, cam, 64, 48)
    assert "_hierusd_normal_data" not in dl2.batches[0].__dict__
    monkeypatch.setattr(pl, "CHUNK_INSTANCES", 1 << 16)
    d = render(dl2, cam, 64, 48)
    assert "_hierusd_normal_data" in dl2.batches[0].__dict__
    for x, y in ((a.rgba, b.rgba), (a.depth, b.depth), (a.instance_id, b.instance_id), (c.rgba, d.rgba)):
        assert np.array_equal(x, y)


def _tri_scene(order, **kw):
    pts = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
    return DrawList([MeshBatch(points=pts, triangles=np.array([order]), instances=np.eye(4), **kw)])


CAM = Camera(look_at((0, 0, 5), (0, 0, 0)), near=0.1, far=100)


@pytest.mark.parametrize("order,kw,instance,drawn", [
    ((0, 1, 2), {}, np.eye(4), True),                       # counter-clockwise seen from +Z: front
    ((0, 2, 1), {}, np.eye(4), False),                      # clockwise: culled
    ((0, 2, 1), {"left_handed": True}, np.eye(4), True),    # leftHanded: clockwise is front
    ((0, 1, 2), {"left_handed": True}, np.eye(4), False),
    ((0, 2, 1), {"double_sided": True}, np.eye(4), True),
    # a mirroring instance flips the screen winding, but the face the object calls front
    # (its normal through the inverse transpose: still +Z here) stays front
    ((0, 1, 2), {}, scale((-1, 1, 1)), True),
    ((0, 2, 1), {}, scale((-1, 1, 1)), False),
    ((0, 1, 2), {}, rotate_y(180), False),
])
def test_backface_culling_and_orientation(order, kw, instance, drawn):
    pts = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
    dl = DrawList([MeshBatch(points=pts, triangles=np.array([order]), instances=instance[None], **kw)])
    f = render(dl, CAM, 40, 40, aovs=("normal",))
    assert ((f.prim_id >= 0).sum() > 100) == drawn
    if drawn:  # the shading normal faces the camera
        assert np.allclose(f.normal[20, 20], (0, 0, 1), atol=1e-6)


def test_far_plane_and_behind_camera():
    s = trimesh.creation.icosphere(2)
    cam = Camera(look_at((0, 0, 5), (0, 0, 0)), near=0.1, far=4.5)
    f = render(DrawList([batch(s)]), cam, 40, 40)
    ref = raycast_depth(DrawList([batch(s)]), cam, 40, 40)
    assert (f.prim_id >= 0).sum() == np.isfinite(ref).sum() > 0  # only the cap nearer than 3.5
    assert np.nanmax(np.where(np.isfinite(f.depth), f.depth, np.nan)) <= 4.5
    behind = Camera(look_at((0, 0, 5), (0, 0, 10)), near=0.1, far=100)
    assert (render(DrawList([batch(s)]), behind, 40, 40).prim_id < 0).all()


def test_perspective_correct_interpolation():
    # a long strip receding in depth; colour = linear function of world z
    pts = np.array([[-1, 0, 0], [1, 0, 0], [1, 0, -20], [-1, 0, -20]], np.float32)
    col = np.array([[0, 0, 0], [0, 0, 0], [1, 1, 1], [1, 1, 1]], np.float32)
    dl = DrawList([MeshBatch(points=pts, triangles=[[0, 1, 2], [0, 2, 3]], colors=col, instances=np.eye(4),
                             double_sided=True)])
    cam = Camera(look_at((0, 1, 1), (0, 0, -5)), near=0.1, far=100)
    lights = Lights(ambient=1.0, headlight=0.0, key=0.0)
    f = render(dl, cam, W, H, lights=lights, background=(0, 0, 0, 0))
    org, d = pixel_rays(cam, W, H)
    loc, iray, _ = RayMeshIntersector(world_mesh(dl)).intersects_location(org, d, multiple_hits=False)
    want = np.full(W * H, np.nan)
    want[iray] = -loc[:, 2] / 20.0
    want = want.reshape(H, W)
    both = (f.prim_id >= 0) & np.isfinite(want)
    assert both.sum() > 500
    assert np.abs(f.rgba[..., 0][both] - want[both]).max() < 2e-3


def test_flat_and_smooth_shading():
    s = trimesh.creation.icosphere(2)
    cam = Camera(look_at((0, 0, 4), (0, 0, 0)), near=0.1, far=100)
    smooth = render(DrawList([batch(s, normals=s.vertex_normals)]), cam, 64, 64, aovs=("normal",))
    flat = render(DrawList([batch(s, normals=s.vertex_normals)]), cam, 64, 64, aovs=("normal",), shading="flat")
    ref = raycast_depth(DrawList([batch(s)]), cam, 64, 64)
    hit = (smooth.prim_id >= 0) & np.isfinite(ref)
    # smooth normals approach the analytic sphere normal; flat ones are the facets'
    org, d = pixel_rays(cam, 64, 64)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    dist = (ref.ravel() / -(d @ cam.view[2, :3]))
    p = org + d * dist[:, None]
    n_true = (p / np.linalg.norm(p, axis=1, keepdims=True)).reshape(64, 64, 3)
    err_s = np.degrees(np.arccos(np.clip((smooth.normal * n_true).sum(-1)[hit], -1, 1)))
    err_f = np.degrees(np.arccos(np.clip((flat.normal * n_true).sum(-1)[hit], -1, 1)))
    assert np.median(err_s) < 1.0 < np.median(err_f)
    # flat: one colour per facet
    fid = flat.rgba[..., 0][hit]
    assert len(np.unique(fid)) < len(s.faces)
    assert np.allclose(np.linalg.norm(smooth.normal[hit], axis=-1), 1, atol=1e-5)


def test_background_and_transparent_alpha():
    s = trimesh.creation.icosphere(2)
    cam = Camera(look_at((0, 0, 4), (0, 0, 0)), near=0.1, far=100)
    f = render(DrawList([batch(s)]), cam, 32, 32, background=(0.1, 0.2, 0.3, 0.0))
    empty = f.prim_id < 0
    assert np.array_equal(f.rgba[empty], np.tile(np.float32([0.1, 0.2, 0.3, 0.0]), (empty.sum(), 1)))
    assert (f.rgba[~empty, 3] == 1).all()


def test_antialiasing_coverage_matches_area():
    # orthographic: a triangle of known area; mean alpha = covered fraction of the view
    pts = np.array([[-0.73, -0.61, 0], [0.81, -0.37, 0], [0.05, 0.77, 0]], np.float32)
    dl = DrawList([MeshBatch(points=pts, triangles=[[0, 1, 2]], instances=np.eye(4))])
    cam = Camera(np.eye(4) @ translate((0, 0, 5)), projection="orthographic",
                 horizontal_aperture=20, vertical_aperture=20, near=1, far=10)
    v = pts[:, :2].astype(np.float64)
    e1, e2 = v[1] - v[0], v[2] - v[0]
    area = abs(e1[0] * e2[1] - e1[1] * e2[0]) / 2 / 4.0  # view is 2 x 2 units
    errs = {}
    for aa in (1, 4):
        f = render(dl, cam, 37, 37, aa=aa, background=(0, 0, 0, 0))
        errs[aa] = abs(f.rgba[..., 3].mean() - area)
        edge = (f.rgba[..., 3] > 0) & (f.rgba[..., 3] < 1)
        assert edge.any() == (aa > 1)
    assert errs[4] < errs[1] and errs[4] < 2e-3
    a = render(dl, cam, 37, 37, aa=3)
    b = render(dl, cam, 37, 37, aa=3)
    assert a.rgba.tobytes() == b.rgba.tobytes()


def test_wireframe_overlay():
    box = trimesh.creation.box((1, 1, 1))
    cam = Camera(look_at((2, 1.5, 3), (0, 0, 0)), near=0.1, far=100)
    dl = DrawList([batch(box, color=(0.8, 0.8, 0.8))])
    plain = render(dl, cam, 96, 96)
    wire = render(dl, cam, 96, 96, wireframe=True, wire_color=(1.0, 0.0, 0.0))
    red = (wire.rgba[..., 0] == 1) & (wire.rgba[..., 1] == 0)
    assert 100 < red.sum() < 0.5 * (wire.prim_id >= 0).sum()
    assert not ((plain.rgba[..., 0] == 1) & (plain.rgba[..., 1] == 0)).any()
    assert np.array_equal(wire.depth, plain.depth)


def test_colours_opacity_and_instance_colours():
    pts = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
    flat_light = Lights(ambient=1.0, headlight=0.0, key=0.0)
    cols = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    f = render(DrawList([MeshBatch(points=pts, triangles=[[0, 1, 2]], instances=np.eye(4), colors=cols)]),
               CAM, 64, 64, lights=flat_light)
    c = f.rgba[f.prim_id >= 0, :3]
    assert np.allclose(c.sum(1), 1, atol=1e-5)  # barycentric blend of the corners
    ic = DrawList([MeshBatch(points=pts, triangles=[[0, 1, 2]], instances=np.stack([np.eye(4)]),
                             colors=cols, instance_colors=[[0.2, 0.4, 0.6]], opacity=np.full(3, 0.5))])
    g = render(ic, CAM, 64, 64, lights=flat_light, background=(0, 0, 0, 1))
    px = g.rgba[32, 32]
    assert np.allclose(px, (0.1, 0.2, 0.3, 1.0), atol=1e-6)


def test_empty_drawlist_and_bad_arguments():
    f = render(DrawList(), CAM, 8, 4)
    assert f.rgba.shape == (4, 8, 4) and f.depth.shape == (4, 8) and f.normal is None
    assert (f.prim_id == -1).all() and np.isinf(f.depth).all()
    for kw in ({"aa": 0}, {"aovs": ("beauty",)}, {"shading": "phong"}, {"background": (1, 2)}):
        with pytest.raises(ValueError):
            render(DrawList(), CAM, 8, 4, **kw)
    for w, h in ((0, 4), (16385, 4)):
        with pytest.raises(ValueError):
            render(DrawList(), CAM, w, h)
    # checked arguments are remembered per value (a frame loop skips the checks): a bad value after
    # good ones with the same other arguments is still refused, and a list or an array still works
    for bg in ((0.1, 0.2, 0.3), [0.1, 0.2, 0.3], np.array([0.1, 0.2, 0.3, 1.0])):
        got = render(DrawList(), CAM, 8, 4, background=bg).rgba
        assert np.array_equal(got[0, 0], np.float32([0.1, 0.2, 0.3, 1.0]))
    for bad in ((0.1, 0.2, np.nan), (0.1, 0.2, 0.3, 1.0, 0.0)):
        with pytest.raises(ValueError, match="background"):
            render(DrawList(), CAM, 8, 4, background=bad)


def test_non_finite_geometry_is_skipped():
    pts = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0], [np.nan, 0, 0], [np.inf, 1, 0]], np.float32)
    dl = DrawList([MeshBatch(points=pts, triangles=[[0, 1, 2], [0, 3, 1], [4, 1, 2]], instances=np.eye(4))])
    f = render(dl, CAM, 40, 40)
    good = render(_tri_scene((0, 1, 2)), CAM, 40, 40)
    assert np.array_equal(f.prim_id, good.prim_id)


def test_frame_buffers_are_reused_only_when_nobody_holds_them():
    from hierusd.raster import framebuffer as fb
    s = trimesh.creation.icosphere(2)
    dl = DrawList([batch(s)])
    cam = Camera(look_at((0, 0, 5), (0, 0, 0)), near=0.1, far=100)
    frames = [render(dl, cam, 48, 40) for _ in range(4)]  # all held: four distinct sets
    assert len({id(f.rgba) for f in frames}) == 4
    keep = [f.rgba.copy() for f in frames]
    view = frames[1].depth[5:9]
    want_view = view.copy()
    del frames[1]
    again = [render(dl, cam, 48, 40, background=(1, 0, 0, 1)) for _ in range(3)]
    assert np.array_equal(view, want_view)  # a view keeps its frame's buffers out of reuse
    for f, k in zip([frames[0]] + frames[1:], [keep[0]] + keep[2:]):
        assert np.array_equal(f.rgba, k)
    del frames, again, view
    a = render(dl, cam, 48, 40)
    assert any(a.rgba.base is t.ro[1] for t in fb._POOL.sets[1])  # nothing held: a pooled set is reused
    b = render(dl, cam, 48, 40, background=(0, 1, 0, 1))
    assert b.rgba.base is not a.rgba.base and a.rgba[0, 0, 1] != 1.0


def test_a_reused_set_is_cleared_where_the_last_frame_drew():
    """Reused buffers are cleared only in the tiles drawn last time: a big frame, then a small one,
    must give what the small one gives in fresh buffers (every AOV, both sizes of tile set)."""
    from hierusd.raster.pipeline import release_scratch
    s = trimesh.creation.icosphere(3)
    cam = Camera(look_at((0, 0, 5), (0, 0, 0)), near=0.1, far=100)
    big = DrawList([batch(s)])
    # two batches: the first to draw into a stale tile clears it, the second must not
    small = DrawList([MeshBatch(points=s.vertices * 0.2 + [0.5, 0.3, 0], triangles=s.faces,
                                normals=s.vertex_normals, instances=np.eye(4)[None], prim_id=3),
                      MeshBatch(points=s.vertices * 0.15 + [0.2, 0.3, 0.4], triangles=s.faces,
                                instances=np.eye(4)[None], prim_id=4, color=(0.1, 0.9, 0.2))])
    for size in ((96, 80), (161, 67)):
        release_scratch()
        fresh = render(small, cam, *size, aovs=("normal",))
        fresh = [np.array(a) for a in (fresh.rgba, fresh.depth, fresh.normal, fresh.prim_id, fresh.instance_id)]
        for _ in range(3):  # big, small, big, small...: each set is reused after a bigger frame
            render(big, cam, *size, aovs=("normal",))
            f = render(small, cam, *size, aovs=("normal",))
            for got, want in zip((f.rgba, f.depth, f.normal, f.prim_id, f.instance_id), fresh):
                assert np.array_equal(got, want)
        del f


def test_a_frame_that_failed_half_way_leaves_no_stale_tile(monkeypatch):
    """Tiles are cleared as they are first drawn: a render that raises after its first batch has
    drawn must not leave those tiles marked clean for the next frame in the same buffers."""
    from hierusd.raster import pipeline
    s = trimesh.creation.icosphere(3)
    cam = Camera(look_at((0, 0, 5), (0, 0, 0)), near=0.1, far=100)
    small = DrawList([MeshBatch(points=s.vertices * 0.2 + [0.5, 0.3, 0], triangles=s.faces,
                                normals=s.vertex_normals, instances=np.eye(4)[None], prim_id=3)])
    pipeline.release_scratch()
    want = np.array(render(small, cam, 96, 80).rgba)
    two = DrawList([batch(s), MeshBatch(points=s.vertices, triangles=s.faces, instances=np.eye(4)[None], name="b")])
    real = pipeline._normal_data
    calls = []

    def failing(b):
        calls.append(b.name)
        if len(calls) == 2:
            raise RuntimeError("injected")
        return real(b)

    monkeypatch.setattr(pipeline, "_normal_data", failing)
    with pytest.raises(RuntimeError, match="injected"):
        render(two, cam, 96, 80)  # the first batch drew the big sphere, then the second one failed
    monkeypatch.setattr(pipeline, "_normal_data", real)
    assert np.array_equal(render(small, cam, 96, 80).rgba, want)


def test_frames_are_read_only():
    f = render(DrawList([batch(trimesh.creation.icosphere(1))]), Camera(look_at((0, 0, 5), (0, 0, 0))), 16, 16)
    for a in (f.rgba, f.depth, f.prim_id, f.instance_id):
        with pytest.raises(ValueError):
            a[0, 0] = 0
        with pytest.raises(ValueError):
            a.flags.writeable = True
    assert np.array(f.rgba).flags.writeable


def test_frame_constants_follow_the_camera_lights_and_aspect():
    """The view, projection and lights kept from the last frame are reused only for the same camera,
    lights, aspect and fit (and camera matrix contents)."""
    from hierusd.geometry.camera import projection_matrix
    from hierusd.raster import Lights
    from hierusd.raster.pipeline import _camera_constants
    a = Camera(look_at((0, 0, 5), (0, 0, 0)), near=0.1, far=100)
    b = Camera(look_at((3, 1, 5), (0, 0, 0)), near=0.1, far=100)
    lights, other = Lights(), Lights(key=0.9)
    for cam, aspect, fit, lt in ((a, 1.0, "vertical", lights), (a, 1.0, "vertical", lights), (b, 1.0, "vertical", lights),
                                 (b, 2.0, "vertical", lights), (b, 2.0, "horizontal", lights), (b, 2.0, "horizontal", other),
                                 (a, 1.0, "vertical", lights)):
        view, proj, dirs, ints = _camera_constants(cam, aspect, fit, lt)
        want_dirs, want_ints = lt.world(cam.to_world)
        assert np.array_equal(view, cam.view) and np.array_equal(proj, projection_matrix(cam, aspect, fit))
        assert np.array_equal(dirs, want_dirs) and np.array_equal(ints, want_ints)
    a.to_world.flags.writeable = True  # a caller going behind the frozen camera's back
    a.to_world[0, 3] = 2.0
    assert np.array_equal(_camera_constants(a, 1.0, "vertical", lights)[0], np.linalg.inv(a.to_world))


def test_lambert_shading_matches_the_formula_both_sides_of_each_terminator():
    # rgb = albedo * (ambient + sum_i I_i max(0, n . l_i)), from the frame's own normal AOV and the
    # rig's world-space lights; a key light from the side leaves part of the visible sphere unlit by it
    s = trimesh.creation.icosphere(3)
    cam = Camera(look_at((0, 0, 4), (0, 0, 0)), near=0.1, far=100)
    lights = Lights(ambient=0.1, headlight=0.5, key=0.8, key_direction=(1.0, 0.2, -0.3))
    albedo = np.array([0.7, 0.5, 0.3])
    f = render(DrawList([batch(s, normals=s.vertex_normals, color=tuple(albedo))]), cam, 96, 96,
               lights=lights, aovs=("normal",))
    dirs, inten = lights.world(cam.to_world)
    hit = f.prim_id >= 0
    n = f.normal[hit].astype(np.float64)
    d = n @ dirs.T
    assert (d[:, 1] > 0.05).sum() > 200 and (d[:, 1] < -0.05).sum() > 200  # the key light's terminator is in view
    want = albedo * (lights.ambient + np.maximum(d, 0.0) @ inten)[:, None]
    assert np.abs(f.rgba[hit][:, :3] - want).max() < 1e-5
    assert np.all(f.rgba[hit][:, 3] == 1.0)


def test_lights_take_negative_zero_as_zero():
    assert np.copysign(1.0, Lights(ambient=-0.0).ambient) == 1.0
    with pytest.raises(ValueError, match="ambient"):
        Lights(ambient=-0.1)


def test_a_pickled_batch_draws_with_the_same_kernels_and_bytes():
    # a batch worker gets its scene through pickle, which does not keep numpy's read-only flag: the
    # copy's arrays must be read-only again (else every kernel compiles and loads a writable twin),
    # and what the rasteriser kept on the batch is not shipped
    import pickle

    from hierusd.raster import pipeline

    s = trimesh.creation.icosphere(2)
    dl = DrawList([batch(s, np.stack([np.eye(4), translate((2.5, 0, 0))]), normals=s.vertex_normals,
                         colors=np.abs(s.vertex_normals))])
    cam = frame_bounds(dl.computed_bounds(), "Y", 30, 20, aspect=1.0)
    kernels = (pipeline._transform_serial, pipeline._setup_serial, pipeline._bin_write_serial, pipeline._raster_serial)
    want = render(dl, cam, 48, 48)  # small: the serial kernels
    known = [len(k.signatures) for k in kernels]
    assert "_hierusd_normal_data" in dl.batches[0].__dict__
    copy = pickle.loads(pickle.dumps(dl))
    b = copy.batches[0]
    assert "_hierusd_normal_data" not in b.__dict__
    assert not any(a.flags.writeable for a in (b.points, b.triangles, b.instances, b.normals, b.colors))
    got = render(copy, cam, 48, 48)
    assert [len(k.signatures) for k in kernels] == known
    assert np.array_equal(got.rgba, want.rgba) and np.array_equal(got.prim_id, want.prim_id)


def test_instance_ids_name_each_instance_in_the_id_aovs():
    s = trimesh.creation.icosphere(1)
    inst = np.stack([translate((-1.2, 0, 0)), translate((1.2, 0, 0))])
    dl = DrawList([batch(s, inst, instance_ids=[[5, 7], [9, 3]])], prim_paths=tuple(f"/p{i}" for i in range(10)))
    cam = frame_bounds(dl.computed_bounds(), "Y", 0, 0, aspect=2.0)
    f = render(dl, cam, 80, 40)
    hit = f.prim_id >= 0
    assert set(np.unique(f.prim_id[hit])) == {5, 9}
    assert np.array_equal(f.prim_id[hit] == 5, f.instance_id[hit] == 7)  # each instance its own pair
    assert set(np.unique(f.instance_id[hit])) == {7, 3}
    with pytest.raises(ValueError, match="instance_ids must be"):
        batch(s, inst, instance_ids=[[1, 2]])


def test_instance_ids_follow_their_instances_across_chunks(monkeypatch):
    from hierusd.raster import pipeline

    s = trimesh.creation.icosphere(1)
    inst = np.stack([translate((2.2 * (i % 4) - 3.3, 2.2 * (i // 4) - 1.1, 0)) for i in range(8)])
    ids = np.stack([np.arange(8) + 20, (np.arange(8) * 7) % 5], axis=1)
    cols = np.random.default_rng(3).random((8, 3))
    dl = DrawList([batch(s, inst, instance_ids=ids, instance_colors=cols)])
    cam = frame_bounds(dl.computed_bounds(), "Y", 0, 0, aspect=2.0)
    whole = render(dl, cam, 96, 48)
    monkeypatch.setattr(pipeline, "CHUNK_INSTANCES", 3)  # chunks of 3, 3 and 2 instances
    dl2 = DrawList([batch(s, inst, instance_ids=ids, instance_colors=cols)])
    parts = render(dl2, cam, 96, 48)
    assert set(np.unique(whole.prim_id[whole.prim_id >= 0])) == set(range(20, 28))
    for k in ("rgba", "depth", "prim_id", "instance_id"):
        assert np.array_equal(getattr(whole, k), getattr(parts, k)), k


def test_batches_sharing_arrays_merge_whatever_their_colour_is_spelled_as():
    from hierusd.raster import pipeline

    s = trimesh.creation.icosphere(1)
    pts, tri = s.vertices.astype(np.float32), s.faces.astype(np.int32)
    spelled = [(0.2, 0.4, 0.6), [0.2, 0.4, 0.6], np.array([0.2, 0.4, 0.6]), (0.9, 0.1, 0.1)]
    b = [MeshBatch(points=pts, triangles=tri, instances=translate((2.2 * i, 0, 0))[None], color=c, prim_id=i)
         for i, c in enumerate(spelled)]
    b = [b[0]] + [MeshBatch(points=b[0].points, triangles=b[0].triangles, instances=x.instances, color=x.color,
                            prim_id=x.prim_id) for x in b[1:]]
    dl = DrawList(b, prim_paths=("/a", "/b", "/c", "/d"))
    drawn = pipeline._drawn_batches(dl)
    assert [len(x.instances) for x in drawn] == [3, 1]  # the same colour three ways, and another colour
    cam = frame_bounds(dl.computed_bounds(), "Y", 0, 0, aspect=3.0)
    merged = render(dl, cam, 120, 40)
    assert set(np.unique(merged.prim_id[merged.prim_id >= 0])) == {0, 1, 2, 3}
