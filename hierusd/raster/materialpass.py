"""
The shading pass of batches with a UsdPreviewSurface material, and of every batch under lights
the simple pass does not draw (a dome, area lights). L2: numba.

It reads what the visibility pass left per pixel of a tile (the piece that won it, two
barycentrics, whether it faces away, its distance to the nearest edge) and writes colour, alpha,
normal, ids and the ``albedo`` and ``st`` AOVs. Its kernels are built apart from the plain
pass, so frames without materials never compile it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry.looks import C_KIND, I_NORMAL, K_CONST
from .brdf import SURF_LEN, S_DB, S_DG, S_DR, S_EB, S_EG, S_ER, S_OPACITY, preview_surface, simple_lighting
from .framebuffer import clear_row
from .surface import perturb_normal, plane_bary, ray, surface_at, triangle_setup

# per-frame parameters (`frame_params`)
F_UNLIT, F_LIGHT_SCALE, F_BRDF_DOME, F_SIMPLE_DOME, F_DOME_KD, F_DOME_KS, F_AMBIENT, F_ALBEDO_AMBIENT, \
    F_MAT_SPECULAR, F_SHININESS, F_BACK = range(11)
F_LEN = 14


def frame_params(fl) -> np.ndarray:
    """The scalars of a `lighting.FrameLights` as one array (the kernels' argument)."""
    p = np.zeros(F_LEN)
    p[F_UNLIT] = fl.unlit
    p[F_LIGHT_SCALE] = fl.light_scale
    p[F_BRDF_DOME] = fl.brdf_dome
    p[F_SIMPLE_DOME] = fl.simple_dome
    p[F_DOME_KD] = fl.dome_diffuse
    p[F_DOME_KS] = fl.dome_specular
    p[F_AMBIENT] = fl.ambient
    p[F_ALBEDO_AMBIENT] = fl.albedo_ambient
    p[F_MAT_SPECULAR] = fl.mat_specular
    p[F_SHININESS] = fl.shininess
    p[F_BACK:F_BACK + 3] = fl.backward
    return p


def ray_constants(view, proj, width: int, height: int) -> np.ndarray:
    """
    (6, 3): the world ray through raster sample (x, y) (pixel centres at + 0.5) is origin
    ``O0 + x Ox + y Oy``, direction ``D0 + x Dx + y Dy`` (rows O0 Ox Oy D0 Dx Dy).
    """
    inv = np.linalg.inv(np.asarray(proj, np.float64) @ np.asarray(view, np.float64))

    def at(x, y, z):
        h = inv @ np.array([2.0 * x / width - 1.0, 1.0 - 2.0 * y / height, z, 1.0])
        return h[:3] / h[3]

    def od(x, y):
        o = at(x, y, -1.0)
        return o, at(x, y, 0.0) - o

    o0, d0 = od(0.0, 0.0)
    o1, d1 = od(1.0, 0.0)
    o2, d2 = od(0.0, 1.0)
    return np.stack([o0, o1 - o0, o2 - o0, d0, d1 - d0, d2 - d0])


@njit(cache=True)
def _unit(x, y, z):
    ln = math.sqrt(x * x + y * y + z * z)
    if ln > 0.0:
        return x / ln, y / ln, z / ln
    return x, y, z


@njit(cache=True)
def shade_pixel(mat, varyings, st_slot, tri, a, b, c, w0, w1, w2, nx, ny, nz, x, y, rays,
                texels, half, levels, nlevels, tslots, lights, fp, sh, pf, rot, lut, surf, val):
    """
    Colour of one pixel of a material batch: (r, g, b, opacity, albedo r g b, s, t, world normal x y z).
    (x, y) is the sample position (pixel centre), n the interpolated world normal facing the viewer.
    """
    ox, oy, oz, dx, dy, dz = ray(rays, x, y)
    b0, b1, b2, px, py, pz = plane_bary(tri, ox, oy, oz, dx, dy, dz)
    rx = ray(rays, x + 1.0, y)
    ry = ray(rays, x, y + 1.0)
    c0x, c1x, c2x, _, _, _ = plane_bary(tri, rx[0], rx[1], rx[2], rx[3], rx[4], rx[5])
    c0y, c1y, c2y, _, _, _ = plane_bary(tri, ry[0], ry[1], ry[2], ry[3], ry[4], ry[5])
    tnx, tny, tnz, _thr = surface_at(mat, varyings, a, b, c, w0, w1, w2, c0x - b0, c1x - b1, c2x - b2,
                                     c0y - b0, c1y - b1, c2y - b2, texels, half, levels, nlevels, tslots, surf, val)
    if mat[I_NORMAL, C_KIND] != K_CONST:
        nx, ny, nz = perturb_normal(mat, varyings, tri, a, b, c, nx, ny, nz, tnx, tny, tnz)
    op = surf[S_OPACITY]
    s = t = 0.0
    if st_slot >= 0:
        s = w0 * varyings[st_slot, a, 0] + w1 * varyings[st_slot, b, 0] + w2 * varyings[st_slot, c, 0]
        t = w0 * varyings[st_slot, a, 1] + w1 * varyings[st_slot, b, 1] + w2 * varyings[st_slot, c, 1]
    # the unlit base colour (before the pre-multiplication by opacity)
    inv = 1.0 / op if op > 0.0 else 0.0
    ar, ag, ab = surf[S_DR] * inv, surf[S_DG] * inv, surf[S_DB] * inv
    if fp[F_UNLIT] != 0.0:
        return (surf[S_DR] + surf[S_ER], surf[S_DG] + surf[S_EG], surf[S_DB] + surf[S_EB], op, ar, ag, ab, s, t,
                nx, ny, nz)
    vx, vy, vz = _unit(-dx, -dy, -dz)
    if nx * vx + ny * vy + nz * vz < 0.0 and mat[I_NORMAL, C_KIND] == K_CONST:
        pass
    r, g, bl = preview_surface(surf, nx, ny, nz, vx, vy, vz, px, py, pz, lights, fp[F_LIGHT_SCALE],
                               fp[F_BRDF_DOME] != 0.0, sh, pf, rot, fp[F_DOME_KD], fp[F_DOME_KS], lut)
    return r, g, bl, op, ar, ag, ab, s, t, nx, ny, nz


@njit(cache=True)
def simple_pixel(ar, ag, ab, nx, ny, nz, x, y, rays, tri, lights, fp, sh, pf, rot, lut):
    """Colour of one pixel of a batch without a material under the frame's lights (simple lighting)."""
    if fp[F_UNLIT] != 0.0:
        return ar, ag, ab
    ox, oy, oz, dx, dy, dz = ray(rays, x, y)
    _b0, _b1, _b2, px, py, pz = plane_bary(tri, ox, oy, oz, dx, dy, dz)
    return simple_lighting(ar, ag, ab, nx, ny, nz, px, py, pz, fp[F_BACK], fp[F_BACK + 1], fp[F_BACK + 2], lights,
                           fp[F_AMBIENT], fp[F_ALBEDO_AMBIENT], fp[F_MAT_SPECULAR], fp[F_SHININESS],
                           fp[F_SIMPLE_DOME] != 0.0, sh, pf, rot, fp[F_DOME_KD], fp[F_DOME_KS], lut)


@njit(cache=True)
def new_scratch():
    """Per-tile scratch of `shade_pixel`: (triangle, surface, input value)."""
    return np.empty(13), np.empty(SURF_LEN), np.empty(4)


@njit(cache=True)
def composite(r, g, b, op, background):
    """Straight colour and alpha of a surface of (premultiplied diffuse) colour rgb and opacity `op` over the background."""
    ba = background[3]
    alpha = op + ba * (1.0 - op)
    if op >= 1.0:
        return r, g, b, alpha
    if alpha > 0.0:
        kb = ba * (1.0 - op)
        return (r + background[0] * kb) / alpha, (g + background[1] * kb) / alpha, (b + background[2] * kb) / alpha, \
            alpha
    return 0.0, 0.0, 0.0, 0.0


__all__ = ["shade_pixel", "simple_pixel", "composite", "ray_constants", "frame_params", "triangle_setup",
           "new_scratch", "clear_row"]
