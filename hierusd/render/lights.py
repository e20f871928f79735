"""
UsdLux lights as the rasteriser draws them: plain rows in world space, and the dome. L3.

Each light's colour is ``color x intensity x 2^exposure`` (x the blackbody colour of
``colorTemperature`` when ``enableColorTemperature``, ``UsdLux.BlackbodyTemperatureAsRgb``),
times the light's size unless ``normalize`` is on, the way Storm approximates lights
(``HdStLight``): pi r^2 for a sphere or disk, width x height for a rect, the solid angle
2 pi (1 - cos(angle / 2)) for a distant light. A distant light shines along its -Z with no
falloff; a sphere light (``treatAsPoint`` or not) is a point at its origin falling off with the
square of the distance (exact for a sphere above the horizon); a disk or rect light is a small
one-sided emitter facing its -Z (the same falloff, times the cosine at the emitter, which Storm
leaves out). A DomeLight (or DomeLight_1, with ``poleAxis``) is a constant colour or its
``texture:file`` lat-long image (:class:`hierusd.looks.Environment`). The pre-``inputs:``
attribute names (``intensity``, ``color``, ...) are read where the new ones are not authored.
Not drawn, with one warning each: shadows (usdview's default draws none), light linking,
shaping (spot cones), CylinderLight, GeometryLight, PortalLight, light filters.
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry import looks as _looks
from ..usd.gf import from_gf

# dome environments of the last extractions: (file identity, scale, rotation) -> Environment
_DOMES: dict = {}
_DOMES_KEPT = 2
DRAWN = ("DistantLight", "SphereLight", "DiskLight", "RectLight", "DomeLight", "DomeLight_1")
NOT_DRAWN = ("CylinderLight", "GeometryLight", "PortalLight", "PluginLight")


def _value(prim, name: str, time, default=None):
    """``inputs:NAME``, or the pre-21.02 ``NAME`` where only that one is authored."""
    new = prim.GetAttribute("inputs:" + name)
    if new and new.HasAuthoredValue():
        return new.Get(time)
    old = prim.GetAttribute(name)
    if old and old.HasAuthoredValue():
        return old.Get(time)
    if new:
        v = new.Get(time)
        if v is not None:
            return v
    return default


def light_color(prim, time) -> np.ndarray:
    """``color x intensity x 2^exposure`` (x the blackbody colour when enabled), linear RGB."""
    from pxr import UsdLux

    color = np.asarray(_value(prim, "color", time, (1.0, 1.0, 1.0)), dtype=np.float64).reshape(3)
    intensity = float(_value(prim, "intensity", time, 1.0))
    exposure = float(_value(prim, "exposure", time, 0.0))
    c = color * intensity * 2.0 ** min(max(exposure, -50.0), 50.0)
    if bool(_value(prim, "enableColorTemperature", time, False)):
        k = float(_value(prim, "colorTemperature", time, 6500.0))
        c = c * np.asarray(UsdLux.BlackbodyTemperatureAsRgb(k), dtype=np.float64)
    return c


def scene_lights(stage, time, warn) -> _looks.SceneLights | None:
    """
    The stage's visible UsdLux lights (the PointInstancer- and instance-free part of the scene).

    Parameters
    ----------
    stage : Usd.Stage
    time : Usd.TimeCode
    warn : callable(path, message)

    Returns
    -------
    SceneLights or None
      None when the stage has no light the rasteriser draws.
    """
    from pxr import UsdGeom, UsdLux

    xc = UsdGeom.XformCache(time)
    rows, names, dome = [], [], None
    for prim in stage.Traverse():
        if not prim.HasAPI(UsdLux.LightAPI):
            continue
        kind = prim.GetTypeName()
        path = str(prim.GetPath())
        if kind not in DRAWN:
            warn(path, f"not drawn: {kind or 'a light'} is not supported by the rasteriser")
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        _unsupported_features(prim, warn)
        m = from_gf(xc.GetLocalToWorldTransform(prim))
        color = light_color(prim, time)
        diffuse = float(_value(prim, "diffuse", time, 1.0))
        specular = float(_value(prim, "specular", time, 1.0))
        normalize = bool(_value(prim, "normalize", time, False))
        if kind.startswith("DomeLight"):
            if dome is not None:
                warn(path, f"not drawn: only one dome light is drawn ({dome.name})")
                continue
            dome = _dome(stage, prim, time, m, color, diffuse, specular, warn)
            continue
        down = m[:3, :3] @ np.array([0.0, 0.0, -1.0])
        if kind == "DistantLight":
            angle = float(_value(prim, "angle", time, 0.53))
            area = 2.0 * math.pi * (1.0 - math.cos(math.radians(angle) / 2.0))
            k, falloff = _looks.L_DISTANT, 0
        elif kind == "SphereLight":
            r = float(_value(prim, "radius", time, 0.5))
            area = math.pi * r * r
            k, falloff = _looks.L_SPHERE, 2
        elif kind == "DiskLight":
            r = float(_value(prim, "radius", time, 0.5))
            area = math.pi * r * r
            k, falloff = _looks.L_DISK, 2
        else:
            area = float(_value(prim, "width", time, 1.0)) * float(_value(prim, "height", time, 1.0))
            k, falloff = _looks.L_RECT, 2
        if not normalize:
            color = color * area
        if not np.all(np.isfinite(color)) or not np.all(np.isfinite(m)):
            warn(path, "not drawn: its colour or transform is not finite")
            continue
        rows.append(_looks.light_row(k, m[:3, 3], down, color, diffuse=diffuse, specular=specular, falloff=falloff))
        names.append(path)
    if not rows and dome is None:
        return None
    if dome is not None:
        names.append(dome.name)
    return _looks.SceneLights(lights=np.array(rows).reshape(-1, _looks.LIGHT_COLS), dome=dome, names=tuple(names))


def _unsupported_features(prim, warn) -> None:
    path = str(prim.GetPath())
    for coll in ("lightLink",):
        inc = prim.GetAttribute(f"collection:{coll}:includeRoot")
        linked = (inc and inc.HasAuthoredValue() and not inc.Get()) or \
            any(prim.GetRelationship(f"collection:{coll}:{r}").GetTargets()
                for r in ("includes", "excludes") if prim.GetRelationship(f"collection:{coll}:{r}"))
        if linked:
            warn(path, "light linking is ignored: the light shines on every prim")
    cone = prim.GetAttribute("inputs:shaping:cone:angle") or prim.GetAttribute("shaping:cone:angle")
    if cone and cone.HasAuthoredValue() and float(cone.Get()) < 180.0:
        warn(path, "shaping (a spot cone) is not drawn: the light shines in every direction")
    filters = prim.GetRelationship("light:filters")
    if filters and filters.GetTargets():
        warn(path, "light filters are not drawn")


def _dome(stage, prim, time, m, color, diffuse, specular, warn):
    from pxr import Ar, UsdGeom

    from ..images.textures import read_texture  # OpenImageIO, only when a dome has a texture

    path = str(prim.GetPath())
    r = m[:3, :3]
    r = r / np.where(np.linalg.norm(r, axis=0) > 0, np.linalg.norm(r, axis=0), 1.0)
    pole = prim.GetAttribute("poleAxis")
    pole = str(pole.Get(time)) if pole and pole.Get(time) else "Y"
    if pole == "Z" or (pole == "scene" and UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z):
        r = r @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # the dome's +Y pole on +Z
    to_dome = r.T
    tex = _value(prim, "texture:file", time, None)
    authored = getattr(tex, "path", "") or ""
    kw = dict(to_dome=to_dome, diffuse=diffuse, specular=specular, name=path)
    if not authored:
        return _looks.Environment.constant(color, **kw)
    fmt = str(_value(prim, "texture:format", time, "automatic"))
    if fmt not in ("automatic", "latlong"):
        warn(path, f"texture:format {fmt!r} is read as latlong")
    resolved = str(getattr(tex, "resolvedPath", "") or "")
    if not resolved:
        warn(path, f"dome texture {authored!r} is not found; the dome's colour is used")
        return _looks.Environment.constant(color, **kw)
    key = (resolved, tuple(color), to_dome.tobytes(), diffuse, specular)
    got = _DOMES.get(key)
    if got is not None:
        return got
    try:
        if "[" in resolved and resolved.endswith("]"):
            asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
            img = read_texture(resolved[resolved.rindex("[") + 1:-1], data=bytes(asset.GetBuffer()))
        else:
            img = read_texture(resolved)
    except OSError as exc:
        warn(path, f"dome texture {authored!r} cannot be read ({exc}); the dome's colour is used")
        return _looks.Environment.constant(color, **kw)
    px = img.pixels
    if px.shape[2] < 3:
        px = np.repeat(px[..., :1], 3, axis=2)
    env = _looks.Environment.from_latlong(px, scale=color, **kw)
    while len(_DOMES) >= _DOMES_KEPT:
        _DOMES.pop(next(iter(_DOMES)))
    _DOMES[key] = env
    return env
