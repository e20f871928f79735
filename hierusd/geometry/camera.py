"""
Cameras as plain values: view and projection matrices, automatic framing. L1: numpy only.

CONTRACT: ``Camera`` follows UsdGeom.Camera: looks down -Z of its own frame with +Y up;
focal length and apertures in the same (tenth-of-a-unit) convention, so any USD camera
maps 1:1.

Projection follows ``GfCamera::GetFrustum`` / ``GfFrustum::ComputeProjectionMatrix``:
the window is ``[-ap/2, ap/2] + offset`` per axis, divided by the focal length for
perspective cameras (units cancel) or scaled by 0.1 (tenths of a unit) for orthographic
ones; when the image aspect differs from the aperture aspect the window is conformed
the way ``usdrecord`` does it (``CameraUtilMatchVertically``: the vertical extent is
kept, the horizontal one follows the image), around the window's centre.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: GfCamera::APERTURE_UNIT and FOCAL_LENGTH_UNIT: apertures and focal length are tenths of a unit.
APERTURE_UNIT = 0.1
FIT_POLICIES = ("vertical", "horizontal", "fit", "crop", "none")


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
        if not np.all(np.isfinite(m)):
            raise ValueError("to_world must be finite")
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

    @property
    def position(self) -> np.ndarray:
        """Eye position in world space, (3,)."""
        return np.array(self.to_world[:3, 3])

    @property
    def aspect(self) -> float:
        """Aperture aspect ratio, horizontal / vertical (GfCamera::GetAspectRatio)."""
        return self.horizontal_aperture / self.vertical_aperture

    @property
    def horizontal_fov(self) -> float:
        """Horizontal field of view in degrees, ``2 atan(ap / (2 focal))`` (perspective)."""
        return math.degrees(2.0 * math.atan(self.horizontal_aperture / (2.0 * self.focal_length)))

    @property
    def vertical_fov(self) -> float:
        """Vertical field of view in degrees, ``2 atan(ap / (2 focal))`` (perspective)."""
        return math.degrees(2.0 * math.atan(self.vertical_aperture / (2.0 * self.focal_length)))


def window(camera: Camera, aspect: float | None = None, fit: str = "vertical") -> np.ndarray:
    """
    The frustum window of `camera`, conformed to an image `aspect`.

    Parameters
    ----------
    camera : Camera
    aspect : float, optional
      Image width / height. None keeps the aperture's own aspect.
    fit : {"vertical", "horizontal", "fit", "crop", "none"}
      CameraUtilConformWindowPolicy: MatchVertically (usdrecord's), MatchHorizontally,
      Fit (grow to contain), Crop (shrink to fill), DontConform.

    Returns
    -------
    window : (2, 2) float64
      ``[[xmin, ymin], [xmax, ymax]]``: on the plane at distance 1 for perspective
      cameras (tangents), in scene units for orthographic ones.
    """
    if fit not in FIT_POLICIES:
        raise ValueError(f"fit must be one of {FIT_POLICIES}, got {fit!r}")
    half = np.array([camera.horizontal_aperture, camera.vertical_aperture]) / 2.0
    off = np.array([camera.horizontal_aperture_offset, camera.vertical_aperture_offset])
    lo, hi = (-half + off) * APERTURE_UNIT, (half + off) * APERTURE_UNIT
    if camera.projection == "perspective":
        lo, hi = lo / (camera.focal_length * APERTURE_UNIT), hi / (camera.focal_length * APERTURE_UNIT)
    if aspect is not None and fit != "none":
        if not (aspect > 0 and math.isfinite(aspect)):
            raise ValueError(f"aspect must be > 0, got {aspect}")
        w, h = hi - lo
        c = (hi + lo) / 2.0
        cur = w / h
        if fit == "fit":
            fit = "vertical" if cur < aspect else "horizontal"
        elif fit == "crop":
            fit = "horizontal" if cur < aspect else "vertical"
        if fit == "vertical":
            w = h * aspect
        else:
            h = w / aspect
        lo = c - np.array([w, h]) / 2.0
        hi = c + np.array([w, h]) / 2.0
    return np.array([lo, hi])


def projection_matrix(camera: Camera, aspect: float | None = None, fit: str = "vertical") -> np.ndarray:
    """
    Camera-to-clip matrix (OpenGL clip space, column form), as GfFrustum computes it.

    Parameters
    ----------
    camera : Camera
    aspect : float, optional
      Image width / height; see `window` for how the aperture is conformed.
    fit : str
      Conform policy, default ``"vertical"`` (usdrecord).

    Returns
    -------
    P : (4, 4) float64
      ``clip = P @ camera_point``; for perspective ``clip.w = -z_camera``.
    """
    (l, b), (r, t) = window(camera, aspect, fit)
    n, f = camera.near, camera.far
    P = np.zeros((4, 4))
    if camera.projection == "perspective":
        # glFrustum with the window scaled to the near plane
        P[0, 0] = 2.0 / (r - l)
        P[0, 2] = (r + l) / (r - l)
        P[1, 1] = 2.0 / (t - b)
        P[1, 2] = (t + b) / (t - b)
        P[2, 2] = -(f + n) / (f - n)
        P[2, 3] = -2.0 * f * n / (f - n)
        P[3, 2] = -1.0
    else:
        P[0, 0] = 2.0 / (r - l)
        P[0, 3] = -(r + l) / (r - l)
        P[1, 1] = 2.0 / (t - b)
        P[1, 3] = -(t + b) / (t - b)
        P[2, 2] = -2.0 / (f - n)
        P[2, 3] = -(f + n) / (f - n)
        P[3, 3] = 1.0
    return P


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """
    Camera-to-world matrix of a camera at `eye` looking at `target` (camera -Z towards it, +Y up).

    Parameters
    ----------
    eye, target : (3,) float
    up : (3,) float
      Approximate up direction; must not be parallel to the view direction.

    Returns
    -------
    to_world : (4, 4) float64
      Column form; rotation columns are the camera's X, Y, Z axes in world space.
    """
    eye = np.asarray(eye, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64)
    for name, v in (("eye", eye), ("target", target), ("up", up)):
        if v.shape != (3,):
            raise ValueError(f"{name} must be (3,), got {v.shape}")
    back = eye - target
    nb = np.linalg.norm(back)
    if not nb > 0:
        raise ValueError("eye and target must differ")
    z = back / nb
    x = np.cross(up, z)
    nx = np.linalg.norm(x)
    if not nx > 1e-12:
        raise ValueError("up must not be parallel to the view direction")
    x /= nx
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


def _up_vectors(up_axis: str):
    if up_axis == "Y":
        return np.array([0.0, 1.0, 0.0])
    if up_axis == "Z":
        return np.array([0.0, 0.0, 1.0])
    raise ValueError(f"up_axis must be 'Y' or 'Z', got {up_axis!r}")


def orbit_direction(up_axis: str, azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """
    Unit vector from the target towards the camera.

    Azimuth 0, elevation 0 is the front view: on +Z looking -Z for a Y-up stage, on -Y
    looking +Y for a Z-up stage (the Y-up frame turned by rotateX 90). Azimuth turns
    counter-clockwise about the up axis seen from above; elevation lifts towards it.
    """
    a, e = math.radians(azimuth_deg), math.radians(elevation_deg)
    dy = np.array([math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e)])
    if _up_vectors(up_axis)[2] == 1.0:
        return np.array([dy[0], -dy[2], dy[1]])
    return dy


def box_distance(bounds, back, up, tan_v: float, tan_h: float) -> float:
    """
    The smallest distance from the centre of `bounds` along `back` at which every corner
    of the box is inside a frustum of half-angle tangents `tan_v`, `tan_h`.

    Parameters
    ----------
    bounds : (2, 3) float
    back : (3,) float
      Unit direction from the centre to the eye.
    up : (3,) float
      The camera's up hint (made orthogonal to `back`).
    tan_v, tan_h : float
      Tangents of the vertical and horizontal half fields of view.
    """
    b = np.asarray(bounds, dtype=np.float64)
    back = np.asarray(back, dtype=np.float64)
    right = np.cross(np.asarray(up, dtype=np.float64), back)
    right /= np.linalg.norm(right)
    upv = np.cross(back, right)
    centre = (b[0] + b[1]) / 2.0
    corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]]) - centre
    # depth of a corner = dist - o.back; it must reach |o.right| / tan_h and |o.up| / tan_v
    need = corners @ back + np.maximum(np.abs(corners @ right) / tan_h, np.abs(corners @ upv) / tan_v)
    return float(need.max())


def frame_bounds(bounds, up_axis: str = "Y", azimuth_deg: float = 30.0, elevation_deg: float = 20.0, *,
                 fov_deg: float = 40.0, aspect: float = 1.0, margin: float = 1.1, fit: str = "box",
                 distance: float | None = None) -> Camera:
    """
    A perspective camera looking at the centre of `bounds` that keeps all of it in view.

    ``fit="box"`` (default) moves the camera as close as the eight corners of the box allow
    from this direction, so the bound fills the frame; ``fit="sphere"`` fits the bound's
    sphere (centre, half diagonal) into the narrower field of view, the same distance from
    every direction. The clipping range is taken from the bound's sphere, so nothing of the
    bound is clipped.

    Parameters
    ----------
    bounds : (2, 3) float
      World (min, max).
    up_axis : {"Y", "Z"}
    azimuth_deg, elevation_deg : float
      See `orbit_direction`.
    fov_deg : float
      Vertical field of view in degrees (default 40).
    aspect : float
      Image width / height; the horizontal aperture is set to match it.
    margin : float
      Extra room around the bound (1 = touching).
    fit : {"box", "sphere"}
      How the distance is chosen (see above).
    distance : float, optional
      Use this distance from the centre instead (e.g. the largest of a turntable's views).

    Returns
    -------
    camera : Camera
    """
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (2, 3) or not np.all(np.isfinite(b)) or np.any(b[1] < b[0]):
        raise ValueError(f"bounds must be a finite (2, 3) (min, max), got {b.tolist() if b.size < 12 else b.shape}")
    if not (0 < fov_deg < 180):
        raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg}")
    if not (aspect > 0):
        raise ValueError(f"aspect must be > 0, got {aspect}")
    centre = (b[0] + b[1]) / 2.0
    radius = float(np.linalg.norm(b[1] - b[0]) / 2.0)
    if radius <= 0:
        radius = max(1e-3, float(np.abs(centre).max()) * 1e-3)
    radius *= margin
    focal = 50.0
    vap = 2.0 * focal * math.tan(math.radians(fov_deg) / 2.0)
    hap = vap * aspect
    if fit not in ("box", "sphere"):
        raise ValueError(f"fit must be 'box' or 'sphere', got {fit!r}")
    half = math.atan(min(vap, hap) / (2.0 * focal))
    back = orbit_direction(up_axis, azimuth_deg, elevation_deg)  # centre -> eye
    up = _up_vectors(up_axis)
    if abs(abs(elevation_deg) % 180.0 - 90.0) < 1e-9:  # looking straight down/up: pick a horizontal up
        up = orbit_direction(up_axis, azimuth_deg + 180.0, 0.0) * math.copysign(1.0, elevation_deg)
    if distance is not None:
        if not (distance > 0 and math.isfinite(distance)):
            raise ValueError(f"distance must be finite and > 0, got {distance}")
        dist = float(distance)
    elif fit == "sphere":
        dist = radius / math.sin(half)
    else:
        dist = box_distance(b, back, up, vap / (2.0 * focal * margin), hap / (2.0 * focal * margin))
        dist = max(dist, radius * 1e-3)
    eye = centre + back * dist
    near = max(dist - radius, dist * 1e-4)
    far = dist + radius
    return Camera(to_world=look_at(eye, centre, up), focal_length=focal, horizontal_aperture=hap,
                  vertical_aperture=vap, near=near, far=far)


#: Azimuths (degrees) at which `orbit_distance` measures the whole orbit: fixed, so the distance
#: does not depend on how many frames a turntable has or where it starts.
ORBIT_SAMPLES = 720


def orbit_distance(bounds, up_axis: str = "Y", elevation: float = 20.0, *, fov_deg: float = 40.0,
                   aspect: float = 1.0, margin: float = 1.1, fit: str = "box") -> float:
    """
    The one distance from the centre of `bounds` that frames it from every azimuth of an orbit.

    ``fit="box"``: the largest of the tight box distances (`box_distance`) over the whole
    circle, measured at :data:`ORBIT_SAMPLES` fixed azimuths and refined around the largest,
    so it is the same whatever the frame count and start azimuth (frame 1 of ``--frames 8``
    and of ``--frames 12`` are the same picture). ``fit="sphere"``: the bound's sphere in the
    narrower field of view (looser, the same from every direction).

    Parameters
    ----------
    bounds : (2, 3) float
    up_axis : {"Y", "Z"}
    elevation : float
      Degrees above the horizon.
    fov_deg, aspect : float
      Vertical field of view (degrees) and image width / height.
    margin : float
      Extra room around the bound (1 = touching; 1 + padding).
    fit : {"box", "sphere"}

    Returns
    -------
    distance : float
      In scene units, > 0.
    """
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (2, 3) or not np.all(np.isfinite(b)) or np.any(b[1] < b[0]):
        raise ValueError(f"bounds must be a finite (2, 3) (min, max), got {b.tolist() if b.size < 12 else b.shape}")
    if fit not in ("box", "sphere"):
        raise ValueError(f"fit must be 'box' or 'sphere', got {fit!r}")
    if not margin >= 1.0:
        raise ValueError(f"margin must be >= 1, got {margin}")
    focal = 50.0
    vap = 2.0 * focal * math.tan(math.radians(fov_deg) / 2.0)
    hap = vap * aspect
    radius = float(np.linalg.norm(b[1] - b[0]) / 2.0)
    if radius <= 0:
        radius = max(1e-3, float(np.abs((b[0] + b[1]) / 2.0).max()) * 1e-3)
    if fit == "sphere":
        return radius * margin / math.sin(math.atan(min(vap, hap) / (2.0 * focal)))
    up = _up_vectors(up_axis)
    tan_v, tan_h = vap / (2.0 * focal * margin), hap / (2.0 * focal * margin)

    def need(az: float) -> float:
        return box_distance(b, orbit_direction(up_axis, az, elevation), up, tan_v, tan_h)

    step = 360.0 / ORBIT_SAMPLES
    values = [need(i * step) for i in range(ORBIT_SAMPLES)]
    best = int(np.argmax(values))
    lo, hi = (best - 1) * step, (best + 1) * step  # a maximum between the neighbours: golden-section search
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(40):
        a, c = hi - g * (hi - lo), lo + g * (hi - lo)
        if need(a) < need(c):
            lo = a
        else:
            hi = c
    return max(values[best], need((lo + hi) / 2.0), radius * 1e-3)


def orbit_cameras(bounds, up_axis: str = "Y", frames: int = 36, elevation: float = 20.0, *,
                  start_azimuth: float = 0.0, fov_deg: float = 40.0, aspect: float = 1.0,
                  margin: float = 1.1, fit: str = "box") -> list[Camera]:
    """
    Turntable cameras: `frames` views evenly around the up axis, each framing `bounds`.

    Every view is at the same distance (`orbit_distance`, measured over the whole circle), so
    the asset does not breathe and a view does not depend on the frame count: frame i of
    N is at azimuth ``start_azimuth + 360 i / N``. Positive azimuth turns the camera
    counter-clockwise about the up axis seen from above (right-handed about +up), from the
    front (+Z of a Y-up stage, -Y of a Z-up one) towards +X; the asset seems to turn clockwise.

    Parameters
    ----------
    bounds : (2, 3) float
    up_axis : {"Y", "Z"}
    frames : int
      Number of views, >= 1.
    elevation : float
      Degrees above the horizon.
    start_azimuth : float
      Azimuth of the first frame, in degrees.
    fov_deg, aspect : float
      Vertical field of view (degrees) and image width / height.
    margin : float
      1 + padding: extra room around the bound.
    fit : {"box", "sphere"}
      See `orbit_distance`.

    Returns
    -------
    cameras : list of Camera
    """
    if int(frames) != frames or frames < 1:
        raise ValueError(f"frames must be an integer >= 1, got {frames}")
    if not math.isfinite(start_azimuth):
        raise ValueError(f"start_azimuth must be finite, got {start_azimuth}")
    _up_vectors(up_axis)
    azimuths = [start_azimuth + 360.0 * i / frames for i in range(int(frames))]
    dist = orbit_distance(bounds, up_axis, elevation, fov_deg=fov_deg, aspect=aspect, margin=margin, fit=fit)
    return [frame_bounds(bounds, up_axis, a, elevation, fov_deg=fov_deg, aspect=aspect, margin=margin,
                         distance=dist) for a in azimuths]
