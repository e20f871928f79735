"""
Lighting modes of the rasteriser and the per-frame arrays its shading step reads. L2.

``Lighting(mode)``:

- ``camera``: usdview's and usdrecord's default camera light -- a point light at the eye
  (no falloff), scene ambient 0.01, and for gprims without a material usdview's default
  material (ambient 0.2, specular 0.1, shininess 32);
- ``stage``: the stage's UsdLux lights (``DrawList.lights``), scene ambient 0.01;
- ``studio``: the rig hierusd drew before (`Lights`: a headlight and a key light in camera
  space, Lambert with an ambient term); materials see those lights with irradiance pi x
  intensity (so a matte material matches the Lambert colour) and the ambient as a dome;
- ``none``: no lighting: every surface shows its base colour (the ``albedo`` AOV) plus emission.

``auto`` (what the commands use) is resolved by :func:`resolve_mode`: the stage's lights when
the DrawList has any, else the camera light.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import looks as _looks
from ..geometry.looks import LIGHTING_MODES
from .shading import Lights

SCENE_AMBIENT = 0.01
MATERIAL_AMBIENT = 0.2
MATERIAL_SPECULAR = 0.1
SHININESS = 32.0

_NO_SH = np.zeros((9, 3))
_NO_PF = np.zeros((1, 1, 1, 3), np.float32)
_EYE3 = np.eye(3)
_LUT = []


def brdf_table() -> np.ndarray:
    """The split-sum table (computed once per process)."""
    if not _LUT:
        _LUT.append(np.ascontiguousarray(_looks.brdf_lut()))
    return _LUT[0]


def resolve_mode(mode: str, drawlist) -> str:
    """``auto`` -> ``stage`` when `drawlist` has lights, else ``camera``; other modes are kept."""
    if mode not in LIGHTING_MODES:
        raise ValueError(f"unknown lighting mode {mode!r}; known: {', '.join(LIGHTING_MODES)}")
    if mode == "auto":
        return "stage" if getattr(drawlist, "lights", None) is not None and len(drawlist.lights) else "camera"
    return mode


@dataclass(frozen=True)
class FrameLights:
    """What the shading step reads for one frame (world space)."""

    lights: np.ndarray  # (NL, LIGHT_COLS) float64
    unlit: bool
    ambient: float  # uncoloured ambient of simple lighting
    albedo_ambient: float  # ambient times the albedo (studio)
    mat_specular: float
    shininess: float
    light_scale: float  # irradiance factor for materials
    backward: np.ndarray  # (3,) the camera's +Z axis in world space
    simple_dome: bool
    brdf_dome: bool
    sh: np.ndarray
    prefiltered: np.ndarray
    to_dome: np.ndarray
    dome_diffuse: float
    dome_specular: float
    lut: np.ndarray


@dataclass(frozen=True)
class Lighting:
    """
    A lighting mode with what it needs.

    Attributes
    ----------
    mode : {"stage", "camera", "studio", "none"}
    scene : looks.SceneLights or None
      The stage's lights (``stage``).
    rig : Lights
      The studio rig (``studio``).
    """

    mode: str = "camera"
    scene: _looks.SceneLights | None = None
    rig: Lights = field(default_factory=Lights)

    def __post_init__(self):
        if self.mode not in LIGHTING_MODES[1:]:
            raise ValueError(f"mode must be one of {', '.join(LIGHTING_MODES[1:])} (resolve 'auto' first), got {self.mode!r}")

    @property
    def ambient(self) -> float:
        """The ambient term of the plain shading pass's two-light form (`world`)."""
        return self.rig.ambient if self.mode == "studio" else (1.0 if self.mode == "none" else
                                                                2 * SCENE_AMBIENT * MATERIAL_AMBIENT)

    def world(self, camera_to_world):
        """
        The plain shading pass's two-light form (`Lights.world`): exact for ``studio``; for the others
        the light along the view axis (the camera light of a distant subject) until the tile kernels
        draw through `frame`.
        """
        if self.mode == "studio":
            return self.rig.world(camera_to_world)
        R = np.asarray(camera_to_world, dtype=np.float64)[:3, :3]
        d = R @ np.array([0.0, 0.0, 1.0])
        d = d / np.linalg.norm(d)
        on = 0.0 if self.mode == "none" else 1.0
        return np.array([d, d]), np.array([on, 0.0])

    def camera_light(self, camera_to_world) -> np.ndarray:
        """
        ``look[7]`` of the plain pass (`shading.camera_light`): usdview's camera light for the ``camera`` mode
        (on, eye, backward axis, the default material's specular and shininess, the ambient term), all zeros
        (off) for the others.
        """
        from .shading import CAM_AMBIENT, CAM_BACK, CAM_EYE, CAM_LEN, CAM_ON, CAM_SHININESS, CAM_SPECULAR

        out = np.zeros(CAM_LEN)
        if self.mode == "camera":
            m = np.asarray(camera_to_world, dtype=np.float64)
            out[CAM_ON] = 1.0
            out[CAM_EYE:CAM_EYE + 3] = m[:3, 3]
            out[CAM_BACK:CAM_BACK + 3] = m[:3, 2] / (np.linalg.norm(m[:3, 2]) or 1.0)
            out[CAM_SPECULAR] = MATERIAL_SPECULAR
            out[CAM_SHININESS] = SHININESS
            out[CAM_AMBIENT] = 2 * SCENE_AMBIENT * MATERIAL_AMBIENT
        return out

    def frame(self, camera_to_world) -> FrameLights:
        """The frame's arrays for a camera at `camera_to_world` (4, 4)."""
        m = np.asarray(camera_to_world, dtype=np.float64)
        back = m[:3, 2] / (np.linalg.norm(m[:3, 2]) or 1.0)
        kw = dict(unlit=False, ambient=0.0, albedo_ambient=0.0, mat_specular=0.0, shininess=SHININESS,
                  light_scale=1.0, backward=back, simple_dome=False, brdf_dome=False, sh=_NO_SH,
                  prefiltered=_NO_PF, to_dome=_EYE3, dome_diffuse=1.0, dome_specular=1.0, lut=brdf_table())
        rows = np.zeros((0, _looks.LIGHT_COLS))
        if self.mode == "none":
            kw["unlit"] = True
        elif self.mode == "camera":
            rows = _looks.light_row(_looks.L_SPHERE, m[:3, 3], -back, (1.0, 1.0, 1.0), falloff=0)[None]
            kw.update(ambient=2 * SCENE_AMBIENT * MATERIAL_AMBIENT, mat_specular=MATERIAL_SPECULAR)
        elif self.mode == "stage":
            kw.update(ambient=SCENE_AMBIENT * MATERIAL_AMBIENT, mat_specular=MATERIAL_SPECULAR)
            if self.scene is not None:
                rows = self.scene.lights
                dome = self.scene.dome
                if dome is not None:
                    kw.update(simple_dome=True, brdf_dome=True, sh=dome.sh, prefiltered=dome.prefiltered,
                              to_dome=dome.to_dome, dome_diffuse=dome.diffuse, dome_specular=dome.specular)
        else:  # studio: the rig as two distant lights towards the camera-space directions
            dirs, ints = self.rig.world(m)
            rows = np.stack([_looks.light_row(_looks.L_DISTANT, (0, 0, 0), -d, (i, i, i), specular=0.0, falloff=0)
                             for d, i in zip(dirs, ints)])
            amb = _looks.Environment.constant((self.rig.ambient,) * 3)
            kw.update(albedo_ambient=self.rig.ambient, light_scale=math.pi, brdf_dome=self.rig.ambient > 0,
                      sh=amb.sh, prefiltered=amb.prefiltered)
        return FrameLights(lights=np.ascontiguousarray(rows, dtype=np.float64), **kw)


def for_drawlist(lights, drawlist) -> "Lighting | Lights":
    """
    What `render` draws `drawlist` with: a mode name (``auto`` resolved on the DrawList), a
    `Lighting`, or a `Lights` rig (the studio mode with that rig).
    """
    if isinstance(lights, (Lighting, Lights)):
        return lights
    mode = resolve_mode("auto" if lights is None else str(lights), drawlist)
    return Lighting(mode, scene=getattr(drawlist, "lights", None))
