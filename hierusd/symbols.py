"""
Symbols (the notes' primitives) authored as USD prims. L3.

SKELETON: the interface below is the contract; the primitives helper replaces the
body (all eight primitives, mesh files through trimesh, USD files by reference).

Pivot convention: a symbol's origin is the centre of its base; its height runs
along the stage's up axis (3ds Max places primitives on their base). Sphere,
GeoSphere and Torus are centred (as in 3ds Max). USD gprims are centred, so a
native gprim inside a symbol carries a translate of h/2 along the up axis.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

PRIMITIVE_NAMES = ("box", "sphere", "geosphere", "cylinder", "cone", "tube", "torus", "teapot")


@dataclass(frozen=True)
class SymbolSpec:
    """
    One symbol: a primitive with parameters, a mesh file, or a USD file/prim.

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


def define_symbol(stage, path: str, spec: SymbolSpec, *, up_axis: str = "Y"):
    """
    Author `spec` at `path` on `stage` and return the symbol's root prim (an Xform).

    The caller chooses the specifier (``class`` for symbols under ``/Symbols``).
    """
    from pxr import Gf, UsdGeom

    root = UsdGeom.Xform.Define(stage, path)
    up = 1 if up_axis.upper() == "Y" else 2
    if spec.kind == "box":
        p = {"length": 1.0, "width": 1.0, "height": 1.0, **spec.params}
        geom = UsdGeom.Cube.Define(stage, path + "/Geom")
        geom.CreateSizeAttr(1.0)
        off = [0.0, 0.0, 0.0]
        off[up] = p["height"] / 2
        geom.AddTranslateOp().Set(Gf.Vec3d(*off))
        dims = [p["length"], p["width"], p["width"]]
        dims[up] = p["height"]
        geom.AddScaleOp().Set(Gf.Vec3f(*dims))
    elif spec.kind == "sphere":
        p = {"radius": 1.0, **spec.params}
        geom = UsdGeom.Sphere.Define(stage, path + "/Geom")
        geom.CreateRadiusAttr(float(p["radius"]))
        r = float(p["radius"])
        geom.CreateExtentAttr([(-r, -r, -r), (r, r, r)])
    else:
        raise NotImplementedError(f"symbol kind {spec.kind!r} is not implemented yet")
    if spec.color is not None:
        geom.CreateDisplayColorAttr([Gf.Vec3f(*spec.color)])
    return root.GetPrim()
