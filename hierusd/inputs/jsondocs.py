"""
JSON input documents: checked against the JSON Schemas of ``hierusd/schemas`` (table,
symbols), and the line of every value, so that an error at a JSON location
(``instances[3]``) names its line: ``t.json:14: instances[3]: sx: ...``. L1: stdlib, plus
jsonschema for validation only; no pxr.
"""
from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import InputError


# --------------------------------------------------------------------------- schemas
@lru_cache(maxsize=None)
def _validator(name: str):
    from importlib import resources

    import jsonschema
    from referencing import Registry, Resource

    docs = {}
    for fname in ("table.schema.json", "symbols.schema.json"):
        docs[fname] = json.loads(resources.files("hierusd.schemas").joinpath(fname).read_text())
    registry = Registry().with_resources(
        [(fname, Resource.from_contents(doc)) for fname, doc in docs.items()]
        + [(doc["$id"], Resource.from_contents(doc)) for doc in docs.values()])
    cls = jsonschema.validators.validator_for(docs[name])
    return cls(docs[name], registry=registry)


def schema(name: str) -> dict:
    """The JSON Schema ``table``, ``symbols`` or ``model`` (``schemas/NAME.schema.json``) as a dict."""
    from importlib import resources

    return json.loads(resources.files("hierusd.schemas").joinpath(f"{name}.schema.json").read_text())


def _json_where(path) -> tuple[str, str | None]:
    """jsonschema error path -> (location like ``instances[3]``, field)."""
    parts = list(path)
    loc = ""
    fieldname = None
    for i, p in enumerate(parts):
        if isinstance(p, int):
            loc += f"[{p}]"
        elif i == len(parts) - 1 and loc:
            fieldname = p
        else:
            loc += ("." if loc else "") + str(p)
    return loc or "document", fieldname


def validate_json(doc: Any, kind: str, source: str) -> None:
    """
    Validate a JSON document against ``schemas/<kind>.schema.json``.

    Raises
    ------
    InputError
      ``file:instances[3]: sx: 'a' is not of type 'number'`` for the first error
      (the deepest, most specific one).
    """
    import jsonschema

    errors = list(_validator(f"{kind}.schema.json").iter_errors(doc))
    if not errors:
        return
    best = jsonschema.exceptions.best_match(errors)
    loc, fieldname = _json_where(best.absolute_path)
    msg = best.message
    if best.validator == "additionalProperties":
        extra = sorted(set(best.instance) - set(best.schema.get("properties", {})))
        loc = _json_where(list(best.absolute_path) + [""])[0]  # the object itself, not its parent
        fieldname = extra[0] if extra else fieldname
        msg = "unknown field"
    elif best.validator == "required":
        m = re.match(r"'([^']+)'", best.message)
        fieldname = m.group(1) if m else fieldname
        msg = "required field is missing"
    if len(msg) > 200:
        msg = msg[:200] + "..."
    raise InputError(source, loc, f"{fieldname}: {msg}" if fieldname else msg)


_WS = re.compile(r"[ \t\n\r]*")
_LOC = re.compile(r"\[(\d+)\]|([^.\[\]]+)")


def json_lines(text: str) -> dict[tuple, int]:
    """
    Line number (1-based) of every value of a well-formed JSON document, by path.

    ``{("instances", 3): 12, ("instances", 3, "sx"): 12, ("symbols", "1"): 3, ...}``;
    leaves are decoded with ``json.JSONDecoder.raw_decode``.
    """
    import bisect

    newlines = [m.start() for m in re.finditer("\n", text)]
    dec = json.JSONDecoder()
    out: dict[tuple, int] = {}

    def skip(i):
        return _WS.match(text, i).end()

    def walk(i, path):
        out[path] = bisect.bisect_left(newlines, i) + 1
        c = text[i]
        if c in "{[":
            close = "}" if c == "{" else "]"
            i = skip(i + 1)
            k = 0
            while text[i] != close:
                if c == "{":
                    key, i = dec.raw_decode(text, i)
                    i = skip(skip(i) + 1)  # past ':'
                else:
                    key = k
                i = skip(walk(i, path + (key,)))
                if text[i] == ",":
                    i = skip(i + 1)
                k += 1
            return i + 1
        return dec.raw_decode(text, i)[1]

    walk(skip(0), ())
    return out


def with_json_line(exc: InputError) -> InputError:
    """
    `exc` with the line of its JSON location (``instances[3]``) in front, if its source is a JSON file.

    ``t.json:instances[3]: sx: ...`` becomes ``t.json:14: instances[3]: sx: ...``.
    """
    where = exc.where
    if not (isinstance(where, str) and exc.source and exc.source.lower().endswith(".json")) or where.startswith("<"):
        return exc
    try:
        text = Path(exc.source).read_text(encoding="utf-8-sig")
        lines = json_lines(text)
    except (OSError, ValueError, IndexError):
        return exc
    path = tuple(int(a) if a else b for a, b in _LOC.findall(where))
    while path and path not in lines:
        path = path[:-1]
    if not path:
        return exc
    field = exc.message.split(":", 1)[0]
    line = lines.get(path + (field,), lines[path])  # the field's own line when the message names one
    return InputError(exc.source, line, f"{where}: {exc.message}")
