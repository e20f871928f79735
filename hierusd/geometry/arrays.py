"""
Arrays of clones (3ds Max's Array tool): linear and radial placements. L1: numpy only.

Every clone ``i`` (0-based) gets the column-form matrix

``M_i = T(p_i) @ A_i @ Rinc_i @ R(u) @ S(s * f**i)``

* ``T(p_i)`` moves it to its place: ``origin + i * step * axis`` (linear) or
  ``center + A_i @ (radius * e)`` on the circle (radial; ``e`` is the fixed
  reference direction of :func:`reference_direction`).
* ``A_i`` is the radial sweep ``rotate(axis, theta_i)`` (identity for linear arrays,
  and for radial arrays with ``orient=False``): a radial array turns its clones so
  that they all face the centre the same way.
* ``Rinc_i = rotateXYZ(i * rotate)``: the optional per-clone rotation, about the
  clone's own origin, in the parent frame.
* ``R(u)`` and ``S(s)``: the object's own base rotation (``rotateXYZ``) and scale;
  ``f`` is the optional per-clone scale factor (multiplicative, > 0).

Because ``A_i @ Rinc_i @ R(u)`` is a rotation and the scales are diagonal, every
clone is exactly a ``T·R·S`` table row (no shear), whatever the options.

Incremental versus totals
-------------------------
``totals=False`` (incremental, the default): `distance`, `rotate` and `scale` are
the step from one clone to the next; clone ``i`` gets ``i`` steps
(``i * distance``, ``i * rotate``, ``scale ** i``).

``totals=True``: the same values are what the *last* clone gets; the steps are the
totals divided over ``count - 1`` intervals (``distance / (count-1)``,
``rotate / (count-1)``, ``scale ** (1/(count-1))``), so the first clone sits at the
start and the last one exactly at the total. With one clone a total is never reached.

The radial sweep `angle` is always a total. A full turn (``angle`` a non-zero
multiple of 360) is closed: the step is ``angle / count``, and no clone lands on
top of the first at 360°. Any other sweep is an open arc from 0 to `angle`
inclusive: the step is ``angle / (count - 1)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._types import Matrices, read_only

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _vec3(value, name: str) -> np.ndarray:
    v = np.asanyarray(value, dtype=np.float64)
    if v.shape == ():
        v = np.full(3, float(v))
    if v.shape != (3,):
        raise ValueError(f"{name} must be (3,), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    return v


def axis_vector(axis) -> np.ndarray:
    """
    A unit axis from ``"X"``/``"Y"``/``"Z"`` (optionally signed, ``"-Z"``) or a 3-vector.

    Parameters
    ----------
    axis : str or (3,) float
      Axis name or direction; must not be zero.

    Returns
    -------
    axis : (3,) float
      Unit length.
    """
    if isinstance(axis, str):
        name = axis.strip().upper()
        sign = 1.0
        if name[:1] in "+-" and len(name) > 1:
            sign = -1.0 if name[0] == "-" else 1.0
            name = name[1:]
        if name not in _AXES:
            raise ValueError(f"axis must be X, Y, Z or a 3-vector, got {axis!r}")
        return sign * np.array(_AXES[name])
    a = _vec3(axis, "axis")
    n = float(np.linalg.norm(a))
    if not n > 0:
        raise ValueError("axis must not be zero")
    return a / n


def reference_direction(axis) -> np.ndarray:
    """
    The direction of the first clone of a radial array about `axis`.

    +X for axes along Y or Z, +Y for an axis along X; in general the
    projection of the world axis least aligned with `axis` onto its normal plane.

    Parameters
    ----------
    axis : str or (3,) float

    Returns
    -------
    e : (3,) float
      Unit vector perpendicular to `axis`.
    """
    a = axis_vector(axis)
    k = 0 if abs(a[0]) < 0.9 else 1
    e = np.zeros(3)
    e[k] = 1.0
    e = e - a * float(a @ e)
    return e / np.linalg.norm(e)


def _cos_sin(deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos/sin of degrees, exact at multiples of 90 (keeps tables round-tripping cleanly)."""
    rad = np.radians(deg)
    c, s = np.cos(rad), np.sin(rad)
    q = deg / 90.0
    exact = q == np.round(q)
    if np.any(exact):
        k = np.mod(np.round(q[exact]).astype(np.int64), 4)
        c[exact] = np.array([1.0, 0.0, -1.0, 0.0])[k]
        s[exact] = np.array([0.0, 1.0, 0.0, -1.0])[k]
    return c, s


def euler_xyz_matrices(angles) -> np.ndarray:
    """
    ``rotateXYZ`` of each row of `angles`: ``Rz(z) @ Ry(y) @ Rx(x)``.

    Parameters
    ----------
    angles : (n, 3) float
      Degrees about x, y, z.

    Returns
    -------
    r : (n, 3, 3) float
    """
    ang = np.asanyarray(angles, dtype=np.float64).reshape(-1, 3)
    cx, sx = _cos_sin(ang[:, 0])
    cy, sy = _cos_sin(ang[:, 1])
    cz, sz = _cos_sin(ang[:, 2])
    r = np.empty((len(ang), 3, 3))
    r[:, 0, 0] = cy * cz
    r[:, 0, 1] = sx * sy * cz - cx * sz
    r[:, 0, 2] = cx * sy * cz + sx * sz
    r[:, 1, 0] = cy * sz
    r[:, 1, 1] = sx * sy * sz + cx * cz
    r[:, 1, 2] = cx * sy * sz - sx * cz
    r[:, 2, 0] = -sy
    r[:, 2, 1] = sx * cy
    r[:, 2, 2] = cx * cy
    return r


def euler_xyz_from_matrices(r) -> np.ndarray:
    """
    Angles (x, y, z) in degrees with ``euler_xyz_matrices(angles) == r``, row by row.

    Uses ``atan2`` throughout (well conditioned near gimbal lock); at the lock
    (|y| = 90) the z angle is 0 and x takes the whole remaining rotation.

    Parameters
    ----------
    r : (n, 3, 3) float
      Proper rotations.

    Returns
    -------
    angles : (n, 3) float
    """
    r = np.asanyarray(r, dtype=np.float64).reshape(-1, 3, 3)
    cy = np.hypot(r[:, 0, 0], r[:, 1, 0])
    y = np.arctan2(-r[:, 2, 0], cy)
    x = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    z = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    lock = cy < 1e-12
    if np.any(lock):
        x[lock] = np.arctan2(-r[lock, 1, 2], r[lock, 1, 1])
        z[lock] = 0.0
    return np.degrees(np.stack([x, y, z], axis=1))


def quaternion_matrices(q) -> np.ndarray:
    """
    Rotation matrices of unit quaternions (w, x, y, z).

    Parameters
    ----------
    q : (n, 4) float
      Real part first; normalised here.

    Returns
    -------
    r : (n, 3, 3) float
      Column form.
    """
    q = np.asanyarray(q, dtype=np.float64).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    r = np.stack([1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
                  2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
                  2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)], axis=-1)
    return r.reshape(-1, 3, 3)


def _is_zero(v) -> bool:
    return isinstance(v, float) and v == 0.0


def _dot(*pairs):
    """sum of sign * a * b over (sign, a, b), skipping terms with a scalar zero factor."""
    acc = 0.0
    for sign, a, b in pairs:
        if _is_zero(a) or _is_zero(b):
            continue
        t = a * b
        acc = (acc + t if sign > 0 else acc - t) if not _is_zero(acc) else (t if sign > 0 else -t)
    return acc


def _qmul4(a, b):
    """Hamilton products a ⊗ b of quaternions held as 4 components (w, x, y, z): (n,) arrays or floats."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (_dot((1, aw, bw), (-1, ax, bx), (-1, ay, by), (-1, az, bz)),
            _dot((1, aw, bx), (1, ax, bw), (1, ay, bz), (-1, az, by)),
            _dot((1, aw, by), (-1, ax, bz), (1, ay, bw), (1, az, bx)),
            _dot((1, aw, bz), (1, ax, by), (-1, ay, bx), (1, az, bw)))


def _euler_q4_cs(cx, sx, cy, sy, cz, sz):
    """rotateXYZ quaternion (w, x, y, z) from cos/sin of the half angles."""
    cycz, sysz, cysz, sycz = cy * cz, sy * sz, cy * sz, sy * cz
    return (cx * cycz + sx * sysz, sx * cycz - cx * sysz, cx * sycz + sx * cysz, cx * cysz - sx * sycz)


def _euler_q4(ax, ay, az):
    """rotateXYZ half-angle formula on (n,) arrays (or scalars) of degrees -> 4 components (w, x, y, z)."""
    hx, hy, hz = np.radians(ax) * 0.5, np.radians(ay) * 0.5, np.radians(az) * 0.5
    return _euler_q4_cs(np.cos(hx), np.sin(hx), np.cos(hy), np.sin(hy), np.cos(hz), np.sin(hz))


@dataclass(frozen=True)
class ArrayParts:
    """
    The clones of an array as T·R·S parts: ``M_i = T(positions[i]) @ R(orientations[i]) @ S(scales[i])``.

    Attributes
    ----------
    positions : (n, 3) float
    orientations : (n, 4) float
      Unit quaternions (w, x, y, z), real part first as in Gf, ``w >= 0``.
    scales : (n, 3) float
    """

    positions: np.ndarray
    orientations: np.ndarray
    scales: np.ndarray

    def __post_init__(self):
        n = len(self.positions)
        if self.positions.shape != (n, 3) or self.orientations.shape != (n, 4) or self.scales.shape != (n, 3):
            raise ValueError("ArrayParts: positions (n,3), orientations (n,4), scales (n,3) must agree")
        for a in (self.positions, self.orientations, self.scales):
            a.flags.writeable = False

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def rotations(self) -> np.ndarray:
        """(n, 3, 3) rotation matrices, column form."""
        return quaternion_matrices(self.orientations)

    def matrices(self) -> Matrices:
        """The (n, 4, 4) read-only column-form placement matrices."""
        n = len(self)
        m = np.zeros((n, 4, 4))
        m[:, :3, :3] = self.rotations * self.scales[:, None, :]
        m[:, :3, 3] = self.positions
        m[:, 3, 3] = 1.0
        return read_only(m)

    def euler_xyz(self) -> np.ndarray:
        """(n, 3) ``rotateXYZ`` angles in degrees of each clone's rotation."""
        return euler_xyz_from_matrices(self.rotations)

    def quaternions(self) -> np.ndarray:
        """(n, 4) unit quaternions (w, x, y, z) of each clone's rotation (same as `orientations`)."""
        return self.orientations


def _check_count(count) -> int:
    if isinstance(count, bool) or int(count) != count or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    return int(count)


_CHUNK = 1 << 15


class _Steps:
    """cos/sin of ``i * step`` degrees for a chunk of indices ``i0 .. i0+m-1``, by angle addition.

    The table for ``j * step`` (j < chunk) is computed once, exact at multiples of 90;
    each chunk then costs two products and a sum per element, and the first chunk
    (i0 = 0) is the table itself, so small arrays stay exact.
    """

    def __init__(self, step: float, size: int):
        self.step = step
        self.c, self.s = _cos_sin(np.arange(size, dtype=np.float64) * step)

    def at(self, i0: int, m: int):
        if i0 == 0:
            return self.c[:m], self.s[:m]
        c0, s0 = _cos_sin(np.array([i0 * self.step]))
        c0, s0 = float(c0[0]), float(s0[0])
        cl, sl = self.c[:m], self.s[:m]
        return c0 * cl - s0 * sl, s0 * cl + c0 * sl


def _generate(n: int, position, *, rotate, scale, totals: bool, u, s, sweep: tuple | None = None) -> ArrayParts:
    """
    Shared core of linear and radial arrays, in chunks that stay in cache.

    position(i0, m, j) -> (m, 3) positions of clones i0..i0+m-1 (j = arange(m) as float).
    sweep = (axis (3,), step degrees) turns clone i by ``i * step`` about axis (radial ``orient``).
    """
    rot = _vec3(rotate, "rotate")
    sc = _vec3(scale, "scale")
    if np.any(sc <= 0):
        raise ValueError(f"scale factors must be > 0, got {sc.tolist()}")
    bu = _vec3(u, "u")
    bs = _vec3(s, "s")
    if np.any(bs == 0):
        raise ValueError(f"s must not be zero, got {bs.tolist()}")
    if totals:
        k = max(n - 1, 1)
        rot = rot / k
        sc = sc ** (1.0 / k)
    size = min(n, _CHUNK)
    q_base = tuple(float(x) for x in _euler_q4(bu[0], bu[1], bu[2]))
    identity_base = q_base == (1.0, 0.0, 0.0, 0.0)
    inc = [_Steps(0.5 * float(r), size) if r else None for r in rot]  # half angles
    sw = _Steps(0.5 * sweep[1], size) if sweep is not None else None
    sw_axis = tuple(float(a) for a in sweep[0]) if sweep is not None else None
    grow = None if np.all(sc == 1.0) else sc[None, :] ** np.arange(size, dtype=np.float64)[:, None]
    pos = np.empty((n, 3))
    quat = np.empty((n, 4))
    scales = np.empty((n, 3))
    jf = np.arange(size, dtype=np.float64)
    for i0 in range(0, n, size):
        m = min(size, n - i0)
        pos[i0:i0 + m] = position(i0, m, jf[:m])
        q = q_base
        if any(t is not None for t in inc):
            cs = [t.at(i0, m) if t is not None else (1.0, 0.0) for t in inc]
            q = _euler_q4_cs(cs[0][0], cs[0][1], cs[1][0], cs[1][1], cs[2][0], cs[2][1])
            if not identity_base:
                q = _qmul4(q, q_base)
        if sw is not None:
            ch, sh = sw.at(i0, m)
            q = _qmul4((ch,) + tuple(sh * a if a else 0.0 for a in sw_axis), q)
        w, x, y, z = (np.broadcast_to(np.asarray(c, dtype=np.float64), (m,)) for c in q)
        k = np.where(w < 0, -1.0, 1.0) / np.sqrt(w * w + x * x + y * y + z * z)  # unit, w >= 0
        out = quat[i0:i0 + m]
        out[:, 0] = w * k
        out[:, 1] = x * k
        out[:, 2] = y * k
        out[:, 3] = z * k
        if grow is None:
            scales[i0:i0 + m] = bs
        else:
            scales[i0:i0 + m] = (bs * sc ** i0)[None, :] * grow[:m]
    return ArrayParts(pos, quat, scales)


def linear_parts(count: int, axis="X", distance: float = 1.0, *, totals: bool = False, origin=(0.0, 0.0, 0.0),
                 rotate=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0), u=(0.0, 0.0, 0.0),
                 s=(1.0, 1.0, 1.0)) -> ArrayParts:
    """
    Parts of a linear array; see :func:`linear_array` for the parameters.

    Returns
    -------
    parts : ArrayParts
    """
    n = _check_count(count)
    ax = axis_vector(axis)
    dist = float(distance)
    if not math.isfinite(dist):
        raise ValueError(f"distance must be finite, got {distance!r}")
    org = _vec3(origin, "origin")
    if totals:
        dist = dist / max(n - 1, 1)

    def position(i0, m, j):
        return org[None, :] + ((i0 + j) * dist)[:, None] * ax[None, :]

    return _generate(n, position, rotate=rotate, scale=scale, totals=totals, u=u, s=s)


def linear_array(count: int, axis="X", distance: float = 1.0, *, totals: bool = False, origin=(0.0, 0.0, 0.0),
                 rotate=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0), u=(0.0, 0.0, 0.0),
                 s=(1.0, 1.0, 1.0)) -> Matrices:
    """
    Place `count` clones in a row along `axis`.

    Parameters
    ----------
    count : int
      Number of clones, >= 1. The first sits at `origin`.
    axis : str or (3,) float
      Direction of the row: ``"X"``, ``"Y"``, ``"Z"`` (``"-X"`` ...) or a vector (normalised).
    distance : float
      Spacing between neighbours (incremental) or first-to-last length (`totals`), in stage units.
    totals : bool
      Read `distance`, `rotate` and `scale` as totals reached by the last clone
      instead of per-clone steps (see the module docstring).
    origin : (3,) float
      Position of the first clone.
    rotate : (3,) float
      Per-clone extra ``rotateXYZ`` in degrees (step or total), about each clone's own origin.
    scale : (3,) float
      Per-clone scale factor, > 0 (step: clone i gets ``scale**i``; total: the last gets ``scale``).
    u : (3,) float
      The object's own base ``rotateXYZ`` in degrees.
    s : (3,) float
      The object's own base scale (non-zero).

    Returns
    -------
    matrices : (count, 4, 4) float
      Read-only placement matrices, column-vector form.
    """
    return linear_parts(count, axis, distance, totals=totals, origin=origin, rotate=rotate, scale=scale,
                        u=u, s=s).matrices()


def radial_parts(count: int, axis="Y", radius: float = 1.0, *, angle: float = 360.0, center=(0.0, 0.0, 0.0),
                 orient: bool = True, totals: bool = False, rotate=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0),
                 u=(0.0, 0.0, 0.0), s=(1.0, 1.0, 1.0)) -> ArrayParts:
    """
    Parts of a radial array; see :func:`radial_array` for the parameters.

    Returns
    -------
    parts : ArrayParts
    """
    n = _check_count(count)
    ax = axis_vector(axis)
    rad = float(radius)
    ang = float(angle)
    if not (math.isfinite(rad) and math.isfinite(ang)):
        raise ValueError(f"radius and angle must be finite, got {radius!r}, {angle!r}")
    full = ang != 0 and (ang / 360.0) == round(ang / 360.0)
    step = ang / n if full else ang / max(n - 1, 1)
    e = reference_direction(ax) * rad
    f = np.cross(ax, e)  # rotate(axis, t) @ e = cos t e + sin t (axis x e), as e is normal to axis
    cen = _vec3(center, "center")
    steps = _Steps(step, min(n, _CHUNK))

    def position(i0, m, j):
        c, sn = steps.at(i0, m)
        return cen[None, :] + c[:, None] * e[None, :] + sn[:, None] * f[None, :]

    return _generate(n, position, rotate=rotate, scale=scale, totals=totals, u=u, s=s,
                     sweep=(ax, step) if orient else None)


def radial_array(count: int, axis="Y", radius: float = 1.0, *, angle: float = 360.0, center=(0.0, 0.0, 0.0),
                 orient: bool = True, totals: bool = False, rotate=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0),
                 u=(0.0, 0.0, 0.0), s=(1.0, 1.0, 1.0)) -> Matrices:
    """
    Place `count` clones evenly on a circle (or arc) around `axis`.

    Parameters
    ----------
    count : int
      Number of clones, >= 1.
    axis : str or (3,) float
      Axis of the circle through `center`; clones turn right-handed about it.
    radius : float
      Distance from the axis, in stage units. The first clone sits at
      ``center + radius * reference_direction(axis)`` (+X for a Y or Z axis).
    angle : float
      Total sweep in degrees. A non-zero multiple of 360 is a closed circle
      (step ``angle/count``, no clone at 360); otherwise an arc from 0 to `angle`
      inclusive (step ``angle/(count-1)``).
    center : (3,) float
      Centre of the circle.
    orient : bool
      Turn each clone by its sweep angle too (like rotating copies about a centre).
    totals, rotate, scale, u, s
      As in :func:`linear_array`.

    Returns
    -------
    matrices : (count, 4, 4) float
      Read-only placement matrices, column-vector form.
    """
    return radial_parts(count, axis, radius, angle=angle, center=center, orient=orient, totals=totals,
                        rotate=rotate, scale=scale, u=u, s=s).matrices()
