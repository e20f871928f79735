"""
UsdShade materials as the rasteriser draws them: binding, UsdPreviewSurface networks, textures. L3.

Binding is USD's own: ``UsdShade.MaterialBindingAPI.ComputeBoundMaterial`` with the ``preview``
purpose (which falls back to ``allPurpose``), so binding strength and collection bindings
resolve as in usdview; GeomSubsets of family ``materialBind`` bind per face.

A bound material's surface must be a ``UsdPreviewSurface`` (the universal render context). Each
of its inputs is a constant or connected, through any number of interface inputs and NodeGraph
outputs (``GetValueProducingAttributes``), to a ``UsdUVTexture`` output (its ``st`` from a
``UsdPrimvarReader_float2``, through any chain of ``UsdTransform2d``, or a constant) or a
``UsdPrimvarReader_*`` output. Anything else (a MaterialX, glslfx, MDL or OSL network, another
node) is one warning naming the material and the node; such a material draws the prim's
displayColor, such an input its default.

Textures are found as USD resolves asset paths (relative to the layer that authored them,
inside ``.usdz`` packages through Ar), ``<UDIM>`` tiles 1001-1100 next to the pattern; each
file is read once per scene (:mod:`hierusd.textureio`) into one :class:`hierusd.looks.TextureSet`.
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry import looks as _looks
from ..geometry.looks import (C_BIAS, C_CHAN, C_FALLBACK, C_KIND, C_SCALE, C_SLOT, C_ST, C_TEX, C_WIDTH, C_WRAP_S,
                    C_WRAP_T, C_XF, INPUTS, K_PRIMVAR, K_TEXTURE, OUTPUTS, WIDTHS, WRAPS, Material)

PURPOSE = "preview"
READERS = ("UsdPrimvarReader_float", "UsdPrimvarReader_float2", "UsdPrimvarReader_float3",
           "UsdPrimvarReader_float4", "UsdPrimvarReader_int", "UsdPrimvarReader_normal",
           "UsdPrimvarReader_point", "UsdPrimvarReader_vector", "UsdPrimvarReader_string")
READER_WIDTH = {"UsdPrimvarReader_float": 1, "UsdPrimvarReader_int": 1, "UsdPrimvarReader_float2": 2,
                "UsdPrimvarReader_float3": 3, "UsdPrimvarReader_normal": 3, "UsdPrimvarReader_point": 3,
                "UsdPrimvarReader_vector": 3, "UsdPrimvarReader_float4": 4}
UDIM = "<UDIM>"

# the TextureSets of the last extractions: (texture keys, slots, budget) -> TextureSet (an animated
# turntable extracts once per time; its textures are read and filtered once)
_SETS: dict = {}
_SETS_KEPT = 2


class _Unsupported(Exception):
    """A node of the network the rasteriser does not evaluate (the message names it)."""


def reader_primvar_names(stage, time) -> set:
    """
    The primvars any ``UsdPrimvarReader_*`` of the stage reads (its ``varname``, followed through
    connections), and ``st``: what the tessellation keeps per vertex for the materials.
    """
    from pxr import Usd, UsdShade

    names = {"st"}
    roots = [stage.GetPseudoRoot()] + list(stage.GetPrototypes())
    for root in roots:
        for prim in Usd.PrimRange(root):
            if prim.GetTypeName() != "Shader":
                continue
            sh = UsdShade.Shader(prim)
            if str(sh.GetShaderId() or "").startswith("UsdPrimvarReader_"):
                v = _input_value(sh, "varname", time)
                if v:
                    names.add(str(v))
    return names


def _input_value(shader, name, time):
    inp = shader.GetInput(name)
    if not inp:
        return None
    attrs = inp.GetValueProducingAttributes()
    if not attrs:
        return None
    from pxr import UsdShade

    if UsdShade.Output.IsOutput(attrs[0]):
        return None
    return attrs[0].Get(time)


def _producer(shader, name):
    """``(attribute, None)`` for a value, ``(None, (shader, output name))`` for a connection, or (None, None)."""
    from pxr import UsdShade

    inp = shader.GetInput(name)
    if not inp:
        return None, None
    attrs = inp.GetValueProducingAttributes()
    if not attrs:
        return None, None
    a = attrs[0]
    if UsdShade.Output.IsOutput(a):
        return None, (UsdShade.Shader(a.GetPrim()), a.GetBaseName())
    return a, None


class MaterialResolver:
    """
    Resolves the materials of one extraction; collects their textures.

    Parameters
    ----------
    stage : Usd.Stage
    time : Usd.TimeCode
    warn : callable(path, message)
    budget : int
      Bytes for all texture pyramids (see :meth:`hierusd.looks.TextureSet.build`).
    """

    def __init__(self, stage, time, warn, budget: int = _looks.DEFAULT_TEXTURE_BUDGET):
        self.stage = stage
        self.time = time
        self.warn = warn
        self.budget = int(budget)
        self.by_path: dict = {}  # material path -> Material or None
        self.images: list = []  # (key, name, TextureImage)
        self.image_index: dict = {}
        self.slots: list = []  # per slot: tuple of image indices (UDIM: 100)
        self.slot_index: dict = {}
        self._has_binding: dict = {}
        self.any_binding = None

    # ------------------------------------------------------------------ binding

    def bound(self, prim):
        """The UsdShade.Material bound to `prim` for the preview purpose, or None."""
        from pxr import UsdShade

        mat, _rel = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(PURPOSE)
        return mat if mat else None

    def material_of(self, prim) -> Material | None:
        """The resolved material bound to `prim` (a gprim, a GeomSubset), or None."""
        mat = self.bound(prim)
        if mat is None:
            return None
        return self.resolve(mat)

    def binds(self, prim) -> tuple[bool, bool]:
        """(any material binding authored on `prim`, any collection binding) -- memoised."""
        key = prim.GetPath()
        got = self._has_binding.get(key)
        if got is None:
            names = [n for n in prim.GetPropertyNames() if n.startswith("material:binding")]
            got = (bool(names), any(n.startswith("material:binding:collection") for n in names))
            self._has_binding[key] = got
        return got

    def chain(self, prim) -> tuple:
        """
        The prims from `prim` up to the root that author bindings, as ``(paths, has collections)``:
        two instances with the same chain (and no collection binding) resolve their prototype's
        gprims to the same materials.
        """
        paths, coll = [], False
        p = prim
        while p and not p.IsPseudoRoot():
            b, c = self.binds(p)
            if b:
                paths.append(str(p.GetPath()))
                coll = coll or c
            p = p.GetParent()
        return tuple(paths), coll

    # ------------------------------------------------------------------ networks

    def resolve(self, mat) -> Material | None:
        key = str(mat.GetPath())
        if key in self.by_path:
            return self.by_path[key]
        try:
            got = self._resolve(mat)
        except _Unsupported as exc:
            self.warn(key, f"{exc}; its prims are drawn with their displayColor")
            got = None
        self.by_path[key] = got
        return got

    def _resolve(self, mat) -> Material:
        shader = mat.ComputeSurfaceSource()[0]
        if not shader:
            others = sorted({o.GetBaseName() for o in mat.GetOutputs() if o.GetBaseName().endswith(":surface")})
            what = f" (only {', '.join(others)})" if others else ""
            raise _Unsupported(f"the material has no UsdPreviewSurface surface{what}, which the rasteriser does not "
                               "read (MaterialX, glslfx, MDL and OSL networks are not evaluated)")
        sid = str(shader.GetShaderId() or "")
        if sid != "UsdPreviewSurface":
            raise _Unsupported(f"surface shader {sid or shader.GetPath()} is not a UsdPreviewSurface")
        table = _looks.default_table()
        self._primvars: list = []
        self._st_name = None
        path = str(mat.GetPath())
        for i, name in enumerate(INPUTS):
            attr, conn = _producer(shader, name)
            if conn is not None:
                try:
                    table[i] = self._connected(conn, WIDTHS[name], path)
                except _Unsupported as exc:
                    self.warn(path, f"{name}: {exc}; its default is used")
            elif attr is not None:
                v = attr.Get(self.time)
                if v is not None:
                    arr = np.asarray(v, dtype=np.float64).ravel()
                    if arr.size and np.all(np.isfinite(arr)):
                        table[i] = _looks.constant_row(arr[:WIDTHS[name]] if arr.size >= WIDTHS[name] else arr[0])
        # slot 0: the primvar the st AOV shows (the first texture's st, else "st")
        st_name = self._st_name or "st"
        order = [st_name] + [p for p in self._primvars if p != st_name]
        for row in table:
            if row[C_KIND] in (K_PRIMVAR, K_TEXTURE) and row[C_SLOT] >= 0:
                row[C_SLOT] = order.index(self._primvars[int(row[C_SLOT])])
        return Material(table=table, primvars=tuple(order), name=path)

    def _slot(self, primvar: str) -> int:
        if primvar in self._primvars:
            return self._primvars.index(primvar)
        self._primvars.append(primvar)
        return len(self._primvars) - 1

    def _connected(self, conn, width: int, mat_path: str) -> np.ndarray:
        shader, output = conn
        sid = str(shader.GetShaderId() or "")
        row = _looks.constant_row(0.0)
        if sid in READER_WIDTH:
            varname = _input_value(shader, "varname", self.time)
            if not varname:
                raise _Unsupported(f"{sid} {shader.GetPath()} has no varname")
            fb = _input_value(shader, "fallback", self.time)
            fbv = np.zeros(4) if fb is None else np.resize(np.asarray(fb, dtype=np.float64).ravel(), 4)
            row[C_KIND] = K_PRIMVAR
            row[C_SLOT] = self._slot(str(varname))
            row[C_CHAN] = 0
            row[C_WIDTH] = READER_WIDTH[sid]
            row[C_FALLBACK:C_FALLBACK + 4] = fbv
            return row
        if sid == "UsdUVTexture":
            if output not in OUTPUTS:
                raise _Unsupported(f"UsdUVTexture output {output!r} is not one of r, g, b, a, rgb")
            chan, count = OUTPUTS[output]
            return self._texture_row(shader, chan, count, mat_path)
        raise _Unsupported(f"it comes from {sid or shader.GetPath()}, which the rasteriser does not evaluate")

    def _texture_row(self, shader, chan: int, count: int, mat_path: str) -> np.ndarray:
        row = _looks.constant_row(0.0)
        fb = _input_value(shader, "fallback", self.time)
        fallback = np.array([0.0, 0.0, 0.0, 1.0]) if fb is None else np.resize(np.asarray(fb, np.float64).ravel(), 4)
        scale = _vec4(_input_value(shader, "scale", self.time), 1.0)
        bias = _vec4(_input_value(shader, "bias", self.time), 0.0)
        space = str(_input_value(shader, "sourceColorSpace", self.time) or "auto")
        if space not in ("auto", "raw", "sRGB"):
            self.warn(shader.GetPath(), f"sourceColorSpace {space!r} is not auto, raw or sRGB; auto is used")
            space = "auto"
        slot, wrap_meta = self._texture(shader, space, mat_path)
        if slot is None:  # no file: the node's fallback, as a constant
            v = fallback[chan:chan + count]
            return _looks.constant_row(v if count > 1 else v[0])
        wraps = []
        for which, meta in (("wrapS", wrap_meta[0]), ("wrapT", wrap_meta[1])):
            w = str(_input_value(shader, which, self.time) or "useMetadata")
            if w == "useMetadata":
                w = meta or "black"  # the file's own mode, else black (Storm: no opinion -> black)
            if w not in WRAPS:
                self.warn(shader.GetPath(), f"{which} {w!r} is not black, clamp, repeat, mirror or useMetadata; "
                                            "black is used")
                w = "black"
            wraps.append(WRAPS[w])
        xf, st_src = self._st(shader)
        row[C_KIND] = K_TEXTURE
        row[C_CHAN] = chan
        row[C_WIDTH] = count
        row[C_TEX] = slot
        row[C_XF:C_XF + 6] = xf
        row[C_SCALE:C_SCALE + 4] = scale
        row[C_BIAS:C_BIAS + 4] = bias
        row[C_WRAP_S], row[C_WRAP_T] = wraps
        row[C_FALLBACK:C_FALLBACK + 4] = fallback
        if isinstance(st_src, str):
            row[C_SLOT] = self._slot(st_src)
            if self._st_name is None:  # the st AOV shows the coordinates of the first texture
                self._st_name = st_src
        else:
            row[C_SLOT] = -1
            row[C_ST:C_ST + 2] = st_src
        return row

    def _st(self, shader):
        """The st a texture reads: (affine, primvar name) or (affine, constant (2,))."""
        xf = np.array(_looks.IDENTITY_XF)
        node, name = shader, "st"
        for _depth in range(32):
            attr, conn = _producer(node, name)
            if conn is None:
                v = attr.Get(self.time) if attr is not None else None
                st = np.zeros(2) if v is None else np.resize(np.asarray(v, np.float64).ravel(), 2)
                return xf, _apply(xf, st)
            src, _out = conn
            sid = str(src.GetShaderId() or "")
            if sid == "UsdTransform2d":
                xf = _compose(xf, _transform2d(src, self.time))
                node, name = src, "in"
                continue
            if sid in READER_WIDTH:
                varname = _input_value(src, "varname", self.time)
                if not varname:
                    raise _Unsupported(f"{sid} {src.GetPath()} has no varname")
                return xf, str(varname)
            raise _Unsupported(f"the st of {shader.GetPath()} comes from {sid or src.GetPath()}, which the "
                               "rasteriser does not evaluate")
        raise _Unsupported(f"the st of {shader.GetPath()} passes through more than 32 UsdTransform2d")

    # ------------------------------------------------------------------ textures

    def _texture(self, shader, space: str, mat_path: str):
        """(slot, (wrapS, wrapT) of the file's metadata) for the UsdUVTexture's file; (None, ..) when it cannot be read."""
        from pxr import Ar, Usd, UsdShade

        inp = shader.GetInput("file")
        attrs = inp.GetValueProducingAttributes() if inp else []
        if not attrs or UsdShade.Output.IsOutput(attrs[0]):
            self.warn(mat_path, f"UsdUVTexture {shader.GetPath()} has no file; its fallback is used")
            return None, (None, None)
        attr = attrs[0]
        value = attr.Get(self.time)
        authored = getattr(value, "path", "") or ""
        if not authored:
            self.warn(mat_path, f"UsdUVTexture {shader.GetPath()} has no file; its fallback is used")
            return None, (None, None)
        if UDIM in authored:
            stack = attr.GetPropertyStack(self.time) if not isinstance(self.time, float) else attr.GetPropertyStack()
            layer = stack[0].layer if stack else self.stage.GetRootLayer()
            pattern = layer.ComputeAbsolutePath(authored)
            tiles = []
            for k in range(_looks.UDIM_TILES):
                resolved = str(Ar.GetResolver().Resolve(pattern.replace(UDIM, str(1001 + k))))
                tiles.append(self._image(resolved, space, mat_path, authored) if resolved else -1)
            if all(t < 0 for t in tiles):
                self.warn(mat_path, f"texture {authored!r}: no UDIM tile (1001-1100) is found; the fallback is used")
                return None, (None, None)
            key = tuple(tiles)
            first = next(t for t in tiles if t >= 0)
        else:
            resolved = str(getattr(value, "resolvedPath", "") or "")
            if not resolved:
                self.warn(mat_path, f"texture {authored!r} is not found (relative to the layer that authors it); "
                                    "the fallback is used")
                return None, (None, None)
            t = self._image(resolved, space, mat_path, authored)
            if t < 0:
                return None, (None, None)
            key = (t,)
            first = t
        if key not in self.slot_index:
            self.slot_index[key] = len(self.slots)
            self.slots.append(key)
        del Usd
        return self.slot_index[key], self.images[first][2].wrap

    def _image(self, resolved: str, space: str, mat_path: str, authored: str) -> int:
        """Index of the decoded image of `resolved` in `self.images` (read once), -1 when it cannot be read."""
        import os

        from pxr import Ar

        from ..images.textures import read_texture  # OpenImageIO, only when a texture is read

        key = (resolved, space)
        got = self.image_index.get(key)
        if got is not None:
            return got
        try:
            if "[" in resolved and resolved.endswith("]"):  # inside a package (.usdz)
                asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
                if asset is None:
                    raise OSError("cannot be opened inside its package")
                data = bytes(asset.GetBuffer())
                img = read_texture(resolved[resolved.rindex("[") + 1:-1], data=data, color_space=space)
                ident = resolved
            else:
                img = read_texture(resolved, color_space=space)
                st = os.stat(resolved)
                ident = (resolved, st.st_mtime_ns, st.st_size)
        except OSError as exc:
            self.warn(mat_path, f"texture {authored!r} cannot be read ({exc}); the fallback is used")
            self.image_index[key] = -1
            return -1
        self.image_index[key] = len(self.images)
        self.images.append(((ident, space), resolved, img))
        return len(self.images) - 1

    def texture_set(self):
        """Every texture read, as one TextureSet (shared with an earlier extraction of the same files), or None."""
        if not self.slots:
            return None
        key = (tuple(k for k, _n, _i in self.images), tuple(self.slots), self.budget)
        got = _SETS.get(key)
        if got is None:
            got = _looks.TextureSet.build([(name, img.pixels) for _k, name, img in self.images], self.slots,
                                          self.budget)
            while len(_SETS) >= _SETS_KEPT:
                _SETS.pop(next(iter(_SETS)))
            _SETS[key] = got
        return got


# --------------------------------------------------------------------------- UsdTransform2d


def _vec4(v, default: float) -> np.ndarray:
    if v is None:
        return np.full(4, default)
    a = np.asarray(v, dtype=np.float64).ravel()
    return np.resize(a, 4) if a.size else np.full(4, default)


def _transform2d(shader, time) -> np.ndarray:
    """The affine of a UsdTransform2d: result = in x scale, rotated (counter-clockwise, degrees), translated."""
    s = _input_value(shader, "scale", time)
    r = _input_value(shader, "rotation", time)
    t = _input_value(shader, "translation", time)
    sx, sy = (1.0, 1.0) if s is None else (float(s[0]), float(s[1]))
    ang = math.radians(0.0 if r is None else float(r))
    tx, ty = (0.0, 0.0) if t is None else (float(t[0]), float(t[1]))
    c, sn = math.cos(ang), math.sin(ang)
    return np.array([c * sx, -sn * sy, tx, sn * sx, c * sy, ty])


def _compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """outer(inner(st)) as one affine (both as (a, b, c, d, e, f))."""
    a, b, c, d, e, f = outer
    A, B, C, D, E, F = inner
    return np.array([a * A + b * D, a * B + b * E, a * C + b * F + c, d * A + e * D, d * B + e * E, d * C + e * F + f])


def _apply(xf, st) -> np.ndarray:
    a, b, c, d, e, f = xf
    return np.array([a * st[0] + b * st[1] + c, d * st[0] + e * st[1] + f])


# --------------------------------------------------------------------------- per batch


def for_batch(material: Material, primvars: dict):
    """
    `material` specialised to one geometry, and the varyings it reads.

    Parameters
    ----------
    material : Material
      As resolved: ``primvars[0]`` is the primvar the ``st`` AOV shows.
    primvars : dict
      The geometry's primvars: name -> (n, w) float32 per vertex, or (w,) constant.

    Returns
    -------
    material : Material
      Rows reading a primvar the geometry lacks take the reader's fallback (a texture: st (0, 0)),
      constant primvars are folded into constants, slots renumbered to the varyings kept;
      ``st_slot`` is 0 when the geometry has the st AOV's primvar per vertex, else -1.
    varyings : (v, n, 4) float32 or None
    """
    t = material.table.copy()

    def per_vertex(name):
        v = primvars.get(name)
        return v is not None and np.ndim(v) == 2

    st_name = material.primvars[0] if material.primvars else "st"
    kept = [st_name] if per_vertex(st_name) else []
    for row in t:
        if row[C_KIND] in (K_PRIMVAR, K_TEXTURE) and row[C_SLOT] >= 0:
            name = material.primvars[int(row[C_SLOT])]
            if per_vertex(name) and name not in kept:
                kept.append(name)
    for i in range(len(t)):
        row = t[i]
        if row[C_KIND] not in (K_PRIMVAR, K_TEXTURE) or row[C_SLOT] < 0:
            continue
        name = material.primvars[int(row[C_SLOT])]
        if name in kept:
            row[C_SLOT] = kept.index(name)
            continue
        got = primvars.get(name)
        if got is None:
            const = row[C_FALLBACK:C_FALLBACK + 4].copy() if row[C_KIND] == K_PRIMVAR else np.zeros(4)
        else:
            g = np.asarray(got, np.float64).ravel()[:4]
            const = np.zeros(4)
            const[:g.size] = g
        if row[C_KIND] == K_PRIMVAR:
            w = int(row[C_WIDTH])
            t[i] = _looks.constant_row(const[:w] if w > 1 else const[0])
        else:  # a texture at a constant st, through its transform
            row[C_ST:C_ST + 2] = _apply(row[C_XF:C_XF + 6], const[:2])
            row[C_SLOT] = -1
    arrays = []
    for name in kept:
        a = np.asarray(primvars[name], dtype=np.float32)
        v = np.zeros((len(a), 4), np.float32)
        v[:, :min(4, a.shape[1])] = a[:, :4]
        arrays.append(v)
    out = Material(table=t, primvars=tuple(kept), name=material.name,
                   st_slot=0 if kept and kept[0] == st_name else -1)
    return out, (np.stack(arrays) if arrays else None)
