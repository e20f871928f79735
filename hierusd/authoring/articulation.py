"""
Poses and animation of articulated stages: the DOFs recorded by ``HierusdDofAPI``. L3.

A DOF's value is the value of the single-axis xformOp it drives (degrees for
rotateX/Y/Z, stage units along its axis for a translate op). A driven DOF
(``drivenBy``, ``gain``, ``offset``: a wheel rolling with the car's travel, a URDF mimic joint) is
always written from its driver, never set on its own. Animation writes time
samples on those scalar ops in unwrapped degrees, so 0 -> 360 turns once (a
quaternion would take the short arc).
"""
from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

from .._fs import write_text_atomic
from .._inputs import read_json
from .._types import PathLike
from ..errors import InputError
from ..inputs.model import AXIS_INDEX, limits_text
from ..usd.gf import from_gf
from ..usd.schema import DOF_API  # (importing it registers the DOF schema)


@dataclass(frozen=True)
class DofInfo:
    """
    One DOF as recorded on a stage.

    Attributes
    ----------
    name : str
    prim_path : str
    op : str
      The xformOp attribute it drives (``xformOp:rotateZ``).
    type : {"revolute", "prismatic"}
    axis : {"X", "Y", "Z"}
    lower, upper : float
      -inf / inf when unbounded.
    default : float
    driven_by : str or None
    gain : float
    offset : float
      A driven DOF's value is ``gain * value(driven_by) + offset``.
    """

    name: str
    prim_path: str
    op: str
    type: str
    axis: str
    lower: float
    upper: float
    default: float
    driven_by: str | None
    gain: float
    offset: float = 0.0

    def within(self, v: float) -> bool:
        return self.lower <= v <= self.upper

    def limits_text(self) -> str:
        return limits_text(self.lower, self.upper)


def _source(stage) -> str:
    """The stage's file as the user most likely named it (relative to the cwd when inside it)."""
    import os

    layer = stage.GetRootLayer()
    path = layer.realPath
    if not path:
        return layer.identifier
    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


#: largest time code a key may have: whole frames stay exact in a double up to 2**53 (about 9e15)
MAX_TIME = 1e15


def stage_dofs(stage) -> dict[str, DofInfo]:
    """
    Every DOF on `stage`, by name, in traversal order.

    Raises
    ------
    InputError
      A DOF name used on two prims, or a DOF whose op is not in the prim's xformOpOrder.
    """
    out: dict[str, DofInfo] = {}
    for prim in stage.Traverse():  # editable prims only: not inside prototypes, not under classes
        for entry in prim.GetAppliedSchemas():
            if not entry.startswith(DOF_API + ":"):
                continue
            name = entry.split(":", 1)[1]
            ns = f"hierusd:dof:{name}:"

            def get(attr, fallback=None):
                a = prim.GetAttribute(ns + attr)
                v = a.Get() if a else None
                return fallback if v is None else v

            numbers = {}
            for key, fallback in (("lower", -math.inf), ("upper", math.inf), ("default", 0.0), ("gain", 1.0),
                                  ("offset", 0.0)):
                try:
                    numbers[key] = float(get(key, fallback))
                except (TypeError, ValueError):
                    raise InputError(_source(stage), str(prim.GetPath()), f"DOF {name!r}: {ns}{key} is not a "
                                                                          "number") from None
                v = numbers[key]
                if v != v or (key in ("default", "gain", "offset") and not math.isfinite(v)):
                    raise InputError(_source(stage), str(prim.GetPath()),
                                     f"DOF {name!r}: {ns}{key} is {v:g}; it must be a finite number"
                                     + (" (or -inf/inf for no limit)" if key in ("lower", "upper") else ""))
            info = DofInfo(name=name, prim_path=str(prim.GetPath()), op=str(get("op", "")),
                           type=str(get("type", "revolute")), axis=str(get("axis", "X")),
                           lower=numbers["lower"], upper=numbers["upper"], default=numbers["default"],
                           driven_by=(str(get("drivenBy", "")) or None), gain=numbers["gain"],
                           offset=numbers["offset"])
            if name in out:
                raise InputError(_source(stage), info.prim_path, f"DOF name {name!r} is also used on "
                                                                 f"<{out[name].prim_path}>")
            order = [str(t) for t in (prim.GetAttribute("xformOpOrder").Get() or [])]
            if info.op not in order:
                raise InputError(_source(stage), info.prim_path, f"DOF {name!r} drives {info.op!r}, which is not "
                                                                 "in the prim's xformOpOrder")
            out[name] = info
    return out


def _time(time):
    from pxr import Usd

    return Usd.TimeCode.Default() if time is None else Usd.TimeCode(float(time))


def _read(stage, d: DofInfo, t) -> float:
    attr = stage.GetPrimAtPath(d.prim_path).GetAttribute(d.op)
    v = attr.Get(t)
    if v is None:
        return d.default
    return float(v) if d.type == "revolute" else float(v[AXIS_INDEX[d.axis]])


def _write(stage, d: DofInfo, value: float, t) -> None:
    from pxr import Gf, Usd

    attr = stage.GetPrimAtPath(d.prim_path).GetAttribute(d.op)
    if d.type == "revolute":
        attr.Set(float(value), t)
        return
    # prismatic: only the axis component moves; the others keep the op's rest (default) value
    base = attr.Get(Usd.TimeCode.Default())
    if base is None:
        base = attr.Get(t)
    vec = [0.0, 0.0, 0.0] if base is None else [float(x) for x in base]
    vec[AXIS_INDEX[d.axis]] = float(value)
    attr.Set((Gf.Vec3d if base is None else type(base))(*vec), t)


def _check_values(stage, dofs: dict[str, DofInfo], values: Mapping[str, float], clamp: bool,
                  on_warning: Callable[[str], None] | None, what: str = "") -> dict[str, float]:
    src = _source(stage)
    out: dict[str, float] = {}
    for name, v in values.items():
        if name not in dofs:
            raise InputError(src, None, f"unknown DOF {name!r} (known: {', '.join(sorted(dofs)) or 'none'})")
        d = dofs[name]
        if d.driven_by is not None:
            raise InputError(src, d.prim_path, f"DOF {name!r} is driven by {d.driven_by!r} (gain {d.gain:g}); "
                                               f"set {d.driven_by!r} instead")
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise InputError(src, d.prim_path, f"DOF {name!r}: value {v!r} is not a number") from None
        if not math.isfinite(v):
            raise InputError(src, d.prim_path, f"DOF {name!r}: value must be finite, got {v}")
        if not d.within(v):
            if not clamp:
                raise InputError(src, d.prim_path, f"DOF {name!r} = {v:g}{what} is outside its limits "
                                                   f"{d.limits_text()}")
            c = min(max(v, d.lower), d.upper)
            msg = f"DOF {name!r} = {v:g}{what} clamped to {c:g} (limits {d.limits_text()})"
            (on_warning or (lambda s: warnings.warn(s, stacklevel=4)))(msg)
            v = c
        out[name] = v
    return out


def set_pose(stage, values: Mapping[str, float], *, time: float | None = None, clamp: bool = False,
             on_warning: Callable[[str], None] | None = None) -> dict[str, float]:
    """
    Set DOF values (a pose) on `stage`; driven DOFs follow their drivers.

    Everything is checked before anything is written.

    Parameters
    ----------
    stage : Usd.Stage
    values : mapping of str to float
      DOF name -> degrees (revolute) or stage units (prismatic).
    time : float, optional
      Time code to author; None writes the default (unanimated) value.
    clamp : bool
      Clamp out-of-limit values (reported through `on_warning`) instead of raising.
    on_warning : callable, optional
      Receives one message per clamped value, and one per animated DOF set without
      `time` (its time samples, not the default written here, decide what renders at a
      time code). Default: ``warnings.warn``.

    Returns
    -------
    written : dict of str to float
      Every DOF value written, driven DOFs included.

    Raises
    ------
    InputError
      Unknown DOF, driven DOF, non-finite value, or (without `clamp`) a value outside its limits:
      ``arm.usda:</Arm/Lower>: DOF 'phi' = 200 is outside its limits [-180, 180]``.
    """
    dofs = stage_dofs(stage)
    vals = _check_values(stage, dofs, values, clamp, on_warning)
    t = _time(time)
    written = dict(vals)
    for d in dofs.values():
        if d.driven_by in vals:
            written[d.name] = d.gain * vals[d.driven_by] + d.offset
    if time is None:
        warn = on_warning or (lambda s: warnings.warn(s, stacklevel=2))
        for name in vals:  # the driven ones follow their driver: one message is enough
            d = dofs[name]
            n = stage.GetPrimAtPath(d.prim_path).GetAttribute(d.op).GetNumTimeSamples()
            if n:
                warn(f"DOF {name!r} is animated ({n} time samples): the default value set here only shows "
                     "where no time is asked for; give a time to change a frame")
    for name, v in written.items():
        _write(stage, dofs[name], v, t)
    return written


def read_pose(stage, time: float | None = None) -> dict[str, float]:
    """
    The value of every DOF of `stage` at `time` (None: the default value), by name.

    Parameters
    ----------
    stage : Usd.Stage
    time : float, optional
    """
    t = _time(time)
    return {name: _read(stage, d, t) for name, d in stage_dofs(stage).items()}


def animate(stage, keys: Mapping[str, Sequence[tuple[float, float]]], *, fps: float | None = None,
            start: float | None = None, end: float | None = None, clamp: bool = False,
            on_warning: Callable[[str], None] | None = None) -> dict[str, list[tuple[float, float]]]:
    """
    Write time samples for DOFs (and their driven DOFs) and the stage's time metadata.

    The keyed DOFs' previous time samples are replaced; their default values stay.
    Samples are scalars in unwrapped degrees, so ``(0, 0), (48, 360)`` is one full
    turn (180 at 24). ``startTimeCode``/``endTimeCode`` cover every DOF sample
    unless given; ``timeCodesPerSecond`` and ``framesPerSecond`` are `fps`.

    Parameters
    ----------
    stage : Usd.Stage
    keys : mapping of str to sequence of (time, value)
      DOF name -> keys.
    fps : float, optional
      Time codes per second (default: the stage's, 24 if unauthored).
    start, end : float, optional
      Stage time range (default: the sample range).
    clamp, on_warning :
      As in :func:`set_pose`.

    Returns
    -------
    samples : dict of str to list of (time, value)
      Everything written, driven DOFs included.
    """
    dofs = stage_dofs(stage)
    src = _source(stage)
    if fps is not None and not fps > 0:
        raise InputError(src, None, f"fps must be > 0, got {fps}")
    if start is not None and end is not None and start > end:
        raise InputError(src, None, f"start time {start:g} is after end time {end:g}")
    checked: dict[str, list[tuple[float, float]]] = {}
    for name, ks in keys.items():
        ks = list(ks)
        if not ks:
            raise InputError(src, None, f"DOF {name!r}: no keys")
        out = []
        for t, v in ks:
            t = float(t)
            if not math.isfinite(t):
                raise InputError(src, None, f"DOF {name!r}: time must be finite, got {t}")
            if abs(t) > MAX_TIME:
                raise InputError(src, None, f"DOF {name!r}: time {t:g} is outside -{MAX_TIME:g}..{MAX_TIME:g} "
                                            "(the time codes a stage can play frame by frame)")
            out.append((t, _check_values(stage, dofs, {name: v}, clamp, on_warning, f" at time {t:g}")[name]))
        times = [t for t, _ in out]
        if len(set(times)) != len(times):
            raise InputError(src, None, f"DOF {name!r} has two keys at the same time")
        checked[name] = sorted(out)
    for d in dofs.values():
        if d.driven_by in checked:
            checked[d.name] = [(t, d.gain * v + d.offset) for t, v in checked[d.driven_by]]
    for name, ks in checked.items():
        attr = stage.GetPrimAtPath(dofs[name].prim_path).GetAttribute(dofs[name].op)
        for t in attr.GetTimeSamples():
            attr.ClearAtTime(t)
        for t, v in ks:
            _write(stage, dofs[name], v, _time(t))
    all_times = []
    for d in dofs.values():
        all_times += stage.GetPrimAtPath(d.prim_path).GetAttribute(d.op).GetTimeSamples()
    if fps is not None:
        stage.SetTimeCodesPerSecond(float(fps))
        stage.SetFramesPerSecond(float(fps))
    elif not stage.GetRootLayer().HasTimeCodesPerSecond():
        stage.SetTimeCodesPerSecond(24.0)
        stage.SetFramesPerSecond(24.0)
    first = float(min(all_times) if start is None else start) if (all_times or start is not None) else None
    last = float(max(all_times) if end is None else end) if (all_times or end is not None) else None
    if first is not None and last is not None and first > last:
        raise InputError(src, None, f"start time {first:g} is after end time {last:g} (the samples run "
                                    f"{min(all_times):g}..{max(all_times):g})")
    if first is not None:
        stage.SetStartTimeCode(first)
    if last is not None:
        stage.SetEndTimeCode(last)
    return checked


# --------------------------------------------------------------------------- pose files


def save_pose(path: PathLike, values: Mapping[str, float], *, time: float | None = None) -> Path:
    """
    Write a pose as JSON: ``{"hierusd_pose": 1, "time": null, "values": {"theta": 30.0}}`` (atomic).

    Parameters
    ----------
    path : path
    values : mapping of str to float
    time : float, optional
    """
    doc = {"hierusd_pose": 1, "time": time, "values": {k: float(v) for k, v in values.items()}}
    write_text_atomic(path, json.dumps(doc, indent=2) + "\n")
    return Path(path)


def load_pose(path: PathLike) -> dict[str, float]:
    """
    Read a pose file written by :func:`save_pose` (or a bare ``{"name": value}`` object).

    Raises
    ------
    InputError
      Missing file, bad JSON, or a value that is not a number (naming its JSON pointer).
    """
    path = Path(path)
    doc = read_json(path, "pose")
    base = "#"
    if isinstance(doc, dict) and "values" in doc:
        doc, base = doc["values"], "#/values"
    if not isinstance(doc, dict):
        raise InputError(path, base, "a pose is an object of DOF name -> number")
    out = {}
    for k, v in doc.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(path, f"{base}/{k}", f"DOF {k!r}: value {v!r} is not a number")
        out[k] = float(v)
    return out


# --------------------------------------------------------------------------- physics


def author_physics_joints(stage) -> list[str]:
    """
    Author a ``UsdPhysics`` revolute or prismatic joint for every single-DOF node.

    The joint sits under ``/<defaultPrim>/Physics``; body0 is the parent prim (none, i.e. the
    world, for a root prim) and
    body1 the DOF's prim; localPos0/localRot0 are the joint frame in the parent
    (the ops before the DOF's op) and localPos1/localRot1 the same frame in the child
    (the inverse of the ops after it). Limits are in degrees (revolute) or stage units.
    Both bodies get ``PhysicsRigidBodyAPI`` (a joint needs at least one rigid body).
    Nodes with two DOFs (the head) get no joint (a spherical/D6 joint would be needed).

    Returns
    -------
    paths : list of str
      The joint prims written.
    """
    import numpy as np
    from pxr import Gf, UsdGeom, UsdPhysics

    dofs = stage_dofs(stage)
    per_prim: dict[str, list[DofInfo]] = {}
    for d in dofs.values():
        per_prim.setdefault(d.prim_path, []).append(d)
    root = stage.GetDefaultPrim()
    base = str(root.GetPath()) + "/Physics"
    UsdGeom.Scope.Define(stage, base)
    written = []
    for prim_path, ds in per_prim.items():
        if len(ds) != 1:
            continue
        d = ds[0]
        prim = stage.GetPrimAtPath(prim_path)
        ops = UsdGeom.Xformable(prim).GetOrderedXformOps()
        names = [op.GetOpName() for op in ops]
        k = names.index(d.op)
        pre, post = np.eye(4), np.eye(4)
        for op in ops[:k]:
            pre = pre @ from_gf(op.GetOpTransform(_time(None)))
        for op in ops[k + 1:]:
            post = post @ from_gf(op.GetOpTransform(_time(None)))
        post_inv = np.linalg.inv(post)
        cls = UsdPhysics.RevoluteJoint if d.type == "revolute" else UsdPhysics.PrismaticJoint
        j = cls.Define(stage, f"{base}/{d.name}")
        j.CreateAxisAttr(d.axis)
        if not prim.GetParent().IsPseudoRoot():  # a root joint is attached to the world (no body0)
            j.CreateBody0Rel().SetTargets([prim.GetParent().GetPath()])
            UsdPhysics.RigidBodyAPI.Apply(prim.GetParent())
        UsdPhysics.RigidBodyAPI.Apply(prim)
        j.CreateBody1Rel().SetTargets([prim.GetPath()])
        for which, m in ((0, pre), (1, post_inv)):
            rot = Gf.Matrix4d(m.T.tolist()).ExtractRotationQuat()
            q = Gf.Quatf(float(rot.GetReal()), *map(float, rot.GetImaginary()))
            getattr(j, f"CreateLocalPos{which}Attr")(Gf.Vec3f(*map(float, m[:3, 3])))
            getattr(j, f"CreateLocalRot{which}Attr")(q)
        if math.isfinite(d.lower):
            j.CreateLowerLimitAttr(float(d.lower))
        if math.isfinite(d.upper):
            j.CreateUpperLimitAttr(float(d.upper))
        written.append(str(j.GetPath()))
    return written
