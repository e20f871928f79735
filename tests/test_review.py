"""Review images: the heat map's scale and the triplet's numbers, held against OpenImageIO's own compare."""
from __future__ import annotations

import numpy as np
import pytest

from hierusd import compare_images, read_image, write_image
from hierusd.turntable.review import HEAT_STOPS, heat_map, write_triplet


def test_heat_map_ends():
    assert np.allclose(heat_map(np.array([[0.0, 1.0]])), [HEAT_STOPS[0], HEAT_STOPS[-1]])
    mid = heat_map(np.linspace(0, 1, 101)[None])
    assert np.all(np.diff(mid.sum(axis=2), axis=1) >= -1e-12)  # brighter as the difference grows


def test_triplet_numbers_match_oiio_compare(tmp_path):
    rng = np.random.default_rng(7)
    a = rng.integers(0, 256, (24, 40, 4), dtype=np.uint8)
    a[..., 3] = 255
    b = a.copy()
    b[5, 9, 1] = np.uint8((int(b[5, 9, 1]) + 90) % 256)  # one big difference at (x 9, y 5)
    b[10:14, 20:30, 0] ^= 3  # small ones
    pa, pb = tmp_path / "new.png", tmp_path / "golden.png"
    write_image(pa, a)
    write_image(pb, b)
    out = tmp_path / "t.triplet.png"
    nums = write_triplet(pa, pb, out, label="x frame 1", fail=0.02, failpercent=0.1)
    ref = compare_images(pa, pb, fail=0.02, failpercent=0.1)
    assert nums["max"] == pytest.approx(ref.maxerror, abs=1e-6)
    assert nums["at"] == [ref.maxx, ref.maxy] == [9, 5]
    assert nums["scale"] == pytest.approx(1 / ref.maxerror, rel=1e-6)
    assert nums["over"] == pytest.approx(100.0 * ref.nfail / ref.npixels)
    img = read_image(out)
    # three tiles, each enlarged by a whole factor to at least 192 px (40 px -> x5), plus the caption band
    assert img.shape[1] >= 3 * 200 and img.shape[0] > 24 * 5
    # the largest difference is the brightest (white) pixel of the heat-map tile
    tile = img[4:4 + 120, 4 + 2 * (200 + 4):4 + 2 * (200 + 4) + 200, :3]
    y, x = np.unravel_index(np.argmax(tile.sum(axis=2)), tile.shape[:2])
    assert (x // 5, y // 5) == (9, 5) and np.allclose(tile[y, x], 1.0, atol=1 / 255)
