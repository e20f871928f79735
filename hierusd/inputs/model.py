"""
Hierarchical / articulated models as plain values, parsed and checked without pxr. L1.

A model is the notes' ``treenode`` tree: each :class:`Node` has a geometry (a
symbol), an ordered list of placement ops (its incremental matrix relative to
its parent, in xformOpOrder = column-product order), DOFs that drive some of
those ops, and children. Shared parts are trees authored once and instanced.

The JSON form (``schemas/model.schema.json``) lists nodes flat, each naming
its parent; :func:`hierusd.inputs.modelfile.read_model` checks it and reports mistakes as
``InputError(file, "#/nodes/3/parent", ...)`` (a JSON pointer).
"""
from __future__ import annotations

import functools
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from .._types import Matrix
from ..errors import InputError
from ..geometry import xforms

ROTATE1 = ("rotateX", "rotateY", "rotateZ")
EULER = tuple("rotate" + o for o in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"))
OP_TYPES = ("translate", "scale") + ROTATE1 + EULER
INVERT = "!invert!"
GEOM_CHILD = "Geom"
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
#: Axis letter -> vector component.
AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def _w(where: str | None, fallback: str) -> str:
    return where if where else fallback


@dataclass(frozen=True)
class Op:
    """
    One placement op of a node, as USD will author it.

    Attributes
    ----------
    key : str
      Model form of the op: its type plus optional suffix, e.g. ``"rotateZ"`` or
      ``"translate:pivot"``; with a leading ``"!invert!"`` it is the inverse of an
      earlier op with the same key (the pivot pattern).
    value : float or (3,) float or None
      Degrees for rotateX/Y/Z, (3,) for the others; None: the type's identity value,
      or the driving DOF's default.
    """

    key: str
    value: Any = None
    where: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        base = self.key[len(INVERT):] if self.inverse else self.key
        typ = base.split(":", 1)[0]
        if typ not in OP_TYPES or not all(_IDENT.match(p) for p in base.split(":")[1:]):
            raise InputError(None, _w(self.where, f"op {self.key!r}"),
                             f"unknown op {self.key!r} (types: {', '.join(OP_TYPES)})")
        if self.value is not None:
            if self.inverse:
                raise InputError(None, _w(self.where, f"op {self.key!r}"),
                                 "an !invert! op takes its value from its partner; give no value")
            v = np.asarray(self.value, dtype=np.float64)
            want = () if typ in ROTATE1 else (3,)
            if v.shape != want or not np.all(np.isfinite(v)):
                raise InputError(None, _w(self.where, f"op {self.key!r}"),
                                 f"{typ} takes {'a number' if want == () else '3 numbers'}, got {self.value!r}")
            object.__setattr__(self, "value", float(v) if want == () else tuple(float(x) for x in v))

    @property
    def inverse(self) -> bool:
        return self.key.startswith(INVERT)

    @property
    def base_key(self) -> str:
        """The key without ``!invert!``."""
        return self.key[len(INVERT):] if self.inverse else self.key

    @property
    def type(self) -> str:
        return self.base_key.split(":", 1)[0]

    @property
    def attr_name(self) -> str:
        """The USD attribute, e.g. ``xformOp:translate:pivot``."""
        return "xformOp:" + self.base_key

    @property
    def token(self) -> str:
        """The xformOpOrder entry, with ``!invert!`` where inverse."""
        return (INVERT if self.inverse else "") + self.attr_name

    def identity_value(self):
        if self.type in ROTATE1:
            return 0.0
        return (1.0, 1.0, 1.0) if self.type == "scale" else (0.0, 0.0, 0.0)


def op_matrix(op_type: str, value) -> Matrix:
    """
    Column-form matrix of one op type at `value` (degrees for rotations).

    Parameters
    ----------
    op_type : str
      translate, scale, rotateX/Y/Z or rotateABC.
    value : float or (3,) float
    """
    if op_type == "translate":
        return xforms.translate(value)
    if op_type == "scale":
        return xforms.scale(value)
    if op_type in ROTATE1:
        return [xforms.rotate_x, xforms.rotate_y, xforms.rotate_z][ROTATE1.index(op_type)](float(value))
    if op_type in EULER:
        return xforms.rotate_euler(op_type[6:], value)
    raise ValueError(f"unknown op type {op_type!r}")


@dataclass(frozen=True)
class DOF:
    """
    One degree of freedom: drives one op of its node.

    Attributes
    ----------
    name : str
      Unique in the model (``--set NAME=VALUE``).
    op : str
      Key of the node op it drives: rotateX/Y/Z (revolute, degrees) or a translate op
      (prismatic, stage units, along `axis`).
    lower, upper : float or None
      Limits; None is unbounded.
    default : float
      Rest value.
    axis : {"X", "Y", "Z"} or None
      Prismatic axis (required for translate ops); for revolute DOFs the op's axis.
    driven_by : str or None
      Another DOF whose value drives this one: value = gain * value(driven_by) + offset.
    gain : float or None
      Coupling factor (default 1).
    offset : float or None
      Coupling offset in this DOF's units (default 0), e.g. a URDF mimic joint's.
    rolling_radius : float or None
      With `driven_by` naming a prismatic DOF: a wheel of this radius rolling without
      slipping, gain = +-180 / (pi * radius) (sign from the up axis, travel and spin axes).
    """

    name: str
    op: str
    lower: float | None = None
    upper: float | None = None
    default: float = 0.0
    axis: str | None = None
    driven_by: str | None = None
    gain: float | None = None
    rolling_radius: float | None = None
    where: str | None = field(default=None, compare=False, repr=False)
    offset: float | None = None

    def __post_init__(self):
        where = _w(self.where, f"DOF {self.name!r}")
        if not isinstance(self.name, str) or not _IDENT.match(self.name):
            raise InputError(None, where, f"DOF name {self.name!r} is not an identifier")
        typ = self.op.split(":", 1)[0]
        if typ in ROTATE1:
            ax = typ[-1]
            if self.axis not in (None, ax):
                raise InputError(None, where, f"DOF {self.name!r}: axis {self.axis} does not match op {self.op!r}")
            object.__setattr__(self, "axis", ax)
        elif typ == "translate":
            if self.axis not in AXIS_INDEX:
                raise InputError(None, where, f"prismatic DOF {self.name!r} needs an axis (X, Y or Z)")
        else:
            raise InputError(None, where, f"DOF {self.name!r} drives op {self.op!r}; a DOF drives a "
                                          "rotateX, rotateY, rotateZ (revolute) or translate (prismatic) op")
        for k in ("lower", "upper", "default", "gain", "rolling_radius", "offset"):
            v = getattr(self, k)
            if v is not None:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise InputError(None, where, f"DOF {self.name!r}: {k} must be a finite number, got {v!r}")
                object.__setattr__(self, k, float(v))
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise InputError(None, where, f"DOF {self.name!r}: lower limit {_num(self.lower)} > upper limit "
                                          f"{_num(self.upper)}")
        if not self.within(self.default):
            raise InputError(None, where, f"DOF {self.name!r}: default {_num(self.default)} is outside its limits "
                                          f"{self.limits_text()}")
        if self.rolling_radius is not None and self.rolling_radius <= 0:
            raise InputError(None, where, f"DOF {self.name!r}: rolling radius must be > 0")
        if (self.gain is not None or self.rolling_radius is not None or self.offset is not None) \
                and self.driven_by is None:
            raise InputError(None, where, f"DOF {self.name!r}: gain/offset/rolling need drivenBy (the driving DOF)")

    @property
    def type(self) -> str:
        return "prismatic" if self.op.split(":", 1)[0] == "translate" else "revolute"

    def within(self, value: float) -> bool:
        return (self.lower is None or value >= self.lower) and (self.upper is None or value <= self.upper)

    def limits_text(self) -> str:
        return limits_text(self.lower, self.upper)


def _num(v: float) -> str:
    return f"{v:g}"


def limits_text(lower: float | None, upper: float | None) -> str:
    """``[-180, 180]``; unbounded ends print as -inf / inf."""
    lo = "-inf" if lower is None or lower == -math.inf else _num(lower)
    hi = "inf" if upper is None or upper == math.inf else _num(upper)
    return f"[{lo}, {hi}]"


@dataclass(frozen=True)
class Geometry:
    """
    What a node draws: a symbol (see hierusd.authoring.symbols) placed in the node's frame.

    A ``box`` is authored as in the notes, a unit Cube (size 1) with
    ``[translate(0, h/2, 0), scale(width, height, length)]`` (width along x): its origin is
    the centre of its base. Parameters are checked by ``hierusd.authoring.symbols.symbol_spec`` when
    the model is built.

    Attributes
    ----------
    symbol : str
      Primitive name, ``mesh`` or ``usd``.
    params : mapping
      Primitive parameters (box: width, height, length; see hierusd.geometry.primitives).
    color : (3,) float or None
    ops : tuple of Op
      Extra placement of the geometry inside the node (applied to the symbol root).
    source, prim : str or None
      For mesh/usd symbols.
    texture : str or None
      An image drawn on the geometry through its texture coordinates (``primvars:st``): a
      UsdPreviewSurface whose diffuseColor is the texture (x `color` when given), bound to the
      geometry more strongly than the materials of a mesh file's own (a URDF material texture).
    """

    symbol: str
    params: Mapping[str, Any] = field(default_factory=dict)
    color: tuple[float, float, float] | None = None
    ops: tuple[Op, ...] = ()
    source: str | None = None
    prim: str | None = None
    where: str | None = field(default=None, compare=False, repr=False)
    texture: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "ops", tuple(self.ops))
        object.__setattr__(self, "params", dict(self.params))
        if self.color is not None:
            object.__setattr__(self, "color", tuple(float(c) for c in self.color))
        if not isinstance(self.symbol, str) or not self.symbol:
            raise InputError(None, _w(self.where, "geometry"), f"symbol must be a name, got {self.symbol!r}")


@dataclass(frozen=True)
class Node:
    """
    One node of the tree (the notes' ``treenode``): what to draw, where, and its children.

    Attributes
    ----------
    name : str
      Prim name (an identifier, unique among siblings).
    geometry : Geometry or None
      Drawn in the node's frame, as a child prim named ``Geom``.
    ops : sequence of Op
      The node's incremental matrix, in xformOpOrder (= column-product) order.
    dofs : sequence of DOF
      Joint DOFs; each drives one of `ops`.
    children : sequence of Node
      Left to right (the notes' first child, next sibling, ...).
    instance : str or None
      Name of a shared part this node instances (then no geometry and no children).
    array : (int, (3,) float) or None
      ``(count, step)``: the node (with its subtree) is repeated `count` times,
      clone i prefixed by ``translate(i * step)`` and named ``NAME_i``.
    kind : str or None
      USD kind of the prim.
    color : (3,) float or None
      Inherited ``primvars:displayColor`` for the subtree (the notes' pushed attribute):
      geometry without its own color shows the nearest ancestor's.
    purpose : {"default", "render", "proxy", "guide"} or None
      ``UsdGeom`` purpose of the node's prim, inherited by its subtree (a URDF robot's
      collision shapes are ``"guide"``: not drawn by default). None: not authored.
    """

    name: str
    geometry: Geometry | None = None
    ops: Sequence[Op] = ()
    dofs: Sequence[DOF] = ()
    children: Sequence["Node"] = ()
    instance: str | None = None
    array: tuple[int, tuple[float, float, float]] | None = None
    kind: str | None = None
    color: tuple[float, float, float] | None = None
    where: str | None = field(default=None, compare=False, repr=False)
    purpose: str | None = None

    def __post_init__(self):
        if self.purpose not in (None, "default", "render", "proxy", "guide"):
            raise InputError(None, _w(self.where, f"node {self.name!r}"),
                             f"purpose must be default, render, proxy or guide, got {self.purpose!r}")
        if self.color is not None:
            c = np.asarray(self.color, dtype=np.float64)
            if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(c < 0):
                raise InputError(None, _w(self.where, f"node {self.name!r}"),
                                 f"color must be three finite numbers >= 0, got {self.color!r}")
            object.__setattr__(self, "color", tuple(float(x) for x in c))
        for k in ("ops", "dofs", "children"):
            object.__setattr__(self, k, tuple(getattr(self, k)))
        where = _w(self.where, f"node {self.name!r}")
        if not isinstance(self.name, str) or not _IDENT.match(self.name):
            raise InputError(None, where, f"node name {self.name!r} is not an identifier")
        seen: dict[str, int] = {}
        for i, op in enumerate(self.ops):
            if op.inverse:
                if op.base_key not in seen:
                    raise InputError(None, _w(op.where, where), f"node {self.name!r}: {op.key!r} has no earlier "
                                                                f"op {op.base_key!r} to invert")
            elif op.base_key in seen:
                raise InputError(None, _w(op.where, where), f"node {self.name!r}: op {op.key!r} appears twice; "
                                                            "give the second one a suffix (e.g. translate:offset)")
            else:
                seen[op.base_key] = i
        driven: dict[str, str] = {}
        for d in self.dofs:
            dw = _w(d.where, where)
            if d.op not in seen:
                have = ", ".join(o.key for o in self.ops) or "none"
                raise InputError(None, dw, f"DOF {d.name!r} drives op {d.op!r}, which node {self.name!r} does not "
                                           f"have (its ops: {have})")
            if d.op in driven:
                raise InputError(None, dw, f"DOFs {driven[d.op]!r} and {d.name!r} both drive op {d.op!r}")
            driven[d.op] = d.name
            if self.ops[seen[d.op]].value is not None and d.type == "revolute":
                raise InputError(None, dw, f"op {d.op!r} is driven by DOF {d.name!r}; its value is the DOF's "
                                           "default (remove the op's value)")
        if self.instance is not None and (self.geometry is not None or self.children):
            raise InputError(None, where, f"node {self.name!r} instances part {self.instance!r}, so it can have "
                                          "neither geometry nor children (they belong in the part)")
        names = Counter(f"{c.name}_{i}" for c in self.children if c.array is not None for i in range(c.array[0]))
        names.update(c.name for c in self.children if c.array is None)
        for c in self.children:
            if names[c.name if c.array is None else f"{c.name}_0"] > 1:
                raise InputError(None, _w(c.where, where), f"node {self.name!r} has two children named "
                                                           f"{c.name if c.array is None else c.name + '_0'!r}")

            if c.name == GEOM_CHILD and self.geometry is not None:
                raise InputError(None, _w(c.where, where), f"child name {GEOM_CHILD!r} is reserved for the node's "
                                                           "geometry")
        if self.array is not None:
            if any(o.base_key == "translate:array" for o in self.ops):
                raise InputError(None, where, f"node {self.name!r}: op 'translate:array' is reserved for arrays")
            count, step = self.array
            if isinstance(count, bool) or not isinstance(count, int) or count < 1:
                raise InputError(None, where, f"array count must be an integer >= 1, got {count!r}")
            object.__setattr__(self, "array", (count, tuple(float(s) for s in step)))

    def op(self, key: str) -> Op:
        for o in self.ops:
            if o.key == key:
                return o
        raise KeyError(key)

    def walk(self, depth: int = 0) -> Iterator[tuple["Node", int]]:
        """Pre-order, left to right: (node, depth); an explicit stack (deep trees need no recursion)."""
        stack = [(self, depth)]
        while stack:
            node, d = stack.pop()
            yield node, d
            stack.extend((c, d + 1) for c in reversed(node.children))

    def op_value(self, op: Op, values: Mapping[str, float] | None = None):
        """Value of `op` with the node's DOFs at `values` (default: their defaults)."""
        for d in self.dofs:
            if d.op == op.base_key:
                v = (values or {}).get(d.name, d.default)
                if d.type == "revolute":
                    return float(v)
                base = list(op.value if op.value is not None else (0.0, 0.0, 0.0))
                base[AXIS_INDEX[d.axis]] = float(v)
                return tuple(base)
        return op.value if op.value is not None else op.identity_value()

    def local_matrix(self, values: Mapping[str, float] | None = None) -> Matrix:
        """The node's incremental matrix (column form) at DOF `values`."""
        m = np.eye(4)
        vals = {o.base_key: self.op_value(o, values) for o in self.ops if not o.inverse}
        for o in self.ops:
            mo = op_matrix(o.type, vals[o.base_key])
            m = m @ (np.linalg.inv(mo) if o.inverse else mo)
        return m


@dataclass(frozen=True)
class Animation:
    """
    Keys per DOF: ``{"theta": ((0, 0), (48, 360))}`` (time code, value); fps in frames per second.

    ``speed`` maps a DOF to a rate per second, keyed linearly from `start` to `end`.
    """

    keys: Mapping[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)
    fps: float = 24.0
    start: float | None = None
    end: float | None = None
    speed: Mapping[str, float] = field(default_factory=dict)
    where: str | None = field(default=None, compare=False, repr=False)

    def resolved_keys(self) -> dict[str, list[tuple[float, float]]]:
        """`keys` plus the `speed` entries turned into keys at start and end."""
        out = {k: [(float(t), float(v)) for t, v in ks] for k, ks in self.keys.items()}
        for name, rate in self.speed.items():
            if self.start is None or self.end is None:
                raise InputError(None, _w(self.where, "animation"), "speed needs start and end")
            t0, t1 = float(self.start), float(self.end)
            out[name] = [(t0, 0.0), (t1, rate * (t1 - t0) / self.fps)]
        return out


@dataclass(frozen=True)
class Model:
    """
    A whole model: the root node, shared parts, stage metrics and an optional animation.

    Attributes
    ----------
    root : Node
    parts : mapping of str to Node
      Shared parts (authored once under ``/Symbols`` and instanced); no DOFs inside.
    up_axis : {"Y", "Z"}
    meters_per_unit : float
    kind : str
      Kind of the root prim.
    animation : Animation or None
    physics : bool
      Also author UsdPhysics joints.
    part_kinds : mapping of str to str
      Kind of each part's prototype root.
    source : str or None
      File it came from (for error messages).
    """

    root: Node
    parts: Mapping[str, Node] = field(default_factory=dict)
    up_axis: str = "Y"
    meters_per_unit: float = 1.0
    kind: str = "component"
    animation: Animation | None = None
    physics: bool = False
    part_kinds: Mapping[str, str] = field(default_factory=dict)
    name: str | None = None
    source: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "parts", dict(self.parts))
        if self.up_axis not in ("Y", "Z"):
            raise InputError(self.source, "upAxis", f"upAxis must be Y or Z, got {self.up_axis!r}")
        _validate(self)

    def dofs(self) -> dict[str, tuple[Node, DOF]]:
        """Every DOF of the model, by name, with its node (pre-order)."""
        return dict(self._dofs)

    @functools.cached_property
    def _dofs(self) -> dict[str, tuple[Node, DOF]]:
        return {d.name: (n, d) for n, _ in self.root.walk() for d in n.dofs}

    def dof_gain(self, dof: DOF) -> float:
        """The coupling factor of a driven DOF (rolling wheels get +-180/(pi r))."""
        if dof.rolling_radius is None:
            return 1.0 if dof.gain is None else dof.gain
        src = self.dofs()[dof.driven_by][1]
        up = np.eye(3)[AXIS_INDEX[self.up_axis]]
        travel = np.eye(3)[AXIS_INDEX[src.axis]]
        spin = np.eye(3)[AXIS_INDEX[dof.axis]]
        sign = float(np.dot(np.cross(up, travel), spin))
        return sign * 180.0 / (math.pi * dof.rolling_radius)

    def dof_offset(self, dof: DOF) -> float:
        """The coupling offset of a driven DOF (0 unless given)."""
        return 0.0 if dof.offset is None else dof.offset


def _err(model: Model, where: str | None, fallback: str, message: str) -> InputError:
    return InputError(model.source, _w(where, fallback), message)


def _validate(model: Model) -> None:
    if model.root.array is not None:
        raise _err(model, model.root.where, f"node {model.root.name!r}", "the root node cannot be an array")
    if model.parts and model.root.name == "Symbols":
        raise _err(model, model.root.where, "node 'Symbols'", "the root name 'Symbols' is reserved for shared parts")
    dofs: dict[str, tuple[Node, DOF]] = {}
    for node, _ in model.root.walk():
        for d in node.dofs:
            if d.name in dofs:
                raise _err(model, d.where, f"node {node.name!r}", f"DOF name {d.name!r} is used twice "
                                                                  f"(nodes {dofs[d.name][0].name!r}, {node.name!r})")
            dofs[d.name] = (node, d)
        if node.instance is not None and node.instance not in model.parts:
            known = ", ".join(sorted(model.parts)) or "none"
            raise _err(model, node.where, f"node {node.name!r}",
                       f"node {node.name!r} instances unknown part {node.instance!r} (parts: {known})")
        if node.array is not None:
            for sub, _ in node.walk():
                if sub.dofs:
                    raise _err(model, node.where, f"node {node.name!r}",
                               f"arrayed node {node.name!r} contains DOFs ({sub.dofs[0].name!r}); "
                               "arrays repeat fixed geometry")
    for name, (node, d) in dofs.items():
        if d.driven_by is None:
            continue
        where = _w(d.where, f"node {node.name!r}")
        if d.driven_by not in dofs:
            raise InputError(model.source, where, f"DOF {name!r} is driven by unknown DOF {d.driven_by!r}")
        src = dofs[d.driven_by][1]
        if src.driven_by is not None or d.driven_by == name:
            raise InputError(model.source, where, f"DOF {name!r} must be driven by an independent DOF, and "
                                                  f"{d.driven_by!r} is driven itself")
        if d.rolling_radius is not None and (src.type != "prismatic" or d.type != "revolute"):
            raise InputError(model.source, where, f"rolling DOF {name!r} must be revolute and driven by a "
                                                  f"prismatic DOF ({d.driven_by!r} is {src.type})")
        if d.rolling_radius is not None and model.dof_gain(d) == 0:
            raise InputError(model.source, where, f"rolling DOF {name!r}: its axis {d.axis} is parallel to the "
                                                  f"travel axis {src.axis} or the up axis {model.up_axis}")
    # parts: no DOFs inside, no part instancing itself (directly or not)
    for pname, proot in model.parts.items():
        if proot.ops or proot.array is not None or proot.instance is not None:
            raise _err(model, proot.where, f"part {pname!r}",
                       f"part {pname!r}: its root node {proot.name!r} cannot have ops, an array or an instance; "
                       "place each use with the instancing node")
        for node, _ in proot.walk():
            if node.dofs:
                raise _err(model, node.dofs[0].where, f"part {pname!r}",
                           f"part {pname!r} node {node.name!r} has DOF {node.dofs[0].name!r}: a shared part is "
                           "the same in every instance, so put the DOF on the instancing node")
            if node.instance is not None and node.instance not in model.parts:
                raise _err(model, node.where, f"part {pname!r}",
                           f"node {node.name!r} instances unknown part {node.instance!r}")

    uses = {p: [n.instance for n, _ in root.walk() if n.instance is not None] for p, root in model.parts.items()}
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    for start in model.parts:
        if state.get(start):
            continue
        path, stack = [], [(None, iter([start]))]
        while stack:  # depth first without recursion, the path kept for the message
            _, it = stack[-1]
            p = next(it, None)
            if p is None:
                stack.pop()
                if path:
                    state[path.pop()] = 2
                continue
            if state.get(p) == 1:
                raise InputError(model.source, f"part {p!r}", "parts instance each other in a cycle: "
                                                              + " -> ".join(path[path.index(p):] + [p]))
            if state.get(p) == 2:
                continue
            state[p] = 1
            path.append(p)
            stack.append((p, iter(uses[p])))
    if model.animation is not None:
        for name, ks in model.animation.resolved_keys().items():
            where = _w(model.animation.where, "animation")
            if name not in dofs:
                raise InputError(model.source, where, f"animation keys unknown DOF {name!r} "
                                                      f"(known: {', '.join(sorted(dofs)) or 'none'})")
            d = dofs[name][1]
            if d.driven_by is not None:
                raise InputError(model.source, where, f"DOF {name!r} is driven by {d.driven_by!r}; key "
                                                      f"{d.driven_by!r} instead")
            for t, v in ks:
                if not d.within(v):
                    raise InputError(model.source, where, f"DOF {name!r} = {_num(v)} at time {_num(t)} is "
                                                          f"outside its limits {d.limits_text()}")
