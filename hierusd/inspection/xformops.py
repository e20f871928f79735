"""
Our own evaluation of a prim's xformOps, op by op, in column-vector form. L3.

USD computes the same thing in ``UsdGeom.XformCache``; this module derives it
independently from the authored values (``attr.Get(time)``, which interpolates
time samples linearly or holds them, as the stage says) with the matrices of
:mod:`hierusd.geometry.xforms`, so that ``hierusd xforms --explain`` can show every step
and the tests can hold USD and us against each other to 1e-9.

Semantics followed (pxr/usd/usdGeom/xformable.h, xformOp.h):

- ``xformOpOrder`` lists ops from least to most local; read left to right it is
  the column-form product left to right.
- ``!invert!NAME`` is the inverse of op NAME (pivots); ``!resetXformStack!``
  makes the prim ignore its parent's transform (ops listed before it are dropped).
- Names in the order with no attribute behind them, and attributes with no
  value at the time, contribute the identity, as in USD.
- Only ``UsdGeomXformable`` prims have a local transform; xformOps on any other
  prim (a ``Scope``, a typeless ``def``) are ignored.
- ``orient`` follows ``GfRotation(quat)``: angle ``2·acos(clamp(w))`` about the
  normalised imaginary part, so a non-unit quaternion behaves as it does in USD.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._types import Matrix, read_only
from ..errors import InputError
from ..geometry import xforms as X
from ..inputs.model import AXIS_INDEX, INVERT

_ROTATE = {"X": X.rotate_x, "Y": X.rotate_y, "Z": X.rotate_z}

RESET = "!resetXformStack!"

_EULER = {"rotateXYZ", "rotateXZY", "rotateYXZ", "rotateYZX", "rotateZXY", "rotateZYX"}
OP_TYPES = ("translate", "translateX", "translateY", "translateZ", "scale", "scaleX", "scaleY", "scaleZ",
            "rotateX", "rotateY", "rotateZ", *sorted(_EULER), "orient", "transform")


@dataclass(frozen=True)
class OpStep:
    """
    One xformOp as evaluated at a time.

    Attributes
    ----------
    name : str
      The token in ``xformOpOrder``, e.g. ``"!invert!xformOp:translate:pivot"``.
    op_type : str
      ``"translate"``, ``"rotateXYZ"``, ``"orient"``, ...
    inverse : bool
      True for ``!invert!`` ops.
    value : tuple or float or None
      The authored value at the time (quaternions real first; a ``transform``
      op's value in USD row form); None when the attribute has no value.
    matrix : (4, 4) float
      The op's matrix, column form, inversion applied.
    """

    name: str
    op_type: str
    inverse: bool
    value: object
    matrix: Matrix


@dataclass(frozen=True)
class LocalTransform:
    """
    A prim's local transform and how it was built.

    Attributes
    ----------
    xformable : bool
      False for prims that are not ``UsdGeomXformable`` (their local is the identity).
    resets : bool
      True when ``!resetXformStack!`` is in effect.
    ops : tuple of OpStep
      The ops in ``xformOpOrder`` order (after any reset).
    matrix : (4, 4) float
      Product of the ops' matrices, column form.
    """

    xformable: bool
    resets: bool
    ops: tuple
    matrix: Matrix


def usd_quat_matrix(w: float, x: float, y: float, z: float) -> Matrix:
    """
    The rotation USD makes of quaternion (w, x, y, z), column form.

    ``GfRotation(quat)``: angle ``2·acos(clamp(w, -1, 1))`` about ``(x, y, z)``
    normalised; the identity when the imaginary part is (near) zero. For a unit
    quaternion this is the usual rotation.
    """
    imag = math.sqrt(x * x + y * y + z * z)
    if imag <= 1e-10:
        return np.eye(4)
    angle = 2.0 * math.degrees(math.acos(max(-1.0, min(1.0, w))))
    return X.rotate_axis((x / imag, y / imag, z / imag), angle)


def _value(op_type: str, raw):
    """Authored value to plain Python numbers; None if the type does not fit the op."""
    try:
        if op_type == "transform":
            v = np.array(raw, dtype=np.float64)
            return v if v.shape == (4, 4) else None
        if op_type == "orient":
            im = raw.GetImaginary()
            return (float(raw.GetReal()), float(im[0]), float(im[1]), float(im[2]))
        if op_type in ("translate", "scale") or op_type in _EULER:
            if isinstance(raw, (int, float, str)) or len(raw) != 3:
                return None
            return (float(raw[0]), float(raw[1]), float(raw[2]))
        # single-axis ops take a scalar float/double/half (not int: USD rejects it too)
        if isinstance(raw, float):
            return float(raw)
    except (TypeError, AttributeError, ValueError):
        return None
    return None


def op_matrix(op_type: str, value, inverse: bool = False) -> Matrix:
    """
    The column-form matrix of one xformOp.

    Parameters
    ----------
    op_type : str
      One of :data:`OP_TYPES`.
    value : float or (3,) or (4,) or (4, 4)
      The op's value: scalar for single-axis ops, (x, y, z) for vectors and
      Euler ops (degrees, always packed x, y, z), (w, x, y, z) for ``orient``,
      the USD row-form matrix for ``transform``.
    inverse : bool
      Return the inverse (``!invert!`` ops).
    """
    if op_type == "transform":
        m = np.array(value, dtype=np.float64).T
        return np.linalg.inv(m) if inverse else m.copy()
    if op_type.startswith("translate"):
        if op_type == "translate":
            d = np.asarray(value, dtype=np.float64)
        else:
            d = np.zeros(3)
            d[AXIS_INDEX[op_type[-1]]] = float(value)
        return X.translate(-d if inverse else d)
    if op_type.startswith("scale"):
        if op_type == "scale":
            s = np.asarray(value, dtype=np.float64)
        elif inverse and axis_scale_inverse_negates():  # what this USD computes (see below)
            s = np.ones(3)
            s[AXIS_INDEX[op_type[-1]]] = -float(value)
            return X.scale(s)
        else:
            s = np.ones(3)
            s[AXIS_INDEX[op_type[-1]]] = float(value)
        with np.errstate(divide="ignore"):
            return X.scale(1.0 / s if inverse else s)
    if op_type in ("rotateX", "rotateY", "rotateZ"):
        m = _ROTATE[op_type[-1]](float(value))
    elif op_type in _EULER:
        m = X.rotate_euler(op_type[-3:], value)
    elif op_type == "orient":
        m = usd_quat_matrix(*value)
    else:
        raise ValueError(f"unknown xformOp type {op_type!r}")
    return m.T.copy() if inverse else m  # rotations: inverse = transpose


_AXIS_SCALE_NEGATES = None


def axis_scale_inverse_negates() -> bool:
    """
    Whether this USD inverts ``!invert!xformOp:scaleX/Y/Z`` by negating the value instead of taking 1/x.

    usd-core 26.11 does (``!invert!xformOp:scaleX = 2`` gives scale (-2, 1, 1); ``scale`` and
    ``translateX`` invert correctly). We follow whatever the installed USD computes, probed once,
    because every USD consumer of the stage sees that; ``explain`` says so next to such an op.
    """
    global _AXIS_SCALE_NEGATES
    if _AXIS_SCALE_NEGATES is None:
        from pxr import Sdf, Usd, UsdGeom, Vt

        stage = Usd.Stage.CreateInMemory()
        prim = UsdGeom.Xform.Define(stage, "/Probe").GetPrim()
        if not hasattr(UsdGeom.XformOp, "TypeScaleX"):
            _AXIS_SCALE_NEGATES = False
            return False
        prim.CreateAttribute("xformOp:scaleX", Sdf.ValueTypeNames.Double).Set(2.0)
        UsdGeom.Xformable(prim).GetXformOpOrderAttr().Set(Vt.TokenArray(["!invert!xformOp:scaleX"]))
        m = UsdGeom.XformCache().GetLocalTransformation(prim)[0]
        _AXIS_SCALE_NEGATES = abs(m[0][0] + 2.0) < 1e-12
    return _AXIS_SCALE_NEGATES


def parse_op_name(token: str):
    """``"!invert!xformOp:rotateX:hinge"`` -> (``"xformOp:rotateX:hinge"``, ``"rotateX"``, True)."""
    inverse = token.startswith(INVERT)
    name = token[len(INVERT):] if inverse else token
    parts = name.split(":")
    op_type = parts[1] if len(parts) >= 2 and parts[0] == "xformOp" else ""
    return name, op_type, inverse


def local_transform(prim, time=None, *, source=None) -> LocalTransform:
    """
    Evaluate `prim`'s xformOps ourselves.

    Parameters
    ----------
    prim : Usd.Prim
      Any prim, instance proxies included.
    time : float or None
      Time code; None is the default time.
    source : str, optional
      File named in errors.

    Raises
    ------
    InputError
      If an op has an unknown type or a value that does not fit its type.
    """
    from pxr import Usd, UsdGeom

    if not prim.IsA(UsdGeom.Xformable):
        return LocalTransform(False, False, (), read_only(np.eye(4)))
    tc = Usd.TimeCode.Default() if time is None else Usd.TimeCode(float(time))
    order_attr = prim.GetAttribute("xformOpOrder")
    tokens = list(order_attr.Get() or ()) if order_attr else []
    resets = False
    if RESET in tokens:
        resets = True
        last = len(tokens) - 1 - tokens[::-1].index(RESET)
        tokens = tokens[last + 1:]
    steps = []
    m = np.eye(4)
    for token in tokens:
        name, op_type, inverse = parse_op_name(token)
        where = str(prim.GetPath())
        if op_type not in OP_TYPES:
            raise InputError(source, where, f"xformOpOrder names {token!r}, which is not a known xformOp type")
        attr = prim.GetAttribute(name)
        raw = attr.Get(tc) if attr else None
        if raw is None:  # no attribute or no value: identity, as USD does
            steps.append(OpStep(token, op_type, inverse, None, read_only(np.eye(4))))
            continue
        value = _value(op_type, raw)
        if value is None:
            raise InputError(source, where, f"{name} has a value of type {attr.GetTypeName()} "
                                            f"that a {op_type} op cannot use")
        om = read_only(op_matrix(op_type, value, inverse))
        shown = tuple(map(tuple, value)) if op_type == "transform" else value
        steps.append(OpStep(token, op_type, inverse, shown, om))
        with np.errstate(invalid="ignore", over="ignore"):  # an inf in an op: shown as is, no numpy noise
            m = m @ om
    return LocalTransform(True, resets, tuple(steps), read_only(m))


def world_transform(prim, time=None, *, source=None) -> Matrix:
    """`prim`'s local-to-world matrix by our own op evaluation up the chain, column form."""
    chain = []
    p = prim
    while p and not p.IsPseudoRoot():
        chain.append(p)
        p = p.GetParent()
    m = np.eye(4)
    for p in reversed(chain):
        lt = local_transform(p, time, source=source)
        m = lt.matrix.copy() if lt.resets else m @ lt.matrix
    return m
