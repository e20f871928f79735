"""
Traversal of a stage's hierarchy, multiplying incremental matrices as in the notes. L3.

Both orders visit each prim once, through instance proxies, and yield
``(prim, world)`` with ``world`` the column-form product of the local matrices
from the root down (``UsdGeom.XformCache`` is the oracle in the tests). The
depth-first order is pre-order, left to right: the notes' ``traverse(id)``
(push, multiply, draw, children, pop, siblings). It exists twice, recursive
(the implicit stack) and with an explicit stack, giving identical results.
Abstract (``class``) prims such as ``/Symbols`` are not visited.
"""
from __future__ import annotations

from collections import deque
from typing import Callable, Iterator

import numpy as np

from .._types import Matrix
from ..authoring.articulation import read_pose, stage_dofs
from ..inputs.model import limits_text
from ..usd.schema import NODE_API
from ..usd.stageio import resolve_time


def _children(prim):
    from pxr import Usd

    return prim.GetFilteredChildren(Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))


def _local(prim, t) -> tuple[Matrix, bool]:
    from pxr import UsdGeom

    xf = UsdGeom.Xformable(prim)
    if not xf:
        return np.eye(4), False
    m = np.array(xf.GetLocalTransformation(t), dtype=np.float64).T
    return m, bool(xf.GetResetXformStack())


def _start(stage_or_prim, time):
    """Starting prims with the world matrix of their parents, and the time code."""
    from pxr import Usd, UsdGeom

    t = Usd.TimeCode.Default() if time is None else Usd.TimeCode(float(time))
    if isinstance(stage_or_prim, Usd.Stage):
        return [(p, np.eye(4)) for p in _children(stage_or_prim.GetPseudoRoot())], t
    prim = stage_or_prim
    parent = prim.GetParent()
    base = np.eye(4)
    if parent and not parent.IsPseudoRoot():
        base = np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(parent), dtype=np.float64).T
    return [(prim, base)], t


def _combine(parent_world: Matrix, prim, t) -> Matrix:
    local, reset = _local(prim, t)
    return local if reset else parent_world @ local


def is_node(prim) -> bool:
    """True for prims built as model nodes (``HierusdNodeAPI``), instance proxies included."""
    return NODE_API in prim.GetAppliedSchemas()


def _keep(predicate, nodes_only):
    if nodes_only:
        return is_node if predicate is None else (lambda p: is_node(p) and predicate(p))
    return predicate or (lambda p: True)


def traverse_dfs(stage_or_prim, *, time: float | None = None, nodes_only: bool = False,
                 predicate: Callable | None = None, max_depth: int | None = None
                 ) -> Iterator[tuple[object, Matrix]]:
    """
    Depth-first, pre-order, left to right, with an explicit matrix stack.

    Parameters
    ----------
    stage_or_prim : Usd.Stage or Usd.Prim
      A stage (all root prims) or one prim (it and its subtree).
    time : float, optional
      Time code (None: default).
    nodes_only : bool
      Yield only model nodes (``HierusdNodeAPI``); geometry children are still descended.
    predicate : callable, optional
      Yield only prims for which it is true (traversal still descends).
    max_depth : int, optional
      Do not go below this depth (the start prims have depth 0).

    Yields
    ------
    prim : Usd.Prim
    world : (4, 4) float
      Column-form local-to-world matrix.
    """
    starts, t = _start(stage_or_prim, time)
    keep = _keep(predicate, nodes_only)
    # the stack holds (prim, parent world, depth); children pushed right to left
    stack = [(p, w, 0) for p, w in reversed(starts)]
    while stack:
        prim, parent_world, depth = stack.pop()
        world = _combine(parent_world, prim, t)
        if keep(prim):
            yield prim, world
        if max_depth is None or depth < max_depth:
            for child in reversed(_children(prim)):
                stack.append((child, world, depth + 1))


def traverse_dfs_recursive(stage_or_prim, *, time: float | None = None, nodes_only: bool = False,
                           predicate: Callable | None = None, max_depth: int | None = None
                           ) -> Iterator[tuple[object, Matrix]]:
    """
    The same order as :func:`traverse_dfs`, by recursion (the call stack is the matrix stack).

    Parameters are those of :func:`traverse_dfs`. Deep trees may hit Python's recursion limit.
    """
    starts, t = _start(stage_or_prim, time)
    keep = _keep(predicate, nodes_only)

    def visit(prim, parent_world, depth):
        world = _combine(parent_world, prim, t)  # push: MV = MV . node.transform
        if keep(prim):
            yield prim, world  # draw
        if max_depth is None or depth < max_depth:
            for child in _children(prim):  # first child, then its siblings
                yield from visit(child, world, depth + 1)
        # pop: the caller's parent_world is untouched

    for p, w in starts:
        yield from visit(p, w, 0)


def traverse_bfs(stage_or_prim, *, time: float | None = None, nodes_only: bool = False,
                 predicate: Callable | None = None, max_depth: int | None = None
                 ) -> Iterator[tuple[object, Matrix]]:
    """
    Breadth-first (level by level, left to right) with a queue of (prim, parent world).

    Parameters and yields are those of :func:`traverse_dfs`.
    """
    starts, t = _start(stage_or_prim, time)
    keep = _keep(predicate, nodes_only)
    queue = deque((p, w, 0) for p, w in starts)
    while queue:
        prim, parent_world, depth = queue.popleft()
        world = _combine(parent_world, prim, t)
        if keep(prim):
            yield prim, world
        if max_depth is None or depth < max_depth:
            for child in _children(prim):
                queue.append((child, world, depth + 1))


def stage_tree(stage, *, order: str = "dfs", depth: int | None = None, time: float | None = None) -> dict:
    """
    The hierarchy as data: every prim with type, kind, instance markers and DOFs.

    Parameters
    ----------
    stage : Usd.Stage
    order : {"dfs", "bfs"}
    depth : int, optional
      Deepest level shown (roots are 0).
    time : float, None or "auto"
      Time code for DOF values; None is the default time; ``"auto"``: the stage's
      startTimeCode when it authors a time range, else the default time
      (:func:`hierusd.usd.stageio.resolve_time`). The ``"time"`` of the result is the one used.

    Returns
    -------
    tree : dict
      ``{"order", "time", "prims": [{"path", "name", "depth", "type", "kind", "instance",
      "prototype", "proxy", "dofs": [{"name", "op", "type", "value", "lower", "upper",
      "default", "drivenBy", "gain", "offset"}]}], "prototypes": [{"path", "instances"}],
      "classes": [path, ...]}``; unbounded limits are None.
    """
    import math

    from pxr import Usd

    if order not in ("dfs", "bfs"):
        raise ValueError(f"order must be dfs or bfs, got {order!r}")
    if depth is not None and depth < 0:
        raise ValueError(f"depth must be >= 0, got {depth}")
    time = resolve_time(stage, time)
    dofs = stage_dofs(stage)
    pose = read_pose(stage, time)
    by_prim: dict[str, list] = {}
    for d in dofs.values():
        by_prim.setdefault(d.prim_path, []).append(d)
    walk = traverse_dfs if order == "dfs" else traverse_bfs
    prims = []
    for prim, _world in walk(stage, time=time, max_depth=depth):
        kind = Usd.ModelAPI(prim).GetKind()
        entry = {
            "path": str(prim.GetPath()),
            "name": prim.GetName(),
            "depth": prim.GetPath().pathElementCount - 1,
            "type": str(prim.GetTypeName()) or None,
            "kind": str(kind) or None,
            "instance": bool(prim.IsInstance()),
            "prototype": str(prim.GetPrototype().GetPath()) if prim.IsInstance() else None,
            "proxy": bool(prim.IsInstanceProxy()),
            "dofs": [],
        }
        for d in by_prim.get(entry["path"], []):
            entry["dofs"].append({
                "name": d.name, "op": d.op, "type": d.type,
                "value": pose[d.name] if math.isfinite(pose[d.name]) else None,  # JSON has no NaN
                "lower": d.lower if math.isfinite(d.lower) else None,
                "upper": d.upper if math.isfinite(d.upper) else None,
                "default": d.default, "drivenBy": d.driven_by, "gain": d.gain if d.driven_by else None,
                "offset": d.offset if d.driven_by else None,
            })
        prims.append(entry)
    protos = []
    for proto in stage.GetPrototypes():
        protos.append({"path": str(proto.GetPath()), "instances": len(proto.GetInstances())})
    classes = [str(p.GetPath()) for p in stage.GetPseudoRoot().GetAllChildren() if p.IsAbstract()]
    return {"order": order, "time": time, "prims": prims, "prototypes": protos, "classes": classes}


def format_tree(tree: dict) -> str:
    """
    The text form of :func:`stage_tree`: one prim a line, indented by depth.

    ``Lower  Xform  dof phi=90 [-180, 180]``; instances show ``instance of /__Prototype_1``,
    instance proxies ``(proxy)``.
    """

    lines = []
    for p in tree["prims"]:
        bits = [("  " * p["depth"]) + p["name"], p["type"] or "-"]
        if p["kind"]:
            bits.append(f"kind={p['kind']}")
        if p["instance"]:
            bits.append(f"instance of {p['prototype']}")
        if p["proxy"]:
            bits.append("(proxy)")
        for d in p["dofs"]:
            value = "nan" if d["value"] is None else f"{d['value']:g}"
            text = f"dof {d['name']}={value} {limits_text(d['lower'], d['upper'])}"
            if d["drivenBy"]:
                text += f" driven by {d['drivenBy']} x {d['gain']:.6g}"
                if d.get("offset"):
                    text += f" + {d['offset']:.6g}"
            bits.append(text)
        lines.append("  ".join(bits))
    for proto in tree["prototypes"]:
        lines.append(f"prototype {proto['path']}: {proto['instances']} instances")
    for c in tree["classes"]:
        lines.append(f"class {c}")
    return "\n".join(lines)
