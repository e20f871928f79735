"""
Matrix algebra of the notes, in column-vector form. L1: numpy only.

Every function returns a (4, 4) float64 matrix ``M`` that maps column vectors,
``p' = M @ p``, so the instance transform of the notes reads as written:
``M = translate(d) @ rotate_euler("XYZ", u) @ scale(s)``.
USD's ``Gf.Matrix4d`` is the transpose (row vectors); cross that line only
through ``hierusd.usd.gf``.
"""
from __future__ import annotations

import math

import numpy as np

from .._types import Matrix

_EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def _vec3(value, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape == ():
        v = np.full(3, float(v))
    if v.shape != (3,):
        raise ValueError(f"{name} must be (3,), got {v.shape}")
    return v


def identity() -> Matrix:
    """The (4, 4) identity."""
    return np.eye(4)


def translate(d) -> Matrix:
    """
    Translation ``T(d)``.

    Parameters
    ----------
    d : (3,) float
      Offset in stage units.
    """
    m = np.eye(4)
    m[:3, 3] = _vec3(d, "d")
    return m


def scale(s) -> Matrix:
    """
    Scale ``S(s)``; a scalar scales uniformly.

    Parameters
    ----------
    s : (3,) float or float
      Scale factors along x, y, z.
    """
    m = np.eye(4)
    m[[0, 1, 2], [0, 1, 2]] = _vec3(s, "s")
    return m


def _rot(axis: int, degrees: float) -> Matrix:
    a = math.radians(float(degrees))
    c, s = math.cos(a), math.sin(a)
    # exact values at multiples of 90 degrees keep tables round-tripping cleanly
    q = float(degrees) / 90.0
    if q == int(q):
        c, s = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)][int(q) % 4]
    m = np.eye(4)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[i, i] = c
    m[i, j] = -s
    m[j, i] = s
    m[j, j] = c
    return m


def rotate_x(degrees: float) -> Matrix:
    """Right-handed rotation about +X by `degrees`."""
    return _rot(0, degrees)


def rotate_y(degrees: float) -> Matrix:
    """Right-handed rotation about +Y by `degrees`."""
    return _rot(1, degrees)


def rotate_z(degrees: float) -> Matrix:
    """Right-handed rotation about +Z by `degrees` (+X goes to +Y at 90)."""
    return _rot(2, degrees)


def rotate_axis(axis, degrees: float) -> Matrix:
    """
    Right-handed rotation about an arbitrary `axis` (Rodrigues).

    Parameters
    ----------
    axis : (3,) float
      Rotation axis; need not be unit length, must not be zero.
    degrees : float
      Angle.
    """
    a = _vec3(axis, "axis")
    n = np.linalg.norm(a)
    if not n > 0:
        raise ValueError("axis must not be zero")
    x, y, z = a / n
    t = math.radians(float(degrees))
    c, s, C = math.cos(t), math.sin(t), 1.0 - math.cos(t)
    m = np.eye(4)
    m[:3, :3] = [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ]
    return m


def rotate_euler(order: str, xyz) -> Matrix:
    """
    USD's ``rotateABC`` op as a column-form matrix.

    The value is always packed (x, y, z); the letters of `order` say which axis
    is applied first. ``rotate_euler("XYZ", (x, y, z)) == Rz(z) @ Ry(y) @ Rx(x)``.

    Parameters
    ----------
    order : str
      One of XYZ, XZY, YXZ, YZX, ZXY, ZYX.
    xyz : (3,) float
      Angles in degrees about x, y and z.
    """
    order = order.upper()
    if order not in _EULER_ORDERS:
        raise ValueError(f"order must be one of {', '.join(_EULER_ORDERS)}, got {order!r}")
    ang = _vec3(xyz, "xyz")
    m = np.eye(4)
    for letter in order:  # first letter is applied first, i.e. is rightmost
        k = "XYZ".index(letter)
        m = _rot(k, ang[k]) @ m
    return m


def trs(d=(0, 0, 0), u=(0, 0, 0), s=(1, 1, 1), order: str = "XYZ") -> Matrix:
    """
    The instance transform of the notes, ``M = T(d) @ R(u) @ S(s)``.

    Parameters
    ----------
    d : (3,) float
      Translation.
    u : (3,) float
      Euler angles in degrees about x, y, z, applied in `order`.
    s : (3,) float
      Scale.
    order : str
      Euler order, default "XYZ" (USD ``rotateXYZ``).
    """
    return translate(d) @ rotate_euler(order, u) @ scale(s)


def euler_from_rotation(r: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """
    Angles (x, y, z) in degrees with ``rotate_euler(order, angles) == r``.

    Parameters
    ----------
    r : (3, 3) or (4, 4) float
      A proper rotation.
    order : str
      Euler order.
    """
    r = np.asarray(r, dtype=np.float64)[:3, :3]
    order = order.upper()
    if order not in _EULER_ORDERS:
        raise ValueError(f"order must be one of {', '.join(_EULER_ORDERS)}, got {order!r}")
    # R = R_c R_b R_a with a = order[0] first. Solve the generic Tait-Bryan case.
    a, b, c = ("XYZ".index(ch) for ch in order)
    # parity of the permutation (a, b, c)
    sign = 1.0 if (b - a) % 3 == 1 else -1.0
    # for R = Rc Rb Ra, element [c, a] is -sign * sin(b)
    sb = -sign * r[c, a]
    sb = max(-1.0, min(1.0, sb))
    angles = np.zeros(3)
    tb = math.asin(sb)
    if abs(sb) < 1.0 - 1e-12:
        ta = math.atan2(sign * r[c, b], r[c, c])
        tc = math.atan2(sign * r[b, a], r[a, a])
    else:  # gimbal lock: put everything into the first angle
        tc = 0.0
        ta = math.atan2(-sign * r[b, c], r[b, b])
    angles[a], angles[b], angles[c] = ta, tb, tc
    return np.degrees(angles)


def decompose_trs(m: np.ndarray, order: str = "XYZ", tol: float = 1e-9):
    """
    Split `m` into translation, Euler angles and scale with ``trs(d, u, s, order) == m``.

    Negative determinants are expressed as a negative x scale.

    Parameters
    ----------
    m : (4, 4) float
      Column-form affine matrix.
    order : str
      Euler order of the result.
    tol : float
      Relative tolerance for shear / projective parts.

    Returns
    -------
    d, u, s : (3,) float each

    Raises
    ------
    ValueError
      If `m` has shear, a projective row, or a zero scale: T·R·S cannot express it.
    """
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"m must be (4, 4), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("matrix has non-finite entries")
    if np.abs(m[3, :3]).max() > tol or abs(m[3, 3] - 1.0) > tol:
        raise ValueError("matrix is projective (bottom row is not 0 0 0 1)")
    d = m[:3, 3].copy()
    a = m[:3, :3]
    s = np.linalg.norm(a, axis=0)
    if np.any(s <= tol * max(1.0, s.max())):
        raise ValueError("matrix has a zero scale")
    r = a / s
    if np.linalg.det(r) < 0:
        s[0] = -s[0]
        r[:, 0] = -r[:, 0]
    err = np.abs(r.T @ r - np.eye(3)).max()
    if err > max(tol, 1e-9) * 10:
        raise ValueError(f"matrix has shear (columns not orthogonal, error {err:.3g}): T·R·S cannot express it")
    u = euler_from_rotation(r, order)
    return d, u, s
