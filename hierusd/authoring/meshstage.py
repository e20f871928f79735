"""
A mesh file's contents (:class:`hierusd.geometry.meshscene.MeshScene`) authored as USD. L3.

Under the symbol's ``Geom`` prim:

- ``Geom`` is an Xform carrying the up-axis / unit conversion of the file (``rotateX:upAxis``
  of +-90 when the file's up axis is not the stage's, ``scale:units`` = file metres per unit /
  stage metres per unit), so the conversion lives on the symbol, not in the rows. A file of one
  plain mesh that needs no conversion and has no material keeps the simplest form: ``Geom`` is
  the ``Mesh``.
- Each node is an ``Xform`` named after it (``Tf.MakeValidIdentifier``, unique among siblings)
  whose ops are its local transform: ``[translate, orient, scale]`` when the file gave TRS,
  ``transform`` when it gave a matrix. The mesh of a node is one ``Mesh`` per part under it; a
  mesh drawn by several nodes is authored once, as a ``class`` prim under ``Geom/Prototypes``,
  and each node holds an ``instanceable`` internal reference to it.
- ``Mesh``: points, triangles, normals as the file gives them ("vertex"), ``extent``,
  ``subdivisionScheme = "none"``, ``primvars:st`` (and ``st1``) per vertex, vertex colours as
  ``primvars:displayColor`` (and ``displayOpacity``) per vertex, ``doubleSided`` from the material.
- Materials under ``Geom/Looks``: ``UsdPreviewSurface`` (metallic workflow) with
  ``UsdUVTexture`` readers, as the UsdPreviewSurface specification defines them
  (https://openusd.org/release/spec_usdpreviewsurface.html): base colour factor x texture
  (``scale``, sRGB) -> diffuseColor; alpha -> opacity (``MASK``: opacityThreshold = cutoff;
  ``OPAQUE``: not connected); metallic (blue) and roughness (green) of the metallicRoughness
  texture (raw) x their factors; emissive factor x texture; the normal texture through
  ``scale (2s, 2s, 2, 1)``, ``bias (-s, -s, -1, 0)``; occlusion (red) by its strength. Vertex
  colours without a base colour texture reach diffuseColor through a
  ``UsdPrimvarReader_float3`` of displayColor, which then holds ``COLOR_0 x baseColorFactor``.
- Asset paths are absolute in the stage being built and relative to the folder of the written
  layer in the file (``save_stage``, ``hierusd.usd.stageio.relative_asset_paths``); an embedded image
  (GLB) is written into ``textures/`` in that folder, named after the file and image with a hash of
  its bytes (so two files' images never collide, and writing again changes nothing).
"""
from __future__ import annotations

import hashlib
import re
import tempfile
import warnings
from pathlib import Path
from typing import Callable

import numpy as np

from .._fs import write_bytes_atomic
from ..geometry.meshes import MeshData
from ..geometry.meshscene import Material, MeshScene, ScenePart, TextureRef
from ..usd.stageio import mark_absolute_assets, relative_asset_path

TEXTURES_FOLDER = "textures"
_TMP: list[str] = []


def _warn_default(text: str) -> None:
    warnings.warn(text, stacklevel=4)


# --------------------------------------------------------------------------------------------
# asset paths
# --------------------------------------------------------------------------------------------
def layer_folder(stage, asset_dir=None) -> Path | None:
    """The folder of the layer being written: `asset_dir`, else the root layer's folder when on disk."""
    if asset_dir is not None:
        return Path(asset_dir).resolve()
    layer = stage.GetRootLayer()
    if not layer.anonymous and layer.realPath:
        return Path(layer.realPath).resolve().parent
    return None


def asset_path(stage, src, asset_dir=None) -> str:
    """
    The file `src` as the stage's root layer should name it. A layer on disk names it relative to
    its own folder (``../lib/x.usda``). An in-memory layer names it by its absolute path, so that
    the stage being built composes; ``save_stage`` (``hierusd.usd.stageio``) writes such paths
    relative to the written layer's folder.
    """
    del asset_dir
    src = str(Path(src).resolve())
    layer = stage.GetRootLayer()
    if not layer.anonymous and layer.realPath:
        return relative_asset_path(src, Path(layer.realPath).resolve().parent) or src
    mark_absolute_assets(layer)  # save_stage makes it relative to where the layer is written
    return src


def define_mesh(stage, path: str, mesh: MeshData, *, color=None):
    """
    Author `mesh` as a ``UsdGeom.Mesh`` at `path` (points, counts, indices, normals with
    their interpolation, extent, subdivisionScheme "none") and return it.

    Parameters
    ----------
    stage : Usd.Stage
    path : str
      Prim path of the new Mesh.
    mesh : MeshData
    color : (3,) float, optional
      Constant displayColor.
    """
    from pxr import Vt, UsdGeom

    gm = UsdGeom.Mesh.Define(stage, path)
    pts = np.ascontiguousarray(mesh.points, dtype=np.float32)
    gm.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    gm.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.face_vertex_counts, np.int32)))
    gm.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.face_vertex_indices, np.int32)))
    if mesh.normals is not None:
        gm.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(mesh.normals, np.float32)))
        gm.SetNormalsInterpolation(mesh.normals_interpolation)
    gm.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    # float32 bounds of the float32 points: exactly what UsdGeom computes
    gm.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(axis=0), pts.max(axis=0)])))
    if color is not None:
        from pxr import Gf, Sdf

        pv = UsdGeom.PrimvarsAPI(gm.GetPrim()).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                              UsdGeom.Tokens.constant)
        pv.Set([Gf.Vec3f(*color)])
    return gm


class _Names:
    """Valid, sibling-unique prim names."""

    def __init__(self):
        self.used: dict[str, set] = {}

    def __call__(self, parent, name: str) -> str:
        from pxr import Tf

        base = Tf.MakeValidIdentifier(str(name) or "_")
        taken = self.used.setdefault(str(parent), set())
        out, k = base, 1
        while out in taken:
            out = f"{base}_{k}"
            k += 1
        taken.add(out)
        return out


def _texture_folder(asset_dir: Path | None) -> Path:
    if asset_dir is not None:
        return Path(asset_dir) / TEXTURES_FOLDER
    if not _TMP:  # an in-memory stage: the images live as long as this process's temporary folder
        import atexit
        import shutil

        _TMP.append(tempfile.mkdtemp(prefix="hierusd_textures_"))
        atexit.register(shutil.rmtree, _TMP[0], True)
    return Path(_TMP[0])


class _Writer:
    def __init__(self, stage, scene: MeshScene, asset_dir, warn: Callable[[str], None]):
        self.stage = stage
        self.scene = scene
        self.asset_dir = None if asset_dir is None else Path(asset_dir)
        self.warn = warn
        self.names = _Names()
        self.assets: dict[int, str | None] = {}
        self.materials: dict[int, object] = {}
        self.told: set[str] = set()

    def once(self, kind: str, text: str) -> None:
        if kind not in self.told:
            self.told.add(kind)
            self.warn(f"{self.scene.source}: {text}")

    # textures -------------------------------------------------------------
    def asset(self, tex: TextureRef) -> str | None:
        key = id(tex)
        if key in self.assets:
            return self.assets[key]
        if tex.data is not None:
            digest = hashlib.sha256(tex.data).hexdigest()[:12]
            folder = _texture_folder(self.asset_dir)
            target = folder / f"{tex.name}_{digest}{tex.ext}"
            if not (target.is_file() and target.stat().st_size == len(tex.data)):
                write_bytes_atomic(target, tex.data)
            out = asset_path(self.stage, target)
        elif tex.path is not None and Path(tex.path).is_file():
            out = asset_path(self.stage, tex.path)
        else:
            self.once("missing-texture", f"texture file {tex.path} not found; its material is drawn without it")
            out = None
        self.assets[key] = out
        return out

    # materials ------------------------------------------------------------
    def material(self, index: int, looks: str, vertex_colors: bool):
        key = (index, vertex_colors)
        if key in self.materials:
            return self.materials[key]
        from pxr import Gf, Sdf, UsdShade

        m: Material = self.scene.materials[index]
        name = self.names(looks, m.name + ("_vc" if vertex_colors else ""))
        mat = UsdShade.Material.Define(self.stage, f"{looks}/{name}")
        mpath = mat.GetPath()
        sh = UsdShade.Shader.Define(self.stage, mpath.AppendChild("PreviewSurface"))
        sh.CreateIdAttr("UsdPreviewSurface")
        mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
        T = Sdf.ValueTypeNames
        sh.CreateInput("useSpecularWorkflow", T.Int).Set(0)
        readers: dict[int, object] = {}

        def reader(texcoord: int):
            if texcoord not in readers:
                r = UsdShade.Shader.Define(self.stage, mpath.AppendChild("stReader" if texcoord == 0 else
                                                                          f"st{texcoord}Reader"))
                r.CreateIdAttr("UsdPrimvarReader_float2")
                r.CreateInput("varname", T.String).Set("st" if texcoord == 0 else f"st{texcoord}")
                readers[texcoord] = r.CreateOutput("result", T.Float2)
            return readers[texcoord]

        def texture(tex: TextureRef | None, node: str, color_space: str, scale, bias=None, fallback=None):
            if tex is None:
                return None
            file = self.asset(tex)
            if file is None:
                return None
            t = UsdShade.Shader.Define(self.stage, mpath.AppendChild(node))
            t.CreateIdAttr("UsdUVTexture")
            t.CreateInput("file", T.Asset).Set(Sdf.AssetPath(file))
            t.CreateInput("st", T.Float2).ConnectToSource(reader(tex.texcoord))
            t.CreateInput("wrapS", T.Token).Set(tex.wrap_s)
            t.CreateInput("wrapT", T.Token).Set(tex.wrap_t)
            t.CreateInput("sourceColorSpace", T.Token).Set(color_space)
            t.CreateInput("scale", T.Float4).Set(Gf.Vec4f(*map(float, scale)))
            if bias is not None:
                t.CreateInput("bias", T.Float4).Set(Gf.Vec4f(*map(float, bias)))
            # an image that cannot be read gives what its factors alone give (the default is black)
            fb = np.asarray(scale, dtype=np.float64) + (0.0 if bias is None else np.asarray(bias, dtype=np.float64))
            t.CreateInput("fallback", T.Float4).Set(Gf.Vec4f(*map(float, fb if fallback is None else fallback)))
            return t

        r, g, b, a = m.base_color
        base = texture(m.base_color_texture, "baseColorTexture", "sRGB", (r, g, b, a))
        diffuse = sh.CreateInput("diffuseColor", T.Color3f)
        if base is not None:
            diffuse.ConnectToSource(base.ConnectableAPI(), "rgb", UsdShade.AttributeType.Output, T.Float3)
            if vertex_colors:
                self.once("vc-texture", "vertex colours on a textured material: the texture is drawn "
                                        "(USD's preview material cannot multiply them); they stay in displayColor")
        elif vertex_colors:
            pr = UsdShade.Shader.Define(self.stage, mpath.AppendChild("displayColorReader"))
            pr.CreateIdAttr("UsdPrimvarReader_float3")
            pr.CreateInput("varname", T.String).Set("displayColor")
            pr.CreateInput("fallback", T.Float3).Set(Gf.Vec3f(r, g, b))
            diffuse.ConnectToSource(pr.ConnectableAPI(), "result", UsdShade.AttributeType.Output, T.Float3)
        else:
            diffuse.Set(Gf.Vec3f(r, g, b))
        if m.alpha_mode in ("MASK", "BLEND"):
            op = sh.CreateInput("opacity", T.Float)
            if base is not None:
                op.ConnectToSource(base.ConnectableAPI(), "a", UsdShade.AttributeType.Output, T.Float)
            else:
                op.Set(float(a))
            if m.alpha_mode == "MASK":
                sh.CreateInput("opacityThreshold", T.Float).Set(float(m.alpha_cutoff))
        mr = texture(m.metallic_roughness_texture, "metallicRoughnessTexture", "raw",
                     (1.0, m.roughness, m.metallic, 1.0))
        for inp, ch, v in (("metallic", "b", m.metallic), ("roughness", "g", m.roughness)):
            i = sh.CreateInput(inp, T.Float)
            if mr is not None:
                i.ConnectToSource(mr.ConnectableAPI(), ch, UsdShade.AttributeType.Output, T.Float)
            else:
                i.Set(float(v))
        em = texture(m.emissive_texture, "emissiveTexture", "sRGB", (*m.emissive, 1.0))
        if em is not None:
            sh.CreateInput("emissiveColor", T.Color3f).ConnectToSource(
                em.ConnectableAPI(), "rgb", UsdShade.AttributeType.Output, T.Float3)
        elif any(e != 0 for e in m.emissive):
            sh.CreateInput("emissiveColor", T.Color3f).Set(Gf.Vec3f(*m.emissive))
        s = m.normal_scale
        nt = texture(m.normal_texture, "normalTexture", "raw", (2 * s, 2 * s, 2.0, 1.0), (-s, -s, -1.0, 0.0),
                     fallback=(0.0, 0.0, 1.0, 1.0))
        if nt is not None:
            sh.CreateInput("normal", T.Normal3f).ConnectToSource(
                nt.ConnectableAPI(), "rgb", UsdShade.AttributeType.Output, T.Float3)
        k = m.occlusion_strength
        oc = texture(m.occlusion_texture, "occlusionTexture", "raw", (k, k, k, 1.0), (1 - k, 1 - k, 1 - k, 0.0),
                     fallback=(1.0, 1.0, 1.0, 1.0))
        if oc is not None:
            sh.CreateInput("occlusion", T.Float).ConnectToSource(
                oc.ConnectableAPI(), "r", UsdShade.AttributeType.Output, T.Float)
        self.materials[key] = mat
        return mat

    # meshes ---------------------------------------------------------------
    def mesh(self, path, part: ScenePart, looks: str):
        from pxr import Sdf, UsdGeom, UsdShade, Vt

        gm = define_mesh(self.stage, path, part.mesh)
        pv = UsdGeom.PrimvarsAPI(gm.GetPrim())
        for name, st in (("st", part.st), ("st1", part.st1)):
            if st is not None:
                p = pv.CreatePrimvar(name, Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
                p.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(st, dtype=np.float32)))
        mat = self.scene.materials[part.material] if part.material is not None else None
        colors = part.colors
        if colors is not None:
            if mat is not None and mat.base_color_texture is None:
                colors = colors * np.asarray(mat.base_color[:3])[None, :]  # COLOR_0 x baseColorFactor (glTF)
            p = pv.CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex)
            p.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(colors, dtype=np.float32)))
        if part.opacity is not None:
            p = pv.CreatePrimvar("displayOpacity", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
            p.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(part.opacity, dtype=np.float32)))
        if mat is not None:
            if mat.double_sided:
                gm.CreateDoubleSidedAttr(True)
            if mat.base_color_texture is not None and part.st is None and mat.base_color_texture.texcoord == 0:
                self.once("no-uv", "a textured material on a mesh without texture coordinates")
            m = self.material(part.material, looks, part.colors is not None)
            UsdShade.MaterialBindingAPI.Apply(gm.GetPrim()).Bind(m)
        return gm


def bind_texture(stage, path, texture: str, color=None, *, on_warning: Callable[[str], None] | None = None):
    """
    Draw the image `texture` on the geometry under `path`: a UsdPreviewSurface (metallic 0,
    roughness 0.5) whose diffuseColor is the texture x `color`, authored at ``path/Looks`` and
    bound to `path` more strongly than its descendants' own materials (a URDF visual's
    ``<texture>`` over its mesh file's materials).

    Parameters
    ----------
    stage : Usd.Stage
    path : str or Sdf.Path
      The geometry's root prim.
    texture : str
      Image file.
    color : (3,) float, optional
      Linear factor on the texture.

    Returns
    -------
    material : UsdShade.Material
    """
    from pxr import Sdf, UsdShade

    p = Path(texture)
    r, g, b = (1.0, 1.0, 1.0) if color is None else tuple(float(c) for c in color)
    mat = Material(name=f"{_stem(p)}_texture", base_color=(r, g, b, 1.0), metallic=0.0, roughness=0.5,
                   base_color_texture=TextureRef(path=str(p), data=None, ext=p.suffix.lower(), name=_stem(p)))
    scene = MeshScene(source=str(p), nodes=(), meshes=(), materials=(mat,))
    w = _Writer(stage, scene, None, on_warning or _warn_default)
    path = Sdf.Path(str(path))
    looks = str(path.AppendChild("Looks"))
    if not stage.GetPrimAtPath(looks):
        from pxr import UsdGeom

        UsdGeom.Scope.Define(stage, looks)
    m = w.material(0, looks, False)
    UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath(path)).Bind(
        m, bindingStrength=UsdShade.Tokens.strongerThanDescendants)
    return m


def _stem(p: Path) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", p.stem) or "image"


def _node_ops(xf, node) -> None:
    from pxr import Gf, UsdGeom

    if node.trs is not None:
        t, q, s = node.trs
        if any(v != 0 for v in t):
            xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*t))
        if tuple(q) != (1.0, 0.0, 0.0, 0.0):
            xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Quatd(float(q[0]), Gf.Vec3d(*q[1:])))
        if tuple(s) != (1.0, 1.0, 1.0):
            xf.AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*s))
    elif not np.array_equal(node.matrix, np.eye(4)):
        xf.AddTransformOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Matrix4d(node.matrix.T.tolist()))


def define_mesh_scene(stage, path: str, scene: MeshScene, *, up_rotation: float = 0.0, scale: float = 1.0,
                      asset_dir=None, on_warning: Callable[[str], None] | None = None):
    """
    Author `scene` at `path` (the symbol's ``Geom``) and return that prim.

    Parameters
    ----------
    stage : Usd.Stage
    path : str or Sdf.Path
    scene : MeshScene
    up_rotation : float
      rotateX angle in degrees (+90: the file's +Y becomes +Z; -90: its +Z becomes +Y).
    scale : float
      Uniform scale from the file's units to the stage's.
    asset_dir : path, optional
      Folder of the layer being written (textures relative to it, embedded images under it).
    on_warning : callable, optional
      One message per kind of thing the file holds that is not kept; default ``warnings.warn``.
    """
    from pxr import Gf, Sdf, UsdGeom

    warn = on_warning or _warn_default
    w = _Writer(stage, scene, asset_dir, warn)
    for d in scene.dropped:
        w.once(d, f"not kept: {d}")
    path = Sdf.Path(str(path))
    simple = (scene.single and not scene.materials and up_rotation == 0.0 and scale == 1.0
              and np.array_equal(scene.nodes[0].matrix, np.eye(4)))
    if simple:
        part = scene.meshes[0][0]
        return w.mesh(path, part, str(path)).GetPrim()
    geom = UsdGeom.Xform.Define(stage, path)
    if up_rotation:
        geom.AddRotateXOp(UsdGeom.XformOp.PrecisionDouble, "upAxis").Set(float(up_rotation))
    if scale != 1.0:
        geom.AddScaleOp(UsdGeom.XformOp.PrecisionDouble, "units").Set(Gf.Vec3d(scale, scale, scale))
    looks = str(path.AppendChild(w.names(path, "Looks")))
    if scene.materials:
        UsdGeom.Scope.Define(stage, looks)
    w.names(path, "Prototypes")
    uses: dict[int, int] = {}
    for n in scene.nodes:
        if n.mesh is not None:
            uses[n.mesh] = uses.get(n.mesh, 0) + 1
    protos: dict[int, str] = {}
    proto_root = path.AppendChild("Prototypes")
    for mi, count in uses.items():
        if count < 2:
            continue
        if not protos:
            stage.CreateClassPrim(proto_root)
        parts = scene.meshes[mi]
        pname = w.names(proto_root, parts[0].name.rsplit("_", 1)[0] if len(parts) > 1 else parts[0].name)
        ppath = proto_root.AppendChild(pname)
        UsdGeom.Xform.Define(stage, ppath)
        for part in parts:
            w.mesh(ppath.AppendChild(w.names(ppath, part.name)), part, looks)
        protos[mi] = str(ppath)
    prim_of: dict[int, Sdf.Path] = {}
    for i, n in enumerate(scene.nodes):
        parent = path if n.parent is None else prim_of[n.parent]
        npath = parent.AppendChild(w.names(parent, n.name))
        prim_of[i] = npath
        if scene.flat:  # a trimesh file (OBJ objects / groups / materials): each piece is a Mesh of its own
            w.mesh(npath, scene.meshes[n.mesh][0], looks)
            continue
        xf = UsdGeom.Xform.Define(stage, npath)
        _node_ops(xf, n)
        if n.mesh is None:
            continue
        if n.mesh in protos:
            ref = stage.DefinePrim(npath.AppendChild(w.names(npath, Sdf.Path(protos[n.mesh]).name)), "Xform")
            ref.GetReferences().AddInternalReference(protos[n.mesh])
            ref.SetInstanceable(True)
        else:
            for part in scene.meshes[n.mesh]:
                w.mesh(npath.AppendChild(w.names(npath, part.name)), part, looks)
    return geom.GetPrim()
