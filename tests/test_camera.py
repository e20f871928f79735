"""Camera conventions against USD (Gf.Camera / UsdGeom.Camera), framing and orbits."""
import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from hierusd.geometry.camera import Camera, frame_bounds, look_at, orbit_cameras, orbit_direction, projection_matrix, window
from hierusd.geometry.xforms import rotate_x, rotate_y, translate


def gf_camera(cam: Camera) -> Gf.Camera:
    g = Gf.Camera()
    g.transform = Gf.Matrix4d(cam.to_world.T.tolist())
    g.projection = Gf.Camera.Perspective if cam.projection == "perspective" else Gf.Camera.Orthographic
    g.focalLength = cam.focal_length
    g.horizontalAperture = cam.horizontal_aperture
    g.verticalAperture = cam.vertical_aperture
    g.horizontalApertureOffset = cam.horizontal_aperture_offset
    g.verticalApertureOffset = cam.vertical_aperture_offset
    g.clippingRange = Gf.Range1f(cam.near, cam.far)
    return g


@pytest.mark.parametrize("proj", ["perspective", "orthographic"])
@pytest.mark.parametrize("offs", [(0.0, 0.0), (3.5, -1.25)])
def test_projection_matches_gf_frustum(proj, offs):
    cam = Camera(translate((1, 2, 3)) @ rotate_y(25), projection=proj, focal_length=35.0,
                 horizontal_aperture=36.0, vertical_aperture=24.0, horizontal_aperture_offset=offs[0],
                 vertical_aperture_offset=offs[1], near=0.5, far=250.0)
    want = np.array(gf_camera(cam).frustum.ComputeProjectionMatrix()).T
    assert np.allclose(projection_matrix(cam), want, rtol=1e-6, atol=1e-9)
    view = np.array(gf_camera(cam).frustum.ComputeViewMatrix()).T
    assert np.allclose(cam.view, view, atol=1e-9)


def test_fov_formula_and_usd_fallbacks():
    stage = Usd.Stage.CreateInMemory()
    g = UsdGeom.Camera.Define(stage, "/C").GetCamera(Usd.TimeCode.Default())
    cam = Camera(np.eye(4))
    assert (cam.focal_length, cam.horizontal_aperture, cam.vertical_aperture) == \
        (g.focalLength, pytest.approx(g.horizontalAperture), pytest.approx(g.verticalAperture))
    assert (cam.near, cam.far) == (g.clippingRange.min, g.clippingRange.max)
    assert cam.horizontal_fov == pytest.approx(g.GetFieldOfView(Gf.Camera.FOVHorizontal), rel=1e-6)
    assert cam.vertical_fov == pytest.approx(g.GetFieldOfView(Gf.Camera.FOVVertical), rel=1e-6)
    assert cam.horizontal_fov == pytest.approx(math.degrees(2 * math.atan(20.955 / (2 * 50))))


def test_window_conform_policies():
    cam = Camera(np.eye(4), horizontal_aperture=20.0, vertical_aperture=10.0, vertical_aperture_offset=2.0)
    base = window(cam)
    assert np.allclose(base, [[-0.2, -0.06], [0.2, 0.14]])  # (±ap/2 + offset) / focal
    v = window(cam, 1.0, "vertical")  # usdrecord: keep vertical, widen/narrow horizontal, about the centre
    assert np.allclose(v[:, 1], base[:, 1]) and np.isclose(v[1, 0] - v[0, 0], 0.2) and np.isclose(v.mean(0)[0], 0)
    h = window(cam, 1.0, "horizontal")
    assert np.allclose(h[:, 0], base[:, 0]) and np.isclose(h[1, 1] - h[0, 1], 0.4)
    assert np.allclose(window(cam, 1.0, "fit"), h) and np.allclose(window(cam, 1.0, "crop"), v)
    assert np.allclose(window(cam, 1.0, "none"), base)
    with pytest.raises(ValueError):
        window(cam, 1.0, "stretch")


def test_look_at_conventions():
    m = look_at((0, 0, 5), (0, 0, 0))
    assert np.allclose(m, translate((0, 0, 5)))  # USD cameras look down -Z with +Y up
    m = look_at((3, 4, 5), (1, 0, -1), up=(0, 0, 1))
    view = np.linalg.inv(m)
    p = view @ np.array([1, 0, -1, 1.0])
    assert np.allclose(p[:2], 0, atol=1e-12) and p[2] < 0
    assert m[2, 1] > 0  # camera +Y leans to world +Z
    with pytest.raises(ValueError):
        look_at((0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError):
        look_at((0, 5, 0), (0, 0, 0), up=(0, 1, 0))


def test_orbit_direction_front_views():
    assert np.allclose(orbit_direction("Y", 0, 0), (0, 0, 1))
    assert np.allclose(orbit_direction("Z", 0, 0), (0, -1, 0))  # Z-up: the Y-up frame turned by rotateX 90
    assert np.allclose(orbit_direction("Z", 0, 0), (rotate_x(90) @ np.r_[orbit_direction("Y", 0, 0), 0])[:3])
    assert np.allclose(orbit_direction("Z", 0, 90), (0, 0, 1))
    assert np.allclose(orbit_direction("Y", 90, 0), (1, 0, 0))


def _ndc(cam, pts, aspect):
    P = projection_matrix(cam, aspect)
    h = (P @ cam.view @ np.c_[pts, np.ones(len(pts))].T).T
    depth = -(cam.view @ np.c_[pts, np.ones(len(pts))].T)[2]
    return h[:, :2] / h[:, 3:], depth


@pytest.mark.parametrize("up", ["Y", "Z"])
@pytest.mark.parametrize("az,el,aspect", [(0, 0, 1.0), (30, 20, 16 / 9), (200, -35, 0.5), (45, 90, 1.0), (10, -90, 2.0)])
def test_frame_bounds_keeps_the_bound_in_view(up, az, el, aspect):
    b = np.array([[-1.0, 2.0, -0.5], [3.0, 2.5, 4.0]])
    cam = frame_bounds(b, up, az, el, fov_deg=40, aspect=aspect)
    corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
    ndc, depth = _ndc(cam, corners, aspect)
    assert np.all(np.abs(ndc) <= 1.0)
    assert np.all((depth >= cam.near) & (depth <= cam.far))
    assert cam.vertical_fov == pytest.approx(40)
    centre = _ndc(cam, b.mean(0)[None], aspect)[0]
    assert np.allclose(centre, 0, atol=1e-9)
    if abs(el) < 90:  # the stage's up axis points up in the image
        upv = np.eye(3)[1 if up == "Y" else 2]
        assert cam.to_world[:3, 1] @ upv > 0


def test_frame_bounds_rejects_bad_input():
    for b in (np.zeros((3, 3)), [[0, 0, 0], [np.nan, 1, 1]], [[1, 1, 1], [0, 0, 0]]):
        with pytest.raises(ValueError):
            frame_bounds(b)
    cam = frame_bounds([[0, 0, 0], [0, 0, 0]])  # a point still gets a valid camera
    assert 0 < cam.near < cam.far


def test_orbit_cameras_turn_about_the_up_axis():
    b = np.array([[-1, -1, 0], [1, 1, 2.0]])
    cams = orbit_cameras(b, "Z", frames=8, elevation=15)
    assert len(cams) == 8
    c = b.mean(0)
    heights = [cam.position[2] - c[2] for cam in cams]
    assert np.allclose(heights, heights[0]) and heights[0] > 0
    az = [math.degrees(math.atan2(cam.position[0] - c[0], -(cam.position[1] - c[1]))) % 360 for cam in cams]
    assert np.allclose(np.diff(az + [360.0]), 45.0)
    with pytest.raises(ValueError):
        orbit_cameras(b, "Z", frames=0)
    with pytest.raises(ValueError):
        orbit_cameras(b, "X", frames=2)


def test_camera_validation():
    with pytest.raises(ValueError):
        Camera(np.eye(3))
    with pytest.raises(ValueError):
        Camera(np.eye(4), near=0)
    with pytest.raises(ValueError):
        Camera(np.eye(4), projection="fisheye")


@pytest.mark.parametrize("up", ["Y", "Z"])
@pytest.mark.parametrize("az,el,aspect", [(30, 20, 1.5), (200, -35, 0.5), (90, 60, 1.0)])
def test_box_fit_touches_the_frame_at_the_margin_and_beats_the_sphere(up, az, el, aspect):
    """fit='box' puts the outermost corner exactly at 1/margin of the frame; the sphere fit leaves more room."""
    b = np.array([[-2.0, 0.0, -1.5], [2.0, 0.2, 1.5]])  # a flat tray: the sphere fit wastes most of the frame
    corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
    box = frame_bounds(b, up, az, el, aspect=aspect, margin=1.1)
    ndc, depth = _ndc(box, corners, aspect)
    assert np.abs(ndc).max() == pytest.approx(1 / 1.1, abs=1e-9)
    assert np.all((depth >= box.near) & (depth <= box.far))
    sphere = frame_bounds(b, up, az, el, aspect=aspect, margin=1.1, fit="sphere")
    assert np.abs(_ndc(sphere, corners, aspect)[0]).max() < np.abs(ndc).max()
    with pytest.raises(ValueError):
        frame_bounds(b, fit="cube")


def test_orbit_cameras_keep_one_distance_so_the_view_does_not_breathe():
    b = np.array([[-3.0, -0.5, 0.0], [3.0, 0.5, 1.0]])  # long and thin: per-view box fits differ a lot
    cams = orbit_cameras(b, "Z", frames=12, elevation=20, aspect=1.0)
    c = b.mean(0)
    dists = [np.linalg.norm(cam.position - c) for cam in cams]
    assert np.allclose(dists, dists[0])
    corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
    worst = max(np.abs(_ndc(cam, corners, 1.0)[0]).max() for cam in cams)
    assert worst <= 1 / 1.1 + 1e-9  # no frame leaves the margin
    # over a dense orbit (3600 views, none of them a sample of orbit_distance) the widest view touches it
    dense = orbit_cameras(b, "Z", frames=3600, elevation=20, aspect=1.0, start_azimuth=0.05)
    widest = max(np.abs(_ndc(cam, corners, 1.0)[0]).max() for cam in dense)
    assert 1 / 1.1 - 1e-6 <= widest <= 1 / 1.1 + 1e-9


@pytest.mark.parametrize("up", ["Y", "Z"])
def test_orbit_views_do_not_depend_on_the_frame_count(up):
    """Frame 1 of --frames 8 and of --frames 12 is the same camera; frame 3 of 8 is frame 4 of 12 (90 degrees)."""
    b = np.array([[-3.0, -0.5, 0.0], [3.0, 0.5, 1.0]])
    eight = orbit_cameras(b, up, frames=8, elevation=20, aspect=1.6)
    twelve = orbit_cameras(b, up, frames=12, elevation=20, aspect=1.6)
    assert np.array_equal(eight[0].to_world, twelve[0].to_world)
    assert np.allclose(eight[2].to_world, twelve[3].to_world, atol=1e-12)
    # the start azimuth turns the orbit: frame 1 starting at 90 is frame 3 of 8 starting at 0
    turned = orbit_cameras(b, up, frames=8, elevation=20, aspect=1.6, start_azimuth=90)
    assert np.allclose(turned[0].to_world, eight[2].to_world, atol=1e-12)


def test_positive_azimuth_turns_right_handed_about_up():
    """Seen from above, the camera goes counter-clockwise: a quarter turn from the front (+Z) is at +X."""
    b = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    front, quarter = orbit_cameras(b, "Y", frames=4, elevation=0)[:2]
    assert front.position[2] > 0 and abs(front.position[0]) < 1e-9
    assert quarter.position[0] > 0 and abs(quarter.position[2]) < 1e-9
    zf, zq = orbit_cameras(b, "Z", frames=4, elevation=0)[:2]
    assert zf.position[1] < 0 and zq.position[0] > 0


def test_orbit_fit_and_padding():
    b = np.array([[-2.0, 0.0, -1.5], [2.0, 0.2, 1.5]])
    corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
    tight = orbit_cameras(b, "Y", frames=360, elevation=20, margin=1.0)
    assert max(np.abs(_ndc(c, corners, 1.0)[0]).max() for c in tight) == pytest.approx(1.0, abs=1e-5)
    sphere = orbit_cameras(b, "Y", frames=4, elevation=20, margin=1.0, fit="sphere")
    assert np.linalg.norm(sphere[0].position - b.mean(0)) > np.linalg.norm(tight[0].position - b.mean(0))
    with pytest.raises(ValueError):
        orbit_cameras(b, "Y", frames=4, margin=0.5)
