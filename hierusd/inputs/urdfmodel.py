"""
URDF robots (:mod:`hierusd.inputs.urdf`) turned into a :class:`~hierusd.inputs.model.Model`, so that
``build_model`` authors them like any articulated model. L1: numpy; no pxr.

Conventions (the URDF XML specification, https://wiki.ros.org/urdf/XML):

- A joint's ``origin`` (``xyz``, ``rpy``) places the joint frame in the parent link's frame;
  ``rpy`` is fixed-axis roll, pitch, yaw, ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, which is USD's
  ``rotateXYZ(roll, pitch, yaw)`` in degrees. The child link's frame is the joint frame after the
  joint's motion: ``revolute`` / ``continuous`` rotate about ``axis`` (default (1, 0, 0), in the
  joint frame, normalised here), ``prismatic`` translates along it.
- So a child link's node ops are the notes' incremental matrix
  ``[translate(xyz), rotateXYZ(rpy), motion]``. When the axis is +X, +Y or +Z the motion is the
  single-axis op the DOF drives (``rotateZ`` or ``translate:joint``); any other axis (a negative
  one too) is exact: ``[rotateXYZ:axis (A), rotateK or translate:joint, !invert!rotateXYZ:axis]``,
  where the fixed alignment ``A`` turns the op's axis ``K`` (the one closest to the joint axis)
  onto the joint axis, so ``A @ R_K(q) @ A^-1`` turns about the joint axis. ``pose``,
  ``animate``, ``poser`` and the DOF limits work on the driven op unchanged.
- Limits are in radians (revolute) or metres (prismatic) in URDF and in degrees / metres in the
  DOF schema; ``continuous`` joints are unlimited. ``mimic`` becomes the DOF coupling
  ``value = gain * value(drivenBy) + offset`` (gain = ``multiplier``), chains of mimics resolved
  to their independent joint. ``floating`` and ``planar`` joints are authored as fixed (warned).
- Units are metres; URDF has no up axis and robots are Z-up (ROS REP 103), so the stage is Z-up,
  metersPerUnit 1.
- Visuals: ``box`` (centred, ``size`` x y z), ``cylinder`` (centred, along z), ``sphere``,
  ``mesh`` (``scale``; ``package://PKG/...`` is looked up in each ``--package-path`` folder
  (``DIR/PKG/...``, or ``DIR/...`` when DIR is the package itself) and in the folders above the
  URDF named PKG; ``file://`` and plain paths are relative to the URDF's folder), with their
  ``origin`` and material colour; a material ``<texture>`` (found like a mesh) is drawn on a mesh
  visual through its texture coordinates, over the mesh file's own materials. A mesh file used
  more than once (without a texture) is one shared part, instanced.
  Mesh files are read as mesh symbols are: STL, PLY, OBJ and OFF in the link frame as they are,
  glTF turned from its Y-up by its specification (COLLADA ``.dae`` is not read: convert it).
  Collisions are the same geometry under a ``collisions`` Xform with ``purpose = "guide"``
  (not drawn by default). ``inertial`` is ignored.
- Names: links become prims, joints DOFs; names that are not identifiers are made so
  (``a-b`` -> ``a_b``), unique among siblings (prims) or in the robot (DOFs).

Reading mistakes are :func:`hierusd.inputs.urdf.read_urdf`'s; what is not kept is one warning per
kind (``on_warning``).
"""
from __future__ import annotations

import math
import re
import warnings
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .._types import PathLike
from ..geometry import xforms
from .model import DOF, Geometry, Model, Node, Op
from .urdf import UrdfJoint, UrdfRobot, UrdfVisual, read_urdf

__all__ = ["identifier", "alignment", "urdf_to_model", "load_urdf"]

_IDENT_BAD = re.compile(r"[^A-Za-z0-9_]")


# --------------------------------------------------------------------------------------------
# URDF -> Model
# --------------------------------------------------------------------------------------------
def identifier(name: str) -> str:
    """`name` made a USD identifier: other characters become ``_``; a leading digit gets ``_``."""
    s = _IDENT_BAD.sub("_", str(name)) or "_"
    return "_" + s if s[0].isdigit() else s


def _unique(name: str, used: set) -> str:
    out, k = name, 1
    while out in used:
        out = f"{name}_{k}"
        k += 1
    used.add(out)
    return out


def alignment(axis) -> tuple[str, np.ndarray | None]:
    """
    The single-axis op for a joint axis and the fixed rotation that aims it.

    Parameters
    ----------
    axis : (3,) float
      Unit joint axis.

    Returns
    -------
    letter : {"X", "Y", "Z"}
      The op's axis: the coordinate axis closest to `axis`.
    euler : (3,) float or None
      ``rotateXYZ`` angles (degrees) of ``A`` with ``A @ e_letter == axis``; None when `axis`
      is exactly ``+e_letter``.
    """
    a = np.asarray(axis, dtype=np.float64)
    k = int(np.argmax(np.abs(a)))
    e = np.zeros(3)
    e[k] = 1.0
    if np.array_equal(a, e):
        return "XYZ"[k], None
    c = float(np.dot(e, a))
    if c < -1.0 + 1e-15:  # the opposite axis: half a turn about the next axis
        r = xforms.rotate_axis(np.roll(e, 1), 180.0)
    else:
        n = np.cross(e, a)
        s = float(np.linalg.norm(n))
        r = xforms.rotate_axis(n / s, math.degrees(math.atan2(s, c)))
    return "XYZ"[k], xforms.euler_from_rotation(r, "XYZ")


def _origin_ops(origin, Op, extra_key: str = "") -> list:
    xyz, rpy = origin
    ops = []
    if any(v != 0.0 for v in xyz):
        ops.append(Op("translate" + extra_key, tuple(xyz)))
    if any(v != 0.0 for v in rpy):
        ops.append(Op("rotateXYZ" + extra_key, tuple(math.degrees(v) for v in rpy)))
    return ops


def urdf_to_model(robot: UrdfRobot, *, on_warning: Callable[[str], None] | None = None):
    """
    The :class:`~hierusd.inputs.model.Model` of `robot` (see the module docstring for the mapping).

    Parameters
    ----------
    robot : UrdfRobot
    on_warning : callable, optional
      Receives each message about something that is not kept (one per kind); default
      ``warnings.warn``.

    Returns
    -------
    model : Model
      Z-up, metres; its root node is the robot, whose only child is the root link.
    """
    warn = on_warning or (lambda s: warnings.warn(s, stacklevel=3))
    src = robot.source
    told: set[str] = set()

    def once(kind: str, text: str) -> None:
        if kind not in told:
            told.add(kind)
            warn(f"{src}: {text}")

    if robot.ignored:
        once("ignored", f"<{'>, <'.join(robot.ignored)}> element(s) are not imported")
    # DOF names: the joints', made identifiers, unique in the robot
    dof_names: dict[str, str] = {}
    used_dofs: set[str] = set()
    renamed = []
    for j in robot.joints:
        if j.type in ("revolute", "continuous", "prismatic"):
            dof_names[j.name] = _unique(identifier(j.name), used_dofs)
            if dof_names[j.name] != j.name:
                renamed.append(f"{j.name!r} -> {dof_names[j.name]!r}")
        elif j.type in ("floating", "planar"):
            once(j.type, f'line {j.line}: <joint name="{j.name}" type="{j.type}">: {j.type} joints are authored '
                         "as fixed (only revolute, continuous and prismatic joints move)")
    if renamed:
        once("renamed", f"joint names that are not identifiers are renamed as DOFs: {', '.join(renamed)}")
    joints = {j.name: j for j in robot.joints}

    def driver(j: UrdfJoint) -> tuple[str, float, float]:
        """(independent joint, gain, offset) of a mimic chain, in URDF units: value(j) = gain * value(it) + offset."""
        gain, off, cur = 1.0, 0.0, j
        while cur.mimic is not None:  # value(cur) = mult * value(other) + o
            other, mult, o = cur.mimic
            gain, off = gain * mult, off + gain * o
            cur = joints[other]
        return cur.name, gain, off

    def conv(j: UrdfJoint, v: float | None) -> float | None:
        return None if v is None else (math.degrees(v) if j.type != "prismatic" else v)

    def default_of(j: UrdfJoint) -> float:
        lo, hi = conv(j, j.lower), conv(j, j.upper)
        return min(max(0.0, lo if lo is not None else -math.inf), hi if hi is not None else math.inf)

    mesh_uses: dict[str, int] = {}
    for lk in robot.links:
        for v in lk.visuals + lk.collisions:
            if v.geometry.type == "mesh" and not v.texture:  # a textured use gets its own copy and material
                mesh_uses[v.geometry.path] = mesh_uses.get(v.geometry.path, 0) + 1
    parts: dict[str, Node] = {}
    part_of: dict[str, str] = {}
    used_parts: set[str] = {"Symbols"}
    first_line: dict[str, int | None] = {}
    for lk in robot.links:
        for v in lk.visuals + lk.collisions:
            if v.geometry.type == "mesh":
                first_line.setdefault(v.geometry.path, v.geometry.line)
    for path, n in mesh_uses.items():
        if n > 1:
            pname = _unique(identifier(Path(path).stem), used_parts)
            part_of[path] = pname
            parts[pname] = Node(name=pname, geometry=Geometry("mesh", source=path, where=first_line[path]))

    def shape_node(v: UrdfVisual, name: str) -> Node:
        g = v.geometry
        ops = _origin_ops(v.origin, Op)
        color = None if v.color is None else tuple(v.color[:3])
        if v.color is not None and v.color[3] < 1.0:
            once("alpha", "material alpha (rgba's 4th value) is not kept: visuals are opaque")
        if v.texture and g.type != "mesh":
            once("texture", f"line {v.line}: a material <texture> on a {g.type} visual is not drawn (USD's {g.type} "
                            "has no texture coordinates; textures are drawn on mesh visuals)")
        where = g.line
        if g.type == "box":
            sx, sy, sz = g.size
            geom = Geometry("box", {"width": sx, "length": sy, "height": sz}, color=color,
                            ops=(Op("translate", (0.0, 0.0, -sz / 2)),), where=where)
        elif g.type == "cylinder":
            geom = Geometry("cylinder", {"radius": g.radius, "height": g.length}, color=color,
                            ops=(Op("translate", (0.0, 0.0, -g.length / 2)),), where=where)
        elif g.type == "sphere":
            geom = Geometry("sphere", {"radius": g.radius}, color=color, where=where)
        else:
            if g.scale != (1.0, 1.0, 1.0):
                ops.append(Op("scale", tuple(g.scale)))
            if g.path in part_of and not v.texture:
                return Node(name=name, ops=tuple(ops), instance=part_of[g.path], color=color, where=where)
            geom = Geometry("mesh", source=g.path, color=color, where=where, texture=v.texture)
        return Node(name=name, ops=tuple(ops), geometry=geom, where=where)

    def link_node(link_name: str, joint: UrdfJoint | None, name: str) -> Node:
        lk = robot.link(link_name)
        used: set[str] = set()
        kids = []
        for v in lk.visuals:
            kids.append(shape_node(v, _unique(identifier(v.name) if v.name else "visual", used)))
        if lk.collisions:
            cused: set[str] = set()
            cols = tuple(shape_node(c, _unique(identifier(c.name) if c.name else "collision", cused))
                         for c in lk.collisions)
            kids.append(Node(name=_unique("collisions", used), children=cols, purpose="guide"))
        for cj in robot.children(link_name):
            kids.append(link_node(cj.child, cj, _unique(identifier(cj.child), used)))
        ops, dofs = [], []
        if joint is not None:
            ops = _origin_ops(joint.origin, Op)
            if joint.type in ("revolute", "continuous", "prismatic"):
                letter, euler = alignment(joint.axis)
                motion = ("rotate" + letter) if joint.type != "prismatic" else "translate:joint"
                if euler is not None:
                    ops.append(Op("rotateXYZ:axis", tuple(float(x) for x in euler)))
                ops.append(Op(motion))
                if euler is not None:
                    ops.append(Op("!invert!rotateXYZ:axis"))
                lo, hi = conv(joint, joint.lower), conv(joint, joint.upper)
                drv = gain = off = None
                if joint.mimic is not None:
                    drv, gain, off = driver(joint)
                    dj = joints[drv]
                    if dj.type not in ("revolute", "continuous", "prismatic"):
                        once("mimic-fixed", f"line {joint.line}: joint {joint.name!r} mimics {dj.name!r}, which does "
                                            "not move: it is an independent DOF at the mimic's offset")
                        drv = None
                    else:
                        # URDF couples radians and metres; the DOFs are in degrees and metres
                        if joint.type != "prismatic" and dj.type == "prismatic":
                            gain *= math.degrees(1.0)
                        elif joint.type == "prismatic" and dj.type != "prismatic":
                            gain *= math.radians(1.0)
                    off = conv(joint, off)
                if drv is not None:
                    default = gain * default_of(joints[drv]) + off
                elif joint.mimic is not None:
                    default = off
                else:
                    default = default_of(joint)
                if (lo is not None and default < lo) or (hi is not None and default > hi):
                    once("mimic-limits", f"line {joint.line}: joint {joint.name!r}: its limits do not hold its "
                                         "mimic value at rest, so they are dropped")
                    lo = hi = None
                dofs.append(DOF(name=dof_names[joint.name], op=motion, lower=lo, upper=hi, default=default,
                                axis=letter, driven_by=None if drv is None else dof_names[drv],
                                gain=None if drv is None else gain, offset=None if drv is None else off,
                                where=joint.line))
        return Node(name=name, ops=tuple(ops), dofs=tuple(dofs), children=tuple(kids), where=lk.line)

    root_name = identifier(robot.name)
    if root_name == "Symbols" and parts:
        root_name = "Symbols_"
    base = link_node(robot.root, None, identifier(robot.root) if identifier(robot.root) != root_name
                     else root_name + "_link")
    top = Node(name=root_name, children=(base,))
    return Model(root=top, parts=parts, up_axis="Z", meters_per_unit=1.0, kind="component", name=robot.name,
                 source=src)


def load_urdf(path: PathLike, *, package_paths: Sequence[PathLike] = (),
              on_warning: Callable[[str], None] | None = None):
    """
    Read a URDF robot as a :class:`~hierusd.inputs.model.Model` (build it with ``build_model``).

    Parameters
    ----------
    path : path
      The ``.urdf`` file.
    package_paths : sequence of path
      Folders for ``package://`` mesh names (see :func:`read_urdf`).
    on_warning : callable, optional
      Receives one message per kind of thing that is not kept; default ``warnings.warn``.

    Returns
    -------
    model : Model
      Z-up, metres; one node per link (named after it), a DOF per moving joint.

    Raises
    ------
    InputError
      As :func:`read_urdf`.
    """
    return urdf_to_model(read_urdf(path, package_paths=package_paths), on_warning=on_warning)
