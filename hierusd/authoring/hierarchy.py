"""
Hierarchical and articulated models authored as USD stages. L3.

Each model node becomes a ``UsdGeom.Xform`` whose xformOps are exactly the
node's incremental matrix (xformOpOrder = the notes' code order = the column
product). DOFs are recorded with the codeless ``HierusdDofAPI`` schema on the
node that owns the op. A node's geometry is a child prim ``Geom``; a box is the
notes' unit cube, ``Cube(size=1)`` with ``[translate(0, h/2, 0), scale(w, h, l)]``
(width along x, as in ``hierusd.authoring.symbols``); other symbols go through
``hierusd.authoring.symbols.define_symbol``.
Shared parts are authored once as ``class`` prims under ``/Symbols`` and
instanced (``instanceable`` internal references), or copied with
``instancing=False``.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

from .._fs import check_not_input
from .._types import PathLike
from ..errors import InputError
from ..inputs.model import DOF, Animation, Geometry, Model, Node, Op
from ..inputs.modelfile import model_from_json, read_model, with_model_line
from ..usd import schema as _schema  # importing it registers HierusdDofAPI / HierusdNodeAPI
from ..usd.schema import DOF_API, NODE_API
from ..usd.stageio import ABSOLUTE_ASSETS, mark_absolute_assets, save_stage
from .articulation import animate as _animate
from .articulation import author_physics_joints
from ..inputs.urdfmodel import load_urdf
from .clones import SYMBOLS_ROOT
from .meshstage import bind_texture
from .symbols import author_color, define_symbol, symbol_spec

__all__ = ["Node", "Op", "DOF", "Geometry", "Model", "Animation", "build_model", "load_model"]


def load_model(path: PathLike) -> Model:
    """
    Read and check a model file (JSON, see ``schemas/model.schema.json``).

    Parameters
    ----------
    path : path

    Raises
    ------
    InputError
      Naming the file and the JSON pointer of the mistake, e.g.
      ``arm.json:14: #/nodes/2/parent: node 'upper' has unknown parent 'lowr' (...)``.
    """
    return read_model(path)


def _as_model(model: Any) -> Model:
    if isinstance(model, Model):
        return model
    if isinstance(model, Node):
        return Model(root=model)
    if isinstance(model, Mapping):
        return model_from_json(dict(model))
    if isinstance(model, (str, Path)):
        if Path(model).suffix.lower() == ".urdf":
            return load_urdf(model)
        return read_model(model)
    raise TypeError(f"model must be a Model, Node, dict or path, got {type(model).__name__}")


def build_model(model: Model | Node | Mapping | PathLike, output: PathLike | None = None, *,
                up_axis: str | None = None, instancing: bool = True, physics: bool | None = None,
                animate: bool = True):
    """
    Author `model` as a USD stage (and write it to `output` if given).

    Parameters
    ----------
    model : Model, Node, dict or path
      A model value, a bare root node, a parsed JSON document, or a model file (``.json``,
      or a ``.urdf`` robot read by :func:`hierusd.load_urdf`).
    output : path, optional
      Written atomically (format from the extension); nothing is written on error.
    up_axis : {"Y", "Z"}, optional
      Overrides the model's upAxis: boxes and symbols then stand along it; node ops are
      authored as written.
    instancing : bool
      True: shared parts are one class prim each, referenced by ``instanceable`` prims.
      False: every use is an independent copy (the "all copies" stage).
    physics : bool, optional
      Also author ``UsdPhysics`` revolute/prismatic joints and ``ArticulationRootAPI`` on the
      root prim (default: the model's flag).
    animate : bool
      Author the model's animation, if it has one.

    Returns
    -------
    stage : Usd.Stage
      In memory; its root layer is what `output` holds.
    """
    _schema.require_schemas()
    try:
        return _build_model(model, output, up_axis=up_axis, instancing=instancing, physics=physics,
                            animate=animate)
    except InputError as exc:
        raise with_model_line(exc) from None  # model-file mistakes name their JSON line


def _build_model(model: Model | Node | Mapping | PathLike, output: PathLike | None = None, *,
                up_axis: str | None = None, instancing: bool = True, physics: bool | None = None,
                animate: bool = True):
    """`build_model` without the line numbers on errors."""
    from pxr import Sdf, Usd, UsdGeom

    m = _as_model(model)
    up = (up_axis or m.up_axis).upper()
    if up not in ("Y", "Z"):
        raise ValueError(f"up_axis must be Y or Z, got {up_axis!r}")
    # authored into a layer no stage composes yet (a new prim on an open stage costs time in
    # proportion to its depth), then opened once: building is linear in the number of nodes
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.upAxis, UsdGeom.Tokens.y if up == "Y" else UsdGeom.Tokens.z)
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.metersPerUnit, float(m.meters_per_unit))
    b = _Builder(layer, m, up, instancing, None if output is None else Path(output).resolve().parent)
    if instancing and m.parts:
        for pname in _part_order(m):
            b.author_part_class(pname)
    root_path = b.author_tree(m.root, Sdf.Path.absoluteRootPath.AppendChild(m.root.name))
    stage = Usd.Stage.Open(layer)
    root = stage.GetPrimAtPath(root_path)
    stage.SetDefaultPrim(root)
    Usd.ModelAPI(root).SetKind(m.kind)
    if physics if physics is not None else m.physics:
        from pxr import UsdPhysics  # pxr: imported where used

        author_physics_joints(stage)
        UsdPhysics.ArticulationRootAPI.Apply(root)
    if animate and m.animation is not None:
        a = m.animation
        _animate(stage, a.resolved_keys(), fps=a.fps, start=a.start, end=a.end)
    if output is not None:
        inputs = [(m.source, "the model file")] if m.source else []
        for root_node in (m.root, *m.parts.values()):
            inputs += [(n.geometry.source, f"the geometry file of node {n.name!r}") for n, _ in root_node.walk()
                       if n.geometry is not None and n.geometry.source]
        check_not_input(output, inputs)
        save_stage(stage, output)  # asset paths relative to the output's folder; absolute in memory
    return stage


def _part_order(m: Model) -> list[str]:
    """Parts with the parts they instance first (so every reference resolves when authored)."""
    done: list[str] = []
    seen: set[str] = set()
    for p in m.parts:
        stack = [(p, False)]
        while stack:  # post-order without recursion (parts may instance parts many levels deep)
            q, expanded = stack.pop()
            if q in seen:
                continue
            if expanded:
                seen.add(q)
                done.append(q)
                continue
            stack.append((q, True))
            uses = [node.instance for node, _ in m.parts[q].walk() if node.instance is not None]
            stack.extend((u, False) for u in reversed(uses) if u not in seen)
    return done


class _Builder:
    """
    Authors a model into `layer` one prim at a time, without recursion.

    Each node's own prim (its ops, DOFs, kind, colour, instancing) and each geometry is authored with
    USD's schema API on a one-prim scratch stage, then copied into place (``Sdf.CopySpec``): no stage
    composes `layer` while it is built, so a deep chain costs the same per node as a flat one.
    """

    SCRATCH = "/HierusdScratch"

    def __init__(self, layer, model: Model, up: str, instancing: bool, asset_dir: Path | None = None):
        from pxr import Sdf, Usd, UsdGeom

        self.asset_dir = asset_dir  # the folder of the layer being written: asset paths are relative to it
        self.layer = layer
        self.model = model
        self.up = up
        self.instancing = instancing
        self.scratch = Usd.Stage.CreateInMemory()
        UsdGeom.SetStageUpAxis(self.scratch, UsdGeom.Tokens.y if up == "Y" else UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(self.scratch, float(model.meters_per_unit))
        self.scratch_path = Sdf.Path(self.SCRATCH)

    def _commit(self, dest) -> None:
        """Copy the scratch prim to `dest` in the layer (its parent exists) and clear the scratch."""
        from pxr import Sdf

        if not Sdf.CopySpec(self.scratch.GetRootLayer(), self.scratch_path, self.layer, dest):
            raise RuntimeError(f"could not copy the authored prim to {dest}")  # pragma: no cover
        if self.scratch.GetRootLayer().customLayerData.get(ABSOLUTE_ASSETS):
            mark_absolute_assets(self.layer)  # the prim names files by absolute paths: save_stage relativises them
        self.scratch.RemovePrim(self.scratch_path)

    # parts -------------------------------------------------------------
    def author_part_class(self, pname: str) -> None:
        from pxr import Sdf

        symbols = self.layer.GetPrimAtPath(SYMBOLS_ROOT)
        if not symbols:
            symbols = Sdf.PrimSpec(self.layer.pseudoRoot, SYMBOLS_ROOT.lstrip("/"), Sdf.SpecifierClass)
        spec = Sdf.PrimSpec(symbols, pname, Sdf.SpecifierClass, "Xform")
        kind = self.model.part_kinds.get(pname)
        if kind:
            spec.kind = kind
        self._run([("contents", self.model.parts[pname], spec.path)])

    # nodes -------------------------------------------------------------
    def author_tree(self, node: Node, path):
        """Author `node` and its subtree at `path` (an Sdf.Path); return the path."""
        self._run([("node", node, path, None)])
        return path

    def _run(self, stack: list) -> None:
        """Work through `stack` depth first: ("node", node, path, array offset) | ("contents", node, path)."""
        from pxr import Sdf

        while stack:
            item = stack.pop()
            if item[0] == "contents":
                _, node, path = item
                if node.geometry is not None:
                    self.author_geometry(node, node.geometry, path.AppendChild("Geom"))
                for child in reversed(node.children):
                    if child.array is None:
                        stack.append(("node", child, path.AppendChild(child.name), None))
                    else:
                        count, step = child.array
                        for i in reversed(range(count)):
                            stack.append(("node", child, path.AppendChild(f"{child.name}_{i}"),
                                          tuple(s * i for s in step)))
                continue
            _, node, path, offset = item
            self._author_one(node, path, offset)
            if node.instance is not None:
                if self.instancing:
                    spec = self.layer.GetPrimAtPath(path)
                    spec.referenceList.Prepend(Sdf.Reference("", Sdf.Path(f"{SYMBOLS_ROOT}/{node.instance}")))
                    spec.instanceable = True
                else:
                    stack.append(("contents", self.model.parts[node.instance], path))
            else:
                stack.append(("contents", node, path))

    def _author_one(self, node: Node, path, array_offset) -> None:
        from pxr import Usd, UsdGeom

        xf = UsdGeom.Xform.Define(self.scratch, self.scratch_path)
        prim = xf.GetPrim()
        prim.ApplyAPI(NODE_API)
        ops = ([Op("translate:array", array_offset)] if array_offset is not None else []) + list(node.ops)
        _author_ops(xf, ops, node)
        for d in node.dofs:
            _author_dof(prim, node, d, self.model)
        if node.kind:
            Usd.ModelAPI(prim).SetKind(node.kind)
        if node.color is not None:
            author_color(prim, node.color)
        if node.purpose is not None:
            xf.CreatePurposeAttr(node.purpose)
        if node.instance is not None and not self.instancing:
            kind = self.model.part_kinds.get(node.instance)
            if kind and not node.kind:
                Usd.ModelAPI(prim).SetKind(kind)
        self._commit(path)

    def author_geometry(self, node: Node, g: Geometry, path) -> None:
        from pxr import Gf, UsdGeom

        where = g.where or f"node {node.name!r}"
        params = dict(g.params)
        if g.source is not None:
            params["file"] = g.source
        if g.prim is not None:
            params["prim_path"] = g.prim
        try:
            spec = symbol_spec(g.symbol, params, source=self.model.source, where=where, color=g.color)
        except InputError as exc:
            raise InputError(self.model.source, exc.where if exc.where not in (None, "") else where,
                             exc.message) from None
        p = spec.params
        stage, here = self.scratch, self.SCRATCH
        if spec.kind == "box" and not g.ops and all(p.get(k, 1) == 1 for k in
                                                    ("length_segments", "width_segments", "height_segments")):
            # the notes' unit cube: Cube(size=1) with [translate(0, h/2, 0), scale(w, h, l)];
            # width along x, length along the horizontal axis that is not x (as hierusd.authoring.symbols)
            cube = UsdGeom.Cube.Define(stage, here)
            cube.CreateSizeAttr(1.0)
            cube.CreateExtentAttr([Gf.Vec3f(-0.5, -0.5, -0.5), Gf.Vec3f(0.5, 0.5, 0.5)])
            w, ln, h = float(p["width"]), float(p["length"]), float(p["height"])
            if self.up == "Y":
                off, dims = (0.0, h / 2, 0.0), (w, h, ln)
            else:
                off, dims = (0.0, 0.0, h / 2), (w, ln, h)
            cube.AddTranslateOp().Set(Gf.Vec3d(*off))
            cube.AddScaleOp().Set(Gf.Vec3f(*dims))
            if spec.color is not None:
                cube.CreateDisplayColorAttr([Gf.Vec3f(*spec.color)])
            self._commit(path)
            return
        try:
            root = define_symbol(stage, here, spec, up_axis=self.up, asset_dir=self.asset_dir)
        except InputError as exc:
            src = self.model.source
            if exc.source and src and exc.source != src and str(src).lower().endswith(".urdf"):
                # a URDF's mesh: name the URDF line and element, then the mesh file's problem
                raise InputError(src, g.where, f"<mesh>: cannot read {exc}") from None
            raise InputError(exc.source or self.model.source, exc.where if exc.source else where,
                             exc.message) from None
        if g.texture is not None:
            bind_texture(stage, root.GetPath(), g.texture, g.color)
        if g.ops:
            xf = UsdGeom.Xformable(root)
            theirs = list(xf.GetXformOpOrderAttr().Get() or [])
            _author_ops(xf, list(g.ops), node)
            mine = list(xf.GetXformOpOrderAttr().Get() or [])
            xf.GetXformOpOrderAttr().Set([t for t in mine if t not in theirs] + theirs)
        self._commit(path)


def _op_type(typ: str):
    from pxr import UsdGeom

    return getattr(UsdGeom.XformOp, "Type" + typ[0].upper() + typ[1:])


def _author_ops(xf, ops: list[Op], node: Node) -> None:
    from pxr import Gf, UsdGeom

    dbl = UsdGeom.XformOp.PrecisionDouble
    for op in ops:
        parts = op.base_key.split(":", 1)
        suffix = parts[1] if len(parts) > 1 else ""
        xop = xf.AddXformOp(_op_type(op.type), dbl, suffix, op.inverse)
        if op.inverse:
            continue
        v = node.op_value(op)
        xop.Set(float(v) if op.type in ("rotateX", "rotateY", "rotateZ") else Gf.Vec3d(*v))


def _author_dof(prim, node: Node, d: DOF, model: Model) -> None:
    from pxr import Sdf

    prim.ApplyAPI(DOF_API, d.name)
    ns = f"hierusd:dof:{d.name}:"
    prim.CreateAttribute(ns + "op", Sdf.ValueTypeNames.Token, custom=False, variability=Sdf.VariabilityUniform).Set(
        "xformOp:" + d.op)
    prim.CreateAttribute(ns + "type", Sdf.ValueTypeNames.Token, custom=False,
                         variability=Sdf.VariabilityUniform).Set(d.type)
    prim.CreateAttribute(ns + "axis", Sdf.ValueTypeNames.Token, custom=False,
                         variability=Sdf.VariabilityUniform).Set(d.axis)
    dbl = Sdf.ValueTypeNames.Double
    uni = Sdf.VariabilityUniform
    prim.CreateAttribute(ns + "lower", dbl, custom=False, variability=uni).Set(
        -math.inf if d.lower is None else d.lower)
    prim.CreateAttribute(ns + "upper", dbl, custom=False, variability=uni).Set(
        math.inf if d.upper is None else d.upper)
    prim.CreateAttribute(ns + "default", dbl, custom=False, variability=uni).Set(d.default)
    if d.driven_by is not None:
        prim.CreateAttribute(ns + "drivenBy", Sdf.ValueTypeNames.Token, custom=False, variability=uni).Set(
            d.driven_by)
        prim.CreateAttribute(ns + "gain", dbl, custom=False, variability=uni).Set(model.dof_gain(d))
        if model.dof_offset(d) != 0.0:
            prim.CreateAttribute(ns + "offset", dbl, custom=False, variability=uni).Set(model.dof_offset(d))
