"""
Symbols (the notes' primitives) authored as USD prims. L3.

A symbol is authored at a path as an ``Xform`` (the symbol root) with one child, ``Geom``:

- **native gprims** where one matches exactly: Box -> ``Cube`` (size 1, scaled to
  width/height/length; a ``Mesh`` when it has more than one segment on any side),
  Sphere -> ``Sphere``, Cylinder -> ``Cylinder``, Cone with ``radius2 == 0`` -> ``Cone``;
- otherwise a ``Mesh`` (points, faceVertexCounts/Indices, normals with their interpolation,
  extent, ``subdivisionScheme = "none"``): GeoSphere, Tube, Torus, Teapot, a Cone frustum
  (``radius2 > 0``; ``Cylinder_1`` would match, but older consumers do not know it), a Box
  with segments;
- a **mesh file** is copied in with what it holds (:mod:`hierusd.authoring.meshstage`): its node tree
  as Xforms, meshes with the file's normals, texture coordinates and vertex colours, shared
  meshes instanced, materials as UsdPreviewSurface; ``Geom`` turns and scales it from the
  file's up axis and unit (glTF: Y-up metres; STL/PLY/OBJ/OFF: the ``up_axis`` and
  ``units`` / ``meters_per_unit`` parameters, default the stage's) to the stage's. A single
  plain mesh needing no conversion is ``Geom`` itself;
- a **USD file** is referenced, not copied: ``Geom`` references the file's ``prim_path`` (or
  its defaultPrim). When the file's upAxis or metersPerUnit differ from the stage's, ``Geom``
  becomes an Xform that turns/scales the reference (held by ``Geom/Asset``) to fit.

Asset paths (references, textures) are absolute in memory and written relative to the output's
folder (``hierusd.usd.stageio.relative_asset_paths``), so an output folder can be moved or committed.

Pivot convention: a symbol's origin is the centre of its base; its height runs along the
stage's up axis (3ds Max places primitives on their base). Sphere, GeoSphere and Torus are
centred (as in 3ds Max). USD gprims are centred, so a native gprim inside a symbol carries a
translate of h/2 along the up axis. Mesh files and USD files keep their own origin.

The symbol root carries no xformOps (an instance that references it authors its own), and
``extent`` is authored on every gprim; ``displayColor`` comes from ``SymbolSpec.color``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..errors import InputError
from ..geometry.meshes import MESH_EXTENSIONS
from ..geometry.meshscene import read_mesh_scene
from ..geometry.primitives import PRIMITIVE_NAMES, build_primitive, primitive_params
from ..usd.stageio import USD_EXTENSIONS
from .meshstage import asset_path, define_mesh, define_mesh_scene, layer_folder

SYMBOL_KINDS = PRIMITIVE_NAMES + ("mesh", "usd")


@dataclass(frozen=True)
class SymbolSpec:
    """
    One symbol: a primitive with parameters, a mesh file, or a USD file/prim.

    Build it with :func:`symbol_spec`, which validates and fills defaults.

    Attributes
    ----------
    kind : str
      A primitive name (see PRIMITIVE_NAMES), ``"mesh"`` (any file trimesh reads) or ``"usd"``.
    params : mapping
      Primitive parameters (validated, defaults filled in).
    source : str or None
      File path for ``mesh`` and ``usd`` symbols.
    prim_path : str or None
      Prim inside a ``usd`` source (default: its defaultPrim).
    color : (3,) float or None
      displayColor authored on the symbol.
    """

    kind: str
    params: Mapping[str, Any] = field(default_factory=dict)
    source: str | None = None
    prim_path: str | None = None
    color: tuple[float, float, float] | None = None


# --------------------------------------------------------------------------------------------
# building specs from user input
# --------------------------------------------------------------------------------------------
def _split_prim_suffix(text: str) -> tuple[str, str | None]:
    """``"robot.usda</Arm>"`` -> ("robot.usda", "/Arm")."""
    if text.endswith(">") and "<" in text:
        i = text.rindex("<")
        return text[:i], text[i + 1:-1]
    return text, None


def _file_kind(text: str) -> str | None:
    suffix = Path(_split_prim_suffix(text)[0]).suffix.lower()
    if suffix in MESH_EXTENSIONS:
        return "mesh"
    if suffix in USD_EXTENSIONS:
        return "usd"
    return None


def _check_color(color, source, where):
    if color is None:
        return None
    try:
        c = tuple(float(x) for x in color)
    except (TypeError, ValueError):
        raise InputError(source, where, f"color must be three numbers, got {color!r}") from None
    if len(c) != 3 or not all(math.isfinite(x) and x >= 0 for x in c):
        raise InputError(source, where, f"color must be three finite numbers >= 0, got {color!r}")
    return c


def symbol_spec(name_or_kind: str, params: Mapping[str, Any] | None = None, *, source=None,
                where=None, color=None) -> SymbolSpec:
    """
    Validate a symbol given by the user and fill in its defaults.

    Parameters
    ----------
    name_or_kind : str
      A primitive name (any case: box, sphere, geosphere, cylinder, cone, tube, torus, teapot),
      a file path ending in a mesh extension (``.obj .stl .ply .off .glb .gltf``) or a USD
      extension (``.usd .usda .usdc .usdz``, optionally followed by ``<prim path>``), or the
      kind ``"mesh"`` / ``"usd"`` with the path in ``params["file"]``.
    params : mapping, optional
      Primitive parameters (see ``PRIMITIVE_DEFAULTS``); numbers may be numeric strings.
      For a USD file, ``prim_path``. For a mesh file without an axis and unit convention of
      its own (STL, PLY, OBJ, OFF): ``up_axis`` (``Y`` or ``Z``, the file's up axis) and
      ``units`` (one of :data:`UNITS`) or ``meters_per_unit`` (a number > 0); each defaults to
      the stage's, i.e. no conversion. glTF/GLB files are Y-up metres by their specification
      and take neither.
    source : path, optional
      The input that names this symbol (e.g. ``symbols.csv``): used in error messages, and
      relative file paths are taken relative to its folder.
    where : str or int, optional
      Where in `source` (line, row, field), for error messages.
    color : (3,) float, optional
      displayColor, three numbers >= 0.

    Returns
    -------
    spec : SymbolSpec

    Raises
    ------
    InputError
      Unknown primitive or parameter, bad value (naming the parameter and what is allowed),
      missing file.
    """
    if not isinstance(name_or_kind, (str, os.PathLike)):
        raise InputError(source, where, f"symbol must be a primitive name or a file path, got {name_or_kind!r}")
    text = os.fspath(name_or_kind).strip()
    key = text.lower()
    params = dict(params or {})
    c = _check_color(color, source, where)
    if key in PRIMITIVE_NAMES:
        try:
            p = primitive_params(key, params)
        except ValueError as exc:
            raise InputError(source, where, str(exc)) from None
        return SymbolSpec(key, p, color=c)
    if key in ("mesh", "usd"):
        f = params.pop("file", None) or params.pop("path", None)
        if not f:
            raise InputError(source, where, f"{key} symbol needs a 'file' parameter")
        kind, path_text = key, os.fspath(f)
    else:
        kind = _file_kind(text)
        if kind is None:
            raise InputError(source, where, f"unknown symbol {text!r} (known: {', '.join(PRIMITIVE_NAMES)}, "
                             f"or a mesh file {'/'.join(MESH_EXTENSIONS)} or USD file "
                             f"{'/'.join(USD_EXTENSIONS)})")
        path_text = text
    path_text, prim = _split_prim_suffix(path_text)
    allowed = ("prim_path",) if kind == "usd" else MESH_PARAMS
    for k in params:
        if k not in allowed:
            raise InputError(source, where, f"{kind} symbol: unknown parameter {k!r} "
                             f"(allowed: {', '.join(allowed) if allowed else 'none'})")
    prim = params.get("prim_path", prim)
    if prim is not None:
        prim = str(prim)
        if not prim.startswith("/"):
            raise InputError(source, where, f"prim_path must be an absolute prim path, got {prim!r}")
    path = Path(path_text).expanduser()
    if not path.is_absolute() and source is not None and Path(os.fspath(source)).parent != Path(""):
        path = Path(os.fspath(source)).parent / path
    if not path.is_file():
        raise InputError(source, where, f"{kind} file {path_text!r} not found ({path})")
    if kind == "mesh" and _file_kind(str(path)) != "mesh" or kind == "usd" and _file_kind(str(path)) != "usd":
        raise InputError(source, where, f"{path_text!r} is not a {kind} file")
    mp = _mesh_params(params, path, source, where) if kind == "mesh" else {}
    return SymbolSpec(kind, mp, source=str(path), prim_path=prim, color=c)


UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "km": 1000.0, "in": 0.0254, "ft": 0.3048}
"""Unit names a mesh symbol's ``units`` may give, in metres."""
MESH_PARAMS = ("up_axis", "units", "meters_per_unit")
"""Parameters of a mesh-file symbol (formats without their own convention)."""


def _mesh_params(params: Mapping[str, Any], path: Path, source, where) -> dict:
    """``up_axis`` and ``meters_per_unit`` of a mesh symbol, checked (units become meters_per_unit)."""
    out: dict[str, Any] = {}
    given = {k: v for k, v in params.items() if v not in (None, "")}
    if not given:
        return out
    if path.suffix.lower() in (".gltf", ".glb"):
        raise InputError(source, where, f"{', '.join(sorted(given))}: a glTF file is Y-up and in metres by the "
                                        "glTF specification, and is converted to the stage's axis and unit; "
                                        "up_axis and units are for STL, PLY, OBJ and OFF files")
    if "up_axis" in given:
        u = str(given["up_axis"]).strip().upper()
        if u not in ("Y", "Z"):
            raise InputError(source, where, f"up_axis must be Y or Z, got {given['up_axis']!r}")
        out["up_axis"] = u
    if "units" in given and "meters_per_unit" in given:
        raise InputError(source, where, "give units or meters_per_unit, not both")
    if "units" in given:
        name = str(given["units"]).strip().lower()
        if name not in UNITS:
            raise InputError(source, where, f"units must be one of {', '.join(UNITS)}, got {given['units']!r}")
        out["meters_per_unit"] = UNITS[name]
    if "meters_per_unit" in given:
        try:
            v = float(given["meters_per_unit"])
        except (TypeError, ValueError):
            v = float("nan")
        if isinstance(given["meters_per_unit"], bool) or not (math.isfinite(v) and v > 0):
            raise InputError(source, where, f"meters_per_unit must be a number > 0, got "
                                            f"{given['meters_per_unit']!r}")
        out["meters_per_unit"] = v
    return out


# --------------------------------------------------------------------------------------------
# authoring
# --------------------------------------------------------------------------------------------
def _up_index(up_axis: str) -> int:
    u = str(up_axis).upper()
    if u not in ("Y", "Z"):
        raise ValueError(f"up_axis must be Y or Z, got {up_axis!r}")
    return 1 if u == "Y" else 2


def _author_extent(gprim) -> None:
    from pxr import Usd, UsdGeom

    ext = UsdGeom.Boundable.ComputeExtentFromPlugins(UsdGeom.Boundable(gprim), Usd.TimeCode.Default())
    gprim.CreateExtentAttr(ext)


def author_color(prim, color) -> None:
    """A constant displayColor primvar on `prim` (on an Xform: inherited by the gprims below it); none for None."""
    if color is None:
        return
    from pxr import Gf, Sdf, UsdGeom

    pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                  UsdGeom.Tokens.constant)
    pv.Set([Gf.Vec3f(*color)])


def _lift(geom, up: int, amount: float) -> None:
    from pxr import Gf

    off = [0.0, 0.0, 0.0]
    off[up] = amount
    geom.AddTranslateOp().Set(Gf.Vec3d(*off))


def define_symbol(stage, path: str, spec: SymbolSpec, *, up_axis: str = "Y", as_mesh: bool = False,
                  asset_dir=None, on_warning=None):
    """
    Author `spec` at `path` on `stage` and return the symbol's root prim (an Xform).

    The caller chooses the specifier (``class`` for symbols under ``/Symbols``): an existing
    prim at `path` keeps its specifier and becomes an Xform. The geometry is the child
    ``Geom`` (see the module docstring for what each kind becomes).

    Parameters
    ----------
    stage : Usd.Stage
    path : str
      Prim path of the symbol root.
    spec : SymbolSpec
      From :func:`symbol_spec` (a hand-made spec is validated here too).
    up_axis : {"Y", "Z"}
      The stage's up axis: heights run along it, bases sit at 0 on it.
    as_mesh : bool
      Author every primitive as a Mesh with this package's tessellation, never a native gprim.
    asset_dir : path, optional
      The folder of the layer that will hold the symbol (the output's folder): images embedded
      in a mesh file are written into its ``textures/``. Default: the root layer's folder when
      it is on disk, else a temporary folder. Asset paths are authored absolute, so the stage
      composes in memory; ``convert_table`` and ``build_model`` write them relative to the
      output's folder (``hierusd.usd.stageio.relative_asset_paths``).
    on_warning : callable, optional
      Receives one message per kind of thing a mesh file holds that cannot be kept (skins,
      animations, cameras, lights, unhandled extensions...); default ``warnings.warn``.

    Raises
    ------
    InputError
      A mesh or USD file that cannot be read, or a USD prim that does not exist.
    """
    from pxr import Gf, UsdGeom

    up = _up_index(up_axis)
    axis_token = "Y" if up == 1 else "Z"
    prim = stage.GetPrimAtPath(path)
    if prim and prim.IsValid():
        prim.SetTypeName("Xform")
        root = UsdGeom.Xform(prim)
    else:
        root = UsdGeom.Xform.Define(stage, path)
    gpath = root.GetPath().AppendChild("Geom")
    kind = spec.kind.lower()
    if kind in PRIMITIVE_NAMES:
        try:
            p = primitive_params(kind, spec.params)
        except ValueError as exc:
            raise InputError(None, str(root.GetPath()), str(exc)) from None
        geom = None
        if not as_mesh:
            if kind == "box" and p["length_segments"] == p["width_segments"] == p["height_segments"] == 1:
                geom = UsdGeom.Cube.Define(stage, gpath)
                geom.CreateSizeAttr(1.0)
                _lift(geom, up, p["height"] / 2)
                dims = [p["width"], p["length"], p["height"]] if up == 2 else [p["width"], p["height"], p["length"]]
                geom.AddScaleOp().Set(Gf.Vec3f(*dims))
            elif kind == "sphere":
                geom = UsdGeom.Sphere.Define(stage, gpath)
                geom.CreateRadiusAttr(p["radius"])
            elif kind == "cylinder":
                geom = UsdGeom.Cylinder.Define(stage, gpath)
                geom.CreateRadiusAttr(p["radius"])
                geom.CreateHeightAttr(p["height"])
                geom.CreateAxisAttr(axis_token)
                _lift(geom, up, p["height"] / 2)
            elif kind == "cone" and p["radius2"] == 0:
                geom = UsdGeom.Cone.Define(stage, gpath)
                geom.CreateRadiusAttr(p["radius1"])
                geom.CreateHeightAttr(p["height"])
                geom.CreateAxisAttr(axis_token)
                _lift(geom, up, p["height"] / 2)
        if geom is not None:
            _author_extent(geom)
            author_color(geom.GetPrim(), spec.color)
        else:
            define_mesh(stage, gpath, build_primitive(kind, p, up_axis=axis_token), color=spec.color)
    elif kind == "mesh":
        if not spec.source:
            raise InputError(None, path, "mesh symbol has no source file")
        _define_mesh_file(stage, gpath, spec, axis_token, asset_dir, on_warning)
    elif kind == "usd":
        _define_usd_reference(stage, gpath, spec, axis_token, asset_dir)
    else:
        raise InputError(None, path, f"unknown symbol kind {spec.kind!r} (known: {', '.join(SYMBOL_KINDS)})")
    return root.GetPrim()


def _define_mesh_file(stage, gpath, spec: SymbolSpec, axis_token: str, asset_dir, on_warning) -> None:
    """A mesh file under `gpath`: its nodes, meshes and materials, turned and scaled onto the stage."""
    from pxr import UsdGeom


    scene = read_mesh_scene(spec.source)
    ours = UsdGeom.GetStageMetersPerUnit(stage)
    theirs_up = scene.up_axis or spec.params.get("up_axis") or axis_token
    theirs_mpu = scene.meters_per_unit or spec.params.get("meters_per_unit") or ours
    rot = 0.0 if theirs_up == axis_token else (90.0 if theirs_up == "Y" else -90.0)
    scale = theirs_mpu / ours if ours > 0 else 1.0
    if abs(scale - 1.0) <= 1e-12:
        scale = 1.0
    geom = define_mesh_scene(stage, gpath, scene, up_rotation=rot, scale=scale,
                             asset_dir=layer_folder(stage, asset_dir), on_warning=on_warning)
    author_color(geom, spec.color)


def _define_usd_reference(stage, gpath, spec: SymbolSpec, axis_token: str, asset_dir=None) -> None:
    from pxr import Sdf, Tf, Usd, UsdGeom

    if not spec.source:
        raise InputError(None, gpath.GetParentPath().pathString, "usd symbol has no source file")
    src = Path(spec.source)
    if not src.is_file():
        raise InputError(src, None, "no such file")
    try:
        other = Usd.Stage.Open(str(src), Usd.Stage.LoadNone)
    except Tf.ErrorException as exc:
        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else "unreadable"
        raise InputError(src, None, f"cannot open as USD: {msg}") from None
    if other is None:
        raise InputError(src, None, "cannot open as USD")
    if spec.prim_path:
        target = other.GetPrimAtPath(spec.prim_path)
        if not target:
            raise InputError(src, spec.prim_path, "no such prim")
        ref_path = Sdf.Path(spec.prim_path)
    else:
        target = other.GetDefaultPrim()
        if not target:
            raise InputError(src, None, "has no defaultPrim; name the prim (file.usda</Prim>)")
        ref_path = None
    # units and axes: turn/scale the reference onto the stage's, when they differ
    their_up = str(UsdGeom.GetStageUpAxis(other))
    their_mpu = UsdGeom.GetStageMetersPerUnit(other)
    our_mpu = UsdGeom.GetStageMetersPerUnit(stage)
    scale = their_mpu / our_mpu if their_mpu > 0 and our_mpu > 0 else 1.0
    needs_fix = their_up != axis_token or abs(scale - 1.0) > 1e-12
    asset = asset_path(stage, src, asset_dir)
    if needs_fix:
        from pxr import Gf

        fix = UsdGeom.Xform.Define(stage, gpath)
        if their_up != axis_token:
            fix.AddRotateXOp().Set(-90.0 if their_up == "Z" else 90.0)
        if abs(scale - 1.0) > 1e-12:
            fix.AddScaleOp().Set(Gf.Vec3f(scale, scale, scale))
        ref_prim = stage.DefinePrim(gpath.AppendChild("Asset"))
    else:
        ref_prim = stage.DefinePrim(gpath)
    refs = ref_prim.GetReferences()
    if ref_path is None:
        refs.AddReference(asset)
    else:
        refs.AddReference(asset, ref_path)
    author_color(ref_prim, spec.color)
