"""Linear and radial arrays: placements checked against hierusd.geometry.xforms (per clone) and USD's PointInstancer."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierusd.geometry import arrays, xforms
from hierusd.geometry.arrays import linear_array, radial_array


def test_linear_incremental_positions_and_form():
    m = linear_array(4, "X", 2.5, origin=(1, 2, 3))
    assert m.shape == (4, 4, 4) and m.dtype == np.float64
    assert not m.flags.writeable
    for i in range(4):
        np.testing.assert_array_equal(m[i], xforms.translate((1 + 2.5 * i, 2, 3)))


def test_linear_totals_puts_last_clone_at_total():
    m = linear_array(5, "Z", 10.0, totals=True)
    np.testing.assert_allclose(m[:, 2, 3], [0, 2.5, 5, 7.5, 10])
    m1 = linear_array(1, "Z", 10.0, totals=True)
    np.testing.assert_allclose(m1[0], np.eye(4))


def test_linear_vector_axis_is_normalised():
    m = linear_array(3, (0, 3, 4), 5.0)
    np.testing.assert_allclose(m[2, :3, 3], [0, 6, 8])


def test_rotate_and_scale_increments_match_trs():
    m = linear_array(4, "X", 1.0, rotate=(0, 30, 0), scale=(1.5, 1, 1), u=(10, 0, 0), s=(2, 2, 2))
    for i in range(4):
        # clone i: T(p_i) @ rotateXYZ(i*rotate) @ R(u) @ S(s * scale**i)
        want = xforms.translate((i, 0, 0)) @ xforms.rotate_euler("XYZ", (0, 30 * i, 0)) \
            @ xforms.rotate_euler("XYZ", (10, 0, 0)) @ xforms.scale((2 * 1.5 ** i, 2, 2))
        np.testing.assert_allclose(m[i], want, atol=1e-12)


def test_rotate_scale_totals_reach_total_on_last_clone():
    p = arrays.linear_parts(5, "X", 1.0, totals=True, rotate=(0, 0, 80), scale=(16, 1, 1))
    np.testing.assert_allclose(p.euler_xyz()[-1], [0, 0, 80], atol=1e-12)
    np.testing.assert_allclose(p.scales[:, 0], [1, 2, 4, 8, 16])


def test_radial_full_circle_has_no_clone_at_360():
    n = 8
    m = radial_array(n, "Y", 3.0)
    ang = np.degrees(np.arctan2(-m[:, 2, 3], m[:, 0, 3])) % 360  # right-handed about +Y takes +X to -Z
    np.testing.assert_allclose(ang, np.arange(n) * 45.0, atol=1e-9)
    assert len({(round(x, 6), round(z, 6)) for x, z in m[:, [0, 2], 3]}) == n  # all distinct
    np.testing.assert_allclose(np.hypot(m[:, 0, 3], m[:, 2, 3]), 3.0)
    # 720 is also a closed (full) sweep: step 720/n
    m2 = radial_array(4, "Y", 1.0, angle=720)
    np.testing.assert_allclose(m2[1, :3, 3], [-1, 0, 0], atol=1e-12)


def test_radial_arc_is_inclusive():
    m = radial_array(5, "Z", 2.0, angle=180)
    np.testing.assert_allclose(m[0, :3, 3], [2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(m[-1, :3, 3], [-2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(m[2, :3, 3], [0, 2, 0], atol=1e-12)


def test_radial_orient_turns_clones_with_the_sweep():
    m = radial_array(4, "Z", 1.0)
    np.testing.assert_allclose(m[1], xforms.translate((0, 1, 0)) @ xforms.rotate_z(90), atol=1e-12)
    m = radial_array(4, "Z", 1.0, orient=False)
    np.testing.assert_allclose(m[1], xforms.translate((0, 1, 0)), atol=1e-12)


def test_radial_center_and_arbitrary_axis():
    ax = np.array([1.0, 1.0, 1.0]) / math.sqrt(3)
    m = radial_array(6, ax, 2.0, center=(5, 0, 0))
    off = m[:, :3, 3] - [5, 0, 0]
    np.testing.assert_allclose(off @ ax, 0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(off, axis=1), 2.0)
    for i in range(6):
        np.testing.assert_allclose(m[i, :3, :3], xforms.rotate_axis(ax, 60 * i)[:3, :3], atol=1e-12)


@pytest.mark.parametrize("call, msg", [
    (lambda: linear_array(0), "count must be an integer >= 1, got 0"),
    (lambda: linear_array(2.5), "count must be an integer >= 1, got 2.5"),
    (lambda: linear_array(2, "W"), "axis must be X, Y, Z or a 3-vector, got 'W'"),
    (lambda: linear_array(2, (0, 0, 0)), "axis must not be zero"),
    (lambda: linear_array(2, (1, 0)), "axis must be (3,), got (2,)"),
    (lambda: linear_array(2, scale=(0, 1, 1)), "scale factors must be > 0, got [0.0, 1.0, 1.0]"),
    (lambda: radial_array(2, radius=float("nan")), "radius and angle must be finite, got nan, 360.0"),
])
def test_bad_arguments(call, msg):
    with pytest.raises(ValueError) as exc:
        call()
    assert str(exc.value) == msg


angles = st.floats(-720, 720, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(angles, angles, angles), min_size=1, max_size=5))
def test_euler_extraction_reproduces_rotation(rows):
    a = np.array(rows, dtype=float)
    r = arrays.euler_xyz_matrices(a)
    for i in range(len(a)):
        np.testing.assert_allclose(r[i], xforms.rotate_euler("XYZ", a[i])[:3, :3], atol=1e-12)
    back = arrays.euler_xyz_matrices(arrays.euler_xyz_from_matrices(r))
    np.testing.assert_allclose(back, r, atol=1e-12)


def test_gimbal_lock_extraction():
    r = arrays.euler_xyz_matrices([[30, 90, 20], [0, -90, 45]])
    np.testing.assert_allclose(arrays.euler_xyz_matrices(arrays.euler_xyz_from_matrices(r)), r, atol=1e-12)


def test_pointinstancer_matches_usd_compute_instance_transforms(tmp_path):
    """Authored through convert (orientationsf, float positions/scales) vs ComputeInstanceTransformsAtTime."""
    from pxr import Usd, UsdGeom

    from hierusd import convert_table
    from hierusd.usd.gf import from_gf_array

    doc = {"arrays": [{"name": "ring", "symbol": "sphere", "type": "radial", "axis": [0.2, 1, 0.3], "radius": 40,
                       "count": 500, "rotate": [3, 7, 11], "scale": [1.001, 1, 0.999], "ux": 15, "sx": 2,
                       "dx": 1, "dy": 2, "dz": 3, "as": "pointinstancer"}]}
    out = tmp_path / "pi.usda"
    convert_table(doc, out)
    stage = Usd.Stage.Open(str(out))
    pi = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/ring"))
    assert pi.GetOrientationsfAttr().HasAuthoredValue() and not pi.GetOrientationsAttr().HasAuthoredValue()
    got = from_gf_array(pi.ComputeInstanceTransformsAtTime(Usd.TimeCode.Default(), Usd.TimeCode.Default()))
    want = radial_array(500, [0.2, 1, 0.3], 40, center=(1, 2, 3), rotate=(3, 7, 11), scale=(1.001, 1, 0.999),
                        u=(15, 0, 0), s=(2, 1, 1))
    assert got.shape == (500, 4, 4)
    # float32 positions/quaternions/scales: relative accuracy ~1e-7 of the magnitudes involved
    np.testing.assert_allclose(got[:, :3, :3], want[:, :3, :3], atol=3e-6)
    np.testing.assert_allclose(got[:, :3, 3], want[:, :3, 3], atol=1e-5)
