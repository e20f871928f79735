"""
Polygon meshes to triangles: fan triangulation with holes, winding, normals. L1: numpy only.

These are the pieces of ``UsdGeom.Mesh`` tessellation that do not need pxr: the
extractor (``extract``) reads the arrays from USD and hands them here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Triangulation:
    """
    Triangles of a polygon mesh, and where each corner came from.

    Attributes
    ----------
    triangles : (m, 3) int32
      Indices into the mesh points, counter-clockwise = front (right-handed).
    corners : (m, 3) int32
      Indices into ``faceVertexIndices`` (face-varying data) for the same corners.
    faces : (m,) int32
      The face each triangle comes from (uniform data).
    skipped_faces : int
      Faces with fewer than 3 vertices, which are not drawn.
    """

    triangles: np.ndarray
    corners: np.ndarray
    faces: np.ndarray
    skipped_faces: int = 0


def triangulate(face_counts, face_indices, n_points: int, *, holes=None,
                left_handed: bool = False) -> Triangulation:
    """
    Fan-triangulate polygons the way Hydra does (``HdMeshUtil``): face ``(v0 .. vn-1)``
    becomes ``(v0, vi, vi+1)`` for ``i = 1 .. n-2``.

    Parameters
    ----------
    face_counts : (f,) int
      ``faceVertexCounts``: vertices per face. Faces with fewer than 3 are skipped and counted.
    face_indices : (sum(face_counts),) int
      ``faceVertexIndices``.
    n_points : int
      Number of points; every index must lie in ``0 .. n_points-1``.
    holes : (h,) int, optional
      ``holeIndices``: faces that are not drawn.
    left_handed : bool
      ``orientation = "leftHanded"``: the winding is reversed so that the result is
      counter-clockwise = front.

    Returns
    -------
    Triangulation

    Raises
    ------
    ValueError
      Counts and indices disagree, an index is out of range, or a count is negative.
    """
    counts = _ints(face_counts)
    idx = _ints(face_indices)
    if counts.size and counts.min() < 0:
        raise ValueError("faceVertexCounts has a negative count")
    total = int(counts.sum(dtype=np.int64))
    if total != idx.size:
        raise ValueError(f"faceVertexCounts sum to {total} but faceVertexIndices has {idx.size} entries")
    if idx.size and (idx.min() < 0 or idx.max() >= n_points):
        bad = idx[(idx < 0) | (idx >= n_points)][0]
        raise ValueError(f"face vertex index {int(bad)} is out of range 0..{n_points - 1}")
    if (holes is None or len(holes) == 0) and counts.size and counts.min() == 3 and counts.max() == 3 \
            and idx.dtype == np.int32:
        # all triangles (what exporters mostly write): what the fan gives, without its index arrays
        corners = np.arange(idx.size, dtype=np.int32).reshape(-1, 3)
        tris = idx.reshape(-1, 3)  # a view of the caller's indices (USD's own array, read-only)
        if left_handed:
            corners = corners[:, [0, 2, 1]]
            tris = tris[:, [0, 2, 1]]
        return Triangulation(tris, corners, np.arange(counts.size, dtype=np.int32), 0)
    counts = counts.astype(np.int64, copy=False)
    idx = idx.astype(np.int64, copy=False)
    starts = np.zeros(counts.size, dtype=np.int64)
    if counts.size > 1:
        np.cumsum(counts[:-1], out=starts[1:])
    drawn = counts >= 3
    skipped = int(np.count_nonzero(~drawn))
    if holes is not None:
        h = np.asarray(holes, dtype=np.int64).reshape(-1)
        h = h[(h >= 0) & (h < counts.size)]
        drawn[h] = False
    faces = np.nonzero(drawn)[0]
    ntri = counts[faces] - 2
    tri_face = np.repeat(faces, ntri)
    # i = 1 .. n-2 within each face
    first = np.repeat(np.cumsum(ntri) - ntri, ntri)
    i = np.arange(tri_face.size, dtype=np.int64) - first + 1
    base = starts[tri_face]
    corners = np.stack([base, base + i, base + i + 1], axis=1)
    if left_handed:
        corners = corners[:, [0, 2, 1]]
    tris = idx[corners] if corners.size else np.zeros((0, 3), dtype=np.int64)
    return Triangulation(tris.astype(np.int32).reshape(-1, 3), corners.astype(np.int32).reshape(-1, 3),
                         tri_face.astype(np.int32), skipped)


def _ints(a) -> np.ndarray:
    """`a` as a flat int32 or int64 array: USD's int arrays (int32) as views, anything else as int64."""
    a = np.asarray(a).reshape(-1)
    if a.dtype not in (np.int32, np.int64):
        a = np.asarray(a, dtype=np.int64)
    return a


def face_normals(points, triangles) -> tuple[np.ndarray, np.ndarray]:
    """
    Unit normals and areas of triangles (right-hand rule).

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int

    Returns
    -------
    normals : (m, 3) float64
      Zero for degenerate triangles.
    areas : (m,) float64
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    if t.size == 0:
        return np.zeros((0, 3)), np.zeros(0)
    c = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    length = np.linalg.norm(c, axis=1)
    n = np.divide(c, length[:, None], out=np.zeros_like(c), where=length[:, None] > 0)
    return n, 0.5 * length


def smooth_normals(points, triangles) -> np.ndarray:
    """
    Area-weighted vertex normals.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int

    Returns
    -------
    normals : (n, 3) float32
      Unit length; ``(0, 0, 1)`` for points no triangle uses.
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    acc = np.zeros((len(p), 3))
    if t.size:
        c = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])  # |c| = 2 area
        flat = t.reshape(-1)  # each corner gets its triangle's area-weighted normal
        for a in range(3):
            acc[:, a] = np.bincount(flat, weights=np.repeat(c[:, a], 3), minlength=len(p))
    length = np.linalg.norm(acc, axis=1)
    out = np.tile(np.array([0.0, 0.0, 1.0]), (len(p), 1))
    ok = length > 0
    out[ok] = acc[ok] / length[ok, None]
    return out.astype(np.float32)


def total_area(points, triangles) -> float:
    """Sum of the triangle areas."""
    return float(face_normals(points, triangles)[1].sum())


#: `area_check` looks at the triangles this many at a time
AREA_CHUNK = 1 << 16


def area_check(points, triangles) -> str:
    """
    Whether `total_area` is positive and finite, computing it only as far as that takes.

    With coordinates below 1e100 in magnitude the sum cannot overflow (each triangle's is below
    1e201), and it is positive as soon as one triangle's area is (the same per-triangle value as
    `face_normals`): a mesh's first chunk of triangles usually says so. Otherwise the whole sum is
    computed, as `total_area`.

    Returns
    -------
    status : {"ok", "overflow", "degenerate"}
      ``"overflow"`` where the total area is not finite, ``"degenerate"`` where it is zero.
    """
    p = np.asarray(points)
    t = np.asarray(triangles)
    if p.size and max(float(p.max()), -float(p.min())) < 1e100:
        k, step = 0, 256  # a few triangles first: one with an area is usually among them
        while k < len(t):
            if np.any(face_normals(p, t[k:k + step])[1] > 0):
                return "ok"
            k += step
            step = min(2 * step, AREA_CHUNK)
        return "degenerate"
    area = total_area(p, t)
    if not np.isfinite(area):
        return "overflow"
    return "ok" if area > 0 else "degenerate"

