"""The shading models against the UsdPreviewSurface specification's formulas, written again in numpy."""
import math

import numpy as np
import pytest
from numba import njit

from hierusd.geometry import looks
from hierusd.raster import brdf

from _preview import direct as _ref_direct


@njit
def _preview_direct(surf, nx, ny, nz, vx, vy, vz, lx, ly, lz, er, eg, eb, kd, ks):
    """The compiled lobe (the helpers have no Python wrapper of their own)."""
    return brdf.preview_direct(surf, nx, ny, nz, vx, vy, vz, lx, ly, lz, er, eg, eb, kd, ks)


@njit
def _light_dir(lights, i, px, py, pz):
    return brdf.light_dir(lights, i, px, py, pz)


@njit
def _preview_dome(surf, nx, ny, nz, vx, vy, vz, sh, pf, rot, kd, ks, lut):
    return brdf.preview_dome(surf, nx, ny, nz, vx, vy, vz, sh, pf, rot, kd, ks, lut)


@njit
def _simple_lighting(ar, ag, ab, nx, ny, nz, px, py, pz, wx, wy, wz, lights, ambient, albedo_ambient, mat_specular,
                     shininess, has_dome, sh, pf, rot, dome_kd, dome_ks, lut):
    return brdf.simple_lighting(ar, ag, ab, nx, ny, nz, px, py, pz, wx, wy, wz, lights, ambient, albedo_ambient,
                                mat_specular, shininess, has_dome, sh, pf, rot, dome_kd, dome_ks, lut)


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _surf(diffuse, specular, metallic, rough, cc, ccr, ior, occ, use_spec, emissive=(0, 0, 0), opacity=1.0):
    s = np.zeros(brdf.SURF_LEN)
    s[brdf.S_DR:brdf.S_DB + 1] = diffuse
    s[brdf.S_SR:brdf.S_SB + 1] = specular
    s[brdf.S_MET], s[brdf.S_ROUGH], s[brdf.S_CC], s[brdf.S_CCR] = metallic, rough, cc, ccr
    s[brdf.S_IOR], s[brdf.S_OCC], s[brdf.S_USESPEC] = ior, occ, use_spec
    s[brdf.S_ER:brdf.S_EB + 1] = emissive
    s[brdf.S_OPACITY] = opacity
    return s


@pytest.mark.parametrize("seed", range(6))
def test_one_light_matches_the_formulas(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        n = _unit(rng.normal(size=3))
        v = _unit(n + rng.normal(size=3) * 0.7)
        l = _unit(n + rng.normal(size=3) * 0.7)
        params = dict(diffuse=rng.random(3), specular=rng.random(3), metallic=rng.random(), rough=rng.random(),
                      cc=rng.random() * (seed % 2), ccr=rng.random(), ior=1 + rng.random() * 2,
                      occ=rng.random(), use_spec=float(seed % 3 == 0))
        e = rng.random(3) * 3
        got = _preview_direct(_surf(**params), *n, *v, *l, *e, 1.0, 1.0)
        np.testing.assert_allclose(got, _ref_direct(n, v, l, e, **params), rtol=1e-9, atol=1e-12)


def test_diffuse_and_specular_multipliers_split_the_lobes():
    n, v, l = np.array([0, 0, 1.0]), _unit([0.3, 0, 1]), _unit([-0.2, 0.1, 1])
    p = dict(diffuse=(0.5, 0.4, 0.3), specular=(0, 0, 0), metallic=0.0, rough=0.3, cc=0.0, ccr=0.1, ior=1.5,
             occ=1.0, use_spec=0.0)
    both = np.array(_preview_direct(_surf(**p), *n, *v, *l, 1, 1, 1, 1.0, 1.0))
    dif = np.array(_preview_direct(_surf(**p), *n, *v, *l, 1, 1, 1, 1.0, 0.0))
    spec = np.array(_preview_direct(_surf(**p), *n, *v, *l, 1, 1, 1, 0.0, 1.0))
    np.testing.assert_allclose(dif + spec, both, rtol=1e-12)
    assert np.all(dif > 0) and np.all(spec > 0)


def test_lights_fall_off_as_their_kind_says():
    rows = np.stack([looks.light_row(looks.L_DISTANT, (0, 0, 0), (0, 0, -1), (1, 1, 1), falloff=0),
                     looks.light_row(looks.L_SPHERE, (0, 0, 2), (0, 0, -1), (1, 1, 1)),
                     looks.light_row(looks.L_RECT, (0, 3, 4), (0, 0, -1), (1, 1, 1))])
    lx, ly, lz, f = _light_dir(rows, 0, 5.0, 5.0, 5.0)
    assert (lx, ly, lz, f) == (0.0, 0.0, 1.0, 1.0)
    lx, ly, lz, f = _light_dir(rows, 1, 0.0, 0.0, 0.0)
    assert (lx, ly, lz) == (0.0, 0.0, 1.0) and f == pytest.approx(1 / 4)
    lx, ly, lz, f = _light_dir(rows, 2, 0.0, 0.0, 0.0)  # 5 away, the emitter's cosine 4/5
    assert f == pytest.approx((1 / 25) * 0.8)


def test_a_constant_dome_lights_a_lambertian_with_its_radiance():
    """Specular workflow with specularColor 0 and the dome's specular multiplier 0: radiance = albedo x L."""
    env = looks.Environment.constant((0.5, 1.0, 2.0))
    s = _surf(diffuse=(0.2, 0.4, 0.8), specular=(0, 0, 0), metallic=0, rough=0.5, cc=0, ccr=0.01, ior=1.5, occ=1,
              use_spec=1.0)
    lut = looks.brdf_lut()
    for n in ((0, 0, 1.0), _unit([1, 2, 3]), _unit([-1, 0.2, -0.4])):
        n = np.asarray(n)
        got = _preview_dome(s, *n, *n, env.sh, env.prefiltered, np.eye(3), 1.0, 0.0, lut)
        np.testing.assert_allclose(got, (0.1, 0.4, 1.6), rtol=1e-5)


def test_split_sum_table_is_the_lobes_integral_for_a_white_furnace():
    """A white constant dome seen by a perfect white mirror-ish lobe: F0 A + B with F0 = 1 is the lobe's
    directional albedo, at most 1 and close to it for smooth surfaces."""
    lut = looks.brdf_lut()
    a, b = lut[..., 0], lut[..., 1]
    assert np.all(a + b <= 1.0 + 1e-6)
    assert (a + b)[-1, 0] > 0.98  # n.v near 1, roughness near 0


def test_simple_lighting_is_storms_blinn_phong():
    rows = looks.light_row(looks.L_SPHERE, (0, 0, 5), (0, 0, -1), (1, 1, 1), falloff=0)[None]
    n = _unit([0.2, 0.1, 1])
    p = np.array([0.1, -0.2, 0.0])
    back = np.array([0.0, 0.0, 1.0])
    got = _simple_lighting(0.5, 0.25, 0.125, *n, *p, *back, rows, 0.004, 0.0, 0.1, 32.0, False,
                               np.zeros((9, 3)), np.zeros((1, 1, 1, 3), np.float32), np.eye(3), 1.0, 1.0,
                               looks.brdf_lut())
    l = _unit(np.array([0, 0, 5.0]) - p)
    h = _unit(l + back)
    want = 0.004 + max(n @ l, 0) * np.array([0.5, 0.25, 0.125]) + max(n @ h, 0) ** 32 * 0.1
    np.testing.assert_allclose(got, want, rtol=1e-12)


@njit
def _atan2(y, x):
    return brdf.atan2_fast(y, x)


@njit
def _uv(pf, x, y, z):
    return brdf.latlong_uv(pf, x, y, z)


def test_the_fast_atan2_is_math_atan2_within_2e_9_rad_and_the_latlong_position_follows():
    rng = np.random.default_rng(3)
    d = rng.normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = np.concatenate([d[:, :2], [[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [1.0, 1.0], [-1.0, -1.0],
                                     [1e-300, -1.0], [-3.0, 1e-12], [2.0, -2.0]]])
    err = max(abs(_atan2(y, x) - math.atan2(y, x)) for y, x in pts)
    assert err < 2e-9, err
    assert _atan2(0.0, 0.0) == 0.0 and _atan2(float("nan"), 1.0) == 0.0 and _atan2(1.0, float("inf")) == 0.0
    pf = np.zeros((2, 64, 128, 3), np.float32)
    for x, y, z in d[:2000]:  # the lat-long layout's formula, with libm's atan2 and asin
        u, v = _uv(pf, x, y, z)
        lon, lat = math.atan2(x, z), math.asin(min(max(y, -1.0), 1.0))
        assert abs(u - ((math.pi - lon) / (2 * math.pi) * 128 - 0.5)) < 1e-6
        assert abs(v - ((0.5 * math.pi - lat) / math.pi * 64 - 0.5)) < 1e-6
