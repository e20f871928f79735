"""
Lights, the shading model and the shading pass of the rasteriser. L2.

Lambert shading in linear colour: ``rgb = albedo * (ambient + sum_i I_i max(0, n . l_i))``.
Light directions are given in camera space (so the default rig follows the camera on a
turntable, whatever the stage's up axis) and turned into world space once per frame.

The shading pass of a tile (`shade_tile`) runs after its visibility pass
(:func:`hierusd.raster.kernels.depth_tile`) and reads only what that left per pixel: the piece
that won it (``tid``), two barycentrics (``ob0``, ``ob1``; the third is ``1 - ob0 - ob1``), whether
it faces away (``bk``) and its distance to the nearest edge (``ed``, wireframe only). Per pixel it
interpolates the surface attributes (normal, albedo, opacity), shades them (`lambert`), overlays
the wireframe and composites over the background. Another shading model is another pass with
the same parameters (plus its own), built into kernels of its own by
:func:`hierusd.raster.kernels.tile_kernels`, so that frames that do not use it never compile it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .framebuffer import clear_row


@dataclass(frozen=True)
class Lights:
    """
    The light rig: a headlight plus a key light, directional, in camera space.

    Attributes
    ----------
    ambient : float
      Constant term.
    headlight : float
      Intensity of the light shining from the camera along its view direction.
    key : float
      Intensity of the key light.
    key_direction : (3,) float
      Direction towards the key light in camera space (+Y up, -Z forward);
      default upper right, in front of the subject.
    """

    ambient: float = 0.12
    headlight: float = 0.70
    key: float = 0.45
    key_direction: tuple = (0.6, 0.8, 0.45)

    def __post_init__(self):
        d = np.asarray(self.key_direction, dtype=np.float64)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
            raise ValueError(f"key_direction must be a non-zero (3,), got {self.key_direction!r}")
        object.__setattr__(self, "key_direction", tuple(float(x) for x in d))
        for name in ("ambient", "headlight", "key"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
            object.__setattr__(self, name, float(v) + 0.0)  # -0.0 -> 0.0 (see `lambert`)

    def world(self, camera_to_world: np.ndarray):
        """
        Light directions (towards the lights) and intensities in world space.

        Returns
        -------
        dirs : (2, 3) float64
        intensity : (2,) float64
        """
        R = np.asarray(camera_to_world, dtype=np.float64)[:3, :3]
        dirs = []
        for d in ((0.0, 0.0, 1.0), self.key_direction):
            w = R @ np.asarray(d, dtype=np.float64)
            dirs.append(w / np.linalg.norm(w))
        return np.array(dirs), np.array([self.headlight, self.key], dtype=np.float64)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def lambert(nx, ny, nz, ar, ag, ab, l0x, l0y, l0z, i0, l1x, l1y, l1z, i1, ambient):
    """
    Shade albedo (ar, ag, ab) with unit normal n under the rig's two lights (`Lights.world`:
    direction l, intensity i); returns (r, g, b).

    Scalars only and no branch (a light behind the surface adds ``i * 0.0``, which leaves
    the sum as it is: the intensities are finite and >= 0, the ambient term not -0.0), so
    the shading loop inlines it, which a loop over the lights with a branch per light
    prevented.
    """
    d = nx * l0x + ny * l0y + nz * l0z
    s = ambient + i0 * (d if d > 0.0 else 0.0)
    d = nx * l1x + ny * l1y + nz * l1z
    s += i1 * (d if d > 0.0 else 0.0)
    return ar * s, ag * s, ab * s


#: ``look[7]`` of the plain pass: usdview's camera light (`lighting.Lighting.camera_light`)
CAM_ON, CAM_EYE, CAM_BACK, CAM_SPECULAR, CAM_SHININESS, CAM_AMBIENT = 0, 1, 4, 7, 8, 9
CAM_LEN = 10


# the frame's ray constants (`materialpass.ray_constants`): origin and direction of the ray through sample (x, y)
# are O0 + x Ox + y Oy and D0 + x Dx + y Dy, in world space (rows of a (6, 3) array)
@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def ray(rays, x, y):
    """Origin and direction (not unit) of the world ray through sample position (x, y)."""
    ox = rays[0, 0] + x * rays[1, 0] + y * rays[2, 0]
    oy = rays[0, 1] + x * rays[1, 1] + y * rays[2, 1]
    oz = rays[0, 2] + x * rays[1, 2] + y * rays[2, 2]
    dx = rays[3, 0] + x * rays[4, 0] + y * rays[5, 0]
    dy = rays[3, 1] + x * rays[4, 1] + y * rays[5, 1]
    dz = rays[3, 2] + x * rays[4, 2] + y * rays[5, 2]
    return ox, oy, oz, dx, dy, dz


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def camera_light(nx, ny, nz, ar, ag, ab, x, y, depth, camlight, rays):
    """
    Storm's simple lighting of albedo (ar, ag, ab) under usdview's camera light (a point light at the eye,
    no falloff; ambient, default material specular and shininess from `camlight`): the point from the
    sample's ray (`rays`, as `materialpass.ray_constants`) at view depth `depth`, h = normalize(l + the
    camera's backward axis) (a directional viewer).
    """
    ox, oy, oz, dx, dy, dz = ray(rays, x, y)
    bx = camlight[CAM_BACK]
    by = camlight[CAM_BACK + 1]
    bz = camlight[CAM_BACK + 2]
    den = -(dx * bx + dy * by + dz * bz)  # the ray's step along the view direction
    t = depth / den if den > 0.0 else 0.0
    lx = camlight[CAM_EYE] - (ox + t * dx)
    ly = camlight[CAM_EYE + 1] - (oy + t * dy)
    lz = camlight[CAM_EYE + 2] - (oz + t * dz)
    lx, ly, lz = _unit(lx, ly, lz)
    d = nx * lx + ny * ly + nz * lz
    d = d if d > 0.0 else 0.0
    hx, hy, hz = _unit(lx + bx, ly + by, lz + bz)
    h = nx * hx + ny * hy + nz * hz
    s = camlight[CAM_SPECULAR] * (h if h > 0.0 else 0.0) ** camlight[CAM_SHININESS]
    amb = camlight[CAM_AMBIENT]
    return amb + d * ar + s, amb + d * ag + s, amb + d * ab + s


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _mat3(nmat, i, x, y, z):
    """Row-major 3x3 matrix `nmat[i]` times (x, y, z)."""
    return (nmat[i, 0, 0] * x + nmat[i, 0, 1] * y + nmat[i, 0, 2] * z,
            nmat[i, 1, 0] * x + nmat[i, 1, 1] * y + nmat[i, 1, 2] * z,
            nmat[i, 2, 0] * x + nmat[i, 2, 1] * y + nmat[i, 2, 2] * z)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def _unit(x, y, z):
    """(x, y, z) scaled to length 1 (unchanged when zero)."""
    ln = math.sqrt(x * x + y * y + z * z)
    if ln > 0.0:
        rl = 1.0 / ln
        return x * rl, y * rl, z * rl
    return x, y, z


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True)
def triangle_shading(t, i, points, tris, normals, nmat, inst_colors, inst_base, color, has_n, has_ic, left_handed):
    """
    What shading needs of triangle `t` of the chunk's instance `i` (both uint64), once per triangle.

    Returns
    -------
    a, b, c : uint64
      Its corners (rows of the batch's per-vertex arrays).
    n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z : float
      World normals at the corners (`has_n`: authored normals, smooth shading), else zeros.
    fx, fy, fz : float
      Its unit world face normal (without `has_n`), else zeros.
    ar, ag, ab : float
      Its albedo when that is constant over the triangle: the instance's colour (`has_ic`) or
      the batch's `color` (per-vertex colours are interpolated per pixel instead).
    """
    a = np.uint64(tris[t, 0])
    b = np.uint64(tris[t, 1])
    c = np.uint64(tris[t, 2])
    n0x = n0y = n0z = n1x = n1y = n1z = n2x = n2y = n2z = 0.0
    fx = fy = fz = 0.0
    if has_n:
        n0x, n0y, n0z = _mat3(nmat, i, np.float64(normals[a, 0]), np.float64(normals[a, 1]), np.float64(normals[a, 2]))
        n1x, n1y, n1z = _mat3(nmat, i, np.float64(normals[b, 0]), np.float64(normals[b, 1]), np.float64(normals[b, 2]))
        n2x, n2y, n2z = _mat3(nmat, i, np.float64(normals[c, 0]), np.float64(normals[c, 1]), np.float64(normals[c, 2]))
    else:
        ux = np.float64(points[b, 0]) - points[a, 0]
        uy = np.float64(points[b, 1]) - points[a, 1]
        uz = np.float64(points[b, 2]) - points[a, 2]
        vx = np.float64(points[c, 0]) - points[a, 0]
        vy = np.float64(points[c, 1]) - points[a, 1]
        vz = np.float64(points[c, 2]) - points[a, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        if left_handed:
            nx, ny, nz = -nx, -ny, -nz
        wx, wy, wz = _mat3(nmat, i, nx, ny, nz)
        fx, fy, fz = _unit(wx, wy, wz)
    if has_ic:
        ar = np.float64(inst_colors[np.uint64(inst_base) + i, 0])
        ag = np.float64(inst_colors[np.uint64(inst_base) + i, 1])
        ab = np.float64(inst_colors[np.uint64(inst_base) + i, 2])
    else:
        ar = np.float64(color[0])
        ag = np.float64(color[1])
        ab = np.float64(color[2])
    return a, b, c, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z, fx, fy, fz, ar, ag, ab


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def keep(t, i, w0, w1, px, py, scene, extra):
    """
    Whether the fragment of triangle `t` of the chunk's instance `i` (uint64) at pixel (px, py), with
    barycentrics ``(w0, w1, 1 - w0 - w1)`` of the triangle's corners, may win the depth test (it is
    nearer than what the pixel holds). Always, for this shading model; a pass with cut-outs
    (opacityThreshold) rejects fragments here (``kernels.tile_kernels(..., keep=...)``).
    """
    return True


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def shade_setup(pd, k, t, i, scene, extra):
    """
    Row `k` of the shading pass's table of a tile's pieces, for triangle `t` of the chunk's
    instance `i` (all uint64): what shading needs of it, once per piece (columns: instance, corners
    a b c, albedo, world normals at the corners or the face normal; see `triangle_shading`). The
    visibility pass calls it as it visits the piece (its triangle is in cache then), where a tile
    has fewer pieces than pixels; `shade_tile` reads the table instead of looking the triangle up
    once per run of pixels (a mispredicted branch and a chain of dependent loads per run).
    """
    points, tris, normals, colors, opacity, inst_colors, color = scene[2], scene[3], scene[4], scene[5], scene[6], \
        scene[7], scene[9]
    nmat, left_handed, smooth, inst_base = scene[10], scene[13], scene[14], scene[15]
    has_n = normals.shape[0] > 0 and smooth
    has_ic = inst_colors.shape[0] > 0
    a, b, c, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z, fx, fy, fz, ar, ag, ab = triangle_shading(
        t, i, points, tris, normals, nmat, inst_colors, inst_base, color, has_n, has_ic, left_handed)
    pd[k, 0] = i
    if colors.shape[0] > 0 or opacity.shape[0] > 0:  # (what `shade_tile` reads of the row)
        pd[k, 1] = a
        pd[k, 2] = b
        pd[k, 3] = c
    if has_ic:
        pd[k, 4] = ar
        pd[k, 5] = ag
        pd[k, 6] = ab
    if has_n:
        pd[k, 7] = n0x
        pd[k, 8] = n0y
        pd[k, 9] = n0z
        pd[k, 10] = n1x
        pd[k, 11] = n1y
        pd[k, 12] = n1z
        pd[k, 13] = n2x
        pd[k, 14] = n2y
        pd[k, 15] = n2z
    else:
        pd[k, 7] = fx
        pd[k, 8] = fy
        pd[k, 9] = fz


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, forceinline=True, _nrt=False)
def shade_tile(s, e, X0, Y0, X1, Y1, tile, fresh, items, slots, tid, ob0, ob1, bk, ed, pd, scene, look, fb, extra):
    """
    The shading pass of one tile: every pixel of ``[X0, X1] x [Y0, Y1]`` that a piece of
    ``items[s:e]`` won (``tid >= 0``) gets its colour, alpha, normal and ids; when `fresh` (the
    tile holds another frame's values) every other pixel gets the clear values.

    Parameters
    ----------
    s, e : int
      The tile's pieces are ``items[s:e]``; ``tid[loc]`` is a piece's index ``it - s``.
    tid, ob0, ob1, bk, ed : (tile * tile,) arrays
      The visibility pass's result per pixel (``loc = (py - Y0) * tile + (px - X0)``).
    scene, look, fb, extra : tuple
      As :func:`hierusd.raster.kernels.raster_tiles` (`fb`'s depth only to clear; `extra` is empty
      for this pass: a pass of another shading model gets its own values through it).
    """
    (vs, vc, points, tris, normals, colors, opacity, inst_colors, inst_ids, color, nmat, flips, double_sided,
     left_handed, smooth, inst_base, prim_id, near, far) = scene
    light_dirs, light_int, ambient, background, wire, wire_width, wire_color = look[0], look[1], look[2], look[3], \
        look[4], look[5], look[6]
    camlight, rays = look[7], look[8]
    cam_on = camlight[0] != 0.0
    zbuf, rgba, nrm, pid, iid, pending = fb
    has_n = normals.shape[0] > 0 and smooth
    has_c = colors.shape[0] > 0
    has_o = opacity.shape[0] > 0
    has_ic = inst_colors.shape[0] > 0
    has_ids = inst_ids.shape[0] > 0
    want_n = nrm.shape[0] > 0
    hw = 0.5 * wire_width
    # the two lights of the rig (`Lights.world`), read once
    l0x = light_dirs[0, 0]
    l0y = light_dirs[0, 1]
    l0z = light_dirs[0, 2]
    l1x = light_dirs[1, 0]
    l1y = light_dirs[1, 1]
    l1z = light_dirs[1, 2]
    i0 = light_int[0]
    i1 = light_int[1]
    eager = pd.shape[0] > 0
    # shade the pixels this chunk won: the triangle of a pixel from `pd` (an `eager` tile), else
    # looked up once per run (neighbouring pixels mostly share a triangle)
    last = -1
    i = np.uint64(0)
    a = np.uint64(0)
    b = np.uint64(0)
    c = np.uint64(0)
    # per triangle: world normals at its corners, or its unit face normal; its albedo when constant
    n0x = n0y = n0z = n1x = n1y = n1z = n2x = n2y = n2z = 0.0
    fx = fy = fz = 0.0
    ar = ag = ab = 0.0
    if not has_ic and not has_c:
        ar = color[0]
        ag = color[1]
        ab = color[2]
    for py in range(Y0, Y1 + 1):
        pyu = np.uint64(py)
        for px in range(X0, X1 + 1):
            loc = np.uint64((py - Y0) * tile + (px - X0))
            pxu = np.uint64(px)
            item = tid[loc]
            if item < 0:
                if fresh:
                    clear_row(py, px, px + 1, zbuf, rgba, nrm, pid, iid, background)
                continue
            if eager:
                ku = np.uint64(item)
                i = np.uint64(pd[ku, 0])
                if has_c or has_o:
                    a = np.uint64(pd[ku, 1])
                    b = np.uint64(pd[ku, 2])
                    c = np.uint64(pd[ku, 3])
                if has_n:
                    n0x = pd[ku, 7]
                    n0y = pd[ku, 8]
                    n0z = pd[ku, 9]
                    n1x = pd[ku, 10]
                    n1y = pd[ku, 11]
                    n1z = pd[ku, 12]
                    n2x = pd[ku, 13]
                    n2y = pd[ku, 14]
                    n2z = pd[ku, 15]
                else:
                    fx = pd[ku, 7]
                    fy = pd[ku, 8]
                    fz = pd[ku, 9]
                if has_ic:
                    ar = pd[ku, 4]
                    ag = pd[ku, 5]
                    ab = pd[ku, 6]
            elif items[np.uint64(s + item)] >> 1 != last:
                last = items[np.uint64(s + item)] >> 1
                lu = np.uint64(last)
                i = np.uint64(slots[lu, 5])
                a, b, c, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z, fx, fy, fz, tr, tg, tb = triangle_shading(
                    np.uint64(slots[lu, 0]), i, points, tris, normals, nmat, inst_colors, inst_base, color, has_n,
                    has_ic, left_handed)
                if has_ic or not has_c:
                    ar = tr
                    ag = tg
                    ab = tb
            w0 = ob0[loc]
            w1 = ob1[loc]
            w2 = 1.0 - w0 - w1
            if has_n:
                wx, wy, wz = _unit(w0 * n0x + w1 * n1x + w2 * n2x, w0 * n0y + w1 * n1y + w2 * n2y,
                                   w0 * n0z + w1 * n1z + w2 * n2z)
            else:
                wx = fx
                wy = fy
                wz = fz
            if bk[loc]:
                wx, wy, wz = -wx, -wy, -wz
            if has_c and not has_ic:
                ar = w0 * colors[a, 0] + w1 * colors[b, 0] + w2 * colors[c, 0]
                ag = w0 * colors[a, 1] + w1 * colors[b, 1] + w2 * colors[c, 1]
                ab = w0 * colors[a, 2] + w1 * colors[b, 2] + w2 * colors[c, 2]
            op = 1.0
            if has_o:
                op = w0 * opacity[a] + w1 * opacity[b] + w2 * opacity[c]
                op = 0.0 if 0.0 > op else op  # (numba's max(op, 0.0), then min(op, 1.0))
                op = 1.0 if 1.0 < op else op
            if cam_on:
                r, g, bl = camera_light(wx, wy, wz, ar, ag, ab, px + 0.5, py + 0.5, np.float64(zbuf[pyu, pxu]),
                                        camlight, rays)
            else:
                r, g, bl = lambert(wx, wy, wz, ar, ag, ab, l0x, l0y, l0z, i0, l1x, l1y, l1z, i1, ambient)
            if wire and ed[loc] < hw:
                r = wire_color[0]
                g = wire_color[1]
                bl = wire_color[2]
            ba = background[3]
            alpha = op + ba * (1.0 - op)
            if op >= 1.0:
                pass  # opaque: the surface colour as shaded
            elif alpha > 0.0:
                kb = ba * (1.0 - op)
                r = (r * op + background[0] * kb) / alpha
                g = (g * op + background[1] * kb) / alpha
                bl = (bl * op + background[2] * kb) / alpha
            else:
                r = 0.0
                g = 0.0
                bl = 0.0
            rgba[pyu, pxu, 0] = r
            rgba[pyu, pxu, 1] = g
            rgba[pyu, pxu, 2] = bl
            rgba[pyu, pxu, 3] = alpha
            if want_n:
                nrm[pyu, pxu, 0] = wx
                nrm[pyu, pxu, 1] = wy
                nrm[pyu, pxu, 2] = wz
            if has_ids:
                gi = np.uint64(inst_base) + i
                pid[pyu, pxu] = inst_ids[gi, 0]
                iid[pyu, pxu] = inst_ids[gi, 1]
            else:
                pid[pyu, pxu] = prim_id
                iid[pyu, pxu] = inst_base + np.int64(i)
