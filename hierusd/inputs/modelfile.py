"""
Model files: the JSON form of a model (``schemas/model.schema.json``) read into the
:class:`~hierusd.inputs.model.Model` values, mistakes reported as ``InputError(file,
"#/nodes/3/parent", ...)`` (a JSON pointer) and, for a file, its line. L1: no pxr; jsonschema
for the schema check.

The JSON form lists nodes flat, each naming its parent; :func:`read_model` checks that the
parents make one tree (known names, no cycles, one root) and builds it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from .._inputs import read_json
from .._types import PathLike
from ..errors import InputError
from .jsondocs import json_lines, schema
from .model import DOF, Animation, Geometry, Model, Node, Op


def _schema():
    return schema("model")


def _ptr(parts: Sequence[Any]) -> str:
    return "#/" + "/".join(str(p).replace("~", "~0").replace("/", "~1") for p in parts)


def read_model(path: PathLike) -> Model:
    """
    Read and check a model file.

    Parameters
    ----------
    path : path
      A ``.json`` model (see ``schemas/model.schema.json``).

    Raises
    ------
    InputError
      Naming the file and the JSON pointer (or line) of the first mistake.
    """
    path = Path(path)
    data = read_json(path, "model")
    try:
        return model_from_json(data, source=str(path))
    except InputError as exc:
        raise with_model_line(exc) from None


def with_model_line(exc: InputError) -> InputError:
    """
    `exc` with the line of its JSON pointer in front, when its source is a model file:
    ``m.json:#/nodes/1/ops/0: ...`` becomes ``m.json:14: #/nodes/1/ops/0: ...``.
    """
    where = exc.where
    if not (isinstance(where, str) and where.startswith("#") and exc.source):
        return exc
    try:
        lines = json_lines(Path(exc.source).read_text(encoding="utf-8"))
    except (OSError, ValueError, IndexError):
        return exc
    key = tuple(int(p) if p.isdigit() else p.replace("~1", "/").replace("~0", "~")
                for p in where[1:].split("/") if p)
    while key and key not in lines:
        key = key[:-1]
    line = lines.get(key, lines.get((), None))
    return exc if line is None else InputError(exc.source, line, f"{where}: {exc.message}")


def model_from_json(data: Any, source: str | None = None) -> Model:
    """
    Build a :class:`Model` from the parsed JSON document `data`.

    Parameters
    ----------
    data : dict
      The document.
    source : str, optional
      File name for error messages.
    """
    import jsonschema

    validator = jsonschema.Draft202012Validator(_schema())
    errors = sorted(validator.iter_errors(data), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        e = jsonschema.exceptions.best_match(errors)
        raise InputError(source, _ptr(e.absolute_path), _schema_message(e))
    try:
        root = _tree(data["nodes"], ["nodes"], source, "model")
        parts = {k: _tree(v["nodes"], ["parts", k, "nodes"], source, f"part {k!r}")
                 for k, v in data.get("parts", {}).items()}
        anim = None
        if "animation" in data:
            a = data["animation"]
            anim = Animation(keys={k: tuple(tuple(x) for x in v) for k, v in a.get("keys", {}).items()},
                             fps=float(a.get("fps", 24.0)), start=a.get("start"), end=a.get("end"),
                             speed=dict(a.get("speed", {})), where="#/animation")
        return Model(root=root, parts=parts, up_axis=data.get("upAxis", "Y"),
                     meters_per_unit=float(data.get("metersPerUnit", 1.0)), kind=data.get("kind", "component"),
                     animation=anim, physics=bool(data.get("physics", False)),
                     part_kinds={k: v["kind"] for k, v in data.get("parts", {}).items() if "kind" in v},
                     name=data.get("name"), source=source)
    except InputError as exc:
        if exc.source is None:
            raise InputError(source, exc.where, exc.message) from None
        raise


def _schema_message(e) -> str:
    if e.validator == "additionalProperties":
        return e.message.replace("Additional properties are not allowed", "unknown key(s)")
    if e.validator == "pattern" and isinstance(e.instance, str):
        return f"{e.instance!r} is not a valid name here"
    return e.message


def _tree(items: list[dict], base: list, source: str | None, what: str) -> Node:
    """Flat node list with parent names -> the root Node (checks parents, cycles, one root)."""
    index: dict[str, int] = {}
    for i, item in enumerate(items):
        if item["name"] in index:
            raise InputError(source, _ptr(base + [i, "name"]), f"node name {item['name']!r} is used twice in the "
                                                               f"{what} (also {_ptr(base + [index[item['name']]])})")
        index[item["name"]] = i
    for i, item in enumerate(items):
        p = item.get("parent")
        if p is not None and p not in index:
            raise InputError(source, _ptr(base + [i, "parent"]),
                             f"node {item['name']!r} has unknown parent {p!r} (nodes: {', '.join(index)})")
    for i, item in enumerate(items):  # cycles: follow parents
        chain = [item["name"]]
        cur = item.get("parent")
        while cur is not None:
            if cur in chain:
                loop = chain[chain.index(cur):] + [cur]
                raise InputError(source, _ptr(base + [i, "parent"]), f"parent cycle: {' -> '.join(loop)}")
            chain.append(cur)
            cur = items[index[cur]].get("parent")
    roots = [it["name"] for it in items if it.get("parent") is None]
    if len(roots) != 1:
        raise InputError(source, _ptr(base), f"the {what} needs exactly one root node (no parent), found "
                                             f"{len(roots)}: {', '.join(roots)}")
    kids: dict[str, list[int]] = {n: [] for n in index}
    for i, it in enumerate(items):
        if it.get("parent") is not None:
            kids[it["parent"]].append(i)

    def make(i: int) -> Node:
        it = items[i]
        here = base + [i]
        ops = tuple(Op(o["op"], o.get("value"), where=_ptr(here + ["ops", k])) for k, o in enumerate(it.get("ops", [])))
        dofs = tuple(DOF(name=d["name"], op=d["op"], lower=d.get("lower"), upper=d.get("upper"),
                         default=d.get("default", 0.0), axis=d.get("axis"),
                         driven_by=d.get("drivenBy", d.get("rolling", {}).get("dof")), gain=d.get("gain"),
                         offset=d.get("offset"),
                         rolling_radius=d.get("rolling", {}).get("radius"), where=_ptr(here + ["dofs", k]))
                     for k, d in enumerate(it.get("dofs", [])))
        geom = None
        if "geometry" in it:
            g = it["geometry"]
            gw = _ptr(here + ["geometry"])
            geom = Geometry(symbol=g["symbol"], params=g.get("params", {}), color=g.get("color"),
                            ops=tuple(Op(o["op"], o.get("value"), where=gw + f"/ops/{k}")
                                      for k, o in enumerate(g.get("ops", []))),
                            source=g.get("source"), prim=g.get("prim"), where=gw)
        arr = it.get("array")
        return Node(name=it["name"], geometry=geom, ops=ops, dofs=dofs,
                    children=tuple(make(k) for k in kids[it["name"]]), instance=it.get("instance"),
                    array=None if arr is None else (arr["count"], tuple(arr["step"])), kind=it.get("kind"),
                    color=it.get("color"), where=_ptr(here))

    return make(index[roots[0]])
