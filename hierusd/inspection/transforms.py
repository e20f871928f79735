"""
Composed world transforms of any stage: streaming, explained op by op, and per PointInstancer instance. L3.

``world_transforms`` walks ``Usd.PrimRange`` with ``Usd.TraverseInstanceProxies``
and never holds the whole result: it yields one prim at a time. Two methods give
the same numbers (the tests hold both against ``UsdGeom.XformCache`` to 1e-9):

- ``"cache"`` (default, fast): ``UsdGeom.XformCache`` for ordinary prims; an
  instance's prototype subtree is evaluated once and reused for every instance
  of it (world of a proxy = its transform relative to the prototype root, times
  the instance's world; ``!resetXformStack!`` inside a prototype is honoured).
- ``"ops"``: our own op-by-op evaluation (:mod:`hierusd.inspection.xformops`) with a
  matrix stack, as the traversal of the notes does.

This module is ``hierusd xforms``; explanations live in :mod:`hierusd.inspection.explain`,
validation in :mod:`hierusd.inspection.check` and flattening in :mod:`hierusd.inspection.flatten`.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from .._types import Matrices, Matrix, read_only
from ..errors import InputError
from ..usd.stageio import resolve_time, stage_and_source, time_code
from . import xformops
from ._common import (
    USD_LAYOUT_NOTE,
    json_safe,
    root_prims,
    tf_guard,
    tf_input_error,
    time_text,
    traversal_predicate,
    usd_matrix_text,
)

CHUNK = 2048
"""Prims per output block: memory stays flat in the number of prims."""


# ----------------------------------------------------------------------------- world transforms
class _Block:
    """One prototype's subtree: suffix paths, row-form transforms relative to the prototype root, 'absolute' flags."""

    __slots__ = ("suffixes", "rel", "absolute", "any_abs", "k")

    def __init__(self, suffixes, rel, absolute):
        self.suffixes = suffixes
        self.rel = read_only(rel)
        self.absolute = read_only(absolute)
        self.any_abs = bool(absolute.any())
        self.k = len(suffixes)


class _ProtoBlocks:
    """Prototype subtrees, each evaluated once (``XformCache.GetLocalTransformation``) and reused by every instance."""

    def __init__(self, cache, predicate, source):
        self.cache = cache
        self.predicate = predicate
        self.source = source
        self.memo = {}

    def get(self, proto) -> _Block:
        hit = self.memo.get(proto)  # Usd.Prim hashes and compares by prim
        if hit is None:
            hit = self.memo[proto] = self._build(proto)
        return hit

    def _build(self, proto) -> _Block:
        from pxr import Usd

        base = str(proto.GetPath())
        n0 = len(base)
        suffixes, mats, absolute = [], [], []
        rel_of = {proto.GetPath(): (np.eye(4), False)}
        it = iter(Usd.PrimRange(proto, self.predicate))
        next(it)  # the prototype root stands for the instance prim itself
        for p in it:
            path = p.GetPath()
            local, resets = tf_guard(lambda: self.cache.GetLocalTransformation(p), self.source, str(path))
            L = np.array(local, dtype=np.float64)
            prel, pabs = rel_of[path.GetParentPath()]
            rel, ab = (L, True) if resets else (L @ prel, pabs)
            rel_of[path] = (rel, ab)
            suffix = str(path)[n0:]
            suffixes.append(suffix)
            mats.append(rel)
            absolute.append(ab)
            if p.IsInstance():  # nested instancing
                it.PruneChildren()
                sub = self.get(p.GetPrototype())
                suffixes.extend(suffix + x for x in sub.suffixes)
                if sub.k:
                    mats.extend(np.where(sub.absolute[:, None, None], sub.rel, sub.rel @ rel))
                    absolute.extend((sub.absolute | ab).tolist())
        return _Block(suffixes, np.array(mats, dtype=np.float64).reshape(-1, 4, 4), np.array(absolute, dtype=bool))


def _assemble(n, gfs, inst):
    """
    The (n, 4, 4) row-form worlds of one block: `gfs` (USD's matrices of the prims that are not
    instance proxies, in order) interleaved with every instance's proxies, computed in one matmul per
    prototype: proxy world = (transform relative to the prototype root) * (instance world).
    """
    from pxr import Vt

    G = np.array(Vt.Matrix4dArray(gfs), dtype=np.float64).reshape(-1, 4, 4)
    if not inst:
        return G
    out = np.empty((n, 4, 4))
    plain = np.ones(n, dtype=bool)
    groups = {}
    for start, gi, blk in inst:
        plain[start:start + blk.k] = False
        g = groups.get(id(blk))
        if g is None:
            g = groups[id(blk)] = (blk, [], [])
        g[1].append(start)
        g[2].append(gi)
    out[plain] = G
    for blk, starts, gis in groups.values():
        prod = np.matmul(blk.rel[None], G[gis][:, None])  # (instances, k, 4, 4)
        if blk.any_abs:  # !resetXformStack! inside the prototype: the instance does not apply
            prod[:, blk.absolute] = blk.rel[blk.absolute]
        pos = (np.asarray(starts)[:, None] + np.arange(blk.k)).ravel()
        out[pos] = prod.reshape(-1, 4, 4)
    return out


def _cache_blocks(stage, roots, tc, instance_proxies, source, chunk=CHUNK):
    """
    Yield (paths, (n, 4, 4) row-form worlds) blocks in PrimRange order.

    Paths are built from a stack of names (``str(prim.GetPath())`` costs
    microseconds on deep paths); instance subtrees come from :class:`_ProtoBlocks`.
    """
    from pxr import Tf, Usd, UsdGeom

    cache = UsdGeom.XformCache(tc)
    pred = traversal_predicate(instance_proxies)
    protos = _ProtoBlocks(cache, pred, source)
    l2w = cache.GetLocalToWorldTransform
    paths: list[str] = []
    gfs: list = []   # USD's matrices of the prims that are not instance proxies
    inst: list = []  # (index of the first proxy in paths, index of the instance in gfs, block)

    for root in roots:
        it = iter(Usd.PrimRange.PreAndPostVisit(root, pred))
        post = it.IsPostVisit
        rs = str(root.GetPath())
        stack = []
        for prim in it:
            if post():
                stack.pop()
                continue
            if stack:
                ps = stack[-1] + "/" + prim.GetName()
            else:  # the range's root
                ps = rs
                if prim.IsPseudoRoot():
                    stack.append("")
                    continue
            stack.append(ps)
            try:
                world = l2w(prim)
            except Tf.ErrorException as exc:  # bad authored data: name the prim
                raise tf_input_error(exc, source, ps) from None
            paths.append(ps)
            gfs.append(world)
            if instance_proxies and prim.IsInstance():
                it.PruneChildren()
                blk = protos.get(prim.GetPrototype())
                if blk.k:
                    inst.append((len(paths), len(gfs) - 1, blk))
                    paths.extend([ps + x for x in blk.suffixes])
            if len(paths) >= chunk:
                yield paths, _assemble(len(paths), gfs, inst)
                paths, gfs, inst = [], [], []
                cache.Clear()  # XformCache keeps every prim it saw: forget them, so memory stays flat
    if paths:
        yield paths, _assemble(len(paths), gfs, inst)


def _usd_texts(mats, for_json: bool = False) -> list[str]:
    """
    Row-form (n, 4, 4) matrices printed by USD itself, one string each without the outer parentheses:
    ``"(1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)"``.

    With `for_json`, USD's ``nan``/``inf`` become ``null`` (standard JSON has no NaN or Infinity).
    """
    import re

    from pxr import Vt

    text = str(Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(mats, dtype=np.float64)))
    if for_json and "n" in text:  # only numbers in here: "n" means nan or inf
        text = re.sub(r"-?(?:nan|inf)", "null", text)
    # "[( (..), (..), (..), (..) ), ( ... )]"
    return text[3:-3].split(" ), ( ") if len(mats) else []


def _ops_walk(stage, roots, time, instance_proxies, source):
    """Our own evaluation with a matrix stack; yields (path, column-form world)."""
    from pxr import Usd

    pred = traversal_predicate(instance_proxies)
    for root in roots:
        stack = []  # (Sdf.Path, world) of the current ancestors
        if not root.IsPseudoRoot() and not root.GetParent().IsPseudoRoot():
            parent = root.GetParent()
            stack.append((parent.GetPath(), xformops.world_transform(parent, time, source=source)))
        for prim in Usd.PrimRange(root, pred):
            if prim.IsPseudoRoot():
                continue
            path = prim.GetPath()
            parent_path = path.GetParentPath()
            while stack and stack[-1][0] != parent_path:
                stack.pop()
            parent_world = stack[-1][1] if stack else np.eye(4)
            lt = xformops.local_transform(prim, time, source=source)
            world = lt.matrix.copy() if lt.resets else parent_world @ lt.matrix
            stack.append((path, world))
            yield str(path), read_only(world)


def world_transforms(stage, paths=None, *, time: float | None = None, instance_proxies: bool = True,
                     method: str = "cache") -> Iterator[tuple[str, Matrix]]:
    """
    Stream every prim's composed local-to-world matrix.

    Parameters
    ----------
    stage : Usd.Stage or path
      The stage, or a USD file to open.
    paths : sequence of str, optional
      Prim paths whose subtrees to visit (default: the whole stage). Checked
      before the first result.
    time : float, None or "auto"
      Time code; None is the default time; ``"auto"``: the stage's startTimeCode when it
      authors a time range, else the default time (:func:`hierusd.usd.stageio.resolve_time`).
    instance_proxies : bool
      Descend into instances (``Usd.TraverseInstanceProxies``).
    method : {"cache", "ops"}
      ``"cache"``: ``UsdGeom.XformCache`` with per-prototype reuse (fast);
      ``"ops"``: our own op-by-op evaluation.

    Yields
    ------
    path : str
      Prim path, in ``Usd.PrimRange`` (depth-first pre-) order.
    matrix : (4, 4) float
      Read-only, column-vector form (``usdmath.from_gf`` of USD's matrix).

    Raises
    ------
    InputError
      Unknown prim path, bad time, or authored xformOps USD cannot evaluate.
    """
    stage, source = stage_and_source(stage)
    time = resolve_time(stage, time)
    tc = time_code(time, source)
    roots = root_prims(stage, paths, source)
    if method == "ops":
        yield from _ops_walk(stage, roots, None if time is None else float(time), instance_proxies, source)
        return
    if method != "cache":
        raise ValueError(f"method must be 'cache' or 'ops', got {method!r}")
    for block_paths, mats in _cache_blocks(stage, roots, tc, instance_proxies, source):
        cols = mats.transpose(0, 2, 1)
        cols.flags.writeable = False
        for i, p in enumerate(block_paths):
            yield p, cols[i]


def write_xforms(stage, out, paths=None, *, time: float | None | str = None, as_json: bool = False,
                 instances: bool = False, instance_proxies: bool = True, source: str | None = None,
                 on_warning=None) -> int:
    """
    Write world transforms to the text stream `out` as they are computed.

    The text form is a table, one prim a line: path, then the matrix as USD
    prints it. The JSON form is one document ``{"layout": "usd", ..., "prims":
    [{"path": ..., "matrix": [[...] x4]}, ...], "count": n}``; with `instances`,
    ``"instances"`` lists each PointInstancer instance instead. Matrices are in
    USD's row-vector form (translation in the last row). Memory is flat in the
    number of prims: output is written every :data:`CHUNK` prims.

    Parameters
    ----------
    stage : Usd.Stage or path
    out : text stream
    paths : sequence of str, optional
      Subtrees to visit (default: the whole stage).
    time : float, None or "auto"
      Time code; None is the default time; ``"auto"``: the stage's startTimeCode when it
      authors a time range, else the default time (:func:`hierusd.usd.stageio.resolve_time`).
    as_json : bool
      One JSON document instead of the text table.
    instances : bool
      PointInstancer instances (``instance_transforms``) instead of prims.
    source : str, optional
      Name of the stage in the header (default: the root layer's path).
    on_warning : callable, optional
      With `instances`: ``on_warning(message)`` for each malformed PointInstancer (no
      positions at `time`, a bad prototype index, mismatched array lengths), which is then
      left out while the others are written. Without it, the first one is an InputError.

    Returns
    -------
    count : int
      Prims (or instances) written.
    """
    stage, src = stage_and_source(stage)
    source = source or src
    time = resolve_time(stage, time)
    tc = time_code(time, source)
    roots = root_prims(stage, paths, source)
    if instances:
        return _write_instances(stage, out, roots, time, as_json, source, on_warning)
    count = 0
    if as_json:
        enc = json.JSONEncoder(check_circular=False, ensure_ascii=False)
        out.write('{"layout": "usd", "matrix_form": ' + enc.encode(USD_LAYOUT_NOTE)
                  + ', "stage": ' + enc.encode(source) + ', "time": ' + enc.encode(time) + ', "prims": [')
        sep = "\n"
        for block_paths, mats in _cache_blocks(stage, roots, tc, instance_proxies, source):
            texts = _usd_texts(mats, for_json=True)
            body = "\n".join([f'{{"path": "{p}", "matrix": [{m}]}},' for p, m in zip(block_paths, texts)])
            body = body.replace("(", "[").replace(")", "]")  # prim paths never hold parentheses
            out.write(sep + body[:-1])
            sep = ",\n"
            count += len(block_paths)
        out.write("\n], \"count\": " + str(count) + "}\n")
    else:
        out.write(f"# world transforms of {source} at time {time_text(time)}; matrices in {USD_LAYOUT_NOTE}\n")
        for block_paths, mats in _cache_blocks(stage, roots, tc, instance_proxies, source):
            out.write("".join([f"{p:<39} ( {m} )\n" for p, m in zip(block_paths, _usd_texts(mats))]))
            count += len(block_paths)
    return count


# ----------------------------------------------------------------------------- PointInstancer
@dataclass(frozen=True)
class InstancerTransforms:
    """
    World transforms of one PointInstancer's instances.

    Attributes
    ----------
    path : str
      The instancer's prim path.
    prototypes : tuple of str
      Targets of ``prototypes``, in index order.
    proto_indices : (n,) int
    ids : (n,) int or None
      Authored ``ids``, if any.
    invisible : (n,) bool
      Instances hidden by ``invisibleIds`` (matched against `ids`, or the index without ids).
    matrices : (n, 4, 4) float
      Read-only, column form: instancer world @ per-instance transform
      (``ComputeInstanceTransformsAtTime``, prototype root xform included).
    """

    path: str
    prototypes: tuple
    proto_indices: np.ndarray
    ids: np.ndarray | None
    invisible: np.ndarray
    matrices: Matrices = field(repr=False)


def _instancer_prims(roots):
    from pxr import Usd, UsdGeom

    for root in roots:
        for prim in Usd.PrimRange(root, traversal_predicate(True)):
            if prim.IsA(UsdGeom.PointInstancer):
                yield prim


def _instancer_problem(prim, time, source) -> InputError | None:
    """Why an instancer has nothing to compute from at `time` (an InputError naming it), or None."""
    from pxr import UsdGeom

    tc = time_code(time, source)
    pi = UsdGeom.PointInstancer(prim)
    pos_attr = pi.GetPositionsAttr()
    where = str(prim.GetPath())
    if pos_attr.Get(tc) is None:
        hint = " (it has only time samples: pass --time)" if pos_attr.GetNumTimeSamples() else ""
        return InputError(source, where, f"positions has no value at time {time_text(time)}{hint}")
    idx = np.array(pi.GetProtoIndicesAttr().Get(tc) or [], dtype=np.int64)
    n_idx, n_protos = len(idx), len(pi.GetPrototypesRel().GetForwardedTargets())
    bad = np.nonzero((idx < 0) | (idx >= n_protos))[0]
    if len(bad):
        i = int(bad[0])
        return InputError(source, where, f"protoIndices[{i}] = {int(idx[i])} is not a prototype index "
                                         f"({n_protos} prototypes)")
    if n_idx != len(pos_attr.Get(tc)):
        return InputError(source, where, f"protoIndices has {n_idx} entries but positions has "
                                         f"{len(pos_attr.Get(tc))}")
    return None


def _check_instancers(roots, time, source, on_warning=None) -> set:
    """
    Fail before any output when an instancer has nothing to compute from at `time`; with
    `on_warning`, report each such instancer instead and return their paths (to leave out).
    """
    skipped = set()
    for prim in _instancer_prims(roots):
        problem = _instancer_problem(prim, time, source)
        if problem is None:
            continue
        if on_warning is None:
            raise problem
        on_warning(f"{problem}; this PointInstancer is left out")
        skipped.add(str(prim.GetPath()))
    return skipped


def _instancers(stage, roots, time, source, skip=None):
    from pxr import UsdGeom

    if skip is None:
        skip = _check_instancers(roots, time, source)
    tc = time_code(time, source)
    cache = UsdGeom.XformCache(tc)
    for prim in _instancer_prims(roots):
        pi = UsdGeom.PointInstancer(prim)
        where = str(prim.GetPath())
        if where in skip:
            continue
        rel = tf_guard(lambda: pi.ComputeInstanceTransformsAtTime(
            tc, tc, UsdGeom.PointInstancer.IncludeProtoXform, UsdGeom.PointInstancer.IgnoreMask), source, where)
        rel = np.array(rel, dtype=np.float64).reshape(-1, 4, 4)
        W = np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64)
        world_rows = rel @ W  # row form: instance * instancer world
        idx = np.array(pi.GetProtoIndicesAttr().Get(tc) or [], dtype=np.int64)
        ids = pi.GetIdsAttr().Get(tc)
        ids = None if ids is None or len(ids) == 0 else read_only(np.array(ids, dtype=np.int64))
        protos = tuple(str(t) for t in pi.GetPrototypesRel().GetForwardedTargets())
        hidden = pi.GetInvisibleIdsAttr().Get(tc)
        keys = ids if ids is not None else np.arange(len(idx))
        invisible = np.isin(keys, np.array(hidden or [], dtype=np.int64))
        if len(idx) != len(world_rows):
            raise InputError(source, where, f"protoIndices has {len(idx)} entries but "
                                            f"{len(world_rows)} instances could be computed (check positions)")
        yield InstancerTransforms(where, protos, read_only(idx), ids, read_only(invisible),
                                  read_only(np.ascontiguousarray(world_rows.transpose(0, 2, 1))))


def instance_transforms(stage, path: str | None = None, *, time: float | None | str = None,
                        on_warning=None) -> Iterator[InstancerTransforms]:
    """
    Each ``UsdGeom.PointInstancer``'s instance world transforms, one instancer at a time.

    Parameters
    ----------
    stage : Usd.Stage or path
    path : str, optional
      Only instancers in this prim's subtree (default: the whole stage,
      instance proxies included).
    time : float, None or "auto"
      Time code (also the base time for velocities); None is the default time; ``"auto"``:
      the stage's startTimeCode when it authors a time range, else the default time.
    on_warning : callable, optional
      ``on_warning(message)`` for each malformed instancer, which is then skipped (without
      it, the first one raises InputError before anything is yielded).

    Yields
    ------
    InstancerTransforms
      World = ``ComputeInstanceTransformsAtTime`` times the instancer's world matrix.
    """
    stage, source = stage_and_source(stage)
    time = resolve_time(stage, time)
    roots = root_prims(stage, [path] if path else None, source)
    yield from _instancers(stage, roots, time, source, _check_instancers(roots, time, source, on_warning))


def _write_instances(stage, out, roots, time, as_json, source, on_warning=None) -> int:
    skip = _check_instancers(roots, time, source, on_warning)
    count = 0
    if as_json:
        enc = json.JSONEncoder(check_circular=False, ensure_ascii=False)
        out.write('{"layout": "usd", "matrix_form": ' + enc.encode(USD_LAYOUT_NOTE) + ', "stage": '
                  + enc.encode(source) + ', "time": ' + enc.encode(time) + ', "instances": [')
        sep = "\n"
        for it in _instancers(stage, roots, time, source, skip):
            rows = it.matrices.transpose(0, 2, 1).tolist()
            for k in range(len(rows)):
                item = {"instancer": it.path, "index": k,
                        "prototype": it.prototypes[it.proto_indices[k]]
                        if 0 <= it.proto_indices[k] < len(it.prototypes) else None,
                        "id": None if it.ids is None else int(it.ids[k]),
                        "visible": not bool(it.invisible[k]), "matrix": json_safe(rows[k])}
                out.write(sep + enc.encode(item))
                sep = ",\n"
            count += len(rows)
        out.write('\n], "count": ' + str(count) + "}\n")
    else:
        out.write(f"# PointInstancer instance world transforms of {source} at time {time_text(time)}; "
                  f"matrices in {USD_LAYOUT_NOTE}\n")
        for it in _instancers(stage, roots, time, source, skip):
            rows = it.matrices.transpose(0, 2, 1).tolist()
            for k in range(len(rows)):
                pid = int(it.proto_indices[k])
                proto = it.prototypes[pid] if 0 <= pid < len(it.prototypes) else f"<bad index {pid}>"
                label = f"{it.path}[{k}]"
                hidden = "  (invisible)" if it.invisible[k] else ""
                out.write(f"{label:<39} {usd_matrix_text(rows[k])}  {proto}{hidden}\n")
            count += len(rows)
    return count
