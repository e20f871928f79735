"""
Cameras as plain values: view and projection matrices, automatic framing. L1: numpy only.

CONTRACT: ``Camera`` follows UsdGeom.Camera: looks down -Z of its own frame with +Y up;
focal length and apertures in the same (tenth-of-a-unit) convention, so any USD camera
maps 1:1. The rasteriser helper completes the functions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """
    Attributes
    ----------
    to_world : (4, 4) float64
      Camera-to-world, column form (the camera prim's world matrix).
    projection : {"perspective", "orthographic"}
    focal_length : float
      As UsdGeom.Camera (default 50).
    horizontal_aperture, vertical_aperture : float
      As UsdGeom.Camera (defaults 20.955, 15.2908). For orthographic cameras the
      apertures are the view size in tenths of a unit.
    horizontal_aperture_offset, vertical_aperture_offset : float
    near, far : float
      Clipping range in scene units.
    """

    to_world: np.ndarray
    projection: str = "perspective"
    focal_length: float = 50.0
    horizontal_aperture: float = 20.955
    vertical_aperture: float = 15.2908
    horizontal_aperture_offset: float = 0.0
    vertical_aperture_offset: float = 0.0
    near: float = 1.0
    far: float = 1000000.0

    def __post_init__(self):
        m = np.array(self.to_world, dtype=np.float64)
        if m.shape != (4, 4):
            raise ValueError(f"to_world must be (4, 4), got {m.shape}")
        m.flags.writeable = False
        object.__setattr__(self, "to_world", m)
        if self.projection not in ("perspective", "orthographic"):
            raise ValueError(f"projection must be perspective or orthographic, got {self.projection!r}")
        if not (0 < self.near < self.far):
            raise ValueError(f"clipping range must satisfy 0 < near < far, got ({self.near}, {self.far})")
        if not (self.focal_length > 0 and self.horizontal_aperture > 0 and self.vertical_aperture > 0):
            raise ValueError("focal length and apertures must be > 0")

    @property
    def view(self) -> np.ndarray:
        """World-to-camera, column form."""
        return np.linalg.inv(self.to_world)
