"""
Copy, instance and reference: the three kinds of clone, authored at the Sdf level. L3.

* **instance** — an internal reference to the symbol's ``class`` prim with
  ``instanceable = true``: USD composes one shared prototype for all instances of
  a symbol; editing the symbol edits every instance, and an instance cannot be
  edited below its root (only its own transform, visibility and inherited
  primvars such as ``displayColor`` on the root).
* **reference** — the same internal reference, not instanceable: follows the
  symbol, and may carry local overrides anywhere below it (3ds Max "Reference").
* **copy** — the symbol's specs copied with ``Sdf.CopySpec``: an independent
  clone; editing the symbol changes no copy and vice versa.

Every clone root gets ``xformOpOrder = [xformOp:translate, xformOp:rotateXYZ,
xformOp:scale]`` (``M = T · R · S``), all double precision, and an optional
``primvars:displayColor`` (constant, inherited by the symbol's gprims).

All functions here take ``Sdf.PrimSpec`` parents and are meant to be called
inside one ``Sdf.ChangeBlock`` on a layer that no stage is composing.
"""
from __future__ import annotations

from typing import Sequence

from ..inputs.tablevalues import MODES

XFORM_OP_ORDER = ("xformOp:translate", "xformOp:rotateXYZ", "xformOp:scale")
SYMBOLS_ROOT = "/Symbols"
WRAPPER_CHILD = "Clone"
"""Name of the clone prim under a row that has children (an instance cannot hold children of its own)."""


class PxrHandles:
    """Cached pxr handles for the hot loop."""

    _done = False

    @classmethod
    def load(cls):
        if cls._done:
            return cls
        from pxr import Gf, Sdf, Vt

        cls.Sdf, cls.Gf, cls.Vt = Sdf, Gf, Vt
        cls.PrimSpec = Sdf.PrimSpec
        cls.AttributeSpec = Sdf.AttributeSpec
        cls.DEF = Sdf.SpecifierDef
        cls.D3 = Sdf.ValueTypeNames.Double3
        cls.C3A = Sdf.ValueTypeNames.Color3fArray
        cls.TOKA = Sdf.ValueTypeNames.TokenArray
        cls.UNIFORM = Sdf.VariabilityUniform
        cls.Vec3d = Gf.Vec3d
        cls.ORDER = Vt.TokenArray(list(XFORM_OP_ORDER))
        cls.Reference = Sdf.Reference
        cls._done = True
        return cls


def author_trs(spec, d: Sequence[float], u: Sequence[float], s: Sequence[float]) -> None:
    """
    Author ``[translate d, rotateXYZ u, scale s]`` (double precision) on prim spec `spec`.

    Parameters
    ----------
    spec : Sdf.PrimSpec
    d, u, s : (3,) float
      Translation, rotateXYZ angles in degrees, scale.
    """
    k = PxrHandles.load()
    a = k.AttributeSpec(spec, "xformOp:translate", k.D3)
    a.default = k.Vec3d(d[0], d[1], d[2])
    a = k.AttributeSpec(spec, "xformOp:rotateXYZ", k.D3)
    a.default = k.Vec3d(u[0], u[1], u[2])
    a = k.AttributeSpec(spec, "xformOp:scale", k.D3)
    a.default = k.Vec3d(s[0], s[1], s[2])
    a = k.AttributeSpec(spec, "xformOpOrder", k.TOKA, k.UNIFORM)
    a.default = k.ORDER


def author_color(spec, color: Sequence[float]) -> None:
    """Author a constant ``primvars:displayColor`` on `spec` (inherited by the gprims below it)."""
    k = PxrHandles.load()
    a = spec.attributes.get("primvars:displayColor") if spec.attributes else None
    if a is None:
        a = k.AttributeSpec(spec, "primvars:displayColor", k.C3A)
    a.SetInfo("interpolation", "constant")
    a.default = k.Vt.Vec3fArray([k.Gf.Vec3f(*map(float, color))])


def author_clone(parent, name: str, symbol_path: str, mode: str, d=(0.0, 0.0, 0.0), u=(0.0, 0.0, 0.0),
                 s=(1.0, 1.0, 1.0), color: Sequence[float] | None = None, *, xform: bool = True):
    """
    Author one clone of the symbol at `symbol_path` as child `name` of prim spec `parent`.

    Parameters
    ----------
    parent : Sdf.PrimSpec
      Parent spec in the same layer as the symbol.
    name : str
      Prim name of the clone.
    symbol_path : str
      The symbol's prim (a ``class`` prim under ``/Symbols``).
    mode : {"copy", "instance", "reference"}
    d, u, s : (3,) float
      The clone's ``T · R · S``.
    color : (3,) float, optional
      Local ``displayColor`` override on the clone root.
    xform : bool
      Author the three xformOps (False: identity, no ops).

    Returns
    -------
    spec : Sdf.PrimSpec
    """
    k = PxrHandles.load()
    if mode == "copy":
        layer = parent.layer
        dst = parent.path.AppendChild(name)
        if not k.Sdf.CopySpec(layer, k.Sdf.Path(symbol_path), layer, dst):
            raise RuntimeError(f"Sdf.CopySpec failed for {symbol_path} -> {dst}")
        spec = layer.GetPrimAtPath(dst)
        spec.specifier = k.DEF
        for op in list(spec.attributes.keys()):
            if op.startswith("xformOp:") or op == "xformOpOrder":
                del spec.attributes[op]
    elif mode in ("instance", "reference"):
        spec = k.PrimSpec(parent, name, k.DEF, "Xform")
        spec.referenceList.Prepend(k.Reference(primPath=symbol_path))
        if mode == "instance":
            spec.instanceable = True
    else:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if xform:
        author_trs(spec, d, u, s)
    if color is not None:
        author_color(spec, color)
    return spec


def author_group(parent, name: str, d=None, u=None, s=None, *, wrapper: bool = False):
    """
    An ``Xform`` prim spec to hold clones (an array group, or a row that has children).

    With `d`, `u`, `s` it gets the three xformOps. ``wrapper=True`` marks it as a
    table row whose symbol is its ``Clone`` child (customData ``hierusd.wrapper``).
    """
    k = PxrHandles.load()
    spec = k.PrimSpec(parent, name, k.DEF, "Xform")
    if d is not None:
        author_trs(spec, d, u, s)
    if wrapper:
        spec.customData = {"hierusd": {"wrapper": True}}
    return spec


def symbol_info(prim) -> dict | None:
    """
    ``{"symbol": key, "mode": mode, "symbol_path": path}`` if `prim` places a symbol, else None.

    Works for hierusd's clones (customData ``hierusd.symbol`` composed from the
    symbol) and for any prim with an internal reference to a prim under ``/Symbols``.
    """
    from pxr import Sdf

    data = prim.GetCustomDataByKey("hierusd")
    key = data.get("symbol") if isinstance(data, dict) else None
    target = None
    internal = False
    refs = prim.GetMetadata("references")
    if refs is not None:
        for item in list(refs.prependedItems) + list(refs.appendedItems) + list(refs.explicitItems):
            if not item.assetPath:
                internal = True  # e.g. </Flattened_Prototype_1> after Stage.Flatten (usdz)
                if item.primPath.HasPrefix(Sdf.Path(SYMBOLS_ROOT)):
                    target = item.primPath
                    break
    if key is None and target is None:
        return None
    if target is not None or internal:
        mode = "instance" if prim.IsInstanceable() else "reference"
    else:
        mode = "copy"
    if key is None:
        key = target.name
    if target is None and isinstance(data, dict) and data.get("path"):
        target = data["path"]  # a copy: the symbol it was copied from, recorded on the symbol
    return {"symbol": str(key), "mode": mode, "symbol_path": str(target) if target else None}


class CloneWriter:
    """
    Fast authoring of many clones into one layer (use inside ``Sdf.ChangeBlock``).

    An instance or reference clone is one ``Sdf.CopySpec`` of a per-symbol template
    prim (Xform, the internal reference, ``instanceable``, the three double xformOps
    and ``xformOpOrder``) kept in a scratch layer, followed by setting the three op
    values: fewer Python-to-C++ calls than building each spec field by field, and
    exactly the same specs as :func:`author_clone` writes. Copies go through
    :func:`author_clone` (``Sdf.CopySpec`` of the symbol itself).

    Parameters
    ----------
    layer : Sdf.Layer
      The layer receiving the clones; the symbols must already be in it.
    """

    def __init__(self, layer):
        k = PxrHandles.load()
        self.layer = layer
        self._k = k
        self._scratch = k.Sdf.Layer.CreateAnonymous(".usda")
        self._templates: dict = {}
        self._get_attr = layer.GetAttributeAtPath
        self._copy = k.Sdf.CopySpec

    def _template(self, symbol_path: str, mode: str):
        key = (symbol_path, mode)
        t = self._templates.get(key)
        if t is None:
            k = self._k
            root = k.PrimSpec(self._scratch, f"T{len(self._templates)}", k.DEF, "Xform")
            spec = author_clone(root, "clone", symbol_path, mode)
            t = self._templates[key] = spec.path
        return t

    def clone(self, parent, name: str, symbol_path: str, mode: str, d, u, s, color=None):
        """
        Author one clone as child `name` of prim spec `parent`; same arguments as :func:`author_clone`.

        Returns
        -------
        path : Sdf.Path
        """
        if mode == "copy":
            return author_clone(parent, name, symbol_path, mode, d, u, s, color).path
        k = self._k
        path = parent.path.AppendChild(name)
        if not self._copy(self._scratch, self._template(symbol_path, mode), self.layer, path):
            raise RuntimeError(f"Sdf.CopySpec failed for {path}")
        ga, V = self._get_attr, k.Vec3d
        ga(path.AppendProperty("xformOp:translate")).default = V(d[0], d[1], d[2])
        ga(path.AppendProperty("xformOp:rotateXYZ")).default = V(u[0], u[1], u[2])
        ga(path.AppendProperty("xformOp:scale")).default = V(s[0], s[1], s[2])
        if color is not None:
            author_color(self.layer.GetPrimAtPath(path), color)
        return path
