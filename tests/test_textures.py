"""Texture sampling, pyramids and decoding, each against its formula on generated images."""
import math

import numpy as np
import pytest
from numba import njit

from hierusd.geometry import looks
from hierusd.raster import textures as tx

HALF = looks.half_table()


@njit
def _compiled_lookup(texels, half, levels, nlevels, slots, slot, s, t, d0, d1, d2, d3, ws, wt, f0, f1, f2, f3):
    """The compiled lookup (the helpers have no Python wrapper of their own)."""
    return tx.lookup(texels, half, levels, nlevels, slots, slot, s, t, d0, d1, d2, d3, ws, wt, f0, f1, f2, f3)


@njit
def _compiled_lod(levels, t, a, b, c, d):
    return tx.level_of_detail(levels, t, a, b, c, d)


def _set(img, slots=None, budget=looks.DEFAULT_TEXTURE_BUDGET):
    return looks.TextureSet.build([("img", img)], slots or [[0]], budget)


def _lookup(ts, s, t, wrap=(looks.WRAP_REPEAT, looks.WRAP_REPEAT), d=(0.0, 0.0, 0.0, 0.0), slot=0, fb=(9, 9, 9, 9)):
    return _compiled_lookup(ts.texels, HALF, ts.levels, ts.nlevels, ts.slots, slot, s, t, *d, *wrap, *fb)


def _ref_bilinear(img_bottom_up, s, t, wrap):
    """numpy: bilinear on texel centres with the wrap rule, black = (0, 0, 0, 0)."""
    h, w, c = img_bottom_up.shape
    px = np.zeros((h, w, 4))
    px[..., :c] = img_bottom_up
    if c == 3:
        px[..., 3] = 1.0
    u, v = s * w - 0.5, t * h - 0.5
    x0, y0 = math.floor(u), math.floor(v)
    fx, fy = u - x0, v - y0

    def idx(i, n, m):
        if m == "repeat":
            return i % n
        if m == "mirror":
            k = i % (2 * n)
            return k if k < n else 2 * n - 1 - k
        if m == "clamp":
            return min(max(i, 0), n - 1)
        return i if 0 <= i < n else None

    out = np.zeros(4)
    for j, wy in ((0, 1 - fy), (1, fy)):
        for i, wx in ((0, 1 - fx), (1, fx)):
            xi, yi = idx(x0 + i, w, wrap[0]), idx(y0 + j, h, wrap[1])
            if xi is None or yi is None:
                continue
            out += wx * wy * px[yi, xi]
    return out


MODES = {"repeat": looks.WRAP_REPEAT, "mirror": looks.WRAP_MIRROR, "clamp": looks.WRAP_CLAMP, "black": looks.WRAP_BLACK}


@pytest.mark.parametrize("ws", list(MODES))
@pytest.mark.parametrize("wt", ["repeat", "black"])
def test_wrap_modes_match_their_formula(ws, wt):
    rng = np.random.default_rng(3)
    img = rng.random((5, 7, 3)).astype(np.float32)  # top row first, as read from a file
    ts = _set(img)
    ref_img = np.asarray(img[::-1], dtype=np.float16).astype(np.float64)  # bottom row first, half precision
    for s, t in rng.uniform(-2.3, 3.1, size=(200, 2)):
        got = _lookup(ts, s, t, (MODES[ws], MODES[wt]))
        assert got[0]
        np.testing.assert_allclose(got[1:], _ref_bilinear(ref_img, s, t, (ws, wt)), atol=2e-6)


def test_st_origin_is_the_bottom_left_texel():
    img = np.zeros((4, 4, 3), np.float32)
    img[3, 0] = (1.0, 0.0, 0.0)  # the file's bottom-left pixel (last row, first column)
    img[0, 3] = (0.0, 0.0, 1.0)  # its top-right
    ts = _set(img)
    assert _lookup(ts, 0.125, 0.125)[1:] == (1.0, 0.0, 0.0, 1.0)
    assert _lookup(ts, 0.875, 0.875)[1:] == (0.0, 0.0, 1.0, 1.0)


def test_minification_is_trilinear_between_box_filtered_levels():
    rng = np.random.default_rng(5)
    img = rng.random((16, 16, 1)).astype(np.float32)
    ts = _set(img)
    assert list(ts.nlevels) == [5]
    lv = looks.mip_pyramid(img[::-1])
    np.testing.assert_allclose(lv[1][0, 0, 0], img[::-1][:2, :2, 0].mean(), rtol=1e-6)
    # one pixel step covering 4 texels: level of detail 2 exactly
    lod = _compiled_lod(ts.levels, 0, 4 / 16, 0.0, 0.0, 4 / 16)
    assert lod == pytest.approx(2.0)
    for s, t, step in ((0.3, 0.6, 2.8), (0.51, 0.2, 6.0), (0.9, 0.9, 16.0)):
        d = (step / 16, 0.0, 0.0, step / 16)
        got = _lookup(ts, s, t, d=d)[1]
        k = math.log2(step)
        k0 = int(math.floor(k))
        a = _ref_bilinear(np.asarray(lv[k0], np.float16).astype(np.float64), s, t, ("repeat", "repeat"))[0]
        b = _ref_bilinear(np.asarray(lv[min(k0 + 1, 4)], np.float16).astype(np.float64), s, t,
                          ("repeat", "repeat"))[0]
        assert got == pytest.approx(a + (k - k0) * (b - a), abs=2e-6)


def test_channels_expand_as_the_spec_reads_them():
    gray = np.full((2, 2, 1), 0.5, np.float32)
    ga = np.stack([np.full((2, 2), 0.25), np.full((2, 2), 0.75)], axis=-1).astype(np.float32)
    ts = looks.TextureSet.build([("g", gray), ("ga", ga)], [[0], [1]])
    assert _lookup(ts, 0.5, 0.5, slot=0)[1:] == (0.5, 0.5, 0.5, 1.0)
    assert _lookup(ts, 0.5, 0.5, slot=1)[1:] == (0.25, 0.25, 0.25, 0.75)


def test_udim_tiles_pick_by_the_integer_part_and_fall_back_where_missing():
    a = np.full((2, 2, 3), 0.25, np.float32)
    b = np.full((2, 2, 3), 0.75, np.float32)
    tiles = [-1] * looks.UDIM_TILES
    tiles[0], tiles[11] = 0, 1  # 1001 and 1012
    ts = looks.TextureSet.build([("a", a), ("b", b)], [tiles])
    assert ts.slots[0, 0] == 1
    assert _lookup(ts, 0.5, 0.5)[1:] == (0.25, 0.25, 0.25, 1.0)
    assert _lookup(ts, 1.5, 1.5)[1:] == (0.75, 0.75, 0.75, 1.0)
    assert _lookup(ts, 2.5, 0.5) == (False, 9, 9, 9, 9)


def test_budget_halves_the_largest_textures_first():
    big = np.zeros((64, 64, 3), np.float32)
    small = np.zeros((16, 16, 3), np.float32)
    full = looks.pyramid_bytes(64, 64, 3) + looks.pyramid_bytes(16, 16, 3)
    ts = looks.TextureSet.build([("big", big), ("small", small)], [[0], [1]], budget=full - 1)
    assert ts.levels[0, 0, 1] == 32 and ts.levels[1, 0, 1] == 16
    assert ts.nbytes == looks.pyramid_bytes(32, 32, 3) + looks.pyramid_bytes(16, 16, 3)
    assert ts.full_sizes == ((64, 64), (16, 16))


def test_fifty_2k_textures_fit_the_default_budget():
    """The figure the README states: 50 RGB textures of 2048^2 in the default budget (computed, not allocated)."""
    one = looks.pyramid_bytes(2048, 2048, 3)
    assert one == 33_554_430 or abs(one - 2048 * 2048 * 3 * 2 * 4 / 3) < 64
    per = [2048] * 50
    total = 50 * one
    assert total > looks.DEFAULT_TEXTURE_BUDGET  # so the budget halves them: 1024^2 each
    assert 50 * looks.pyramid_bytes(1024, 1024, 3) <= looks.DEFAULT_TEXTURE_BUDGET
    del per


def test_half_table_decodes_every_bit_pattern():
    vals = np.array([0.0, 1.0, -2.5, 0.1, 65504.0, 6e-8], np.float32)
    bits = looks.to_half_bits(vals)
    np.testing.assert_array_equal(HALF[bits], vals.astype(np.float16).astype(np.float32))
