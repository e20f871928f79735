"""
Tables to stages and stages back to tables. L3.

``convert_table`` writes, for a table (see :mod:`hierusd.inputs.tables`)::

    /World                    defaultPrim, Xform
        <row>                 one prim per row: [translate, rotateXYZ, scale] = T·R·S,
                              a clone (instance | reference | copy) of its symbol
        <row with children>   an Xform with the row's ops, holding its symbol as
            Clone             (identity) and the child rows beside it
        <array>               an Xform group of clones <array>_0 .. <array>_N-1, or
                              one PointInstancer (positions, orientationsf, scales,
                              protoIndices) whose prototype <array>/Prototypes/<symbol>
                              is an instance of the symbol
    /Symbols                  class (abstract): each symbol once, as a class prim

Colours are constant ``primvars:displayColor`` on the symbol root and on clone
roots (a row's ``color``), inherited by the symbol's gprims (read them with
``PrimvarsAPI.FindPrimvarWithInheritance``): a row's colour overrides its
symbol's in every mode, and instances keep sharing one prototype.

The rows are authored with the Sdf API inside one ``Sdf.ChangeBlock`` on a layer
no stage is composing, then saved atomically. ``stage_to_table`` reads any stage
back to rows whose re-conversion reproduces every world transform.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._fs import write_text_atomic
from .._inputs import MAX_DEPTH
from .._types import PathLike
from ..errors import InputError
from ..geometry.xforms import decompose_trs
from ..inputs.jsondocs import with_json_line
from ..inputs.tables import check_clone_count, read_table
from ..inputs.tablevalues import MODES, SymbolDef, Table, symbol_prim_name
from ..usd.gf import from_gf, from_gf_array
from ..usd.stageio import check_usd_output, new_stage, save_stage, stage_and_source
from . import clones
from . import symbols as symmod

ROW_FIELDS = ("name", "symbol", "sx", "sy", "sz", "ux", "uy", "uz", "dx", "dy", "dz", "mode", "parent", "color")


class _LayerStage:
    """Just enough of a stage for ``save_stage`` to export a layer no stage composes."""

    def __init__(self, layer):
        self._layer = layer

    def GetRootLayer(self):
        return self._layer

    def Flatten(self):
        from pxr import Usd

        return Usd.Stage.Open(self._layer).Flatten()


# --------------------------------------------------------------------------- symbols
def _check_output_is_no_source(tbl: Table, out: Path) -> None:
    """The output must not replace a file the stage reads (a usd symbol's source, a mesh)."""
    if not out.exists():
        return
    for sd in tbl.symbols.values():
        if sd.source and os.path.exists(sd.source) and os.path.samefile(sd.source, out):
            raise InputError(out, None, f"is the source of symbol {sd.key} ({sd.where}); writing it would "
                                        "destroy that input (give another -o)")


def _symbol_spec(sd: SymbolDef):
    """A validated SymbolSpec for `sd` (colour kept off: it is authored on the symbol root)."""

    params = dict(sd.params)
    if sd.kind in ("mesh", "usd"):
        params["file"] = sd.source
        if sd.prim:
            params["prim_path"] = sd.prim
    return symmod.symbol_spec(sd.kind, params, source=sd.file, where=sd.where)


def _define_symbols(stage, symbols: Mapping[str, SymbolDef], up_axis: str, asset_dir=None) -> dict[str, str]:
    from pxr import Sdf, UsdGeom

    root = stage.CreateClassPrim(clones.SYMBOLS_ROOT)
    root.SetTypeName("Scope")
    paths = {}
    used_names = set()
    for key, sd in symbols.items():
        name = symbol_prim_name(key)
        while name in used_names:
            name += "_"
        used_names.add(name)
        path = f"{clones.SYMBOLS_ROOT}/{name}"
        spec = _symbol_spec(sd)
        try:
            prim = symmod.define_symbol(stage, path, spec, up_axis=up_axis, asset_dir=asset_dir)
        except InputError as exc:
            if exc.source == sd.file:
                raise
            if sd.kind in ("mesh", "usd"):
                inner = str(InputError(None, exc.where, exc.message))  # keeps the prim path
                raise InputError(sd.file, sd.where, f"source: cannot read {sd.kind} file {sd.source}: "
                                                    f"{inner}") from None
            raise InputError(sd.file, sd.where, f"symbol {key}: {exc}") from None
        except NotImplementedError as exc:
            raise InputError(sd.file, sd.where, f"kind: {sd.kind} is not supported yet ({exc})") from None
        except Exception as exc:
            if sd.kind in ("mesh", "usd"):
                raise InputError(sd.file, sd.where, f"source: cannot read {sd.kind} file {sd.source}: "
                                                    f"{str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__}") from None
            raise
        prim.SetSpecifier(Sdf.SpecifierClass)
        info: dict[str, Any] = {"symbol": key, "kind": sd.kind, "path": path}
        if sd.params:
            info["params"] = {k: v for k, v in sd.params.items()}
        if sd.source:  # relative to the output's folder, as its asset paths are (stage_symbols resolves it)
            info["source"] = _portable(sd.source, asset_dir)
        if sd.prim:
            info["prim"] = sd.prim
        prim.SetCustomData({"hierusd": info})
        if sd.color is not None:
            pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                         UsdGeom.Tokens.constant)
            from pxr import Gf

            pv.Set([Gf.Vec3f(*sd.color)])
        paths[key] = path
    return paths


def _portable(source: str, folder) -> str:
    """`source` relative to `folder` (``../meshes/x.obj``), or as it is when that is impossible."""
    if folder is None:
        return source
    try:
        rel = os.path.relpath(os.path.abspath(source), folder).replace(os.sep, "/")
    except ValueError:  # another drive
        return source
    return rel if rel.startswith(".") else "./" + rel


# --------------------------------------------------------------------------- arrays
def _author_pointinstancer(parent, name: str, symbol_path: str, parts, color) -> None:
    from pxr import Sdf, Vt

    k = clones.PxrHandles.load()
    pi = Sdf.PrimSpec(parent, name, Sdf.SpecifierDef, "PointInstancer")
    protos = Sdf.PrimSpec(pi, "Prototypes", Sdf.SpecifierDef, "Scope")
    proto = clones.author_clone(protos, symbol_path.rsplit("/", 1)[-1], symbol_path, "instance", xform=False,
                                color=color)
    n = len(parts)
    tn = Sdf.ValueTypeNames
    a = Sdf.AttributeSpec(pi, "protoIndices", tn.IntArray)
    a.default = Vt.IntArray.FromNumpy(np.zeros(n, dtype=np.int32))
    a = Sdf.AttributeSpec(pi, "positions", tn.Point3fArray)
    a.default = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(parts.positions, dtype=np.float32))
    q = parts.orientations  # (w, x, y, z); Gf.Quatf memory is (x, y, z, w)
    a = Sdf.AttributeSpec(pi, "orientationsf", tn.QuatfArray)
    a.default = Vt.QuatfArray.FromNumpy(np.ascontiguousarray(q[:, [1, 2, 3, 0]], dtype=np.float32))
    a = Sdf.AttributeSpec(pi, "scales", tn.Float3Array)
    a.default = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(parts.scales, dtype=np.float32))
    rel = Sdf.RelationshipSpec(pi, "prototypes", False)
    rel.targetPathList.explicitItems = [proto.path]
    del k


def _author_array(parent, a, symbol_path: str, mode: str, clone) -> int:
    parts = a.parts()
    as_ = a.as_ or mode
    if as_ == "pointinstancer":
        _author_pointinstancer(parent, a.name, symbol_path, parts, a.color)
        return 1
    group = clones.author_group(parent, a.name)
    pos = parts.positions.tolist()
    eul = parts.euler_xyz().tolist()
    sc = parts.scales.tolist()
    for i in range(len(parts)):
        clone(group, f"{a.name}_{i}", symbol_path, as_, pos[i], eul[i], sc[i], a.color)
    return 1 + len(parts)


# --------------------------------------------------------------------------- convert
def convert_table(table: PathLike | Mapping | Table, output: PathLike, *, symbols: PathLike | None = None,
                  up_axis: str = "Y", meters_per_unit: float = 1.0, force: bool = False,
                  mode: str = "instance") -> dict:
    """
    Convert a symbol/instance table to a USD stage written atomically to `output`.

    Parameters
    ----------
    table : path, mapping or Table
      CSV or JSON table file, a parsed JSON document, or a :class:`~hierusd.inputs.tablevalues.Table`.
    output : path
      ``.usda``, ``.usdc``, ``.usd`` or ``.usdz``. Left untouched on any error.
    symbols : path, optional
      Symbols table (CSV or JSON) giving the rows' symbol numbers a meaning.
    up_axis : {"Y", "Z"}
      Stage up axis.
    meters_per_unit : float
      Stage unit in metres, > 0.
    force : bool
      Allow more than 10 million clones.
    mode : {"instance", "copy", "reference"}
      Clone mode of rows and arrays that do not give one.

    Returns
    -------
    report : dict
      ``output``, ``rows``, ``arrays``, ``prims`` (prims authored under /World),
      ``instances``, ``references``, ``copies``, ``point_instancers``,
      ``point_instances``, ``prototypes`` (what USD will share: one per symbol used
      by instances), ``symbols``, ``up_axis``, ``meters_per_unit``, ``seconds``.

    Raises
    ------
    InputError
      Any mistake in the table, the symbols or the options.
    """
    from pxr import Sdf

    t0 = time.perf_counter()
    out = check_usd_output(output)
    up = str(up_axis).upper()
    if up not in ("Y", "Z"):
        raise InputError(None, None, f"--up-axis must be Y or Z, got {up_axis!r}")
    if not (isinstance(meters_per_unit, (int, float)) and math.isfinite(meters_per_unit) and meters_per_unit > 0):
        raise InputError(None, None, f"--meters-per-unit must be a positive number, got {meters_per_unit!r}")
    if mode not in MODES:
        raise InputError(None, None, f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    tbl = table if isinstance(table, Table) else read_table(table, symbols=symbols)
    t_read = time.perf_counter()
    _check_output_is_no_source(tbl, out)
    check_clone_count(tbl, force)
    parents = tbl.children()
    for r in tbl.rows:
        if r.name == clones.WRAPPER_CHILD and r.parent:
            raise InputError(tbl.source, r.where, f"name: {r.name!r} is reserved for the symbol of a row "
                                                  "with children; choose another name")

    stage = new_stage(up, float(meters_per_unit))
    try:
        sym_paths = _define_symbols(stage, tbl.symbols, up, asset_dir=out.resolve().parent)
    except InputError as exc:
        raise with_json_line(exc) from None
    # author on a bare layer that we own: no stage recomposes 100k prims after the change block
    layer = Sdf.Layer.CreateAnonymous(out.suffix if out.suffix.lower() != ".usdz" else ".usdc")
    layer.TransferContent(stage.GetRootLayer())
    del stage
    t_syms = time.perf_counter()

    counts = {"instance": 0, "reference": 0, "copy": 0}
    prims = 0
    n_pi = n_pts = 0
    proto_syms = set()
    with Sdf.ChangeBlock():
        world = layer.GetPrimAtPath(Sdf.Path("/World"))
        specs = {}
        author = clones.author_clone
        clone = clones.CloneWriter(layer).clone
        for r in tbl.rows:
            parent = specs[r.parent] if r.parent else world
            m = r.mode or mode
            sp = sym_paths[r.symbol]
            if r.name in parents:
                g = clones.author_group(parent, r.name, r.d, r.u, r.s, wrapper=True)
                author(g, clones.WRAPPER_CHILD, sp, m, color=r.color, xform=False)
                specs[r.name] = g
                prims += 2
            else:
                clone(parent, r.name, sp, m, r.d, r.u, r.s, r.color)
                prims += 1
            counts[m] += 1
            if m == "instance":
                proto_syms.add(r.symbol)
        for a in tbl.arrays:
            parent = specs[a.parent] if a.parent else world
            m = a.as_ or mode
            prims += _author_array(parent, a, sym_paths[a.symbol], mode, clone)
            if m == "pointinstancer":
                n_pi += 1
                n_pts += a.count
                proto_syms.add(a.symbol)  # the prototype prim is an instance of the symbol
            else:
                counts[m] += a.count
                if m == "instance":
                    proto_syms.add(a.symbol)
    t_author = time.perf_counter()
    save_stage(_LayerStage(layer), out)
    t_end = time.perf_counter()
    return {
        "output": str(out),
        "rows": len(tbl.rows),
        "arrays": len(tbl.arrays),
        "prims": prims,
        "instances": counts["instance"],
        "references": counts["reference"],
        "copies": counts["copy"],
        "point_instancers": n_pi,
        "point_instances": n_pts,
        "prototypes": len(proto_syms),
        "symbols": len(sym_paths),
        "up_axis": up,
        "meters_per_unit": float(meters_per_unit),
        "seconds": round(t_end - t0, 6),
        "timings": {"read": round(t_read - t0, 6), "symbols": round(t_syms - t_read, 6),
                    "author": round(t_author - t_syms, 6), "save": round(t_end - t_author, 6)},
    }


# --------------------------------------------------------------------------- back to a table
def _color_of(prim):
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    if not pv or not pv.HasAuthoredValue():
        return None
    v = pv.Get()
    if v is None or len(v) != 1:
        return None
    return tuple(float(x) for x in v[0])


def _tidy(x: float) -> float:
    """
    Snap float noise (45.00000000000001 -> 45.0); moves a value by at most 1e-14 relative (a few
    dozen ulps): 1e-12 let -178.5337108338614 degrees become -178.533710834, which a nested row's
    lever of 140 units turned into 1e-9 of world-space error.
    """
    r = round(x, 9)
    if abs(r - x) <= 1e-14 * max(1.0, abs(x)):
        x = r
    return 0.0 if x == 0 else x  # no -0.0 in tables


def _row(name, key, m_local, prim_path, source, mode, parent, color, tol: float = 1e-9) -> dict:

    try:
        d, u, s = decompose_trs(m_local, tol=tol)
    except ValueError as exc:
        raise InputError(source, prim_path, f"{exc}; a table row (T·R·S) cannot express this transform") from None
    row = {"name": name, "symbol": key}
    for pre, v in (("s", s), ("u", u), ("d", d)):
        for ax, x in zip("xyz", v):
            row[pre + ax] = _tidy(float(x))
    row["mode"] = mode
    row["parent"] = parent
    row["color"] = None if color is None else tuple(float(f"{c:.7g}") for c in color)  # color3f precision
    return row


def stage_to_table(stage_or_path) -> list[dict]:
    """
    One row per placed symbol of a stage: instances, references, copies and PointInstancer points.

    A row's transform is relative to its parent row (the nearest ancestor that is
    a row) or, without one, its world transform, so converting the rows again
    reproduces every world transform (to ~1e-12). Prims under ``/Symbols`` and
    abstract prims are not rows; prims between rows (groups) are folded into the
    rows' transforms.

    Parameters
    ----------
    stage_or_path : Usd.Stage or path

    Returns
    -------
    rows : list of dict
      Keys ``name, symbol, sx, sy, sz, ux, uy, uz, dx, dy, dz, mode, parent, color``
      (``parent`` and ``color`` may be None).

    Raises
    ------
    InputError
      If a transform has shear or a projective part, naming the prim.
    """
    from pxr import Usd, UsdGeom

    stage, source = stage_and_source(stage_or_path)
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    rows: list[dict] = []
    used: set[str] = set()
    sym_colors: dict[str, Any] = {}

    def unique(name: str) -> str:
        out, j = name, 1
        while out in used:
            j += 1
            out = f"{name}_{j}"
        used.add(out)
        return out

    def symbol_color(info):
        p = info.get("symbol_path") or f"{clones.SYMBOLS_ROOT}/{symbol_prim_name(info['symbol'])}"
        if p not in sym_colors:
            sp = stage.GetPrimAtPath(p)
            sym_colors[p] = _color_of(sp) if sp else None
        return sym_colors[p]

    def own_color(prim, info):
        c = _color_of(prim)
        return None if c == symbol_color(info) else c

    def world(prim):
        return from_gf(cache.GetLocalToWorldTransform(prim))

    def local(prim, parent_prim):
        """Transform of `prim` relative to row prim `parent_prim` (None: the world), as a product of
        local transforms (no matrix inverse, so no loss of precision)."""
        m, reset = cache.GetLocalTransformation(prim)
        acc = from_gf(m)
        p = prim.GetParent()
        while not reset and p and not p.IsPseudoRoot() and p != parent_prim:
            m, reset = cache.GetLocalTransformation(p)
            acc = from_gf(m) @ acc
            p = p.GetParent()
        if reset and parent_prim is not None and p != parent_prim:
            return np.linalg.solve(world(parent_prim), world(prim))
        return acc

    # the walk: an explicit stack of (prim, parent row name, parent row prim), pre-order (no recursion)
    stack: list = []

    def visit(prim, parent_name, parent_prim, skip=None):
        stack.extend((c, parent_name, parent_prim) for c in reversed(prim.GetChildren()) if c.GetName() != skip)

    def handle(child, parent_name, parent_prim):
        if child.IsAbstract() or not child.IsDefined():
            return
        if child.GetPath().pathElementCount > MAX_DEPTH:
            names = str(child.GetPath()).split("/")[1:]
            raise InputError(source, "/" + "/".join(names[:3] + ["..."] + names[-2:]),
                             f"is {len(names):,} levels deep; hierusd walks at most {MAX_DEPTH:,} levels "
                             "(hierusd.MAX_DEPTH)")
        if child.IsA(UsdGeom.PointInstancer):
            point_rows(child, parent_name, parent_prim)
            return
        data = child.GetCustomDataByKey("hierusd")
        if isinstance(data, dict) and data.get("wrapper"):
            inner = child.GetChild(clones.WRAPPER_CHILD)
            info = clones.symbol_info(inner) if inner else None
            if info is None:
                visit(child, parent_name, parent_prim)
                return
            name = unique(child.GetName())
            rows.append(_row(name, info["symbol"], local(child, parent_prim), str(child.GetPath()), source,
                             info["mode"], parent_name, own_color(inner, info)))
            visit(child, name, child, skip=clones.WRAPPER_CHILD)
            return
        info = clones.symbol_info(child)
        if info is not None:
            name = unique(child.GetName())
            rows.append(_row(name, info["symbol"], local(child, parent_prim), str(child.GetPath()), source,
                             info["mode"], parent_name, own_color(child, info)))
            return
        visit(child, parent_name, parent_prim)

    def point_rows(pi_prim, parent_name, parent_prim):
        pi = UsdGeom.PointInstancer(pi_prim)
        targets = pi.GetPrototypesRel().GetTargets()
        infos = []
        for t in targets:
            p = stage.GetPrimAtPath(t)
            info = clones.symbol_info(p) if p else None
            infos.append((info, _color_of(p) if p else None))
        xf = pi.ComputeInstanceTransformsAtTime(Usd.TimeCode.Default(), Usd.TimeCode.Default())
        if not xf:
            return
        mats = from_gf_array(xf)
        rel = local(pi_prim, parent_prim)
        idx = np.asarray(pi.GetProtoIndicesAttr().Get())
        base = pi_prim.GetName()
        for i, m in enumerate(mats):
            info, col = infos[int(idx[i])]
            if info is None:
                raise InputError(source, str(t), "prototype does not place a symbol; cannot write it as a row")
            own = None if col == symbol_color(info) else col
            rows.append(_row(unique(f"{base}_{i}"), info["symbol"], rel @ m, f"{pi_prim.GetPath()}[{i}]",
                             source, "instance", parent_name, own, tol=1e-5))

    for root in stage.GetPseudoRoot().GetChildren():
        if root.IsAbstract() or not root.IsDefined() or root.GetPath().pathString == clones.SYMBOLS_ROOT:
            continue
        handle(root, None, None)
        while stack:
            handle(*stack.pop())
    return rows


def stage_symbols(stage_or_path) -> dict[str, dict]:
    """
    The symbols of a hierusd stage (``/Symbols`` children), as a table's ``symbols`` section.

    Returns
    -------
    symbols : dict key -> {"kind", "params", "source", "prim", "color"}
      Only symbols whose definition hierusd recorded (customData ``hierusd``).
    """
    stage, _ = stage_and_source(stage_or_path)
    root = stage.GetPrimAtPath(clones.SYMBOLS_ROOT)
    out: dict[str, dict] = {}
    layer = stage.GetRootLayer()
    folder = None if layer.anonymous or not layer.realPath else os.path.dirname(layer.realPath)
    if not root:
        return out
    for p in root.GetAllChildren():  # symbols are abstract (class) prims
        data = p.GetCustomDataByKey("hierusd")
        if not isinstance(data, dict) or "kind" not in data:
            continue
        sd: dict[str, Any] = {"kind": data["kind"]}
        if data.get("params"):
            sd["params"] = dict(data["params"])
        for k in ("source", "prim"):
            if data.get(k):
                sd[k] = data[k]
        if sd.get("source") and folder and not os.path.isabs(sd["source"]):  # recorded relative to the stage
            sd["source"] = os.path.normpath(os.path.join(folder, sd["source"]))
        c = _color_of(p)
        if c is not None:
            sd["color"] = [float(x) for x in c]
        out[str(data.get("symbol", p.GetName()))] = sd
    return out


def _color_text(c) -> str:
    return "" if c is None else " ".join(repr(float(x)) for x in c)


def table_csv(rows: list[dict]) -> str:
    """Rows as CSV text (floats printed with ``repr``: exact round trip)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(ROW_FIELDS)
    for r in rows:
        w.writerow([r["name"], r["symbol"]] + [repr(float(r[c])) for c in ROW_FIELDS[2:11]]
                   + [r.get("mode") or "", r.get("parent") or "", _color_text(r.get("color"))])
    return buf.getvalue()


def table_json(rows: list[dict], symbols: Mapping[str, dict] | None = None) -> dict:
    """Rows (and symbols) as a JSON table document (``schemas/table.schema.json``)."""
    inst = []
    for r in rows:
        item = {k: r[k] for k in ROW_FIELDS[:11]}
        for k in ("mode", "parent"):
            if r.get(k):
                item[k] = r[k]
        if r.get("color") is not None:
            item["color"] = [float(x) for x in r["color"]]
        inst.append(item)
    doc: dict[str, Any] = {}
    if symbols:
        doc["symbols"] = {k: dict(v) for k, v in symbols.items()}
    doc["instances"] = inst
    return doc


def write_table(rows: list[dict], path: PathLike, *, symbols: Mapping[str, dict] | None = None) -> Path:
    """
    Write rows atomically as ``.csv`` or ``.json`` (by extension).

    Parameters
    ----------
    rows : list of dict
      As :func:`stage_to_table` returns.
    path : path
      ``.csv`` or ``.json``.
    symbols : mapping, optional
      A ``symbols`` section for JSON output (:func:`stage_symbols`); CSV has none
      (convert it again with the original ``--symbols``).
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext in (".csv", ".json"):
        write_text_atomic(path, format_table(rows, ext[1:], symbols=symbols))
    else:
        raise InputError(path, None, "table output must end in .csv or .json")
    return path


def format_table(rows: list[dict], fmt: str = "csv", *, symbols: Mapping[str, dict] | None = None) -> str:
    """
    Rows as text: ``"csv"`` (header + one line per row) or ``"json"`` (one table document).

    Parameters
    ----------
    rows : list of dict
      As :func:`stage_to_table` returns.
    fmt : {"csv", "json"}
    symbols : mapping, optional
      ``symbols`` section for JSON (:func:`stage_symbols`).
    """
    if fmt == "csv":
        return table_csv(rows)
    if fmt == "json":
        return json.dumps(table_json(rows, symbols), indent=1) + "\n"
    raise ValueError(f"fmt must be csv or json, got {fmt!r}")
