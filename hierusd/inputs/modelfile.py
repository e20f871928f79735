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

from .._inputs import MAX_DEPTH, read_json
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

    _refuse_too_deep(data, source)  # before the schema check, which takes time per node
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


def _refuse_too_deep(data: Any, source: str | None) -> None:
    """
    A node list deeper than MAX_DEPTH levels, refused at once (naming the deepest node) where the
    document is well formed enough to tell; anything malformed is left to the schema check.
    """
    items = data.get("nodes") if isinstance(data, dict) else None
    if not isinstance(items, list) or len(items) <= MAX_DEPTH:
        return
    parent: dict = {}
    for it in items:
        if not (isinstance(it, dict) and isinstance(it.get("name"), str)):
            return
        parent[it["name"]] = it.get("parent")
    depth: dict = {}
    for i, it in enumerate(items):
        walk, name = [], it["name"]
        while isinstance(name, str) and name in parent and name not in depth and len(walk) <= len(items):
            walk.append(name)
            name = parent[name]
        if len(walk) > len(items):
            return  # a cycle: the tree check names it
        d = depth.get(name, 0) if isinstance(name, str) else 0
        for n in reversed(walk):
            d += 1
            depth[n] = d
        if depth.get(it["name"], 0) > MAX_DEPTH:
            deepest = next(k for k, v in depth.items() if v > MAX_DEPTH)
            k = next(j for j, x in enumerate(items) if x["name"] == deepest)
            raise InputError(source, _ptr(["nodes", k]), f"node {deepest!r} is {MAX_DEPTH + 1:,} levels deep; a model "
                                                          f"may be at most {MAX_DEPTH:,} levels deep (hierusd.MAX_DEPTH)")


def _names_text(names, limit: int = 12) -> str:
    names = list(names)
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} nodes)" if len(names) > limit else "")


def _tree(items: list[dict], base: list, source: str | None, what: str) -> Node:
    """
    Flat node list with parent names -> the root Node (checks parents, cycles, one root, the depth).

    Linear in the number of nodes and without recursion: a chain of :data:`hierusd._inputs.MAX_DEPTH`
    nodes builds like a flat list; a deeper one is refused naming its deepest node.
    """
    index: dict[str, int] = {}
    for i, item in enumerate(items):
        if item["name"] in index:
            raise InputError(source, _ptr(base + [i, "name"]), f"node name {item['name']!r} is used twice in the "
                                                               f"{what} (also {_ptr(base + [index[item['name']]])})")
        index[item["name"]] = i
    parent = [None] * len(items)
    for i, item in enumerate(items):
        p = item.get("parent")
        if p is not None:
            if p not in index:
                raise InputError(source, _ptr(base + [i, "parent"]),
                                 f"node {item['name']!r} has unknown parent {p!r} (nodes: {_names_text(index)})")
            parent[i] = index[p]
    # depth of every node by following parents once each (a cycle is met on the walk)
    depth = [-1] * len(items)  # -1 unknown, -2 on the current walk
    for i in range(len(items)):
        walk = []
        j = i
        while j is not None and depth[j] == -1:
            depth[j] = -2
            walk.append(j)
            j = parent[j]
        if j is not None and depth[j] == -2:  # back on this walk: a cycle
            names = [items[k]["name"] for k in walk[walk.index(j):]] + [items[j]["name"]]
            shown = names if len(names) <= 12 else names[:6] + ["..."] + names[-6:]
            raise InputError(source, _ptr(base + [walk[0], "parent"]), f"parent cycle: {' -> '.join(shown)}")
        d = -1 if j is None else depth[j]
        for k in reversed(walk):
            d += 1
            depth[k] = d
            if d >= MAX_DEPTH:
                raise InputError(source, _ptr(base + [k]), f"node {items[k]['name']!r} is {d + 1:,} levels deep; "
                                                            f"a {what} may be at most {MAX_DEPTH:,} levels deep "
                                                            "(hierusd.MAX_DEPTH)")
    roots = [it["name"] for it in items if it.get("parent") is None]
    if len(roots) != 1:
        raise InputError(source, _ptr(base), f"the {what} needs exactly one root node (no parent), found "
                                             f"{len(roots)}: {_names_text(roots)}")
    kids: list[list[int]] = [[] for _ in items]
    for i, p in enumerate(parent):
        if p is not None:
            kids[p].append(i)

    def make(i: int, children: tuple) -> Node:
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
        return Node(name=it["name"], geometry=geom, ops=ops, dofs=dofs, children=children,
                    instance=it.get("instance"),
                    array=None if arr is None else (arr["count"], tuple(arr["step"])), kind=it.get("kind"),
                    color=it.get("color"), where=_ptr(here))

    # children before parents (deepest first), so every Node is made once with its children made
    built: dict[int, Node] = {}
    for i in sorted(range(len(items)), key=depth.__getitem__, reverse=True):
        built[i] = make(i, tuple(built.pop(k) for k in kids[i]))
    return built[index[roots[0]]]
