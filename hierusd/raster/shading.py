"""
Lights and the shading model of the rasteriser. L2.

Lambert shading in linear colour: ``rgb = albedo * (ambient + sum_i I_i max(0, n . l_i))``.
Light directions are given in camera space (so the default rig follows the camera on a
turntable, whatever the stage's up axis) and turned into world space once per frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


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


@njit(cache=True, inline='always')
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
