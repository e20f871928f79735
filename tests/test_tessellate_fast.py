"""The shortcuts of geometry.tessellate (all-triangle meshes, the area check) give what the general code gives."""
import numpy as np
import pytest

from hierusd.geometry import tessellate as T


def _random_mesh(rng, n=40, m=120):
    p = rng.normal(size=(n, 3)).astype(np.float32)
    idx = rng.integers(0, n, size=3 * m).astype(np.int32)
    return p, np.full(m, 3, np.int32), idx


@pytest.mark.parametrize("left", [False, True])
@pytest.mark.parametrize("holes", [None, []])
def test_an_all_triangle_mesh_triangulates_as_the_general_fan_does(left, holes):
    rng = np.random.default_rng(1)
    p, counts, idx = _random_mesh(rng)
    fast = T.triangulate(counts, idx, len(p), holes=None if holes is None else np.array(holes, np.int32),
                         left_handed=left)
    # int64 input takes the general path
    slow = T.triangulate(counts.astype(np.int64), idx.astype(np.int64), len(p), holes=holes, left_handed=left)
    for name in ("triangles", "corners", "faces"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert a.dtype == b.dtype == np.int32 and np.array_equal(a, b), name
    assert fast.skipped_faces == slow.skipped_faces == 0
    assert np.shares_memory(fast.triangles, idx) != left  # USD's own indices, not a copy (unless reordered)


def test_the_shortcut_still_rejects_bad_indices():
    p, counts, idx = _random_mesh(np.random.default_rng(2))
    idx[7] = len(p)
    with pytest.raises(ValueError, match=f"face vertex index {len(p)} is out of range"):
        T.triangulate(counts, idx, len(p))
    with pytest.raises(ValueError, match="sum to"):
        T.triangulate(counts, idx[:-1], len(p))


def test_the_area_check_agrees_with_the_total_area():
    rng = np.random.default_rng(3)
    p, _, idx = _random_mesh(rng, m=5000)
    tris = idx.reshape(-1, 3)
    assert T.area_check(p, tris) == "ok" and T.total_area(p, tris) > 0
    flat = np.zeros((6000, 3), np.int32)  # every triangle a point: zero area, found only at the end
    flat[-1] = (0, 1, 2)  # ... but one: an area
    assert T.area_check(p, flat) == "ok"
    assert T.area_check(p, np.zeros((6000, 3), np.int32)) == "degenerate" and T.total_area(p, flat[:-1]) == 0
    collinear = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2]], np.float32)
    assert T.area_check(collinear, np.array([[0, 1, 2]])) == "degenerate"
    # a tiny triangle whose area underflows to zero in float64, as in total_area
    tiny = np.array([[0, 0, 0], [1e-170, 0, 0], [0, 1e-170, 0]])
    assert (T.area_check(tiny, np.array([[0, 1, 2]])) == "ok") == (T.total_area(tiny, np.array([[0, 1, 2]])) > 0)
    huge = np.array([[0, 0, 0], [1e200, 0, 0], [0, 1e200, 0]])
    with np.errstate(over="ignore", invalid="ignore"):
        assert T.area_check(huge, np.array([[0, 1, 2]])) == "overflow"
        assert not np.isfinite(T.total_area(huge, np.array([[0, 1, 2]])))
