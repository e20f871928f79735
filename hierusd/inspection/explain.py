"""
Why a prim lands where it does: the chain of transforms from the root, op by op. L3.

``explain_transform`` evaluates every xformOp itself (:mod:`hierusd.inspection.xformops`) and, under
``STRICT``, checks the product against ``UsdGeom.XformCache``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Matrix, read_only
from ..errors import STRICT
from ..geometry.xforms import decompose_trs, trs
from ..usd.stageio import resolve_time, stage_and_source, time_code
from . import xformops
from ._common import USD_LAYOUT_NOTE, json_safe, root_prims, time_text, usd_matrix_text, usd_number


@dataclass(frozen=True)
class ChainStep:
    """
    One prim of the chain from the root to the explained prim.

    Attributes
    ----------
    path : str
    local : xformops.LocalTransform
      Its ops, each with its matrix, and their product.
    world : (4, 4) float
      The running product up to and including this prim, column form.
    """

    path: str
    local: xformops.LocalTransform
    world: Matrix


@dataclass(frozen=True)
class Explanation:
    """
    Why a prim lands where it does: the chain root -> prim, op by op.

    Attributes
    ----------
    path : str
    time : float or None
    chain : tuple of ChainStep
      From the first prim below the pseudo-root down to `path`.
    world : (4, 4) float
      The prim's world matrix, column form (equals ``UsdGeom.XformCache`` to 1e-9).
    trs : (d, u, s) or None
      ``world == trs(d, u, s, "XYZ")``: translate, rotateXYZ degrees, scale.
    trs_note : str
      Why there is no T·R·S decomposition, when `trs` is None.
    """

    path: str
    time: float | None
    chain: tuple
    world: Matrix
    trs: tuple | None
    trs_note: str = ""

    def to_dict(self) -> dict:
        """A JSON-ready dict; matrices in USD row form (``"layout": "usd"``); nan and inf are null."""
        def rows(m):
            return np.asarray(m).T.tolist()

        return json_safe({
            "layout": "usd", "matrix_form": USD_LAYOUT_NOTE, "path": self.path, "time": self.time,
            "chain": [{
                "path": st.path, "xformable": st.local.xformable, "resets_xform_stack": st.local.resets,
                "ops": [{"name": op.name, "type": op.op_type, "inverse": op.inverse,
                         "value": _jsonable(op.value), "matrix": rows(op.matrix)} for op in st.local.ops],
                "local": rows(st.local.matrix), "world": rows(st.world)} for st in self.chain],
            "world": rows(self.world),
            "trs": None if self.trs is None else {
                "translate": self.trs[0].tolist(), "rotateXYZ": self.trs[1].tolist(), "scale": self.trs[2].tolist()},
            "trs_note": self.trs_note,
        })

    def to_text(self) -> str:
        """A readable account, matrices printed as USD prints them."""
        def mt(m):
            return usd_matrix_text((np.asarray(m).T + 0.0).tolist())  # + 0.0: no "-0" from exact rotations

        lines = [f"# how <{self.path}> gets its world transform at time {time_text(self.time)}",
                 f"# matrices in {USD_LAYOUT_NOTE}; ops are listed in xformOpOrder order",
                 "# (left to right = the column-vector product M = M1 * M2 * ..., the notes' order)"]
        for st in self.chain:
            lines.append(st.path)
            if not st.local.xformable:
                lines.append("  not Xformable: local = identity")
            if st.local.resets:
                lines.append("  !resetXformStack!: the parent's transform is ignored")
            if st.local.xformable and not st.local.ops:
                lines.append("  no xformOps: local = identity")
            for op in st.local.ops:
                val = "no value (identity)" if op.value is None else _value_text(op.value)
                if op.inverse and op.op_type in ("scaleX", "scaleY", "scaleZ") \
                        and xformops.axis_scale_inverse_negates():
                    val += "  (this USD inverts single-axis scale ops by negation, not 1/x; shown as USD computes it)"
                lines.append(f"  {op.name} = {val}")
                lines.append(f"      {mt(op.matrix)}")
            lines.append(f"  local  {mt(st.local.matrix)}")
            lines.append(f"  world  {mt(st.world)}")
        if self.trs is not None:
            d, u, s = self.trs
            lines.append("T·R·S of the world matrix: translate " + _value_text(tuple(d)) + ", rotateXYZ "
                         + _value_text(tuple(u)) + ", scale " + _value_text(tuple(s)))
        else:
            lines.append(f"no T·R·S decomposition: {self.trs_note}")
        return "\n".join(lines) + "\n"


def _jsonable(v):
    if v is None or isinstance(v, float):
        return v
    return [_jsonable(x) for x in v] if isinstance(v, (tuple, list)) else v


def _value_text(v) -> str:
    if isinstance(v, (float, np.floating)):
        return usd_number(float(v) + 0.0)  # + 0.0: no "-0" in explanations
    return "(" + ", ".join(_value_text(x) for x in v) + ")"


def explain_transform(stage, path: str, *, time: float | None = None) -> Explanation:
    """
    The chain of transforms from the root to `path`, op by op, by our own evaluation.

    Parameters
    ----------
    stage : Usd.Stage or path
    path : str
      Prim path (instance proxies allowed).
    time : float, None or "auto"
      Time code; None is the default time; ``"auto"``: the stage's startTimeCode when it
      authors a time range, else the default time (:func:`hierusd.usd.stageio.resolve_time`).

    Returns
    -------
    Explanation
      Each prim's xformOps in order with each op's matrix, the prim's local
      matrix and the running product (``!resetXformStack!`` restarts it), and
      the T·R·S decomposition of the world matrix where one exists.

    Raises
    ------
    InputError
      Unknown prim path, bad time, or ops USD cannot evaluate.
    """
    stage, source = stage_and_source(stage)
    time = resolve_time(stage, time)
    tc = time_code(time, source)
    (prim,) = root_prims(stage, [path], source)
    t = None if time is None else float(time)
    prims = []
    p = prim
    while p and not p.IsPseudoRoot():
        prims.append(p)
        p = p.GetParent()
    chain = []
    world = np.eye(4)
    for p in reversed(prims):
        lt = xformops.local_transform(p, t, source=source)
        with np.errstate(invalid="ignore", over="ignore"):
            world = lt.matrix.copy() if lt.resets else world @ lt.matrix
        chain.append(ChainStep(str(p.GetPath()), lt, read_only(world.copy())))
    if STRICT:
        from pxr import UsdGeom

        usd = np.array(UsdGeom.XformCache(tc).GetLocalToWorldTransform(prim)).T
        # with inf in an op, USD's products make nan where ours keep 0: nothing to compare then
        finite = np.isfinite(usd).all() and np.isfinite(world).all()
        err = np.abs(usd - world).max() if finite else 0.0
        if not err <= 1e-9 * max(1.0, np.abs(usd).max() if finite else 1.0):
            raise AssertionError(f"explain_transform({path}): our op-by-op product differs from "
                                 f"UsdGeom.XformCache by {err:.3g}")
    dec, note = None, ""
    try:
        d, u, s = decompose_trs(world)
        back = trs(d, u, s)
        err = np.abs(back - world).max()
        if err > 1e-9 * max(1.0, np.abs(world).max()):
            note = f"T·R·S reproduces the matrix only to {err:.3g}"
        else:
            dec = (read_only(d), read_only(u), read_only(s))
    except ValueError as exc:
        note = str(exc)
    return Explanation(str(prim.GetPath()), t, tuple(chain), read_only(world), dec, note)
