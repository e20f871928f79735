"""
From a composed USD stage to what the rasteriser draws (a ``DrawList``). L3.

Every UsdGeom gprim becomes triangles; scenegraph prototypes and PointInstancer
prototypes are tessellated once and drawn through an ``(k, 4, 4)`` instance stack.
World matrices come from ``UsdGeom.XformCache`` and ``ComputeInstanceTransformsAtTime``,
the bound from ``UsdGeom.BBoxCache``; nothing here re-derives a transform by hand.

Colour resolution (displayColor / displayOpacity), nearest first:

1. the gprim's own primvar (any interpolation, indexed or not);
2. constant primvars on its ancestors inside the same prototype;
3. per instance: constant primvars on the instance root and its ancestors
   (``MeshBatch.instance_colors``), or a PointInstancer's per-instance
   (vertex/varying) primvar, then constant primvars on the PointInstancer and above;
4. the batch's fallback colour.

Prims that cannot be drawn (bad topology, non-finite points, zero area, zero size)
are skipped with a warning naming the prim; extraction never fails on geometry.

Limits, stated: subdivision meshes are drawn as their control cage (with smooth
normals; ``subdivisionScheme = "none"`` meshes are faceted); n-gons are fan-triangulated
as Hydra does, so concave n-gons can be wrong; implicit gprims take constant primvars
only and ignore ``orientation``; BasisCurves, Points, NurbsPatch and other gprims are
not drawn (one warning each); materials are not read, only displayColor/displayOpacity.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geometry.camera import Camera
from ..geometry.drawlist import DrawList, MeshBatch
from ..usd.gf import from_gf
from ..usd import diagnostics
from ..usd.stageio import deep_stage_work, stage_source, time_code
from ..geometry.looks import C_KIND, C_VALUE, I_DIFFUSE, I_OPACITY, I_OPACITY_THRESHOLD, K_CONST
from ._walker import Extractor, Part, tf_text
from .lights import scene_lights
from .materials import for_batch

DEFAULT_PURPOSES = ("default", "render")
PURPOSES = ("default", "render", "proxy", "guide")


def _check_purposes(purposes) -> tuple:
    purposes = tuple(purposes)
    bad = [p for p in purposes if p not in PURPOSES]
    if bad:
        raise InputError(None, None, f"unknown purpose {bad[0]!r} (known: {', '.join(PURPOSES)})")
    return purposes


# --------------------------------------------------------------------------- public


def extract_scene(stage, *, time=None, purposes=DEFAULT_PURPOSES, camera_path: str | None = None,
                  warnings: list | None = None) -> DrawList:
    """
    Tessellate everything drawable on `stage` at `time` into a DrawList.

    Parameters
    ----------
    stage : Usd.Stage
    time : float or Usd.TimeCode or None
      Time code; None is the default time.
    purposes : sequence of str
      Purposes drawn, from ``default``, ``render``, ``proxy``, ``guide``.
    camera_path : str, optional
      A camera the caller will render through; checked here (InputError if it is not a
      camera) so that a bad path fails before any tessellation.
    warnings : list, optional
      Receives one message per skipped or partly drawn prim (they are also logged to
      the ``hierusd.extract`` logger).

    Returns
    -------
    DrawList
      One batch per distinct geometry: scenegraph-instance and PointInstancer copies
      share a batch through its ``(k, 4, 4)`` instance stack. ``bounds`` is the
      BBoxCache world bound of the drawn purposes, ``up_axis`` the stage's.
    """
    from pxr import UsdGeom

    t = time_code(time, where=None)
    purposes = _check_purposes(purposes)
    if camera_path is not None:
        camera_from_usd(stage, camera_path, time)
    collected = warnings is not None
    warnings = [] if warnings is None else warnings
    ex = Extractor(stage, t, purposes, warnings)
    ex.collected = collected
    if collected:  # the caller prints these warnings: USD's own copy of them is not said again
        diagnostics.claim_composition(stage)
    for where, msg in _composition_problems(stage):
        ex.warn(where, f"{msg}; drawn without it")
    parts: list = []
    ex.walk_children(ex.pseudo, ex.pseudo, ex.pseudo, None, parts)
    if ex.pi_targets:
        targets = tuple(ex.pi_targets)
        parts = [p for p in parts
                 if not (p.direct and any(p.path == x or p.path.startswith(x + "/") for x in targets))]
    batches, paths = _batches(parts)
    up = "Z" if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else "Y"
    textures = ex.mr.texture_set() if any(b.material is not None and b.material.textured for b in batches) else None
    bounds = None  # USD cannot bound an instancer that holds itself: the drawn geometry's bound is used
    if not ex.pi_cycle:
        with deep_stage_work(stage, ex.deepest):
            bounds = _world_bound(stage, t, purposes)
    return DrawList(batches=batches, prim_paths=paths, bounds=bounds, up_axis=up,
                    textures=textures, lights=_lights(stage, t, ex))


def _lights(stage, t, ex):
    return scene_lights(stage, t, ex.warn)


def _composition_problems(stage) -> list[tuple[str, str]]:
    """
    ``(prim path, message)`` for each composition error of `stage`: USD's own list (an asset
    that cannot be opened, a reference to a missing prim, a cycle...), one line each.
    """
    import re

    out = []
    for e in stage.GetCompositionErrors():
        site = getattr(e, "rootSite", None)
        where = str(site.path) if site is not None else "/"
        msg = " ".join(str(e).split()).rstrip(".")
        # "... introduced by @layer@</Prim>": the prim is the location already
        msg = re.sub(r" introduced by @[^@]*@<[^>]*>$", "", msg)
        out.append((where, msg[:1].lower() + msg[1:]))
    return out


def _batches(parts):
    groups: dict = {}
    for p in parts:
        lk = tuple(id(m) if m is not None else None for m in p.looks)  # resolved once per material path
        if p.geom.opacity is not None or p.geom.opacity_const is not None:
            groups.setdefault((id(p.geom), lk, None), []).append(p)
            continue
        ops = np.where(np.isnan(p.opacity), 1.0, p.opacity)
        if len(ops) == 1:  # one instance (the common case): no np.unique per part
            groups.setdefault((id(p.geom), lk, float(ops[0])), []).append(p)
            continue
        for v in np.unique(ops):
            sel = ops == v
            part = p if sel.all() else Part(p.geom, p.mats[sel], p.colors[sel], p.opacity[sel], p.path,
                                             p.direct, p.looks)
            groups.setdefault((id(p.geom), lk, float(v)), []).append(part)
    batches, paths = [], []
    pieces_cache: dict = {}
    specialised: dict = {}
    for (_gid, _lk, outside_opacity), ps in groups.items():
        g = ps[0].geom
        mats = np.concatenate([p.mats for p in ps]) if len(ps) > 1 else ps[0].mats
        kw = {}
        if g.colors is not None:
            kw["colors"] = g.colors
        elif g.color is not None:
            kw["color"] = g.color
        else:
            cols = np.concatenate([p.colors for p in ps]) if len(ps) > 1 else ps[0].colors
            unresolved = np.isnan(cols[:, 0])
            if not unresolved.all():
                cols = cols.copy()
                cols[unresolved] = MeshBatch.color
                if np.all(cols == cols[0]):
                    kw["color"] = tuple(float(x) for x in cols[0])
                else:
                    kw["instance_colors"] = cols
        if g.opacity is not None:
            kw["opacity"] = g.opacity
        else:
            v = g.opacity_const if g.opacity_const is not None else outside_opacity
            if v is not None and v != 1.0:
                kw["opacity"] = np.full(len(g.points), v, dtype=np.float32)
        drawn = False
        for material, tris in _pieces(g, ps[0].looks, pieces_cache):
            bkw = dict(kw)
            if material is not None:
                key = (id(g), id(material))
                got = specialised.get(key)
                if got is None:
                    got = specialised[key] = _specialise(material, g)
                material, varyings, fallback = got
                if fallback is False:
                    continue  # a constant opacity below a cut-out threshold: nothing shows
                bkw.update(fallback)
                bkw["material"], bkw["varyings"] = material, varyings
            else:
                st = (g.primvars or {}).get("st")
                if st is not None and np.ndim(st) == 2 and st.shape[1] >= 2:
                    v4 = np.zeros((1, len(st), 4), np.float32)
                    v4[0, :, :2] = st[:, :2]
                    bkw["varyings"] = v4
            batches.append(MeshBatch(points=g.points, triangles=tris, instances=mats, normals=g.normals,
                                     double_sided=g.double_sided, prim_id=len(paths), name=ps[0].path, **bkw))
            drawn = True
        if drawn:
            paths.append(ps[0].path)
    return batches, paths


def _pieces(g, looks, cache):
    """(material, triangles) per material of a geometry: one piece, or one per GeomSubset material."""
    first = looks[0] if looks else None
    if not g.subsets or all(m is first for m in looks[1:]):
        return [(first, g.triangles)]
    key = (id(g), tuple(id(m) for m in looks))
    got = cache.get(key)
    if got is None:
        nf = int(g.faces.max()) + 1 if len(g.faces) else 0
        for faces, _name in g.subsets:
            if len(faces):
                nf = max(nf, int(faces.max()) + 1)
        piece = np.zeros(nf, np.int64)
        for j, (faces, _name) in enumerate(g.subsets, 1):
            piece[faces] = j
        tri_piece = piece[g.faces]
        order: dict = {}
        for j, m in enumerate(looks):
            order.setdefault(id(m), (m, []))[1].append(j)
        got = []
        for m, js in order.values():
            sel = np.isin(tri_piece, js)
            if sel.any():
                got.append((m, np.ascontiguousarray(g.triangles[sel])))
        cache[key] = got
    return got


def _specialise(material, g):
    """The material for geometry `g` (primvars folded, varyings laid out) and the colour fields the
    rasteriser falls back to; ``fallback`` False when nothing shows (constant opacity under a cut-out)."""
    m, varyings = for_batch(material, g.primvars or {})
    t = m.table
    fallback: dict = {}
    if t[I_DIFFUSE, C_KIND] == K_CONST:
        fallback.update(colors=None, instance_colors=None,
                        color=tuple(float(x) for x in t[I_DIFFUSE, C_VALUE:C_VALUE + 3]))
    if t[I_OPACITY, C_KIND] == K_CONST:
        op = float(t[I_OPACITY, C_VALUE])
        thr = t[I_OPACITY_THRESHOLD]
        if thr[C_KIND] == K_CONST and thr[C_VALUE] > 0.0:
            if op < thr[C_VALUE]:
                return m, varyings, False
            op = 1.0
        fallback["opacity"] = None if op == 1.0 else np.full(len(g.points), op, dtype=np.float32)
    return m, varyings, fallback


def _world_bound(stage, t, purposes):
    from pxr import Tf, UsdGeom

    cache = UsdGeom.BBoxCache(t, [getattr(UsdGeom.Tokens, "default_" if p == "default" else p) for p in purposes],
                              useExtentsHint=False)
    try:
        rng = cache.ComputeWorldBound(stage.GetPseudoRoot()).ComputeAlignedRange()
    except Tf.ErrorException:  # data USD cannot bound: the drawn geometry's own bound is used
        return None
    if rng.IsEmpty():
        return None
    b = np.array([list(rng.GetMin()), list(rng.GetMax())], dtype=np.float64)
    return b if np.all(np.isfinite(b)) else None


def camera_from_usd(stage, path: str, time=None) -> Camera:
    """
    The ``UsdGeom.Camera`` at `path` as a Camera value.

    Parameters
    ----------
    stage : Usd.Stage
    path : str
      Absolute prim path of a Camera prim.
    time : float or Usd.TimeCode or None

    Raises
    ------
    InputError
      `path` is not a prim path, names no prim, or names a prim that is not a Camera;
      the message lists the stage's cameras.
    """
    from pxr import Gf, Sdf, Usd, UsdGeom

    t = time_code(time, where=None)
    source = stage_source(stage)
    prim = None
    if isinstance(path, str) and Sdf.Path.IsValidPathString(path) and Sdf.Path(path).IsAbsolutePath() \
            and Sdf.Path(path).IsPrimPath():
        prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsA(UsdGeom.Camera):
        cams = [str(p.GetPath()) for p in stage.Traverse(Usd.TraverseInstanceProxies()) if p.IsA(UsdGeom.Camera)]
        known = f" (cameras: {', '.join(cams[:8])}{', ...' if len(cams) > 8 else ''})" if cams else \
            " (the stage has no cameras)"
        what = "no camera" if not prim else f"a {prim.GetTypeName() or 'typeless prim'}, not a Camera"
        raise InputError(source, str(path) if str(path).startswith("/") else f"<{path}>",
                         f"{what} at this path{known}")
    from pxr import Tf

    try:
        gc = UsdGeom.Camera(prim).GetCamera(t)
        to_world = from_gf(UsdGeom.XformCache(t).GetLocalToWorldTransform(prim))
    except Tf.ErrorException as exc:
        raise InputError(source, str(prim.GetPath()), f"unusable camera: {tf_text(exc)}") from None
    if not np.all(np.isfinite(to_world)) or abs(np.linalg.det(to_world[:3, :3])) < 1e-300:
        raise InputError(source, str(prim.GetPath()), "unusable camera: its transform is not invertible "
                                                      "(a zero scale, or nan/inf in an xformOp)")
    rng = gc.clippingRange
    try:
        return Camera(to_world=to_world,
                      projection="orthographic" if gc.projection == Gf.Camera.Orthographic else "perspective",
                      focal_length=float(gc.focalLength), horizontal_aperture=float(gc.horizontalAperture),
                      vertical_aperture=float(gc.verticalAperture),
                      horizontal_aperture_offset=float(gc.horizontalApertureOffset),
                      vertical_aperture_offset=float(gc.verticalApertureOffset),
                      near=float(rng.min), far=float(rng.max))
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise InputError(source, str(prim.GetPath()), f"unusable camera: {exc}") from None
