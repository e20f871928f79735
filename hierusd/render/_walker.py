"""
The walk behind :func:`hierusd.render.extract.extract_scene`: the prims drawn (visible, of a
purpose drawn), scenegraph instances and PointInstancers, colours and opacity resolved
nearest first, and every gprim tessellated once into the arrays of a batch. L3.

The rules (what is drawn, colour resolution, stated limits) are in :mod:`hierusd.render.extract`;
warnings go to the ``hierusd.extract`` logger. Implicit gprims are tessellated by
:mod:`hierusd.geometry.primitives`, polygon meshes triangulated by :mod:`hierusd.geometry.tessellate`.
"""
from __future__ import annotations

import logging
import math
import weakref
from dataclasses import dataclass

import numpy as np

from .._inputs import MAX_DEPTH
from ..errors import InputError
from ..geometry import primitives as _prims
from ..geometry import tessellate as _tess
from ..usd.gf import from_gf, from_gf_array
from .materials import MaterialResolver, reader_primvar_names
from ..usd.stageio import stage_source

log = logging.getLogger("hierusd.extract")

SEGMENTS = 48
"""Segments around the axis of round gprims (a multiple of 4, so extents are exact)."""
RINGS = 24
"""Rings from pole to pole of spheres (even: there is an equator)."""

IMPLICIT = ("Cube", "Sphere", "Cylinder", "Cone", "Capsule", "Plane", "Cylinder_1", "Capsule_1")
GPRIMS = ("Mesh",) + IMPLICIT


# --------------------------------------------------------------------------- values


@dataclass
class _Geom:
    """One tessellated gprim: the template of a batch."""

    points: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray | None
    colors: np.ndarray | None  # (n, 3) own per-vertex colour
    opacity: np.ndarray | None  # (n,) own per-vertex opacity
    color: tuple | None  # own (or in-prototype inherited) constant colour
    opacity_const: float | None
    double_sided: bool
    path: str
    faces: np.ndarray | None = None  # (m,) the face of each triangle (GeomSubsets)
    primvars: dict | None = None  # name -> (n, w) float32 per vertex or (w,) constant: what materials read
    subsets: tuple = ()  # ((face indices, subset prim name), ...) of familyName "materialBind"


@dataclass
class Part:
    """A geometry placed by `mats` relative to the root of the walk that made it."""

    geom: _Geom
    mats: np.ndarray  # (k, 4, 4)
    colors: np.ndarray  # (k, 3), NaN where not yet resolved
    opacity: np.ndarray  # (k,), NaN where not yet resolved
    path: str
    direct: bool = True  # drawn where it stands (not through an instance or a PointInstancer)
    looks: tuple = ()  # bound materials: (the gprim's, then one per geom.subsets), None where unbound


# --------------------------------------------------------------------------- the walker


class Extractor:
    def __init__(self, stage, time, purposes, warnings):
        from pxr import Usd, UsdGeom

        self.stage = stage
        self.time = time
        self.purposes = set(purposes)
        self.warnings = warnings
        self.collected = False  # True: the caller passed its own list and prints it
        self.inherited_cache: dict = {}
        self.source = stage_source(stage)
        self.xc = UsdGeom.XformCache(time)
        self.pseudo = stage.GetPseudoRoot()
        self.proto_parts: dict = {}
        self.pi_targets: set = set()
        self.pi_active: set = set()  # PointInstancers whose prototypes are being walked
        self.deepest = 0  # levels of the deepest prim walked
        self.pi_cycle = False  # a PointInstancer reaches itself through its prototypes
        self.geoms: dict = {}
        self.implicit_cache: dict = {}
        # through a weak reference: a cycle (walker -> resolver -> walker.warn) would keep the stage, and so its
        # layers, alive until a garbage collection, and USD would open the old layers again if the file changed
        warn = weakref.WeakMethod(self.warn)
        self.mr = MaterialResolver(stage, time, lambda path, message: warn()(path, message))
        self.reader_names = reader_primvar_names(stage, time)
        self.looks_cache: dict = {}
        self.proto_alias: list = []  # (prototype path, the instance walked through it), innermost last
        self._pred = Usd.PrimDefaultPredicate
        self._invisible = UsdGeom.Tokens.invisible

    # messages
    def warn(self, path, message: str) -> None:
        path = str(path)
        # inside a scenegraph prototype: name the prim under the instance being walked (a path the
        # user can open), not ``/__Prototype_N/...`` (a runtime path that is in no file)
        for proto, inst in reversed(self.proto_alias):
            if path == proto or path.startswith(proto + "/"):
                path = inst + path[len(proto):]
        text = str(InputError(self.source, path, message))
        self.warnings.append(text)
        # a caller that collects the warnings prints them itself (hierusd render): log them only once
        (log.debug if self.collected else log.warning)(text)

    # transforms
    def rel(self, prim, root) -> np.ndarray:
        if root == self.pseudo:
            return from_gf(self.xc.GetLocalToWorldTransform(prim))
        if prim == root:
            return np.eye(4)
        m, _reset = self.xc.ComputeRelativeTransform(prim, root)
        return from_gf(m)

    # traversal: an explicit stack, pre-order (deep stages need no recursion)
    def walk_children(self, prim, root, stop, pinfo, out: list) -> None:
        stack = [(c, pinfo) for c in reversed(prim.GetFilteredChildren(self._pred))]
        while stack:
            child, info = stack.pop()
            kids_info = self._visit_one(child, root, stop, info, out)
            if kids_info is not _PRUNE:
                stack.extend((c, kids_info) for c in reversed(child.GetFilteredChildren(self._pred)))

    def visit(self, prim, root, stop, pinfo, out: list) -> None:
        kids_info = self._visit_one(prim, root, stop, pinfo, out)
        if kids_info is not _PRUNE:
            self.walk_children(prim, root, stop, kids_info, out)

    def _visit_one(self, prim, root, stop, pinfo, out: list):
        """Draw `prim` itself; return the purpose info its children inherit, or _PRUNE to skip them."""
        from pxr import Tf

        try:
            return self._visit_prim(prim, root, stop, pinfo, out)
        except Tf.ErrorException as exc:  # authored data USD cannot use (an unknown op, a corrupt array)
            raise InputError(self.source, str(prim.GetPath()), tf_text(exc)) from None

    def _visit_prim(self, prim, root, stop, pinfo, out: list):
        from pxr import UsdGeom

        path = prim.GetPath()
        if path.pathElementCount > self.deepest:
            self.deepest = path.pathElementCount
        if path.pathElementCount > MAX_DEPTH:
            raise InputError(self.source, _short_path(path), f"is {path.pathElementCount:,} levels deep; hierusd "
                                                             f"walks at most {MAX_DEPTH:,} levels (hierusd.MAX_DEPTH)")
        img = UsdGeom.Imageable(prim)
        info = pinfo
        if img:
            if img.GetVisibilityAttr().Get(self.time) == self._invisible:
                return _PRUNE
            info = img.ComputePurposeInfo(pinfo) if pinfo is not None else img.ComputePurposeInfo()
        if prim.IsInstance():
            self.visit_instance(prim, root, stop, info, out)
            return _PRUNE
        type_name = prim.GetTypeName()
        if type_name == "PointInstancer" or (type_name and prim.IsA(UsdGeom.PointInstancer)):
            self.visit_point_instancer(prim, root, stop, info, out)
            return _PRUNE  # its children are drawn only through it
        if type_name in GPRIMS:
            if info is None or info.purpose in self.purposes:
                geom = self.geom(prim, type_name, stop)
                if geom is not None:
                    m = self.rel(prim, root)
                    if self.finite(prim, m):
                        out.append(Part(geom, m[None], np.full((1, 3), np.nan), np.full(1, np.nan),
                                        str(path), looks=self.looks(prim, geom)))
        elif type_name and prim.IsA(UsdGeom.Gprim):
            self.warn(path, f"not drawn: {type_name} is not supported by the rasteriser")
        return info

    def finite(self, prim, m) -> bool:
        """Whether the transform `m` of `prim` is finite; else a warning naming it (it is not drawn)."""
        if np.all(np.isfinite(m)):
            return True
        self.warn(prim.GetPath(), "not drawn: its transform is not finite (an xformOp on it or an ancestor "
                                  "holds nan or inf)")
        return False

    def visit_instance(self, prim, root, stop, info, out: list) -> None:
        proto = prim.GetPrototype()
        key = (str(proto.GetPath()), getattr(info, "purpose", None), getattr(info, "isInheritable", None))
        parts = self.proto_parts.get(key)
        if parts is None:
            parts = []
            self.proto_alias.append((str(proto.GetPath()), str(prim.GetPath())))
            try:
                self.walk_children(proto, proto, proto, info, parts)
            finally:
                self.proto_alias.pop()
            self.proto_parts[key] = parts
        if not parts:
            return
        w = self.rel(prim, root)
        if not self.finite(prim, w):
            return
        color = self.inherited_constant(prim, "displayColor", stop)
        opac = self.inherited_constant(prim, "displayOpacity", stop)
        ppath, ipath = str(proto.GetPath()), str(prim.GetPath())
        # bindings on the instance or above it reach the prototype's gprims: resolved by USD on the
        # instance proxies (the same for every instance under the same bindings, unless collections)
        chain, collections = self.mr.chain(prim)
        for p in parts:
            cols = p.colors
            if color is not None:
                cols = cols.copy()
                cols[np.isnan(cols[:, 0])] = color
            ops = p.opacity
            if opac is not None:
                ops = ops.copy()
                ops[np.isnan(ops)] = opac
            looks = p.looks
            proxy = ipath + p.path[len(ppath):]
            if chain:
                key = None if collections else (p.path, chain)
                looks = self.looks_cache.get(key) if key is not None else None
                if looks is None:
                    looks = self.looks(self.stage.GetPrimAtPath(proxy), p.geom)
                    if key is not None:
                        self.looks_cache[key] = looks
            out.append(Part(p.geom, w @ p.mats, cols, ops, proxy, False, looks))

    def visit_point_instancer(self, prim, root, stop, info, out: list) -> None:
        from pxr import UsdGeom

        pi = UsdGeom.PointInstancer(prim)
        path = prim.GetPath()
        if str(path) in self.pi_active:  # reached again through its own prototypes
            self.pi_cycle = True
            self.warn(path, "not drawn inside its own prototype (a prototype of it holds it)")
            return
        targets = list(pi.GetPrototypesRel().GetForwardedTargets())
        self.pi_targets.update(str(t) for t in targets)
        for t in targets:
            if path.HasPrefix(t):
                self.pi_cycle = True
                self.warn(path, f"prototype {t} is this PointInstancer itself or one of its ancestors; "
                                "its instances of it are not drawn")
        proto_idx = pi.GetProtoIndicesAttr().Get(self.time)
        if proto_idx is None or len(proto_idx) == 0:
            return
        proto_idx = np.asarray(proto_idx, dtype=np.int64)
        n = len(proto_idx)
        problem = point_instancer_problem(pi, self.time, proto_idx, len(targets))
        if problem:
            self.warn(path, f"not drawn: {problem}")
            return
        xf = pi.ComputeInstanceTransformsAtTime(self.time, self.time, UsdGeom.PointInstancer.IncludeProtoXform,
                                                UsdGeom.PointInstancer.IgnoreMask)
        if xf is None or len(xf) != n:
            self.warn(path, f"not drawn: instance transforms could not be computed for {n} protoIndices "
                            "(positions, orientations or scales have the wrong length?)")
            return
        mats = from_gf_array(xf)
        if not np.all(np.isfinite(mats)):
            bad = np.nonzero(~np.all(np.isfinite(mats), axis=(1, 2)))[0]
            self.warn(path, f"{len(bad)} instances with non-finite transforms are not drawn (first: {bad[0]})")
        keep = np.all(np.isfinite(mats), axis=(1, 2))
        mask = pi.ComputeMaskAtTime(self.time)
        if mask is not None and len(mask) == n:
            keep &= np.asarray(mask, dtype=bool)
        out_of_range = (proto_idx < 0) | (proto_idx >= len(targets))
        if np.any(out_of_range & keep):
            self.warn(path, f"{int(np.count_nonzero(out_of_range & keep))} instances have protoIndices outside "
                            f"0..{len(targets) - 1} and are not drawn")
        inst_colors = self.per_instance(prim, "displayColor", n, 3)
        inst_opac = self.per_instance(prim, "displayOpacity", n, 0)
        pi_color = self.inherited_constant(prim, "displayColor", stop)
        pi_opac = self.inherited_constant(prim, "displayOpacity", stop)
        w = self.rel(prim, root)
        if not self.finite(prim, w):
            return
        for j, target in enumerate(targets):
            sel = np.nonzero(keep & (proto_idx == j))[0]
            if not sel.size or path.HasPrefix(target):
                continue
            tprim = self.stage.GetPrimAtPath(target)
            if not tprim or not tprim.IsActive():
                self.warn(path, f"prototype {target} does not exist; {sel.size} instances are not drawn")
                continue
            self.pi_active.add(str(path))
            try:
                parts = self.pi_prototype(tprim)
            finally:
                self.pi_active.discard(str(path))
            a = w @ mats[sel]  # (s, 4, 4)
            for p in parts:
                k = len(p.mats)
                m = (a[:, None] @ p.mats[None]).reshape(-1, 4, 4)
                cols = np.broadcast_to(p.colors, (sel.size, k, 3)).copy()
                fill = np.isnan(cols[..., 0])
                if inst_colors is not None:
                    src = np.broadcast_to(inst_colors[sel][:, None, :], cols.shape)
                    cols[fill] = src[fill]
                elif pi_color is not None:
                    cols[fill] = pi_color
                ops = np.broadcast_to(p.opacity, (sel.size, k)).copy()
                fill = np.isnan(ops)
                if inst_opac is not None:
                    ops[fill] = np.broadcast_to(inst_opac[sel][:, None], ops.shape)[fill]
                elif pi_opac is not None:
                    ops[fill] = pi_opac
                out.append(Part(p.geom, m, cols.reshape(-1, 3), ops.reshape(-1), p.path, False, p.looks))

    def pi_prototype(self, tprim) -> list:
        from pxr import UsdGeom

        parent = tprim.GetParent()
        pinfo = None
        pimg = UsdGeom.Imageable(parent) if parent else None
        if pimg:
            pinfo = pimg.ComputePurposeInfo()
        key = ("pi", str(tprim.GetPath()), getattr(pinfo, "purpose", None), getattr(pinfo, "isInheritable", None))
        parts = self.proto_parts.get(key)
        if parts is None:
            parts = []
            # visibility counts from the prototype root down, the root included; its ancestors' does
            # not (UsdImaging's point instancer adapter: prototypes are often kept under an invisible
            # Scope so that they are drawn only through the instancer)
            self.visit(tprim, tprim, parent, pinfo, parts)
            self.proto_parts[key] = parts
        return parts

    # primvars
    def inherited_constant(self, prim, name: str, stop):
        """A constant primvar on `prim` or an ancestor below `stop` (exclusive).

        The ancestors' answers are memoised (per extraction, so per time): 100k instances
        under one group ask the group once, not 100k times. Walks up without recursion."""
        keys = []
        result = None
        p = prim
        while p and p != stop and p != self.pseudo:
            own = self._own_constant(p, name)
            if own is not None:
                result = own
                break
            parent = p.GetParent()
            key = (parent.GetPath() if parent else None, name, stop.GetPath() if stop else None)
            if key in self.inherited_cache:
                result = self.inherited_cache[key]
                break
            keys.append(key)
            p = parent
        for key in keys:
            self.inherited_cache[key] = result
        return result

    def _own_constant(self, p, name: str):
        from pxr import UsdGeom

        pv = UsdGeom.PrimvarsAPI(p).GetPrimvar(name)
        if pv and pv.HasValue() and pv.GetInterpolation() == UsdGeom.Tokens.constant:
            v = pv.ComputeFlattened(self.time)
            if v is None:
                return None
            if pv.GetTypeName().isArray:  # an array: its first element (a Vec3f, a float)
                if not len(v):
                    return None
                v = v[0]
            # a scalar ``color3f`` is one Vec3f (not three values to take the first of)
            val = np.asarray(v, dtype=np.float64).ravel()
            if val.size and np.all(np.isfinite(val)):
                val.flags.writeable = False  # shared between the prims that inherit it
                return val if val.size > 1 else float(val[0])
        return None

    def per_instance(self, prim, name: str, n: int, width: int):
        from pxr import UsdGeom

        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
        if not (pv and pv.HasValue()) or pv.GetInterpolation() not in (UsdGeom.Tokens.vertex,
                                                                        UsdGeom.Tokens.varying):
            return None
        v = pv.ComputeFlattened(self.time) if pv.GetTypeName().isArray else None
        if v is None or len(v) != n:
            self.warn(prim.GetPath(), f"primvars:{name} has {0 if v is None else len(v)} values for "
                                      f"{n} instances; ignored")
            return None
        a = np.asarray(v, dtype=np.float64)
        return a.reshape(n, width) if width else a.reshape(n)

    def own_primvar(self, prim, name: str):
        """(interpolation, flattened values) of the gprim's own primvar, or None."""
        from pxr import UsdGeom

        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
        if not (pv and pv.HasValue()):
            return None
        v = pv.ComputeFlattened(self.time)
        if v is None:
            return None
        a = np.asarray(v, dtype=np.float64)
        if a.size == 0:
            return None
        return str(pv.GetInterpolation()), a

    # geometry
    def geom(self, prim, type_name: str, stop) -> _Geom | None:
        key = str(prim.GetPath())
        if key in self.geoms:
            return self.geoms[key]
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # huge values: checked, said once
                g = self.mesh(prim, stop) if type_name == "Mesh" else self.implicit(prim, type_name, stop)
        except _Skip as exc:
            self.warn(prim.GetPath(), f"skipped: {exc}")
            g = None
        self.geoms[key] = g
        return g

    def shading(self, prim, stop, counts: dict):
        """
        displayColor and displayOpacity of a gprim: its own primvars checked against `counts`,
        else inherited constants. (A bound material is the batch's: see `looks`.)
        """
        out = {}
        for name, width in (("displayColor", 3), ("displayOpacity", 1)):
            own = self.own_primvar(prim, name)
            if own is not None:
                interp, a = own
                a = a.reshape(-1, width) if a.size % width == 0 else None
                want = counts.get(interp)
                if a is None or want is None or (interp != "constant" and len(a) != want) or \
                        not np.all(np.isfinite(a)):
                    n = "?" if a is None else len(a)
                    self.warn(prim.GetPath(), f"primvars:{name} ({interp}) has {n} values, "
                                              f"expected {want if want is not None else 'constant'}; ignored")
                    own = None
                else:
                    own = (interp, a if width > 1 else a[:, 0])
            if own is None:
                c = self.inherited_constant(prim.GetParent(), name, stop) if prim.GetParent() else None
                if c is not None:
                    own = ("constant", np.asarray(c, dtype=np.float64).reshape(1, -1) if width > 1
                           else np.array([c], dtype=np.float64))
            out[name] = own
        return out["displayColor"], out["displayOpacity"]

    # materials
    def looks(self, prim, geom) -> tuple:
        """The materials bound to `prim` (a gprim or its instance proxy) and to each of its GeomSubsets."""
        first = self.mr.material_of(prim)
        rest = []
        for _faces, name in geom.subsets:
            sub = prim.GetChild(name)
            rest.append(self.mr.material_of(sub) if sub else first)
        return (first, *rest)

    def reader_primvars(self, prim, stop, sizes: dict) -> dict:
        """
        The primvars of `prim` that material primvar readers may read: name -> (interpolation,
        (k, w) float64), checked against `sizes`; inherited constants too.
        """
        out = {}
        for name in sorted(self.reader_names):
            own = self.own_primvar(prim, name)
            if own is not None:
                interp, a = own
                want = sizes.get(interp)
                a2 = a.reshape(want if interp != "constant" else 1, -1) if want and a.size % want == 0 else None
                if a2 is None or not np.all(np.isfinite(a2)):
                    self.warn(prim.GetPath(), f"primvars:{name} ({interp}) has {a.size} values, which do not "
                                              f"divide into {sizes.get(interp, '?')}; ignored")
                    continue
                out[name] = (interp, a2)
                continue
            c = self.inherited_constant(prim.GetParent(), name, stop) if prim.GetParent() else None
            if c is not None:
                out[name] = ("constant", np.asarray(c, dtype=np.float64).reshape(1, -1))
        return out

    def subsets(self, prim, nfaces: int) -> tuple:
        """The ``materialBind`` GeomSubsets of a mesh: ((face indices, subset name), ...), checked."""
        from pxr import UsdShade

        out = []
        for sub in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
            idx = sub.GetIndicesAttr().Get(self.time)
            idx = np.asarray(idx if idx is not None else [], dtype=np.int64)
            bad = (idx < 0) | (idx >= nfaces)
            if bad.any():
                self.warn(sub.GetPrim().GetPath(), f"{int(bad.sum())} face indices are outside 0..{nfaces - 1}; "
                                                   "ignored")
                idx = idx[~bad]
            out.append((idx, sub.GetPrim().GetName()))
        return tuple(out)

    def mesh(self, prim, stop) -> _Geom:
        from pxr import UsdGeom

        mesh = UsdGeom.Mesh(prim)
        t = self.time
        pts = mesh.GetPointsAttr().Get(t)
        if pts is None or len(pts) == 0:
            raise _Skip("the mesh has no points")
        p = _view(pts, np.float32).reshape(-1, 3)  # USD's arrays as they are (float32, int32): no copies
        if not np.all(np.isfinite(p)):
            raise _Skip(f"{int(np.count_nonzero(~np.all(np.isfinite(p), axis=1)))} points are not finite")
        counts = _view(mesh.GetFaceVertexCountsAttr().Get(t), np.int32)
        idx = _view(mesh.GetFaceVertexIndicesAttr().Get(t), np.int32)
        holes = mesh.GetHoleIndicesAttr().Get(t)
        left = mesh.GetOrientationAttr().Get(t) == UsdGeom.Tokens.leftHanded
        nrm = self.own_primvar(prim, "normals")
        if nrm is None:
            a = mesh.GetNormalsAttr().Get(t)
            if a is not None and len(a):
                nrm = (str(mesh.GetNormalsInterpolation()), _view(a, np.float32))
        smooth = mesh.GetSubdivisionSchemeAttr().Get(t) != UsdGeom.Tokens.none
        g = self.polygons(prim, stop, p, counts, idx, None if holes is None else np.asarray(holes), left, nrm,
                          smooth, bool(mesh.GetDoubleSidedAttr().Get(t)), implicit=False)
        g.subsets = self.subsets(prim, len(counts))
        return g

    def implicit(self, prim, type_name: str, stop) -> _Geom:
        from pxr import UsdGeom

        t = self.time

        def num(name):
            attr = prim.GetAttribute(name)
            v = attr.Get(t) if attr else None
            if v is None:
                raise _Skip(f"{name} has no value")
            v = float(v)
            if not math.isfinite(v):
                raise _Skip(f"{name} = {v:g} is not finite")
            if abs(v) > 1e30:  # the rasteriser works in float32
                raise _Skip(f"{name} = {v:g} is too large to draw (more than 1e30)")
            if name in ("radiusTop", "radiusBottom") and type_name == "Cylinder_1":
                if v < 0:  # one zero radius is an apex
                    raise _Skip(f"{name} must be >= 0, got {v:g}")
            elif name == "height" and type_name in ("Capsule", "Capsule_1"):
                if v < 0:
                    raise _Skip(f"height must be >= 0, got {v:g}")
            elif not v > 0:
                raise _Skip(f"{name} must be > 0, got {v:g}")
            return v

        def axis():
            a = prim.GetAttribute("axis")
            v = a.Get(t) if a else None
            return str(v) if v in ("X", "Y", "Z") else "Z"

        values = {n: (axis() if n == "axis" else num(n)) for n in IMPLICIT_PARAMS[type_name]}
        key = (type_name,) + tuple(values.values())
        double_sided = bool(UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get(t))
        shared = self.implicit_cache.get(key)
        if shared is None:
            try:
                m = _implicit_mesh(type_name, values)
            except ValueError as exc:
                raise _Skip(f"cannot tessellate the {type_name}: {exc}") from None
            nrm = None if m.normals is None else (m.normals_interpolation,
                                                  np.asarray(m.normals, dtype=np.float64))
            g = self.polygons(prim, stop, m.points, m.face_vertex_counts, m.face_vertex_indices, None, False, nrm,
                              True, double_sided, implicit=True)
            self.implicit_cache[key] = g
            return g
        # same parameters as an earlier gprim: share its arrays, resolve this prim's own colours
        color, opac = self.shading(prim, stop, {"constant": 1})
        pvs = {k: np.asarray(a[0], dtype=np.float32) for k, (_i, a) in
               self.reader_primvars(prim, stop, {"constant": 1}).items()}
        return _Geom(points=shared.points, triangles=shared.triangles, normals=shared.normals, colors=None,
                     opacity=None, color=None if color is None else tuple(float(x) for x in color[1][0]),
                     opacity_const=None if opac is None else float(opac[1][0]), double_sided=double_sided,
                     path=str(prim.GetPath()), faces=shared.faces, primvars=pvs)

    def polygons(self, prim, stop, p, counts, idx, holes, left, nrm, smooth, double_sided, implicit) -> _Geom:
        """Triangulate a polygon mesh and lay out its colours, opacity and normals for one batch."""
        # float32 or float64 points and int32 or int64 indices as they come (a mesh's from USD, an
        # implicit surface's from the tessellation): each array is read once more at most, and the
        # batch's float32 / int32 arrays are the same memory where they already are
        p = np.asarray(p)
        if p.dtype not in (np.float32, np.float64):
            p = p.astype(np.float64)
        counts = _view(counts, np.int64)
        idx = _view(idx, np.int64)
        try:
            tri = _tess.triangulate(counts, idx, len(p), holes=holes, left_handed=left)
        except ValueError as exc:
            raise _Skip(str(exc)) from None
        if tri.skipped_faces:
            self.warn(prim.GetPath(), f"{tri.skipped_faces} faces with fewer than 3 vertices are not drawn")
        if len(tri.triangles) == 0:
            raise _Skip("the mesh has no faces to draw")
        area = _tess.area_check(p, tri.triangles)
        if area == "overflow":
            raise _Skip("the geometry is too large to draw (its area overflows a float)")
        if area == "degenerate":
            raise _Skip("the geometry is degenerate (zero area)")
        nf, nfv = len(counts), len(idx)
        sizes = {"constant": 1, "uniform": nf, "vertex": len(p), "varying": len(p), "faceVarying": nfv}
        color, opac = self.shading(prim, stop, {"constant": 1} if implicit else sizes)
        pvs = self.reader_primvars(prim, stop, {"constant": 1} if implicit else sizes)
        if nrm is not None:
            interp, a = nrm
            a = a.reshape(-1, 3)
            if interp == "constant" or interp not in sizes or len(a) != sizes[interp] or \
                    not np.all(np.isfinite(a)):
                self.warn(prim.GetPath(), f"normals ({interp}) has {len(a)} values, expected "
                                          f"{sizes.get(interp, '?')}; computed instead")
                nrm = None
            else:
                nrm = (interp, a)
        interps = {x[0] for x in (color, opac, nrm) if x is not None} | {x[0] for x in pvs.values()}
        unweld = bool(interps & {"uniform", "faceVarying"})
        corner_face = np.repeat(np.arange(nf), counts) if "uniform" in interps else None

        def gather(interp, a):
            if not unweld:
                return a  # vertex / varying
            if interp in ("vertex", "varying"):
                return a[idx]
            if interp == "uniform":
                return a[corner_face]
            return a  # faceVarying

        normals = None
        if nrm is not None:
            normals = gather(*nrm)
        elif smooth:
            sm = _tess.smooth_normals(p, tri.triangles)
            normals = sm[idx] if unweld else sm
        kw = dict(colors=None, color=None, opacity=None, opacity_const=None)
        if color is not None:
            if color[0] == "constant":
                kw["color"] = tuple(float(x) for x in color[1][0])
            else:
                kw["colors"] = gather(*color)
        if opac is not None:
            if opac[0] == "constant":
                kw["opacity_const"] = float(opac[1][0])
            else:
                kw["opacity"] = gather(*opac)
        pts, tris = (p[idx], tri.corners) if unweld else (p, tri.triangles)
        # stored as the batch will hold them (float32 / int32), so batches share these arrays
        f32 = lambda a: None if a is None else np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
        kw["colors"], kw["opacity"] = f32(kw["colors"]), f32(kw["opacity"])
        kw["primvars"] = {name: (np.asarray(a[0], dtype=np.float32) if interp == "constant" else f32(gather(interp, a)))
                          for name, (interp, a) in pvs.items()}
        return _Geom(points=f32(pts), triangles=np.ascontiguousarray(tris, dtype=np.int32), normals=f32(normals),
                     double_sided=double_sided, path=str(prim.GetPath()), faces=tri.faces, **kw)


class _Skip(Exception):
    """A prim that cannot be drawn; the message goes into a warning."""


def _view(a, dtype) -> np.ndarray:
    """
    USD array `a` (a Vt array, a list, None) as a numpy array: Vt arrays of float32 or int32 (points,
    normals, indices) as views of their own memory, read-only; others converted to `dtype`.
    """
    if a is None or len(a) == 0:
        return np.zeros(0, dtype)
    v = np.asarray(a)
    if v.dtype not in (np.float32, np.float64, np.int32, np.int64) or v.dtype.kind != np.dtype(dtype).kind:
        v = np.asarray(v, dtype=dtype)
    return v


_PRUNE = object()  # _visit_one: do not walk the prim's children


def tf_text(exc) -> str:
    """The first message of a USD error, on one line, without USD's source location."""
    import re

    text = str(exc).strip()
    msgs = re.findall(r"Error in '.*?' at line \d+ in file .*? : '(.*?)'\s*(?=Error in '|\Z)", text, re.S)
    msg = " ".join((msgs[0] if msgs else text.splitlines()[-1] if text else "USD error").split())
    msg = msg.replace(" Returning identity matrix.", "")
    return (msg[:297] + "...") if len(msg) > 300 else msg


def _short_path(path) -> str:
    """A prim path short enough for a message: the first three and the last two names of a deep one."""
    names = str(path).strip("/").split("/")
    return str(path) if len(names) <= 8 else "/" + "/".join(names[:3] + ["..."] + names[-2:])


# --------------------------------------------------------------------------- implicit surfaces


IMPLICIT_PARAMS = {
    "Cube": ("size",),
    "Sphere": ("radius",),
    "Plane": ("width", "length", "axis"),
    "Cylinder": ("radius", "height", "axis"),
    "Cone": ("radius", "height", "axis"),
    "Cylinder_1": ("radiusBottom", "radiusTop", "height", "axis"),
    "Capsule": ("radius", "height", "axis"),
    "Capsule_1": ("radiusBottom", "radiusTop", "height", "axis"),
}


def _implicit_mesh(type_name: str, v: dict):
    """The ``meshes.MeshData`` of an implicit gprim per its schema (fallbacks as UsdGeom documents them: Cube size 2, Cylinder/Cone height 2, radius 1)."""
    if type_name == "Cube":
        return _prims.cube_mesh(v["size"])
    if type_name == "Sphere":
        return _prims.uv_sphere(v["radius"], SEGMENTS, RINGS)
    if type_name == "Plane":
        return _prims.plane_mesh(v["width"], v["length"], v["axis"])
    if type_name == "Cylinder":
        return _prims.cylinder_mesh(v["radius"], v["radius"], v["height"], SEGMENTS, v["axis"], True, True)
    if type_name == "Cone":
        return _prims.cylinder_mesh(v["radius"], 0.0, v["height"], SEGMENTS, v["axis"], True, True)
    if type_name == "Cylinder_1":
        return _prims.cylinder_mesh(v["radiusBottom"], v["radiusTop"], v["height"], SEGMENTS, v["axis"], True, True)
    if type_name == "Capsule":
        return _prims.capsule_mesh(v["radius"], v["height"], SEGMENTS, RINGS // 2, v["axis"])
    if type_name == "Capsule_1":
        return _prims.capsule_mesh(v["radiusBottom"], v["height"], SEGMENTS, RINGS // 2, v["axis"],
                                   radius_top=v["radiusTop"])
    raise ValueError(f"{type_name} is not an implicit gprim")


# --------------------------------------------------------------------------- PointInstancers


def point_instancer_problem(pi, time, proto_idx, n_prototypes: int) -> str | None:
    """
    Why USD could not compute a PointInstancer's instance transforms, checked before asking it
    (USD only prints a warning of its own): an index outside the prototypes, or positions
    missing or of the wrong length at `time`. None when nothing is wrong.
    """
    n = len(proto_idx)
    bad = np.nonzero((proto_idx < 0) | (proto_idx >= n_prototypes))[0]
    if len(bad):
        i = int(bad[0])
        return f"protoIndices[{i}] = {int(proto_idx[i])} is not a prototype index ({n_prototypes} prototypes)"
    pos = pi.GetPositionsAttr().Get(time)
    if pos is None:
        samples = pi.GetPositionsAttr().GetTimeSamples()
        when = "at the default time" if time.IsDefault() else f"at time {time.GetValue():g}"
        hint = f" (it has time samples {samples[0]:g}..{samples[-1]:g}: give a time)" if samples else ""
        return f"positions has no value {when}{hint}"
    if len(pos) != n:
        return f"positions has {len(pos)} entries, protoIndices {n}"
    return None
