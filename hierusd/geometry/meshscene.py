"""
What a mesh file holds, as plain values: a node tree with local transforms, meshes (welded points,
normals as authored, texture coordinates, vertex colours) and materials with their textures. L1:
numpy, trimesh for OBJ / STL / PLY / OFF, :mod:`hierusd.geometry.gltf` for glTF / GLB; no pxr.

:func:`read_mesh_scene` reads a file; :mod:`hierusd.authoring.meshstage` authors the result as USD.

Conventions
-----------
- Texture coordinates are USD's: (0, 0) is the bottom-left of the image. glTF's (0, 0) is the
  top-left, so ``t = 1 - v`` on reading; OBJ and PLY are bottom-left already.
- Colours are linear (glTF ``COLOR_0`` and factors, OBJ ``Kd``); 8-bit vertex colours are / 255.
- A glTF node's matrix is the spec's ``T @ R @ S`` (or its ``matrix``), column-vector form.
- ``up_axis`` / ``meters_per_unit`` of the scene are the file's convention when it has one
  (glTF: Y, 1.0) and None for formats without one (STL, PLY, OBJ, OFF).
- What cannot be kept is listed in ``MeshScene.dropped``, one entry per kind, for a warning.
"""
from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._inputs import check_input_file
from .._types import PathLike
from ..errors import InputError
from .gltf import read_gltf
from .meshes import MESH_EXTENSIONS, MeshData, read_trimesh_file

__all__ = ["TextureRef", "Material", "ScenePart", "SceneNode", "MeshScene", "read_mesh_scene", "load_mesh_file"]


@dataclass(frozen=True, eq=False)
class TextureRef:
    """
    An image a material samples.

    Attributes
    ----------
    path : str or None
      The image file, when it is a file of its own.
    data : bytes or None
      The image bytes, when embedded (a GLB's buffer view, a data URI): written as a file next
      to the output.
    ext : str
      File extension (``.png``, ``.jpg``).
    name : str
      A name for the written file (no extension).
    wrap_s, wrap_t : {"repeat", "clamp", "mirror"}
    texcoord : int
      Which texture coordinate set (0: ``primvars:st``, 1: ``primvars:st1``).
    """

    path: str | None
    data: bytes | None
    ext: str
    name: str
    wrap_s: str = "repeat"
    wrap_t: str = "repeat"
    texcoord: int = 0


@dataclass(frozen=True, eq=False)
class Material:
    """
    A metallic-roughness material (glTF's ``pbrMetallicRoughness``; OBJ/MTL maps onto it).

    Attributes
    ----------
    base_color : (4,) float
      Linear RGBA factor (glTF ``baseColorFactor``; MTL ``Kd`` and ``d``).
    base_color_texture, metallic_roughness_texture, normal_texture, occlusion_texture,
    emissive_texture : TextureRef or None
      Metallic is the blue channel, roughness the green one (glTF).
    metallic, roughness : float
    emissive : (3,) float
    normal_scale, occlusion_strength : float
    alpha_mode : {"OPAQUE", "MASK", "BLEND"}
    alpha_cutoff : float
    double_sided : bool
    """

    name: str
    base_color: tuple = (1.0, 1.0, 1.0, 1.0)
    base_color_texture: TextureRef | None = None
    metallic: float = 1.0
    roughness: float = 1.0
    metallic_roughness_texture: TextureRef | None = None
    emissive: tuple = (0.0, 0.0, 0.0)
    emissive_texture: TextureRef | None = None
    normal_texture: TextureRef | None = None
    normal_scale: float = 1.0
    occlusion_texture: TextureRef | None = None
    occlusion_strength: float = 1.0
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False


@dataclass(frozen=True, eq=False)
class ScenePart:
    """
    One mesh (a glTF primitive, an OBJ group's faces of one material, a whole STL).

    Attributes
    ----------
    name : str
    mesh : MeshData
      Points, triangles, normals as the file gives them ("vertex"), or none.
    st : (n, 2) float or None
      Per-point texture coordinates, USD orientation; `st1` the second set.
    colors : (n, 3) float or None
      Per-point linear vertex colours; `opacity` (n,) when the file has alpha below 1.
    material : int or None
      Index into ``MeshScene.materials``.
    """

    name: str
    mesh: MeshData
    st: np.ndarray | None = None
    st1: np.ndarray | None = None
    colors: np.ndarray | None = None
    opacity: np.ndarray | None = None
    material: int | None = None


@dataclass(frozen=True, eq=False)
class SceneNode:
    """A node: name as in the file, parent index, local (4, 4) matrix, the mesh it draws (or None)."""

    name: str
    parent: int | None
    matrix: np.ndarray
    mesh: int | None = None
    trs: tuple | None = None  # (translation (3,), rotation (w, x, y, z), scale (3,)) when the file gave TRS


@dataclass(frozen=True, eq=False)
class MeshScene:
    """
    A mesh file's contents.

    Attributes
    ----------
    source : str
    nodes : tuple of SceneNode
      Parents before children.
    meshes : tuple of tuple of ScenePart
      A mesh is one or more parts (glTF primitives); several nodes may draw the same mesh.
    materials : tuple of Material
    up_axis : {"Y", "Z"} or None
      The file format's convention (glTF: "Y"), None when the format has none.
    meters_per_unit : float or None
      Likewise (glTF: 1.0).
    dropped : tuple of str
      What the file holds that is not kept, one phrase per kind.
    single : bool
      One node, one mesh of one part.
    flat : bool
      Every node is a root with an identity transform drawing one part (OBJ, STL, PLY, OFF).
    """

    source: str
    nodes: tuple
    meshes: tuple
    materials: tuple = ()
    up_axis: str | None = None
    meters_per_unit: float | None = None
    dropped: tuple = ()
    single: bool = False
    flat: bool = False


# --------------------------------------------------------------------------------------------
# glTF
# --------------------------------------------------------------------------------------------
_WRAP = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
_HANDLED_EXT = {"KHR_materials_emissive_strength", "KHR_mesh_quantization"}
_UNDECODABLE = {"KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression"}


def _quat_matrix(x, y, z, w) -> np.ndarray:
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _read_gltf_scene(path: Path) -> MeshScene:
    g = read_gltf(path)
    doc = g.doc
    src = str(path)
    dropped: list[str] = []
    used = set(doc.get("extensionsUsed", []))
    need = set(doc.get("extensionsRequired", []))
    bad = (need | used) & _UNDECODABLE
    if bad:
        raise InputError(src, None, f"uses {', '.join(sorted(bad))} (compressed geometry), which is not read; "
                                    "write the file without compression")
    if doc.get("skins"):
        dropped.append(f"{len(doc['skins'])} skin(s) (the meshes are kept in their bind pose)")
    if doc.get("animations"):
        dropped.append(f"{len(doc['animations'])} animation(s)")
    if doc.get("cameras"):
        dropped.append(f"{len(doc['cameras'])} camera(s)")
    if "KHR_lights_punctual" in used:
        dropped.append("lights (KHR_lights_punctual)")
    others = sorted(used - _HANDLED_EXT - {"KHR_lights_punctual"} - _UNDECODABLE)
    if others:
        dropped.append(f"extension(s) {', '.join(others)}")

    images: dict[int, tuple] = {}

    def texture(info, what: str) -> TextureRef | None:
        if not info or "index" not in info:
            return None
        try:
            tex = doc["textures"][int(info["index"])]
        except (KeyError, IndexError, TypeError, ValueError):
            raise g.err(what, f"texture {info.get('index')!r} does not exist") from None
        source = tex.get("source")
        if source is None:
            return None
        if source not in images:
            images[source] = g.image_bytes(int(source))
        data, file, ext = images[source]
        samp = doc.get("samplers", [])[tex["sampler"]] if "sampler" in tex else {}
        iname = doc["images"][int(source)].get("name") or f"image{source}"
        return TextureRef(path=file, data=data, ext=ext, name=_file_stem(f"{path.stem}_{iname}"),
                          wrap_s=_WRAP.get(samp.get("wrapS", 10497), "repeat"),
                          wrap_t=_WRAP.get(samp.get("wrapT", 10497), "repeat"),
                          texcoord=int(info.get("texCoord", 0)))

    materials = []
    tt = False
    for i, m in enumerate(doc.get("materials", [])):
        pbr = m.get("pbrMetallicRoughness", {})
        ext = m.get("extensions", {})
        for info in [pbr.get("baseColorTexture"), pbr.get("metallicRoughnessTexture"), m.get("normalTexture"),
                     m.get("occlusionTexture"), m.get("emissiveTexture")]:
            if info and "KHR_texture_transform" in info.get("extensions", {}):
                tt = True
        strength = float(ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0))
        w = f"materials[{i}]"
        materials.append(Material(
            name=m.get("name") or f"material{i}",
            base_color=tuple(float(x) for x in pbr.get("baseColorFactor", (1, 1, 1, 1))),
            base_color_texture=texture(pbr.get("baseColorTexture"), w),
            metallic=float(pbr.get("metallicFactor", 1.0)), roughness=float(pbr.get("roughnessFactor", 1.0)),
            metallic_roughness_texture=texture(pbr.get("metallicRoughnessTexture"), w),
            emissive=tuple(float(x) * strength for x in m.get("emissiveFactor", (0, 0, 0))),
            emissive_texture=texture(m.get("emissiveTexture"), w),
            normal_texture=texture(m.get("normalTexture"), w),
            normal_scale=float((m.get("normalTexture") or {}).get("scale", 1.0)),
            occlusion_texture=texture(m.get("occlusionTexture"), w),
            occlusion_strength=float((m.get("occlusionTexture") or {}).get("strength", 1.0)),
            alpha_mode=m.get("alphaMode", "OPAQUE"), alpha_cutoff=float(m.get("alphaCutoff", 0.5)),
            double_sided=bool(m.get("doubleSided", False))))
    if tt:
        dropped.append("texture transforms (KHR_texture_transform)")

    meshes = []
    lines = morph = False
    # meshes whose primitives are the same accessors and material are one mesh (instanced):
    # exporters (trimesh among them) write a mesh per node that shares the data
    same: dict = {}
    canonical: dict[int, int] = {}
    for mi, m in enumerate(doc.get("meshes", [])):
        key = json.dumps([[p.get("attributes"), p.get("indices"), p.get("material"), p.get("mode", 4),
                           p.get("targets")] for p in m.get("primitives", [])], sort_keys=True)
        canonical[mi] = same.setdefault(key, mi)
        if canonical[mi] != mi:
            meshes.append(())
            continue
        parts = []
        for pi, p in enumerate(m.get("primitives", [])):
            mode = int(p.get("mode", 4))
            if mode not in (4, 5, 6):
                lines = True
                continue
            if p.get("targets"):
                morph = True
            attr = p.get("attributes", {})
            if "POSITION" not in attr:
                continue
            pts = g.accessor(attr["POSITION"])[:, :3].astype(np.float64)
            if "indices" in p:
                idx = g.accessor(p["indices"]).reshape(-1).astype(np.int64)
            else:
                idx = np.arange(len(pts), dtype=np.int64)
            if mode == 4:
                tris = idx[: len(idx) // 3 * 3].reshape(-1, 3)
            elif mode == 5:
                k = np.arange(len(idx) - 2)
                tris = np.stack([idx[k], idx[k + 1 + (k % 2)], idx[k + 2 - (k % 2)]], axis=1)
            else:
                tris = np.stack([np.full(len(idx) - 2, idx[0]), idx[1:-1], idx[2:]], axis=1)
            if tris.size and (tris.max() >= len(pts) or tris.min() < 0):
                raise g.err(f"meshes[{mi}].primitives[{pi}]", "index out of range of its POSITION accessor")
            nrm = interp = None
            if "NORMAL" in attr:
                n = g.accessor(attr["NORMAL"])[:, :3].astype(np.float64)
                ln = np.linalg.norm(n, axis=1, keepdims=True)
                if n.shape == pts.shape and np.isfinite(n).all() and (ln > 1e-12).all():
                    nrm, interp = n / ln, "vertex"
            st = st1 = None
            if "TEXCOORD_0" in attr:
                uv = g.accessor(attr["TEXCOORD_0"]).astype(np.float64)
                st = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)
            if "TEXCOORD_1" in attr:
                uv = g.accessor(attr["TEXCOORD_1"]).astype(np.float64)
                st1 = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)
            colors = opacity = None
            if "COLOR_0" in attr:
                c = g.accessor(attr["COLOR_0"]).astype(np.float64)
                colors = c[:, :3]
                if c.shape[1] == 4 and (c[:, 3] < 1.0).any():
                    opacity = c[:, 3]
            name = m.get("name") or f"mesh{mi}"
            parts.append(ScenePart(name=name if len(m["primitives"]) == 1 else f"{name}_{pi}",
                                   mesh=MeshData(pts, np.full(len(tris), 3), tris.reshape(-1), nrm, interp),
                                   st=st, st1=st1, colors=colors, opacity=opacity,
                                   material=p.get("material")))
        meshes.append(tuple(parts))
    if lines:
        dropped.append("points and lines primitives")
    if morph:
        dropped.append("morph targets (the base shape is kept)")

    nodes: list[SceneNode] = []
    gnodes = doc.get("nodes", [])
    scene_i = doc.get("scene", 0)
    scenes = doc.get("scenes", [])
    roots = scenes[scene_i].get("nodes", []) if scenes else [i for i in range(len(gnodes))
                                                              if not any(i in n.get("children", [])
                                                                         for n in gnodes)]
    if len(scenes) > 1:
        dropped.append(f"{len(scenes) - 1} scene(s) other than the default one")
    stack = [(r, None) for r in reversed(roots)]
    seen = set()
    while stack:
        i, parent = stack.pop()
        if i in seen:
            raise g.err(f"nodes[{i}]", "is reached twice (glTF nodes form a tree)")
        seen.add(i)
        n = gnodes[i]
        trs = None
        if "matrix" in n:
            mat = np.array(n["matrix"], dtype=np.float64).reshape(4, 4).T
        else:
            t = np.array(n.get("translation", (0, 0, 0)), dtype=np.float64)
            x, y, z, w = (float(v) for v in n.get("rotation", (0, 0, 0, 1)))
            s = np.array(n.get("scale", (1, 1, 1)), dtype=np.float64)
            mat = np.eye(4)
            mat[:3, :3] = _quat_matrix(x, y, z, w) * s[None, :]
            mat[:3, 3] = t
            trs = (tuple(t), (w, x, y, z), tuple(s))
        if not np.isfinite(mat).all():
            raise g.err(f"nodes[{i}]", "has a non-finite transform")
        mesh = n.get("mesh")
        mesh = None if mesh is None else canonical.get(int(mesh), int(mesh))
        idx = len(nodes)
        nodes.append(SceneNode(name=n.get("name") or f"node{i}", parent=parent, matrix=mat,
                               mesh=None if mesh is None or not meshes[mesh] else int(mesh), trs=trs))
        for c in reversed(n.get("children", [])):
            stack.append((c, idx))
    if not any(nd.mesh is not None for nd in nodes):
        raise InputError(src, None, "contains no triangles")
    return MeshScene(source=src, nodes=tuple(nodes), meshes=tuple(meshes), materials=tuple(materials),
                     up_axis="Y", meters_per_unit=1.0, dropped=tuple(dropped))


def _file_stem(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", text)


# --------------------------------------------------------------------------------------------
# OBJ / STL / PLY / OFF through trimesh
# --------------------------------------------------------------------------------------------
def _read_mtl(obj: Path) -> dict[str, Material]:
    """The materials of an OBJ's ``mtllib`` files: Kd, d (or Tr), Ke, map_Kd (others ignored)."""
    out: dict[str, Material] = {}
    try:
        text = obj.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return out
    libs = [ln.split(None, 1)[1].strip() for ln in text.splitlines() if ln.startswith("mtllib ")]
    for lib in libs:
        p = obj.parent / lib
        try:
            mtl = p.read_text(encoding="utf-8", errors="replace")
        except OSError:
            continue
        cur: dict | None = None

        def close():
            if cur is not None:
                out[cur["name"]] = _mtl_material(cur, p)

        for raw in mtl.splitlines():
            parts = raw.strip().split()
            if not parts or parts[0].startswith("#"):
                continue
            key = parts[0]
            if key == "newmtl":
                close()
                cur = {"name": " ".join(parts[1:])}
            elif cur is not None and len(parts) > 1:
                cur[key] = parts[1:]
        close()
    return out


def _mtl_material(m: dict, mtl: Path) -> Material:
    def num(key, n, default):
        try:
            vals = [float(x) for x in m[key][:n]]
            return tuple(vals) if n > 1 else vals[0]
        except (KeyError, ValueError, IndexError):
            return default

    kd = num("Kd", 3, (0.8, 0.8, 0.8))
    d = num("d", 1, None)
    if d is None:
        tr = num("Tr", 1, None)
        d = 1.0 - tr if tr is not None else 1.0
    tex = None
    if "map_Kd" in m:
        args = m["map_Kd"]
        fn = args[-1]  # options (-o, -s ...) come first
        p = (mtl.parent / fn)
        tex = TextureRef(path=os.path.normpath(str(p)), data=None, ext=p.suffix.lower(), name=_file_stem(p.stem))
    ns = num("Ns", 1, None)
    # Blinn-Phong exponent -> roughness: the usual sqrt(2 / (Ns + 2)); 0.5 when not given
    rough = 0.5 if ns is None else float(min(1.0, max(0.0, math.sqrt(2.0 / (max(ns, 0.0) + 2.0)))))
    return Material(name=m["name"], base_color=(*kd, float(d)), base_color_texture=tex, metallic=0.0,
                    roughness=rough, emissive=num("Ke", 3, (0.0, 0.0, 0.0)),
                    alpha_mode="BLEND" if d < 1.0 else "OPAQUE")


def _read_trimesh_scene(path: Path) -> MeshScene:
    src = str(path)
    mtl = _read_mtl(path) if path.suffix.lower() == ".obj" else {}
    mat_index: dict[str, int] = {}
    materials: list[Material] = []
    parts: list[ScenePart] = []
    for g in read_trimesh_file(path):
        mat = None
        if g["material"] in mtl:
            if g["material"] not in mat_index:
                mat_index[g["material"]] = len(materials)
                materials.append(mtl[g["material"]])
            mat = mat_index[g["material"]]
        rgba = g["colors"]
        faces = g["faces"]
        parts.append(ScenePart(
            name=g["name"], mesh=MeshData(g["vertices"], np.full(len(faces), 3), faces.reshape(-1), g["normals"],
                                          None if g["normals"] is None else "vertex"),
            st=g["uv"], colors=None if rgba is None else rgba[:, :3],
            opacity=None if rgba is None or not (rgba[:, 3] < 1.0).any() else rgba[:, 3], material=mat))
    nodes = [SceneNode(name=p.name, parent=None, matrix=np.eye(4), mesh=i) for i, p in enumerate(parts)]
    return MeshScene(source=src, nodes=tuple(nodes), meshes=tuple((p,) for p in parts), materials=tuple(materials),
                     single=len(parts) == 1, flat=True)


def read_mesh_scene(path: PathLike) -> MeshScene:
    """
    Read a mesh file (:data:`hierusd.geometry.meshes.MESH_EXTENSIONS`) with its structure and looks.

    glTF / GLB: nodes with names and local transforms, meshes (one part per primitive) shared by
    the nodes that use them, normals, ``TEXCOORD_0/1``, ``COLOR_0``, ``pbrMetallicRoughness``
    materials and their images. OBJ (with its MTL), STL, PLY, OFF through trimesh: one node per
    OBJ object / group / material, the file's vertex normals, texture coordinates, vertex colours
    and MTL ``Kd``, ``d``, ``Ke``, ``map_Kd``.

    Raises
    ------
    InputError
      Missing, of an unknown type, unreadable, compressed glTF geometry, or no triangles.
    """
    p = Path(path)
    if p.suffix.lower() not in MESH_EXTENSIONS:
        raise InputError(p, None, f"not a mesh file (known types: {', '.join(MESH_EXTENSIONS)})")
    check_input_file(p, "a mesh file")
    if p.suffix.lower() in (".gltf", ".glb"):
        return _read_gltf_scene(p)
    return _read_trimesh_scene(p)


def load_mesh_file(path) -> MeshData:
    """
    Read a mesh file as one triangle mesh (OBJ, STL, PLY, OFF, GLB/glTF): a scene's meshes with
    their node transforms applied (:func:`hierusd.geometry.meshscene.read_mesh_scene` keeps the nodes,
    the materials and the rest).

    Coordinates are taken as they are in the file (no up-axis or unit conversion). The file's
    own vertex normals are kept ("vertex" interpolation, turned with the nodes) when every mesh
    has them; otherwise the mesh has no normals.

    Raises
    ------
    InputError
      The file is missing, of an unknown type, unreadable, or holds no triangles.
    """
    scene = read_mesh_scene(path)
    world: list[np.ndarray] = []
    parts = []
    for n in scene.nodes:
        m = n.matrix if n.parent is None else world[n.parent] @ n.matrix
        world.append(m)
        if n.mesh is not None:
            for part in scene.meshes[n.mesh]:
                parts.append(part.mesh if np.array_equal(m, np.eye(4)) else part.mesh.transformed(m))
    if len(parts) == 1:
        return parts[0]
    offsets = np.cumsum([0] + [p.n_points for p in parts])
    normals = None
    if all(p.normals is not None and p.normals_interpolation == "vertex" for p in parts):
        normals = np.concatenate([p.normals for p in parts])
    return MeshData(np.concatenate([p.points for p in parts]),
                    np.concatenate([p.face_vertex_counts for p in parts]),
                    np.concatenate([p.face_vertex_indices + o for p, o in zip(parts, offsets)]),
                    normals, None if normals is None else "vertex")
