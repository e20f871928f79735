"""
Polygon meshes to triangles: fan triangulation with holes, winding, normals. L1: numpy only.

These are the pieces of ``UsdGeom.Mesh`` tessellation that do not need pxr: the
extractor (``extract``) reads the arrays from USD and hands them here.
"""
from __future__ import annotations

import math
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
    counts = np.asarray(face_counts, dtype=np.int64).reshape(-1)
    idx = np.asarray(face_indices, dtype=np.int64).reshape(-1)
    if counts.size and counts.min() < 0:
        raise ValueError("faceVertexCounts has a negative count")
    total = int(counts.sum())
    if total != idx.size:
        raise ValueError(f"faceVertexCounts sum to {total} but faceVertexIndices has {idx.size} entries")
    if idx.size and (idx.min() < 0 or idx.max() >= n_points):
        bad = idx[(idx < 0) | (idx >= n_points)][0]
        raise ValueError(f"face vertex index {int(bad)} is out of range 0..{n_points - 1}")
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
        for k in range(3):
            np.add.at(acc, t[:, k], c)
    length = np.linalg.norm(acc, axis=1)
    out = np.tile(np.array([0.0, 0.0, 1.0]), (len(p), 1))
    ok = length > 0
    out[ok] = acc[ok] / length[ok, None]
    return out.astype(np.float32)


def total_area(points, triangles) -> float:
    """Sum of the triangle areas."""
    return float(face_normals(points, triangles)[1].sum())


def axis_frame(axis: str) -> np.ndarray:
    """
    The (3, 3) rotation taking a +Z-aligned primitive onto `axis` ("X", "Y" or "Z").

    The columns are the images of x, y, z. Right-handed (determinant +1), so winding is kept.
    """
    axis = axis.upper()
    if axis == "Z":
        return np.eye(3)
    if axis == "X":  # z -> x, x -> y, y -> z
        return np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    if axis == "Y":  # z -> y, x -> z, y -> x
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    raise ValueError(f"axis must be X, Y or Z, got {axis!r}")


def revolve(r, z, nr, nz, sides: int):
    """
    Surface of revolution about +Z of a profile running from bottom to top.

    Profile ends with ``r == 0`` become single pole points closed by triangle fans;
    everything else is quads, counter-clockwise seen from outside.

    Parameters
    ----------
    r, z : (p,) float
      Profile radius and height.
    nr, nz : (p,) float
      Profile normal (radial and axial parts), unit length.
    sides : int
      Divisions around the axis, >= 3.

    Returns
    -------
    points : (n, 3) float64
    counts : (f,) int32
    indices : (sum(counts),) int32
    normals : (n, 3) float64
      Per point ("vertex" interpolation).
    """
    r, z, nr, nz = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (r, z, nr, nz))
    if sides < 3 or r.size < 2:
        raise ValueError("revolve needs sides >= 3 and at least 2 profile points")
    ang = 2.0 * np.pi * np.arange(sides) / sides
    c, s = np.cos(ang), np.sin(ang)
    c[np.abs(c) < 1e-15] = 0.0
    s[np.abs(s) < 1e-15] = 0.0
    pole0, pole1 = r[0] == 0.0, r[-1] == 0.0
    rings = list(range(1 if pole0 else 0, r.size - 1 if pole1 else r.size))
    pts, nrm = [], []
    if pole0:
        pts.append([[0.0, 0.0, z[0]]])
        nrm.append([[0.0, 0.0, float(np.sign(nz[0]) or -1.0)]])
    for i in rings:
        pts.append(np.stack([r[i] * c, r[i] * s, np.full(sides, z[i])], axis=1))
        nrm.append(np.stack([nr[i] * c, nr[i] * s, np.full(sides, nz[i])], axis=1))
    if pole1:
        pts.append([[0.0, 0.0, z[-1]]])
        nrm.append([[0.0, 0.0, float(np.sign(nz[-1]) or 1.0)]])
    points = np.concatenate([np.asarray(p, dtype=np.float64) for p in pts])
    normals = np.concatenate([np.asarray(n, dtype=np.float64) for n in nrm])
    base = 1 if pole0 else 0
    ring = lambda k: base + k * sides + np.arange(sides)  # noqa: E731
    nxt = lambda a: np.roll(a, -1)  # noqa: E731
    faces, counts = [], []
    if pole0:
        a = ring(0)
        faces.append(np.stack([np.zeros(sides, np.int64), nxt(a), a], axis=1))
        counts.append(np.full(sides, 3))
    for k in range(len(rings) - 1):
        a, b = ring(k), ring(k + 1)
        faces.append(np.stack([a, nxt(a), nxt(b), b], axis=1).reshape(-1))
        counts.append(np.full(sides, 4))
    if pole1:
        a = ring(len(rings) - 1)
        top = len(points) - 1
        faces.append(np.stack([a, nxt(a), np.full(sides, top)], axis=1))
        counts.append(np.full(sides, 3))
    idx = np.concatenate([f.reshape(-1) for f in faces]).astype(np.int32)
    return points, np.concatenate(counts).astype(np.int32), idx, normals


def tapered_capsule(radius_bottom: float, radius_top: float, height: float, sides: int = 48,
                    rings: int = 12):
    """
    USD ``Capsule_1`` about +Z, centred: a cone from radius `radius_bottom` at ``-height/2``
    to `radius_top` at ``+height/2``, closed by two spheres tangent to it.

    The tangent spheres have radius ``r / cos(t)``, ``t = atan((rb - rt) / height)``, and
    centres ``-/+ height/2 - r tan(t)``: the geometry whose extent usd-core 26.x computes
    (equal radii give the ordinary Capsule, hemispheres on a cylinder).

    Returns
    -------
    points, counts, indices, normals : see `revolve`.
    """
    rb, rt, h = float(radius_bottom), float(radius_top), float(height)
    if not (rb > 0 and rt > 0 and math.isfinite(rb) and math.isfinite(rt)):
        raise ValueError(f"radii must be > 0, got {rb:g} and {rt:g}")
    if not (h >= 0 and math.isfinite(h)):
        raise ValueError(f"height must be >= 0, got {h:g}")
    if h == 0 and rb != rt:
        raise ValueError("height 0 needs equal radii")
    t = math.atan2(rb - rt, h) if h > 0 else 0.0
    Rb, Rt = rb / math.cos(t), rt / math.cos(t)
    cb, ct = -h / 2 - Rb * math.sin(t), h / 2 - Rt * math.sin(t)
    lat_b = np.linspace(-math.pi / 2, t, rings + 1)
    lat_t = np.linspace(t, math.pi / 2, rings + 1)
    # a ring on the equator of the bigger sphere, so that the radial extent is exact
    if t > 0:
        lat_b = np.unique(np.append(lat_b, 0.0))
    elif t < 0:
        lat_t = np.unique(np.append(lat_t, 0.0))
    r = np.concatenate([Rb * np.cos(lat_b), Rt * np.cos(lat_t)])
    z = np.concatenate([cb + Rb * np.sin(lat_b), ct + Rt * np.sin(lat_t)])
    lat = np.concatenate([lat_b, lat_t])
    r[0] = r[-1] = 0.0
    return revolve(r, z, np.cos(lat), np.sin(lat), sides)
