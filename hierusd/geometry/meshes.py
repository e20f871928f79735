"""
Polygon meshes: the :class:`MeshData` value, polygon soup welded into it, surfaces of
revolution, and mesh files read through trimesh. L1: numpy, plus trimesh for mesh files only;
no pxr.

Conventions
-----------
- A :class:`MeshData` holds the arrays of a ``UsdGeom.Mesh``, read-only: welded points (one
  point per position), polygons wound counter-clockwise seen from outside (right-handed,
  outward), normals per point or per corner, and the exact bounding box of the points.
- The builders of :mod:`hierusd.geometry.primitives` make their meshes from pieces of polygon soup
  (corner points, corner normals, face counts): grids (``_grid_soup``) and profiles swept
  about +Z (``_revolve``), welded into one mesh by ``_build``.
- A mesh file (:data:`MESH_EXTENSIONS`) keeps its own coordinates and, when it has them, its
  own vertex normals (:mod:`hierusd.geometry.meshscene` reads it, structure and looks included).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import STRICT, InputError

__all__ = ["MeshData", "MESH_EXTENSIONS", "read_trimesh_file", "to_trimesh"]

INTERPOLATIONS = ("vertex", "faceVarying")


# --------------------------------------------------------------------------------------------
# the value
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MeshData:
    """
    A polygon mesh in USD's layout (``UsdGeom.Mesh`` attributes), read-only.

    Attributes
    ----------
    points : (n, 3) float64
      Welded point positions.
    face_vertex_counts : (f,) int32
      Corners of each polygon (>= 3).
    face_vertex_indices : (sum(counts),) int32
      Point index of every corner, polygon after polygon, counter-clockwise seen from outside.
    normals : (n, 3) or (sum(counts), 3) float64 or None
      Unit normals, per point (``"vertex"``) or per corner (``"faceVarying"``).
    normals_interpolation : {"vertex", "faceVarying"} or None
      How `normals` are laid out; None when there are no normals.
    extent : (2, 3) float64
      ``[min, max]`` of the points (computed when not given).
    """

    points: np.ndarray
    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    normals: np.ndarray | None = None
    normals_interpolation: str | None = None
    extent: np.ndarray | None = field(default=None)

    def __post_init__(self):
        pts = np.array(self.points, dtype=np.float64, copy=True)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must be (n, 3), got {pts.shape}")
        if not np.isfinite(pts).all():
            raise ValueError("points must be finite")
        counts = np.array(self.face_vertex_counts, dtype=np.int32, copy=True).reshape(-1)
        idx = np.array(self.face_vertex_indices, dtype=np.int32, copy=True).reshape(-1)
        if counts.size and counts.min() < 3:
            raise ValueError("face_vertex_counts must all be >= 3")
        if int(counts.sum()) != idx.size:
            raise ValueError(f"face_vertex_indices has {idx.size} entries, counts sum to {int(counts.sum())}")
        if idx.size and (idx.min() < 0 or idx.max() >= len(pts)):
            raise ValueError("face_vertex_indices out of range")
        nrm = self.normals
        interp = self.normals_interpolation
        if nrm is not None:
            nrm = np.array(nrm, dtype=np.float64, copy=True)
            if interp not in INTERPOLATIONS:
                raise ValueError(f"normals_interpolation must be one of {INTERPOLATIONS}, got {interp!r}")
            want = len(pts) if interp == "vertex" else idx.size
            if nrm.shape != (want, 3):
                raise ValueError(f"{interp} normals must be ({want}, 3), got {nrm.shape}")
            if STRICT and nrm.size:
                if not np.isfinite(nrm).all():
                    raise ValueError("normals must be finite")
                if np.abs(np.linalg.norm(nrm, axis=1) - 1.0).max() > 1e-6:
                    raise ValueError("normals must be unit length")
            nrm.flags.writeable = False
        elif interp is not None:
            raise ValueError("normals_interpolation given without normals")
        if self.extent is None:
            ext = (np.stack([pts.min(axis=0), pts.max(axis=0)]) if len(pts)
                   else np.zeros((2, 3)))
        else:
            ext = np.array(self.extent, dtype=np.float64, copy=True)
            if ext.shape != (2, 3):
                raise ValueError(f"extent must be (2, 3), got {ext.shape}")
        for a in (pts, counts, idx, ext):
            a.flags.writeable = False
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "face_vertex_counts", counts)
        object.__setattr__(self, "face_vertex_indices", idx)
        object.__setattr__(self, "normals", nrm)
        object.__setattr__(self, "extent", ext)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_faces(self) -> int:
        return len(self.face_vertex_counts)

    def triangulate(self) -> tuple[np.ndarray, np.ndarray]:
        """
        Fan-triangulate every polygon from its first corner.

        Returns
        -------
        triangles : (t, 3) int64
          Point indices, same winding as the polygons.
        corners : (t, 3) int64
          The face-vertex (corner) index of each triangle corner, to look up faceVarying data.
        """
        counts = self.face_vertex_counts.astype(np.int64)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        ntri = counts - 2
        face_of_tri = np.repeat(np.arange(len(counts)), ntri)
        k = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri)
        s = starts[face_of_tri]
        corners = np.stack([s, s + k + 1, s + k + 2], axis=1)
        tris = self.face_vertex_indices.astype(np.int64)[corners]
        return tris, corners

    def transformed(self, matrix) -> "MeshData":
        """
        This mesh moved by a (4, 4) column-form matrix; normals by its inverse transpose.

        A mirroring matrix (negative determinant) reverses the winding, so faces stay outward.
        """
        m = np.asanyarray(matrix, dtype=np.float64)
        if m.shape != (4, 4):
            raise ValueError(f"matrix must be (4, 4), got {m.shape}")
        pts = self.points @ m[:3, :3].T + m[:3, 3]
        counts, idx, nrm = self.face_vertex_counts, self.face_vertex_indices, self.normals
        if nrm is not None:
            nrm = nrm @ np.linalg.inv(m[:3, :3])
            nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
        if np.linalg.det(m[:3, :3]) < 0:
            order = _reversed_corner_order(counts)
            idx = idx[order]
            if nrm is not None and self.normals_interpolation == "faceVarying":
                nrm = nrm[order]
        return MeshData(pts, counts, idx, nrm, self.normals_interpolation)


def _reversed_corner_order(counts: np.ndarray) -> np.ndarray:
    """Corner permutation that reverses every polygon, keeping its first corner first."""
    counts = counts.astype(np.int64)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.arange(int(counts.sum())) - starts
    n = np.repeat(counts, counts)
    return starts + (n - k) % n


# --------------------------------------------------------------------------------------------
# polygon soup -> welded MeshData
# --------------------------------------------------------------------------------------------
def _grid_soup(P: np.ndarray, N: np.ndarray, flip: bool = False):
    """Quads of a (nu+1, nv+1) grid, wound so that dP/du x dP/dv is their front."""
    nu, nv = P.shape[0] - 1, P.shape[1] - 1
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    i, j = i.reshape(-1), j.reshape(-1)
    quad = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
    if flip:
        quad = quad[::-1]
    ci = np.stack([q[0] for q in quad], axis=1)
    cj = np.stack([q[1] for q in quad], axis=1)
    return P[ci, cj].reshape(-1, 3), N[ci, cj].reshape(-1, 3), np.full(len(i), 4, np.int64)


def _weld_keys(pts: np.ndarray, tol: float, shift: float):
    """Group points whose coordinates round to the same cell; groups numbered by first appearance."""
    keys = np.rint(pts / tol + shift).astype(np.int64)
    order = np.lexsort((keys[:, 2], keys[:, 1], keys[:, 0]))  # stable: ties keep input order
    sk = keys[order]
    new = np.ones(len(sk), bool)
    if len(sk) > 1:
        new[1:] = np.any(sk[1:] != sk[:-1], axis=1)
    group_sorted = np.cumsum(new) - 1
    first = order[new]  # smallest input index of each group
    rank = np.empty(len(first), np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    ids = np.empty(len(keys), np.int64)
    ids[order] = rank[group_sorted]
    return ids, np.sort(first)


def _sum_rows(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """out[i] = sum of values[index == i] (a fast np.add.at for (m, 3) values)."""
    return np.stack([np.bincount(index, weights=values[:, k], minlength=n) for k in range(3)], axis=1)


def _build(pieces, *, smooth_tol: float = 1e-6) -> MeshData:
    """
    Weld a list of (corner_points, corner_normals, face_counts) pieces into a MeshData.

    Coincident points are merged (two offset grids, so near-equal floats never straddle a
    cell), corners that collapse onto their neighbour are dropped (their normal averaged into
    the neighbour's), polygons left with fewer than 3 corners are removed, and the normals
    become "vertex" normals when every point's corners agree.
    """
    cp = np.concatenate([p[0] for p in pieces]).astype(np.float64)
    cn = np.concatenate([p[1] for p in pieces]).astype(np.float64)
    counts = np.concatenate([p[2] for p in pieces]).astype(np.int64)
    scale = max(1.0, float(np.abs(cp).max()) if cp.size else 1.0)
    tol = 1e-9 * scale
    ids1, rep1 = _weld_keys(cp, tol, 0.0)
    ids2, rep2 = _weld_keys(cp[rep1], tol, 0.5)
    ids = ids2[ids1]
    points = cp[rep1][rep2]
    # drop corners equal to the next corner of their polygon (cyclic)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.arange(len(ids)) - starts
    n = np.repeat(counts, counts)
    nxt = starts + (k + 1) % n
    dup = ids == ids[nxt]
    if dup.any():
        cn = cn + _sum_rows(nxt[dup], cn[dup], len(cn))
        # a chain of 3 equal corners: fold again (rare; polygon is dropped anyway)
        face = np.repeat(np.arange(len(counts)), counts)
        keep = ~dup
        kept_per_face = np.bincount(face[keep], minlength=len(counts))
        good_face = kept_per_face >= 3
        keep &= good_face[face]
        ids, cn = ids[keep], cn[keep]
        counts = kept_per_face[good_face]
    ln = np.linalg.norm(cn, axis=1, keepdims=True)
    cn = cn / np.where(ln > 0, ln, 1.0)
    # unused points (only possible if whole faces vanished) are kept out
    used = np.zeros(len(points), bool)
    used[ids] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        points, ids = points[used], remap[ids]
    # vertex or faceVarying?
    acc = _sum_rows(ids, cn, len(points))
    la = np.linalg.norm(acc, axis=1, keepdims=True)
    vn = acc / np.where(la > 0, la, 1.0)
    if len(ids) and np.abs(vn[ids] - cn).max() <= smooth_tol:
        return MeshData(points, counts, ids, vn, "vertex")
    return MeshData(points, counts, ids, cn, "faceVarying")


def _cos_sin(k: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of 2*pi*k/n, exact at the quarter turns (so extents come out exact)."""
    k = np.asarray(k) % n
    a = 2.0 * np.pi * k / n
    c, s = np.cos(a), np.sin(a)
    quarter = (4 * k) % n == 0
    q = (4 * k[quarter]) // n
    c[quarter] = np.array([1.0, 0.0, -1.0, 0.0])[q]
    s[quarter] = np.array([0.0, 1.0, 0.0, -1.0])[q]
    return c, s


def _revolve(profiles, sides: int):
    """
    Surfaces of revolution about +Z.

    Each profile is (r, z, nr, nz), arrays along the curve; the curve is swept
    counter-clockwise. Profiles that go "up the outside" face outward.
    """
    c, s = _cos_sin(np.arange(sides + 1), sides)
    pieces = []
    for r, z, nr, nz in profiles:
        r, z, nr, nz = (np.asarray(a, dtype=np.float64) for a in (r, z, nr, nz))
        r, z, nr, nz = np.broadcast_arrays(r, z, nr, nz)
        P = np.stack([r[None, :] * c[:, None], r[None, :] * s[:, None],
                      np.broadcast_to(z, (sides + 1, len(z)))], axis=-1)
        N = np.stack([nr[None, :] * c[:, None], nr[None, :] * s[:, None],
                      np.broadcast_to(nz, (sides + 1, len(z)))], axis=-1)
        pieces.append(_grid_soup(P, N))  # u = angle, v = along the profile
    return pieces


def _lin(a: float, b: float, n: int) -> np.ndarray:
    """n+1 values from a to b with both ends exact."""
    t = np.arange(n + 1) / n
    v = a + (b - a) * t
    v[0], v[-1] = a, b
    return v


def _disc(r0: float, r1: float, z: float, segs: int, up: bool):
    """Annulus/disc profile at height z from radius r0 to r1 (direction decides the facing)."""
    return (_lin(r0, r1, segs), z, 0.0, 1.0 if up else -1.0)


# --------------------------------------------------------------------------------------------
# mesh files
# --------------------------------------------------------------------------------------------
MESH_EXTENSIONS = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")
"""File types a mesh symbol may use (read through trimesh)."""


def read_trimesh_file(path) -> list[dict]:
    """
    The meshes of an OBJ, STL, PLY or OFF file as trimesh reads them (an OBJ split by object,
    group and material), as plain arrays.

    Returns
    -------
    meshes : list of dict
      ``name``; ``vertices (n, 3)`` and ``faces (f, 3)``; ``normals (n, 3)`` the file's own unit
      vertex normals or None (never computed here); ``uv (n, 2)`` or None; ``colors (n, 4)``
      linear RGBA in 0..1 or None; ``material`` the OBJ material name or None.

    Raises
    ------
    InputError
      Unreadable, non-finite coordinates, or no triangles.
    """
    import trimesh

    src = str(path)
    suffix = Path(path).suffix.lower()
    kw = dict(split_objects=True, split_groups=True) if suffix == ".obj" else {}
    if suffix in (".obj", ".off"):  # text formats: binary junk is refused here, whatever trimesh's decoders make of it
        with open(src, "rb") as f:
            head = f.read(1 << 16)
        try:
            head.decode("utf-8")
            text = True
        except UnicodeDecodeError as exc:
            text = exc.start > len(head) - 4  # a character cut at the end of the sample
        if not text and b"\0" in head:
            raise InputError(src, None, "cannot read as a mesh: binary data or an unknown text encoding")
    try:
        loaded = trimesh.load(src, process=False, **kw)  # (force="scene" would hide binary junk as empty)
    except ImportError:  # trimesh guessing the text encoding of binary junk (charset_normalizer)
        raise InputError(src, None, "cannot read as a mesh: binary data or an unknown text encoding") from None
    except Exception as exc:  # trimesh raises many kinds
        raise InputError(src, None, f"cannot read as a mesh: {exc}".strip()) from None
    items = loaded.geometry.items() if isinstance(loaded, trimesh.Scene) else [(Path(path).stem, loaded)]
    out = []
    for gname, m in items:
        if not isinstance(m, trimesh.Trimesh) or not len(m.faces):
            continue
        v = np.asarray(m.vertices, dtype=np.float64)
        if not np.isfinite(v).all():
            raise InputError(src, None, "has non-finite vertex coordinates")
        n = m._cache.cache.get("vertex_normals")  # only the file's own (never computed here)
        nrm = None
        if n is not None and np.shape(n) == v.shape:
            n = np.asarray(n, np.float64)
            ln = np.linalg.norm(n, axis=1, keepdims=True)
            if np.isfinite(n).all() and (ln > 1e-12).all():
                nrm = n / ln
        uv = colors = material = None
        vis = m.visual
        if isinstance(vis, trimesh.visual.TextureVisuals):
            u = getattr(vis, "uv", None)
            if u is not None and len(u) == len(v):
                uv = np.asarray(u, dtype=np.float64)[:, :2]
            material = getattr(getattr(vis, "material", None), "name", None)
        elif getattr(vis, "kind", None) == "vertex":
            colors = np.asarray(vis.vertex_colors, dtype=np.float64) / 255.0
        out.append({"name": str(gname), "vertices": v, "faces": np.asarray(m.faces, np.int64), "normals": nrm,
                    "uv": uv, "colors": colors, "material": material})
    if not out:
        raise InputError(src, None, "contains no triangles")
    return out


def to_trimesh(mesh: MeshData):
    """A ``trimesh.Trimesh`` of the fan-triangulated mesh (process=False: nothing merged)."""
    import trimesh

    tris, _ = mesh.triangulate()
    return trimesh.Trimesh(vertices=np.array(mesh.points), faces=tris, process=False)
