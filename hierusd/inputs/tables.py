"""
Symbol/instance tables (CSV or JSON) and symbols tables, read and validated into frozen values. L1: no pxr.
The values are in :mod:`hierusd.inputs.tablevalues`; the JSON Schema checks and the line numbers of JSON
locations in :mod:`hierusd.inputs.jsondocs`.

The notes' table has one row per instance: the symbol number and the parameters
``sx sy sz | ux uy uz | dx dy dz`` (scale, rotation in degrees about x/y/z,
translation), so that the row's instance transform is ``M = T(d) · R(u) · S(s)``
with ``R = rotateXYZ(u)``. Formats (JSON Schemas in ``schemas/``):

* CSV table: required columns ``symbol, sx, sy, sz, ux, uy, uz, dx, dy, dz``;
  optional ``name``, ``mode`` (copy | instance | reference), ``parent`` (the
  ``name`` of another row; cycles are errors) and ``color`` (``#rrggbb`` or
  ``"r g b"`` in 0..1). Blank lines and lines starting with ``#`` are ignored.
* JSON table (``table.schema.json``): ``{"symbols": {...}, "instances": [ROW...],
  "arrays": [ARRAY...]}``; rows have the same keys as the CSV columns, numbers
  default to s = 1, u = 0, d = 0.
* Symbols table (``symbols.schema.json``), CSV or JSON: key -> kind, parameters,
  source file, colour. In CSV, ``symbol, kind`` are required, ``source, prim,
  color`` optional and every other column is a parameter (an empty cell keeps
  the default).

A row's ``symbol`` is a key of the symbols table or the name of a primitive with
its default parameters (``box``, ``sphere``, ...).

Errors are :class:`~hierusd.errors.InputError` with the file and the line, and
the message starts with the field: ``scene.csv:7: sx: 'abc' is not a number``;
JSON files add the location: ``scene.json:12: instances[3]: sx: 'a' is not of
type 'number'`` (an in-memory document has no lines: ``<data>:instances[3]: ...``).
"""
from __future__ import annotations

import csv
import math
import os
import re
from pathlib import Path
from typing import Any, Mapping, Sequence

from .._fs import may_access
from .._inputs import MAX_DEPTH, MAX_FIELD_CHARS, load_json, read_text, text_lines
from .._types import PathLike
from ..errors import InputError
from .jsondocs import validate_json, with_json_line
from .tablevalues import _NAME_RE, KINDS, MODES, PRIMITIVES, ArrayDef, Color, Row, SymbolDef, Table, symbol_prim_name

MAX_CLONES = 10_000_000
"""More clones than this in one table is refused unless ``force=True`` (``--force``)."""

CSV_REQUIRED = ("symbol", "sx", "sy", "sz", "ux", "uy", "uz", "dx", "dy", "dz")
CSV_OPTIONAL = ("name", "mode", "parent", "color")
NUMERIC = CSV_REQUIRED[1:]
_DEFAULTS = {"sx": 1.0, "sy": 1.0, "sz": 1.0, "ux": 0.0, "uy": 0.0, "uz": 0.0, "dx": 0.0, "dy": 0.0, "dz": 0.0}
_KEY_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
_INT_RE = re.compile(r"^[+-]?\d+$")
_NO_OPT: dict = {}


# --------------------------------------------------------------------------- cells
def _number(text: str, source, where, fieldname: str) -> float:
    t = text.strip()
    try:
        v = float(t)
    except ValueError:
        raise InputError(source, where, f"{fieldname}: {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(source, where, f"{fieldname}: {t!r} is not finite")
    return v


def _finite(v, source, where, fieldname: str) -> float:
    v = float(v)
    if not math.isfinite(v):
        raise InputError(source, where, f"{fieldname}: {v!r} is not finite")
    return v


def parse_color(value, source=None, where=None) -> Color:
    """
    A colour from ``"#rrggbb"``, ``"r g b"`` / ``"r,g,b"`` (0..1) or a 3-sequence.

    Returns
    -------
    color : (3,) tuple of float in [0, 1]
    """
    bad = InputError(source, where, f"color: {value!r} is not a colour (use #rrggbb or 'r g b' with values 0..1)")
    if isinstance(value, str):
        t = value.strip()
        if re.fullmatch(r"#[0-9A-Fa-f]{6}", t):
            return tuple(int(t[i:i + 2], 16) / 255.0 for i in (1, 3, 5))  # type: ignore[return-value]
        parts = [p for p in re.split(r"[\s,;]+", t) if p]
    elif isinstance(value, (list, tuple)):
        parts = list(value)
    else:
        raise bad
    if len(parts) != 3:
        raise bad
    try:
        c = tuple(float(p) for p in parts)
    except (TypeError, ValueError):
        raise bad from None
    if not all(math.isfinite(x) and 0.0 <= x <= 1.0 for x in c):
        raise bad
    return c  # type: ignore[return-value]


def _key(ref) -> str:
    if isinstance(ref, bool):
        raise TypeError
    if isinstance(ref, int):
        return str(ref)
    t = str(ref).strip()
    if _INT_RE.match(t):
        return str(int(t))
    return t


def _param_value(text: str):
    t = text.strip()
    if _INT_RE.match(t):
        return int(t) if len(t) <= 18 else float(t)  # a huge integer is a float (inf past 1e308: refused)
    try:
        v = float(t)
    except ValueError:
        low = t.lower()
        if low in ("true", "false"):
            return low == "true"
        return t
    return v


def _csv_reader(lines):
    csv.field_size_limit(MAX_FIELD_CHARS)  # the limit stated in the messages (the csv module's default)
    return csv.reader(lines, skipinitialspace=True, strict=True)


def _csv_error(exc: csv.Error, source: str, reader, start: int) -> InputError:
    """The csv module's error as one line naming the record's line (its first line for a quoted field)."""
    msg = str(exc)
    if "field larger than field limit" in msg:
        return InputError(source, start, f"a field is longer than {MAX_FIELD_CHARS:,} characters, the limit")
    if "unexpected end of data" in msg or "EOF" in msg:
        return InputError(source, start, f"unterminated quote: the quoted field that starts on line {start} is "
                                         f"never closed (it runs to the end of the file, line {reader.line_num})")
    if "expected after" in msg:
        return InputError(source, reader.line_num, "a quoted field is followed by more text before the comma; "
                                                   "quote the whole field")
    return InputError(source, reader.line_num, f"bad CSV: {msg}")


def _csv_records(lines, source: str):
    """Yield (line, cells) of a CSV's records, blank and # comment lines left out; first yield is the header."""
    reader = _csv_reader(lines)
    start = 1
    try:
        for cells in reader:  # cells keep trailing blanks: float() ignores them, text fields are stripped later
            line, start = start, reader.line_num + 1
            if not cells:
                continue
            c0 = cells[0].strip()
            if not c0 and not any(c.strip() for c in cells) or c0.startswith("#"):
                continue
            yield line, cells
    except csv.Error as exc:
        raise _csv_error(exc, source, reader, start) from None


# --------------------------------------------------------------------------- symbols
def _resolve_source(src: str, folder: Path) -> str:
    p = Path(src).expanduser()
    if not p.is_absolute():
        p = folder / p
    return os.path.normpath(str(p))


def _symbol_def(key: str, kind: str, params: dict, source: str | None, prim: str | None, color,
                file: str, where, folder: Path) -> SymbolDef:
    if kind in ("mesh", "usd"):
        if not source:
            raise InputError(file, where, f"source: a {kind} symbol needs a source file")
        source = _resolve_source(source, folder)
        p = Path(source)
        if p.is_dir():
            raise InputError(file, where, f"source: cannot read {kind} file {p}: is a folder")
        if not p.is_file():
            raise InputError(file, where, f"source: cannot read {kind} file {p}: no such file")
        if not may_access(p, os.R_OK):
            raise InputError(file, where, f"source: cannot read {kind} file {p}: permission denied")
    elif source:
        raise InputError(file, where, f"source: only mesh and usd symbols take a source file, not {kind}")
    col = parse_color(color, file, where) if color not in (None, "") else None
    return SymbolDef(key=key, kind=kind, params=dict(params), source=source, prim=prim or None, color=col,
                     file=file, where=where)


def _symbols_from_json(doc: Mapping, file: str, folder: Path, loc_prefix: str = "symbols") -> dict[str, SymbolDef]:
    out = {}
    for key, sd in (doc or {}).items():
        where = f"{loc_prefix}.{key}"
        out[_key(key)] = _symbol_def(_key(key), sd["kind"], sd.get("params", {}), sd.get("source"),
                                     sd.get("prim"), sd.get("color"), file, where, folder)
    return out


def read_symbols(path: PathLike) -> dict[str, SymbolDef]:
    """
    Read a symbols table (``.csv`` or ``.json``).

    Parameters
    ----------
    path : path
      CSV with columns ``symbol, kind[, source, prim, color, PARAM...]`` or JSON
      ``{"symbols": {KEY: {"kind": ..., "params": {...}, "source": ..., "color": ...}}}``.

    Returns
    -------
    symbols : dict str -> SymbolDef
    """
    path = Path(path)
    file = str(path)
    folder = path.resolve().parent
    if path.suffix.lower() == ".json":
        doc = load_json(read_text(path, "symbols"), file)
        try:
            validate_json(doc, "symbols", file)
            return _symbols_from_json(doc["symbols"], file, folder)
        except InputError as exc:
            raise with_json_line(exc) from None
    records = _csv_records(text_lines(path, "symbols"), file)
    try:
        hline, header = next(records)
    except StopIteration:
        raise InputError(file, None, "empty symbols table (needs a header: symbol, kind, ...)") from None
    header = [h.strip().lower() for h in header]
    missing = [c for c in ("symbol", "kind") if c not in header]
    if missing:
        raise InputError(file, hline, f"header: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}"
                                      f"{_separator_hint(header)}")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputError(file, hline, f"header: column {dup[0]!r} appears twice")
    out: dict[str, SymbolDef] = {}
    lines: dict[str, int] = {}
    for line, cells in records:
        if len(cells) != len(header):
            raise InputError(file, line, f"row has {len(cells)} fields, the header has {len(header)}")
        rec = dict(zip(header, (c.strip() for c in cells)))
        key = _key(rec.pop("symbol"))
        if not _KEY_RE.match(key):
            raise InputError(file, line, f"symbol: {key!r} is not a valid key (letters, digits, _ . -)")
        if key in out:
            raise InputError(file, line, f"symbol: {key!r} is already defined on line {lines[key]}")
        kind = rec.pop("kind").lower()
        if kind not in KINDS:
            raise InputError(file, line, f"kind: {kind!r} is not one of {', '.join(KINDS)}")
        source = rec.pop("source", "") or None
        prim = rec.pop("prim", "") or None
        color = rec.pop("color", "") or None
        params = {k: _param_value(v) for k, v in rec.items() if v != ""}
        for k, v in params.items():
            if isinstance(v, float) and not math.isfinite(v):
                t = rec[k]
                shown = t if len(t) <= 24 else f"{t[:12]}...{t[-6:]} ({len(t)} characters)"
                raise InputError(file, line, f"{k}: {shown} is not a finite number (a double reaches about 1.8e308)")
        out[key] = _symbol_def(key, kind, params, source, prim, color, file, line, folder)
        lines[key] = line
    return out


# --------------------------------------------------------------------------- tables
def _separator_hint(header: list[str]) -> str:
    """A header read as one column holding ';' or tabs is a CSV with another separator."""
    if len(header) == 1:
        for sep, name in ((";", "semicolons"), ("\t", "tabs")):
            if sep in header[0]:
                return f" (the header is one column: are the fields separated by {name}? use commas)"
    return ""


def _raw_rows_from_csv(lines, file: str):
    records = _csv_records(lines, file)
    try:
        hline, header = next(records)
    except StopIteration:
        raise InputError(file, None, f"empty table (needs a header: {', '.join(CSV_REQUIRED)})") from None
    header = [h.strip().lower() for h in header]
    missing = [c for c in CSV_REQUIRED if c not in header]
    if missing:
        raise InputError(file, hline, f"header: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}"
                                      f"{_separator_hint(header)}")
    unknown = [h for h in header if h not in CSV_REQUIRED + CSV_OPTIONAL]
    if unknown:
        raise InputError(file, hline, f"header: unknown column {unknown[0]!r} "
                                      f"(columns: {', '.join(CSV_REQUIRED + CSV_OPTIONAL)})")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputError(file, hline, f"header: column {dup[0]!r} appears twice")
    idx = [header.index(c) for c in NUMERIC]
    isym = header.index("symbol")
    iopt = {c: header.index(c) for c in CSV_OPTIONAL if c in header}
    nh = len(header)
    out = []
    contiguous = idx == list(range(idx[0], idx[0] + 9))
    lo, hi = idx[0], idx[0] + 9
    for line, cells in records:
        if len(cells) != nh:
            if any("\n" in c or "\r" in c for c in cells):  # a quote that closes far too late
                raise InputError(file, line, f"row has {len(cells)} fields, the header has {nh}: the quoted field "
                                             f"that starts on line {line} runs over several lines (a missing "
                                             "closing quote?)")
            raise InputError(file, line, f"row has {len(cells)} fields, the header has {nh}")
        try:
            v = list(map(float, cells[lo:hi])) if contiguous else [float(cells[i]) for i in idx]
            t = sum(v)
            ok = t - t == 0  # nan or inf anywhere makes this nan (an overflowing sum takes the slow path)
        except ValueError:
            ok = False
        if not ok:  # slow path: name the first bad field
            v = [_number(cells[i], file, line, c) for i, c in zip(idx, NUMERIC)]
        opt = {c: (cells[i].strip() or None) for c, i in iopt.items()} if iopt else _NO_OPT
        out.append((line, cells[isym].strip(), v, opt))
    return out


def _raw_rows_from_json(items: Sequence[Mapping], file: str):
    out = []
    for k, it in enumerate(items):
        where = f"instances[{k}]"
        v = [_finite(it.get(c, _DEFAULTS[c]), file, where, c) for c in NUMERIC]
        opt = {c: it.get(c) for c in CSV_OPTIONAL}
        out.append((where, it["symbol"], v, opt))
    return out


def _resolve(ref, symbols: dict[str, SymbolDef], file: str, where, sym_file: str | None) -> str:
    try:
        key = _key(ref)
    except TypeError:
        raise InputError(file, where, f"symbol: {ref!r} is not a symbol number or name") from None
    if key in symbols:
        return key
    if key.lower() in PRIMITIVES:
        low = key.lower()
        if low not in symbols:
            symbols[low] = SymbolDef(key=low, kind=low, file=file, where=where)
        return low
    if not key:
        raise InputError(file, where, "symbol: empty")
    defined = [k for k, s in symbols.items() if s.kind not in PRIMITIVES or k not in PRIMITIVES]
    if defined:
        shown = ", ".join(defined[:8]) + (", ..." if len(defined) > 8 else "")
        where_defined = sym_file or "the table"
        raise InputError(file, where, f"symbol: {key!r} is not in {where_defined} (known: {shown}) "
                                      f"and is not a primitive name")
    raise InputError(file, where, f"symbol: {key!r} is not a primitive name ({', '.join(PRIMITIVES)}) "
                                  f"and no symbols table was given (--symbols)")


def _order_by_parent(rows: list[Row], file: str) -> tuple[Row, ...]:
    """Rows reordered so that parents come first (stable otherwise); cycles are errors."""
    by_name = {r.name: r for r in rows}
    state: dict[str, int] = {}  # 1 visiting, 2 done
    depth: dict[str, int] = {}  # levels from the top, 1 for a row without a parent
    out: list[Row] = []
    for r in rows:
        if state.get(r.name) == 2:
            continue
        chain = []
        cur = r
        while cur is not None and state.get(cur.name) != 2:
            if state.get(cur.name) == 1:
                i = [c.name for c in chain].index(cur.name)
                cyc = [c.name for c in chain[i:]] + [cur.name]
                raise InputError(file, cur.where, f"parent: cycle {' -> '.join(cyc)}")
            state[cur.name] = 1
            chain.append(cur)
            cur = by_name[cur.parent] if cur.parent else None
        d = depth[cur.name] if cur is not None else 0
        for c in reversed(chain):
            state[c.name] = 2
            d += 1
            depth[c.name] = d
            if d > MAX_DEPTH:
                raise InputError(file, c.where, f"parent: row {c.name!r} is {d:,} levels deep; a table may nest "
                                                f"at most {MAX_DEPTH:,} levels (hierusd.MAX_DEPTH)")
            out.append(c)
    return tuple(out)


def _arrays_from_json(arrays_raw: Sequence[Mapping], syms: dict[str, SymbolDef], file: str, sym_label,
                      row_names: set[str], taken: set[str]) -> list[ArrayDef]:
    """Validated ArrayDefs of a JSON table's ``arrays`` (already schema-checked)."""
    arrays = []
    for k, a in enumerate(arrays_raw):
        where = f"arrays[{k}]"
        key = _resolve(a["symbol"], syms, file, where, sym_label)
        parent = a.get("parent")
        if parent is not None and parent not in row_names:
            raise InputError(file, where, f"parent: no row is named {parent!r}")
        name = a.get("name")
        if name is None:
            base = f"{a['type']}_array_{k + 1}"
            name, j = base, 1
            while name in taken:
                j += 1
                name = f"{base}_{j}"
            taken.add(name)
        num = {c: _finite(a.get(c, _DEFAULTS[c]), file, where, c) for c in NUMERIC}
        for c in ("sx", "sy", "sz"):
            if num[c] == 0:
                raise InputError(file, where, f"{c}: scale must not be zero")
        for c in ("distance", "radius", "angle"):
            if c in a:
                _finite(a[c], file, where, c)
        axis = a.get("axis", "X" if a["type"] == "linear" else "Y")
        if not isinstance(axis, str):
            ax = [_finite(x, file, where, "axis") for x in axis]
            if not any(ax):
                raise InputError(file, where, "axis: must not be zero")
            axis = tuple(ax)
        else:
            axis = axis.upper()
        color = a.get("color")
        arrays.append(ArrayDef(
            where=where, name=name, symbol=key, type=a["type"], count=int(a["count"]), axis=axis,
            distance=float(a.get("distance", 1.0)), radius=float(a.get("radius", 1.0)),
            angle=float(a.get("angle", 360.0)), orient=bool(a.get("orient", True)),
            totals=bool(a.get("totals", False)),
            rotate=tuple(_finite(x, file, where, "rotate") for x in a.get("rotate", (0, 0, 0))),
            scale=tuple(_finite(x, file, where, "scale") for x in a.get("scale", (1, 1, 1))),
            s=(num["sx"], num["sy"], num["sz"]), u=(num["ux"], num["uy"], num["uz"]),
            d=(num["dx"], num["dy"], num["dz"]), as_=a.get("as"), parent=parent,
            color=parse_color(color, file, where) if color not in (None, "") else None))
    return arrays


def read_table(table: PathLike | Mapping, *, symbols: PathLike | Mapping[str, SymbolDef] | None = None,
               source: str | None = None) -> Table:
    """
    Read and validate a symbol/instance table.

    Parameters
    ----------
    table : path or mapping
      A ``.csv`` or ``.json`` file, or an already-parsed JSON document
      (``{"symbols": ..., "instances": [...], "arrays": [...]}``).
    symbols : path or mapping, optional
      A symbols table file (``--symbols``) or the dict :func:`read_symbols` returns.
      Its keys must not repeat keys of the table's own ``symbols``.
    source : str, optional
      Name used in messages for an in-memory document (default ``"<data>"``).

    Returns
    -------
    table : Table

    Raises
    ------
    InputError
      Any mistake, with file, line (or JSON location) and field.
    """
    try:
        return _read_table(table, symbols=symbols, source=source)
    except InputError as exc:
        raise with_json_line(exc) from None


def _read_table(table, *, symbols, source) -> Table:
    ext_syms: dict[str, SymbolDef] = {}
    sym_file = None
    if symbols is not None:
        if isinstance(symbols, Mapping):
            ext_syms = dict(symbols)
        else:
            sym_file = str(symbols)
            ext_syms = read_symbols(symbols)
    syms: dict[str, SymbolDef] = dict(ext_syms)
    arrays_raw: list = []
    if isinstance(table, Mapping):
        file = source or "<data>"
        folder = Path.cwd()
        doc = table
        is_json = True
    else:
        path = Path(table)
        file = str(path)
        folder = path.resolve().parent
        is_json = path.suffix.lower() == ".json"
        if not is_json and path.suffix.lower() not in (".csv", ".txt", ".tsv"):
            raise InputError(file, None, "table must be a .csv or .json file")
        doc = load_json(read_text(path, "table"), file) if is_json else None
        lines = None if is_json else text_lines(path, "table")  # streamed: a line at a time
    if is_json:
        validate_json(doc, "table", file)
        own = _symbols_from_json(doc.get("symbols", {}), file, folder)
        for k, sd in own.items():
            if k in syms:
                raise InputError(file, sd.where, f"symbol: {k!r} is also defined in {sym_file or 'the symbols'}")
            syms[k] = sd
        raw = _raw_rows_from_json(doc.get("instances", []), file)
        arrays_raw = list(doc.get("arrays", []))
        sym_label = sym_file or file
    else:
        raw = _raw_rows_from_csv(lines, file)
        sym_label = sym_file
    explicit: dict[str, Any] = {}
    for where, _ref, _v, opt in raw:
        name = opt.get("name")
        if name is None:
            continue
        if not _NAME_RE.match(name):
            raise InputError(file, where, f"name: {name!r} is not a valid prim name "
                                          "(letters, digits and _, not starting with a digit)")
        if name in explicit:
            raise InputError(file, where, f"name: {name!r} is already used on line {explicit[name]}"
                             if isinstance(explicit[name], int) else f"name: {name!r} is already used at "
                             f"{explicit[name]}")
        explicit[name] = where
    for k, a in enumerate(arrays_raw):
        name = a.get("name")
        if name is not None:
            if name in explicit:
                raise InputError(file, f"arrays[{k}]", f"name: {name!r} is already used at {explicit[name]}")
            explicit[name] = f"arrays[{k}]"
    taken = set(explicit)
    rows: list[Row] = []
    resolved: dict = {}
    prim_names: dict = {}
    for n, (where, ref, v, opt) in enumerate(raw, 1):
        key = resolved.get(ref) if isinstance(ref, str) else None
        if key is None:
            key = _resolve(ref, syms, file, where, sym_label)
            if isinstance(ref, str):
                resolved[ref] = key
        if v[0] == 0 or v[1] == 0 or v[2] == 0:
            c = NUMERIC[[v[0], v[1], v[2]].index(0)]
            raise InputError(file, where, f"{c}: scale must not be zero")
        mode = opt.get("mode")
        if mode is not None:
            mode = mode.strip().lower()
            if mode not in MODES:
                raise InputError(file, where, f"mode: {opt['mode']!r} is not one of {', '.join(MODES)}")
        name = opt.get("name")
        if name is None:
            pn = prim_names.get(key)
            if pn is None:
                pn = prim_names[key] = symbol_prim_name(key)
            base = f"{pn}_{n}"
            name, j = base, 1
            while name in taken:
                j += 1
                name = f"{base}_{j}"
            taken.add(name)
        color = opt.get("color")
        color = parse_color(color, file, where) if color not in (None, "") else None
        rows.append(Row(where=where, symbol=key, s=(v[0], v[1], v[2]), u=(v[3], v[4], v[5]), d=(v[6], v[7], v[8]),
                        name=name, mode=mode, parent=opt.get("parent") or None, color=color))
    row_names = {r.name for r in rows}
    array_names = {a.get("name") for a in arrays_raw if a.get("name")}
    for r in rows:
        if r.parent is None:
            continue
        if r.parent == r.name:
            raise InputError(file, r.where, f"parent: row {r.name!r} cannot be its own parent")
        if r.parent not in row_names:
            if r.parent in array_names:
                raise InputError(file, r.where, f"parent: {r.parent!r} is an array, not a row")
            raise InputError(file, r.where, f"parent: no row is named {r.parent!r}")
    ordered = _order_by_parent(rows, file) if any(r.parent for r in rows) else tuple(rows)
    arrays = _arrays_from_json(arrays_raw, syms, file, sym_label, row_names, taken)
    return Table(source=file, rows=ordered, symbols=syms, arrays=tuple(arrays))


def check_clone_count(table: Table, force: bool = False, limit: int = MAX_CLONES) -> None:
    """
    Refuse more than `limit` clones unless `force`.

    Raises
    ------
    InputError
      Naming the row or array at which the count passes the limit.
    """
    if force or table.clone_count <= limit:
        return
    n = len(table.rows)
    if n > limit:
        where = table.rows[limit].where
        raise with_json_line(InputError(table.source, where, f"count: more than {limit} clones "
                                                             f"({table.clone_count}); use --force (force=True) "
                                                             "to convert anyway"))
    for a in table.arrays:
        n += a.count
        if n > limit:
            raise with_json_line(InputError(table.source, a.where, f"count: {a.count} clones bring the table to "
                                                                   f"{table.clone_count} clones, more than {limit}; "
                                                                   "use --force (force=True) to convert anyway"))
