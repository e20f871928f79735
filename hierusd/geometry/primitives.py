"""
Mesh builders for the symbols of the notes -- the eight standard 3ds Max primitives --
and generic tessellators for the USD gprims (Cube, Sphere, Cylinder, Cone, Capsule, Plane).
L1: numpy only, no pxr; the :class:`MeshData` they return, its welding and mesh files are
in :mod:`hierusd.geometry.meshes`.

Conventions
-----------
- Every builder returns a :class:`~hierusd.geometry.meshes.MeshData`: welded points (one point per
  position), polygons wound counter-clockwise seen from outside (right-handed, outward),
  analytic normals and the exact bounding box of the points.
- The 3ds Max primitives (:func:`build_primitive`) are built the way 3ds Max builds them: Z up,
  the origin at the centre of the base for Box, Cylinder, Cone, Tube and Teapot; Sphere,
  GeoSphere and Torus are centred. ``up_axis="Y"`` turns the result by -90 degrees about X
  (``(x, y, z) -> (x, z, -y)``), so the height runs along +Y and the base stays at 0.
- Box: width along X, length along Y (Z up; along -Z once turned Y up), height up.
- The generic builders (:func:`uv_sphere`, :func:`cylinder_mesh`, ...) follow the USD gprim
  conventions instead: centred on the origin, along a given axis, fallback sizes of USD.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from . import _teapot
from .meshes import MeshData, _build, _cos_sin, _disc, _grid_soup, _lin, _revolve

__all__ = [
    "PRIMITIVE_NAMES", "PRIMITIVE_DEFAULTS", "PRIMITIVE_PARAMS",
    "primitive_params", "build_primitive",
    "box", "sphere", "geosphere", "cylinder", "cone", "tube", "torus", "teapot",
    "uv_sphere", "cylinder_mesh", "capsule_mesh", "cube_mesh", "plane_mesh",
]


# --------------------------------------------------------------------------------------------
# orientation: USD gprim axes, 3ds Max Z up -> Y up
# --------------------------------------------------------------------------------------------
_AXIS_FROM_Z = {
    "Z": np.eye(3),
    "X": np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]),  # z -> x (cyclic, det +1)
    "Y": np.array([[0.0, 1, 0], [0, 0, 1], [1, 0, 0]]),  # z -> y
}
_Z_UP_TO_Y_UP = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # rotate -90 about X


def _rotated(mesh: MeshData, R: np.ndarray) -> MeshData:
    if R is _AXIS_FROM_Z["Z"]:
        return mesh
    m = np.eye(4)
    m[:3, :3] = R
    return mesh.transformed(m)


def _axis(axis: str) -> np.ndarray:
    a = str(axis).upper()
    if a not in _AXIS_FROM_Z:
        raise ValueError(f"axis must be X, Y or Z, got {axis!r}")
    return _AXIS_FROM_Z[a]


def _up(mesh: MeshData, up_axis: str) -> MeshData:
    u = str(up_axis).upper()
    if u == "Z":
        return mesh
    if u == "Y":
        return _rotated(mesh, _Z_UP_TO_Y_UP)
    raise ValueError(f"up_axis must be Y or Z, got {up_axis!r}")


# --------------------------------------------------------------------------------------------
# parameters of the eight primitives
# --------------------------------------------------------------------------------------------
# (kind, default, minimum, exclusive-minimum?) ; kinds: "length" (finite float), "count" (int),
# "choice" (str), "bool"
MAX_SEGMENTS = 1024

PRIMITIVE_PARAMS: dict[str, dict[str, dict[str, Any]]] = {
    "box": {
        "length": {"type": "length", "default": 1.0, "min": 0.0, "exclusive": True},
        "width": {"type": "length", "default": 1.0, "min": 0.0, "exclusive": True},
        "height": {"type": "length", "default": 1.0, "min": 0.0, "exclusive": True},
        "length_segments": {"type": "count", "default": 1, "min": 1},
        "width_segments": {"type": "count", "default": 1, "min": 1},
        "height_segments": {"type": "count", "default": 1, "min": 1},
    },
    "sphere": {
        "radius": {"type": "length", "default": 0.5, "min": 0.0, "exclusive": True},
        "segments": {"type": "count", "default": 32, "min": 4},
    },
    "geosphere": {
        "radius": {"type": "length", "default": 0.5, "min": 0.0, "exclusive": True},
        "segments": {"type": "count", "default": 4, "min": 1},
        "base": {"type": "choice", "default": "icosa", "choices": ("tetra", "octa", "icosa")},
    },
    "cylinder": {
        "radius": {"type": "length", "default": 0.5, "min": 0.0, "exclusive": True},
        "height": {"type": "length", "default": 1.0, "min": 0.0, "exclusive": True},
        "sides": {"type": "count", "default": 18, "min": 3},
        "height_segments": {"type": "count", "default": 5, "min": 1},
        "cap_segments": {"type": "count", "default": 1, "min": 1},
    },
    "cone": {
        "radius1": {"type": "length", "default": 0.5, "min": 0.0, "exclusive": False},
        "radius2": {"type": "length", "default": 0.0, "min": 0.0, "exclusive": False},
        "height": {"type": "length", "default": 1.0, "min": 0.0, "exclusive": True},
        "sides": {"type": "count", "default": 24, "min": 3},
        "height_segments": {"type": "count", "default": 5, "min": 1},
        "cap_segments": {"type": "count", "default": 1, "min": 1},
    },
    "tube": {
        "radius1": {"type": "length", "default": 0.5, "min": 0.0, "exclusive": True},
        "radius2": {"type": "length", "default": 0.25, "min": 0.0, "exclusive": True},
        "height": {"type": "length", "default": 1.0, "min": 0.0, "exclusive": True},
        "sides": {"type": "count", "default": 18, "min": 3},
        "height_segments": {"type": "count", "default": 5, "min": 1},
        "cap_segments": {"type": "count", "default": 1, "min": 1},
    },
    "torus": {
        "radius1": {"type": "length", "default": 0.375, "min": 0.0, "exclusive": True},
        "radius2": {"type": "length", "default": 0.125, "min": 0.0, "exclusive": True},
        "segments": {"type": "count", "default": 24, "min": 3},
        "sides": {"type": "count", "default": 12, "min": 3},
    },
    "teapot": {
        "radius": {"type": "length", "default": 0.5, "min": 0.0, "exclusive": True},
        "segments": {"type": "count", "default": 4, "min": 1},
        "body": {"type": "bool", "default": True},
        "handle": {"type": "bool", "default": True},
        "spout": {"type": "bool", "default": True},
        "lid": {"type": "bool", "default": True},
    },
}
for _p in PRIMITIVE_PARAMS.values():
    for _info in _p.values():
        if _info["type"] == "count":
            _info["max"] = MAX_SEGMENTS

PRIMITIVE_NAMES = tuple(PRIMITIVE_PARAMS)
"""The eight 3ds Max standard primitives, lower case."""

PRIMITIVE_DEFAULTS: dict[str, dict[str, Any]] = {
    name: {k: v["default"] for k, v in p.items()} for name, p in PRIMITIVE_PARAMS.items()
}
"""
Default parameters of each primitive: 3ds Max's segment/side counts, sizes scaled so that
every default symbol is one unit across (Box 1x1x1; Sphere, GeoSphere, Cylinder, Cone, Tube,
Teapot body radius 0.5; Torus 0.375 + 0.125 = 0.5).
"""

# "segments" on a box sets all three; 3ds Max spellings ("heightsegs", "capsegs") are accepted.
_SHORTHANDS = {"box": {"segments": ("length_segments", "width_segments", "height_segments")}}
_ALIASES = {"size": "radius"}  # teapot "size"


def _canonical_key(key: str) -> str:
    k = str(key).strip().lower().replace("-", "_").replace(" ", "_")
    if k.endswith("segs"):
        k = k[:-4].rstrip("_") + "_segments"
    return k


def _coerce(name: str, key: str, info: Mapping[str, Any], value: Any):
    what = f"{name}: parameter '{key}'"
    t = info["type"]
    if t == "bool":
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        if isinstance(value, (int, np.integer)) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in ("true", "false", "yes", "no", "1", "0", "on", "off"):
            return value.strip().lower() in ("true", "yes", "1", "on")
        raise ValueError(f"{what} must be true or false, got {value!r}")
    if t == "choice":
        v = str(value).strip().lower() if isinstance(value, str) else value
        if v not in info["choices"]:
            raise ValueError(f"{what} must be one of {', '.join(info['choices'])}, got {value!r}")
        return v
    if isinstance(value, (bool, np.bool_)) or value is None:
        raise ValueError(f"{what} must be a number, got {value!r}")
    orig = value
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            raise ValueError(f"{what} must be a number, got {value!r}") from None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{what} must be finite, got {orig!r}")
    if t == "count":
        if x != int(x):
            raise ValueError(f"{what} must be a whole number, got {orig!r}")
        n = int(x)
        if n < info["min"]:
            raise ValueError(f"{what} must be >= {info['min']}, got {n}")
        if n > info["max"]:
            raise ValueError(f"{what} must be <= {info['max']}, got {n}")
        return n
    lo = info["min"]
    if info.get("exclusive", False) and not x > lo:
        raise ValueError(f"{what} must be > {lo:g}, got {x:g}")
    if x < lo:
        raise ValueError(f"{what} must be >= {lo:g}, got {x:g}")
    return x


def primitive_params(name: str, params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """
    Validate a primitive's parameters and fill in the defaults.

    Parameters
    ----------
    name : str
      One of PRIMITIVE_NAMES, any case.
    params : mapping, optional
      Parameter name -> value. Numbers may be given as numeric strings (table cells).

    Returns
    -------
    params : dict
      Every parameter of the primitive, with canonical names and types.

    Raises
    ------
    ValueError
      Unknown primitive or parameter, wrong type, non-finite, out of range, or
      inconsistent (tube inner radius >= outer, torus tube radius >= its centre radius,
      cone with both radii 0). The message names the parameter and what is allowed.
    """
    key = str(name).strip().lower()
    if key not in PRIMITIVE_PARAMS:
        raise ValueError(f"unknown primitive {name!r} (known: {', '.join(PRIMITIVE_NAMES)})")
    table = PRIMITIVE_PARAMS[key]
    shorthands = _SHORTHANDS.get(key, {})
    allowed = list(table) + list(shorthands)
    out = dict(PRIMITIVE_DEFAULTS[key])
    given: dict[str, Any] = {}
    for raw, value in (params or {}).items():
        k = _canonical_key(raw)
        if k not in table and k not in shorthands and _ALIASES.get(k) in table:
            k = _ALIASES[k]
        if k not in table and k not in shorthands:
            raise ValueError(f"{key}: unknown parameter {str(raw)!r} (allowed: {', '.join(allowed)})")
        if k in given:
            raise ValueError(f"{key}: parameter {k!r} given twice")
        given[k] = value
    for k, value in given.items():
        if k in shorthands:
            info = table[shorthands[k][0]]
            v = _coerce(key, k, info, value)
            for target in shorthands[k]:
                if target not in given:
                    out[target] = v
        else:
            out[k] = _coerce(key, k, table[k], value)
    if key == "tube" and not out["radius2"] < out["radius1"]:
        raise ValueError(f"tube: parameter 'radius2' (inner, {out['radius2']:g}) must be < "
                         f"'radius1' (outer, {out['radius1']:g})")
    if key == "torus" and not out["radius2"] < out["radius1"]:
        raise ValueError(f"torus: parameter 'radius2' (tube, {out['radius2']:g}) must be < "
                         f"'radius1' (centre to tube, {out['radius1']:g})")
    if key == "cone" and out["radius1"] == 0 and out["radius2"] == 0:
        raise ValueError("cone: parameters 'radius1' and 'radius2' cannot both be 0")
    if key == "teapot" and not any(out[p] for p in ("body", "handle", "spout", "lid")):
        raise ValueError("teapot: at least one of 'body', 'handle', 'spout', 'lid' must be true")
    return out


def build_primitive(name: str, params: Mapping[str, Any] | None = None, *, up_axis: str = "Z") -> MeshData:
    """
    Tessellate one of the eight 3ds Max primitives.

    Parameters
    ----------
    name : str
      One of PRIMITIVE_NAMES (any case).
    params : mapping, optional
      Parameters (see PRIMITIVE_PARAMS); missing ones take PRIMITIVE_DEFAULTS.
    up_axis : {"Z", "Y"}
      Height axis of the result. 3ds Max is Z up; "Y" turns the mesh -90 degrees about X.

    Returns
    -------
    mesh : MeshData
      Origin at the centre of the base (Sphere, GeoSphere, Torus: at the centre).
    """
    p = primitive_params(name, params)
    key = str(name).strip().lower()
    return _up(_BUILDERS[key](**p), up_axis)


# --------------------------------------------------------------------------------------------
# the eight primitives (Z up, 3ds Max pivots)
# --------------------------------------------------------------------------------------------
def box(length: float = 1.0, width: float = 1.0, height: float = 1.0, length_segments: int = 1,
        width_segments: int = 1, height_segments: int = 1) -> MeshData:
    """
    3ds Max Box: width along X, length along Y, height along +Z from 0; flat faceVarying normals.
    """
    w, l, h = float(width), float(length), float(height)
    ws, ls, hs = int(width_segments), int(length_segments), int(height_segments)
    X, Y, Z = np.eye(3)
    faces = [  # origin, u axis, v axis, u segments, v segments  (u x v = outward)
        ((w / 2, -l / 2, 0), l * Y, h * Z, ls, hs),
        ((-w / 2, l / 2, 0), -l * Y, h * Z, ls, hs),
        ((w / 2, l / 2, 0), -w * X, h * Z, ws, hs),
        ((-w / 2, -l / 2, 0), w * X, h * Z, ws, hs),
        ((-w / 2, -l / 2, h), w * X, l * Y, ws, ls),
        ((-w / 2, l / 2, 0), w * X, -l * Y, ws, ls),
    ]
    pieces = []
    for o, a, b, nu, nv in faces:
        o = np.asarray(o, dtype=np.float64)
        tu, tv = _lin(0.0, 1.0, nu), _lin(0.0, 1.0, nv)
        P = o + tu[:, None, None] * a + tv[None, :, None] * b
        # make the far edges exact (o + a may round)
        n = np.cross(a, b)
        n = n / np.linalg.norm(n)
        pieces.append(_grid_soup(P, np.broadcast_to(n, P.shape)))
    return _build(pieces)


def uv_sphere(radius: float = 1.0, segments: int = 32, rings: int | None = None) -> MeshData:
    """
    A latitude/longitude sphere centred on the origin, poles on Z (USD Sphere tessellation).

    Parameters
    ----------
    radius : float
      > 0.
    segments : int
      Divisions around the Z axis, >= 3.
    rings : int, optional
      Divisions from pole to pole, >= 2 (default: segments // 2, at least 2).
    """
    r = _check_pos("radius", radius)
    segments = _check_count("segments", segments, 3)
    rings = max(2, segments // 2) if rings is None else _check_count("rings", rings, 2)
    c, s = _cos_sin(np.arange(-rings, rings + 1, 2), 4 * rings)  # -90..90 degrees
    prof = (r * c, r * s, c, s)
    return _build(_revolve([prof], segments))


def sphere(radius: float = 0.5, segments: int = 32) -> MeshData:
    """3ds Max Sphere: centred, `segments` around, segments/2 rings (at least 2)."""
    return uv_sphere(radius, segments)


_PHI = (1.0 + 5 ** 0.5) / 2


def _base_polyhedron(base: str):
    if base == "tetra":
        v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64)
        f = [(0, 1, 2), (0, 3, 1), (0, 2, 3), (1, 3, 2)]
    elif base == "octa":
        v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)
        f = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    elif base == "icosa":
        p = _PHI
        v = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p],
                      [0, -1, -p], [0, 1, -p], [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]],
                     dtype=np.float64)
        f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    else:
        raise ValueError(f"base must be tetra, octa or icosa, got {base!r}")
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return v, np.array(f)


def geosphere(radius: float = 0.5, segments: int = 4, base: str = "icosa") -> MeshData:
    """
    3ds Max GeoSphere: a geodesic sphere, centred. Each triangle of the base polyhedron
    (tetra, octa or icosa) is split into segments**2 triangles whose corners are projected
    onto the sphere; vertex normals are the exact sphere normals.
    """
    r = _check_pos("radius", radius)
    f = _check_count("segments", segments, 1)
    v, faces = _base_polyhedron(str(base).lower())
    ii, jj = np.meshgrid(np.arange(f + 1), np.arange(f + 1), indexing="ij")
    m = (ii + jj) <= f
    ii, jj = ii[m], jj[m]
    lookup = -np.ones((f + 1, f + 1), np.int64)
    lookup[ii, jj] = np.arange(len(ii))
    tris = []
    for i in range(f):
        for j in range(f - i):
            tris.append((lookup[i, j], lookup[i + 1, j], lookup[i, j + 1]))
            if i + j + 1 < f:
                tris.append((lookup[i + 1, j], lookup[i + 1, j + 1], lookup[i, j + 1]))
    tris = np.array(tris)
    pieces = []
    for a, b, c in faces:
        A, B, C = v[a], v[b], v[c]
        q = (A * (f - ii - jj)[:, None] + B * ii[:, None]) + C * jj[:, None]
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        n = q[tris].reshape(-1, 3)
        pieces.append((r * n, n, np.full(len(tris), 3)))
    return _build(pieces)


def cylinder_mesh(radius_bottom: float = 1.0, radius_top: float | None = None, height: float = 2.0,
                  sides: int = 32, axis: str = "Z", centred: bool = True, caps: bool = True,
                  height_segments: int = 1, cap_segments: int = 1) -> MeshData:
    """
    A cylinder, cone or frustum along `axis` (USD Cylinder / Cone / Cylinder_1 tessellation).

    Parameters
    ----------
    radius_bottom, radius_top : float
      Radii at the -axis and +axis ends, >= 0, not both 0 (radius_top defaults to
      radius_bottom). A zero radius is an apex (USD Cone: radius_top = 0); so is one under
      1e-5 of the largest of height and radii, opposite a larger one.
    height : float
      Length along the axis, > 0.
    sides : int
      Divisions around the axis, >= 3.
    axis : {"X", "Y", "Z"}
    centred : bool
      True: from -height/2 to +height/2 (USD gprims); False: from 0 to height.
    caps : bool
      Close the ends with discs (a zero-radius end needs none).
    height_segments, cap_segments : int
      Rows along the side and rings on each cap, >= 1.

    Returns
    -------
    mesh : MeshData
      Side normals are the exact normals of the (slanted) side; caps are flat.
    """
    rb = _check_nonneg("radius_bottom", radius_bottom)
    rt = rb if radius_top is None else _check_nonneg("radius_top", radius_top)
    if rb == 0 and rt == 0:
        raise ValueError("radius_bottom and radius_top cannot both be 0")
    h = _check_pos("height", height)
    sides = _check_count("sides", sides, 3)
    hs = _check_count("height_segments", height_segments, 1)
    cs = _check_count("cap_segments", cap_segments, 1)
    # an end radius under 1e-5 of the size: its cap rings would come closer together than the
    # welding tolerance (1e-9 of the size) and weld into a torn surface. Opposite a real radius
    # it is an apex; if both are that thin (a hair-like cylinder), each cap is one ring
    tiny = 1e-5 * max(1.0, h, rb, rt)
    if rb >= tiny > rt:
        rt = 0.0
    elif rt >= tiny > rb:
        rb = 0.0
    elif rb < tiny and rt < tiny:
        cs = 1
    z0, z1 = (-h / 2, h / 2) if centred else (0.0, h)
    slope = math.hypot(h, rb - rt)
    nr, nz = h / slope, (rb - rt) / slope
    profiles = []
    if caps and rb > 0:
        profiles.append(_disc(0.0, rb, z0, cs, up=False))
    profiles.append((_lin(rb, rt, hs), _lin(z0, z1, hs), nr, nz))
    if caps and rt > 0:
        profiles.append(_disc(rt, 0.0, z1, cs, up=True))
    return _rotated(_build(_revolve(profiles, sides)), _axis(axis))


def cylinder(radius: float = 0.5, height: float = 1.0, sides: int = 18, height_segments: int = 5,
             cap_segments: int = 1) -> MeshData:
    """3ds Max Cylinder: quads around the side, capped (triangle fan + rings), base at z = 0."""
    return cylinder_mesh(radius, radius, height, sides, "Z", False, True, height_segments, cap_segments)


def cone(radius1: float = 0.5, radius2: float = 0.0, height: float = 1.0, sides: int = 24,
         height_segments: int = 5, cap_segments: int = 1) -> MeshData:
    """3ds Max Cone: radius1 at the base (z = 0), radius2 at the top (> 0: a frustum)."""
    return cylinder_mesh(radius1, radius2, height, sides, "Z", False, True, height_segments, cap_segments)


def tube(radius1: float = 0.5, radius2: float = 0.25, height: float = 1.0, sides: int = 18,
         height_segments: int = 5, cap_segments: int = 1) -> MeshData:
    """3ds Max Tube: outer radius1, inner radius2, annular caps, base at z = 0."""
    ro, ri, h = float(radius1), float(radius2), float(height)
    if not 0 < ri < ro:
        raise ValueError(f"radius2 (inner) must be in (0, radius1), got {ri:g}")
    hs, cs = int(height_segments), int(cap_segments)
    profiles = [
        _disc(ri, ro, 0.0, cs, up=False),
        (ro, _lin(0.0, h, hs), 1.0, 0.0),
        _disc(ro, ri, h, cs, up=True),
        (ri, _lin(h, 0.0, hs), -1.0, 0.0),
    ]
    return _build(_revolve(profiles, int(sides)))


def torus(radius1: float = 0.375, radius2: float = 0.125, segments: int = 24, sides: int = 12) -> MeshData:
    """
    3ds Max Torus, centred, around Z: radius1 from the centre to the middle of the tube,
    radius2 the tube's radius; `segments` around the ring, `sides` around the tube.
    """
    R, a = float(radius1), float(radius2)
    if not 0 < a < R:
        raise ValueError(f"radius2 must be in (0, radius1), got {a:g}")
    c, s = _cos_sin(np.arange(int(sides) + 1), int(sides))
    return _build(_revolve([(R + a * c, a * s, c, s)], int(segments)))


def capsule_mesh(radius: float = 0.5, height: float = 1.0, sides: int = 32, rings: int = 8,
                 axis: str = "Z", radius_top: float | None = None) -> MeshData:
    """
    A capsule along `axis`, centred: a shaft of length `height` with a hemisphere on each end
    (USD Capsule; total length height + 2 * radius).

    Parameters
    ----------
    radius : float
      Radius of the shaft's bottom end, > 0.
    height : float
      Shaft length, >= 0.
    sides : int
      Divisions around the axis, >= 3.
    rings : int
      Latitude divisions of each end cap, >= 1.
    radius_top : float, optional
      Radius of the shaft's top end (USD Capsule_1, default `radius`). With unequal radii the
      shaft is a cone closed by two spheres tangent to it, of radius ``r / cos(t)``,
      ``t = atan((radius - radius_top) / height)`` (smooth everywhere: vertex normals).
    """
    rb = _check_pos("radius", radius)
    rt = rb if radius_top is None else _check_pos("radius_top", radius_top)
    h = _check_nonneg("height", height)
    sides = _check_count("sides", sides, 3)
    rings = _check_count("rings", rings, 1)
    if h == 0 and rb != rt:
        raise ValueError("height 0 needs radius_top equal to radius")
    t = math.atan2(rb - rt, h) if h > 0 else 0.0
    Rb, Rt = rb / math.cos(t), rt / math.cos(t)
    zb, zt = -h / 2 - Rb * math.sin(t), h / 2 - Rt * math.sin(t)  # sphere centres

    def arc(lo, hi, R, zc):
        lat = np.linspace(lo, hi, rings + 1)
        if lo < 0 < hi:  # a ring on the equator, so the radial extent is exact
            lat = np.unique(np.append(lat, 0.0))
        c, s = np.cos(lat), np.sin(lat)
        c[np.isclose(lat, -np.pi / 2) | np.isclose(lat, np.pi / 2)] = 0.0
        s[np.isclose(lat, -np.pi / 2)], s[np.isclose(lat, np.pi / 2)] = -1.0, 1.0
        s[lat == 0], c[lat == 0] = 0.0, 1.0
        return (R * c, zc + R * s, c, s)

    profiles = [arc(-np.pi / 2, t, Rb, zb)]
    if h > 0:
        profiles.append((np.array([rb, rt]), np.array([-h / 2, h / 2]), math.cos(t), math.sin(t)))
    profiles.append(arc(t, np.pi / 2, Rt, zt))
    return _rotated(_build(_revolve(profiles, sides)), _axis(axis))


def cube_mesh(size: float = 2.0) -> MeshData:
    """An axis-aligned cube centred on the origin, edges `size` long (USD Cube, fallback 2)."""
    s = _check_pos("size", size)
    m = box(s, s, s)
    t = np.eye(4)
    t[2, 3] = -s / 2
    return m.transformed(t)


def plane_mesh(width: float = 2.0, length: float = 2.0, axis: str = "Z") -> MeshData:
    """
    One quad centred on the origin, facing +axis (USD Plane): width along X (along Z when
    axis is X), length along Y (along Z when axis is Y).
    """
    w, l = _check_pos("width", width), _check_pos("length", length)
    a = str(axis).upper()
    X, Y, Z = np.eye(3)
    if a == "Z":
        u, v = w * X, l * Y       # X x Y = +Z
    elif a == "Y":
        u, v = l * Z, w * X       # Z x X = +Y
    elif a == "X":
        u, v = l * Y, w * Z       # Y x Z = +X
    else:
        raise ValueError(f"axis must be X, Y or Z, got {axis!r}")
    o = -(u + v) / 2
    P = np.array([[o, o + v], [o + u, o + u + v]])
    n = np.cross(u, v)
    n /= np.linalg.norm(n)
    return _build([_grid_soup(P, np.broadcast_to(n, P.shape))])


# --------------------------------------------------------------------------------------------
# teapot (data and patch evaluation in hierusd.geometry._teapot)
# --------------------------------------------------------------------------------------------
_teapot_data = _teapot.teapot_data
_bezier_patch = _teapot.bezier_patch


def teapot(radius: float = 0.5, segments: int = 4, body: bool = True, handle: bool = True,
           spout: bool = True, lid: bool = True) -> MeshData:
    """
    3ds Max Teapot: the Newell teapot's 32 bicubic Bezier patches, each tessellated into
    segments x segments quads, with the patches' analytic normals (faceVarying, so the crease
    at the lid rim stays sharp). Z up, the bottom at z = 0, scaled so that the body's widest
    radius is `radius` (the whole teapot then spans x in [-1.5, 1.717] * radius, z in
    [0, 1.575] * radius). Like the original, it is not closed (lid and body do not meet,
    spout and handle pass into the body). `body` includes the rim and the bottom.
    """
    r = _check_pos("radius", radius)
    n = _check_count("segments", segments, 1)
    verts, patches = _teapot_data()
    verts = verts * (r / _teapot.BODY_RADIUS)
    want = []
    for part, on in (("body", body), ("handle", handle), ("spout", spout), ("lid", lid)):
        if on:
            want.extend(_teapot.PARTS[part])
            if part == "body":
                want.extend(_teapot.PARTS["bottom"])
    if not want:
        raise ValueError("teapot needs at least one of body, handle, spout, lid")
    pieces = []
    for k in sorted(want):
        P, N = _bezier_patch(verts[patches[k]], n)
        # Newell's patches run clockwise seen from outside: outward is dP/dv x dP/du
        pieces.append(_grid_soup(P, -N, flip=True))
    return _build(pieces)


_BUILDERS = {
    "box": box, "sphere": sphere, "geosphere": geosphere, "cylinder": cylinder,
    "cone": cone, "tube": tube, "torus": torus, "teapot": teapot,
}


# --------------------------------------------------------------------------------------------
# small checks for the generic builders (ValueError naming the parameter)
# --------------------------------------------------------------------------------------------
def _check_pos(name: str, v) -> float:
    x = float(v)
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return x


def _check_nonneg(name: str, v) -> float:
    x = float(v)
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    return x


def _check_count(name: str, v, lo: int) -> int:
    if isinstance(v, bool) or float(v) != int(v):
        raise ValueError(f"{name} must be a whole number >= {lo}, got {v!r}")
    n = int(v)
    if n < lo:
        raise ValueError(f"{name} must be a whole number >= {lo}, got {v!r}")
    return n
