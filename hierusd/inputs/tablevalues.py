"""
The values a symbol/instance table is read into: its symbols, rows, arrays of clones and the
table itself. L1: frozen dataclasses, no pxr.

:func:`hierusd.inputs.tables.read_table` (and ``read_symbols``) read and validate the CSV or JSON files
into these values; :mod:`hierusd.authoring.convert` writes them as USD. A row's transform is
``M = T(d) · rotateXYZ(u) · S(s)``; an array's clones are placed by :mod:`hierusd.geometry.arrays`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Mapping

from ..geometry import arrays

PRIMITIVES = ("box", "sphere", "geosphere", "cylinder", "cone", "tube", "torus", "teapot")
"""Primitive names a row may use directly (same list as ``hierusd.authoring.symbols.PRIMITIVE_NAMES``)."""
KINDS = PRIMITIVES + ("mesh", "usd")
MODES = ("copy", "instance", "reference")

_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

Color = tuple[float, float, float]


# --------------------------------------------------------------------------- values
@dataclass(frozen=True)
class SymbolDef:
    """
    One symbol of a table: a primitive, a mesh file or a USD file.

    Attributes
    ----------
    key : str
      The key rows use (``"1"``, ``"wheel"``, or a primitive name).
    kind : str
      One of KINDS.
    params : mapping
      Raw primitive parameters (checked later by ``hierusd.authoring.symbols.symbol_spec``).
    source : str or None
      Mesh or USD file, resolved against the table's folder.
    prim : str or None
      Prim path inside a USD source.
    color : (3,) float or None
      displayColor of the symbol (authored on its root, so clones may override it).
    file, where : str, int or str
      Where it was defined, for error messages.
    """

    key: str
    kind: str
    params: Mapping[str, Any] = field(default_factory=dict)
    source: str | None = None
    prim: str | None = None
    color: Color | None = None
    file: str | None = None
    where: int | str | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {self.kind!r}")

    @property
    def prim_name(self) -> str:
        """The symbol's prim name under ``/Symbols``: the key if it is an identifier, else ``sym_<key>``."""
        return symbol_prim_name(self.key)


@dataclass(frozen=True)
class Row:
    """
    One instance row: symbol, ``M = T(d) · rotateXYZ(u) · S(s)``, name, mode, parent, colour.

    Attributes
    ----------
    where : int or str
      CSV line number or JSON location.
    symbol : str
      Key into :attr:`Table.symbols`.
    s, u, d : (3,) tuple of float
      Scale, rotation in degrees, translation.
    name : str
      Unique prim name (generated when the table has none).
    mode : str or None
      copy | instance | reference, or None for the converter's default.
    parent : str or None
      Name of the parent row.
    color : (3,) float or None
    """

    where: int | str
    symbol: str
    s: tuple[float, float, float]
    u: tuple[float, float, float]
    d: tuple[float, float, float]
    name: str
    mode: str | None = None
    parent: str | None = None
    color: Color | None = None


@dataclass(frozen=True)
class ArrayDef:
    """
    One array of clones (see :mod:`hierusd.geometry.arrays` for the placement formula).

    Attributes
    ----------
    where : str
      JSON location, e.g. ``arrays[0]``.
    name : str
      Prim name of the group holding the clones (or of the PointInstancer).
    symbol : str
    type : {"linear", "radial"}
    count : int
    axis : str or (3,) tuple
    distance, radius, angle : float
    orient, totals : bool
    rotate, scale : (3,) tuple
      Per-clone rotation (degrees) and scale factor, steps or totals.
    s, u, d : (3,) tuple
      Base scale and rotation of the object; ``d`` is the origin (linear) or centre (radial).
    as_ : str or None
      copy | instance | reference | pointinstancer (None: the converter's default mode).
    parent : str or None
    color : (3,) float or None
    """

    where: str
    name: str
    symbol: str
    type: str
    count: int
    axis: Any = "X"
    distance: float = 1.0
    radius: float = 1.0
    angle: float = 360.0
    orient: bool = True
    totals: bool = False
    rotate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    s: tuple[float, float, float] = (1.0, 1.0, 1.0)
    u: tuple[float, float, float] = (0.0, 0.0, 0.0)
    d: tuple[float, float, float] = (0.0, 0.0, 0.0)
    as_: str | None = None
    parent: str | None = None
    color: Color | None = None

    def parts(self):
        """The clones as :class:`hierusd.geometry.arrays.ArrayParts`."""

        common = dict(totals=self.totals, rotate=self.rotate, scale=self.scale, u=self.u, s=self.s)
        if self.type == "linear":
            return arrays.linear_parts(self.count, self.axis, self.distance, origin=self.d, **common)
        return arrays.radial_parts(self.count, self.axis, self.radius, angle=self.angle, center=self.d,
                                   orient=self.orient, **common)


@dataclass(frozen=True)
class Table:
    """
    A validated table.

    Attributes
    ----------
    source : str
      File name used in messages (``"<data>"`` for in-memory JSON).
    rows : tuple of Row
      In an order where every parent comes before its children.
    symbols : mapping str -> SymbolDef
      Every symbol the table or its symbols file defines, plus the primitives rows name directly.
    arrays : tuple of ArrayDef
    """

    source: str
    rows: tuple[Row, ...]
    symbols: Mapping[str, SymbolDef]
    arrays: tuple[ArrayDef, ...] = ()

    @property
    def clone_count(self) -> int:
        """Rows plus array clones: what the 10-million limit counts."""
        return len(self.rows) + sum(a.count for a in self.arrays)

    def children(self) -> set[str]:
        """Names of rows that are some row's or array's parent."""
        return {r.parent for r in self.rows if r.parent} | {a.parent for a in self.arrays if a.parent}


def symbol_prim_name(key: str) -> str:
    """Prim name of symbol `key` under ``/Symbols`` (``"1"`` -> ``"sym_1"``, ``"wheel"`` -> ``"wheel"``)."""
    if _NAME_RE.match(key):
        return key
    return "sym_" + re.sub(r"[^A-Za-z0-9_]", "_", key)
