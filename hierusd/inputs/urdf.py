"""
URDF robots (ROS's Unified Robot Description Format) read and checked into plain values. L1:
standard library XML (expat, for line numbers); no pxr. :mod:`hierusd.inputs.urdfmodel` turns
them into a :class:`~hierusd.inputs.model.Model` (the mapping and its conventions are there).

What is read (the URDF XML specification, https://wiki.ros.org/urdf/XML): links with their
``visual`` and ``collision`` elements (``origin``, ``geometry``: ``box``, ``cylinder``, ``sphere``,
``mesh`` with ``scale``; ``material`` colour and texture, robot-level materials by name), joints
(``type``, ``parent``, ``child``, ``origin``, ``axis`` normalised, ``limit``, ``mimic``).
``inertial``, ``transmission``, ``gazebo`` and the like are not imported. A mesh or texture named
``package://PKG/...`` is looked up in each package path (``DIR/PKG/...``, or ``DIR/...`` when
DIR is the package itself) and in the folders above the URDF named PKG; ``file://`` and plain
paths are relative to the URDF's folder.

A mistake is an :class:`~hierusd.errors.InputError` naming the file, the line and the element:
``robot.urdf:12: <joint name="elbow">: parent link 'uper' is not a link of the robot (...)``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from .._inputs import read_input_bytes
from .._types import PathLike
from ..errors import InputError
from ..geometry.meshes import MESH_EXTENSIONS

__all__ = ["UrdfRobot", "UrdfLink", "UrdfJoint", "UrdfGeometry", "UrdfVisual", "read_urdf", "JOINT_TYPES"]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


# --------------------------------------------------------------------------------------------
# a small XML tree with line numbers (ElementTree keeps none)
# --------------------------------------------------------------------------------------------
@dataclass
class _El:
    tag: str
    attrs: dict
    line: int
    children: list = field(default_factory=list)

    def find(self, tag: str):
        for c in self.children:
            if c.tag == tag:
                return c
        return None

    def findall(self, tag: str) -> list:
        return [c for c in self.children if c.tag == tag]

    def label(self) -> str:
        name = self.attrs.get("name")
        if name is not None:
            return f'<{self.tag} name="{name}">'
        if self.tag == "mesh" and "filename" in self.attrs:
            return f'<mesh filename="{self.attrs["filename"]}">'
        return f"<{self.tag}>"


def _parse_xml(data: bytes, source: str) -> _El:
    from xml.parsers import expat

    p = expat.ParserCreate()
    stack: list[_El] = []
    root: list[_El] = []

    def start(tag, attrs):
        el = _El(tag, dict(attrs), p.CurrentLineNumber)
        if stack:
            stack[-1].children.append(el)
        else:
            root.append(el)
        stack.append(el)

    def end(tag):
        stack.pop()

    p.StartElementHandler = start
    p.EndElementHandler = end
    try:
        p.Parse(data, True)
    except expat.ExpatError as exc:
        raise InputError(source, exc.lineno, f"not valid XML: {expat.errors.messages[exc.code]} "
                                             f"(column {exc.offset + 1})") from None
    return root[0]


# --------------------------------------------------------------------------------------------
# values
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class UrdfGeometry:
    """
    A visual or collision shape.

    Attributes
    ----------
    type : {"box", "cylinder", "sphere", "mesh"}
    size : (3,) float or None
      Box edge lengths (x, y, z), metres.
    radius, length : float or None
      Cylinder (along z, centred) and sphere.
    filename : str or None
      The mesh as the URDF names it; `path` is the file found for it.
    scale : (3,) float
      Mesh scale.
    """

    type: str
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None
    filename: str | None = None
    path: str | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class UrdfVisual:
    """One ``visual`` (or ``collision``): origin in the link frame, geometry, colour, and the image file
    found for its material's ``<texture>`` (or None)."""

    name: str | None
    origin: tuple[tuple[float, float, float], tuple[float, float, float]]
    geometry: UrdfGeometry
    color: tuple[float, float, float, float] | None = None
    texture: str | None = None
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class UrdfLink:
    name: str
    visuals: tuple[UrdfVisual, ...] = ()
    collisions: tuple[UrdfVisual, ...] = ()
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class UrdfJoint:
    """
    One joint.

    Attributes
    ----------
    origin : ((3,), (3,)) float
      ``xyz`` (metres) and ``rpy`` (radians).
    axis : (3,) float
      Unit axis in the joint frame.
    lower, upper : float or None
      Limits in radians or metres (None for continuous and unlimited joints).
    mimic : (str, float, float) or None
      (joint, multiplier, offset).
    """

    name: str
    type: str
    parent: str
    child: str
    origin: tuple[tuple[float, float, float], tuple[float, float, float]] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    lower: float | None = None
    upper: float | None = None
    mimic: tuple[str, float, float] | None = None
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class UrdfRobot:
    """
    A checked URDF: one root link, every other link the child of exactly one joint.

    Attributes
    ----------
    links : tuple of UrdfLink
      In file order.
    joints : tuple of UrdfJoint
    root : str
      The root link.
    source : str
      The file.
    ignored : tuple of str
      Element kinds that were present and not imported (``transmission``, ``gazebo``, ...).
    """

    name: str
    links: tuple[UrdfLink, ...]
    joints: tuple[UrdfJoint, ...]
    root: str
    source: str
    ignored: tuple[str, ...] = ()

    def link(self, name: str) -> UrdfLink:
        for lk in self.links:
            if lk.name == name:
                return lk
        raise KeyError(name)

    def children(self, link: str) -> list[UrdfJoint]:
        """Joints whose parent is `link`, in file order."""
        return [j for j in self.joints if j.parent == link]


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------
class _Reader:
    def __init__(self, source: str, package_paths: Sequence[PathLike]):
        self.source = source
        self.folder = Path(source).resolve().parent
        self.package_paths = [Path(p).expanduser() for p in package_paths]

    def err(self, el: _El, message: str) -> InputError:
        return InputError(self.source, el.line, f"{el.label()}: {message}")

    def floats(self, el: _El, attr: str, n: int, default=None, *, positive=False) -> tuple | None:
        text = el.attrs.get(attr)
        if text is None:
            if default is None:
                raise self.err(el, f"needs a {attr!r} attribute ({n} number{'s' if n > 1 else ''})")
            return tuple(default)
        parts = text.split()
        try:
            vals = tuple(float(t) for t in parts)
        except ValueError:
            raise self.err(el, f"{attr}={text!r} is not {n} number{'s' if n > 1 else ''}") from None
        if len(vals) != n or not all(math.isfinite(v) for v in vals):
            raise self.err(el, f"{attr}={text!r} must be {n} finite number{'s' if n > 1 else ''}")
        if positive and not all(v > 0 for v in vals):
            raise self.err(el, f"{attr}={text!r} must be > 0")
        return vals

    def origin(self, parent: _El):
        o = parent.find("origin")
        if o is None:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        return self.floats(o, "xyz", 3, (0.0, 0.0, 0.0)), self.floats(o, "rpy", 3, (0.0, 0.0, 0.0))

    def resolve_mesh(self, el: _El, filename: str, what: str = "mesh file") -> str:
        looked: list[Path] = []
        if filename.startswith("package://"):
            rest = filename[len("package://"):]
            pkg, _, sub = rest.partition("/")
            if not pkg or not sub:
                raise self.err(el, f"{filename!r} is not package://PACKAGE/PATH")
            for d in self.package_paths:
                looked += [d / pkg / sub, d / sub] if d.name == pkg else [d / pkg / sub]
            for up in [self.folder, *self.folder.parents]:
                if up.name == pkg:
                    looked.append(up / sub)
            looked.append(self.folder / sub)
        else:
            rel = filename[len("file://"):] if filename.startswith("file://") else filename
            p = Path(rel).expanduser()
            looked.append(p if p.is_absolute() else self.folder / p)
        for p in looked:
            if p.is_file():
                if not os.access(p, os.R_OK):
                    raise self.err(el, f"cannot read {p}: permission denied")
                return os.path.normpath(str(p))
        hint = "" if not filename.startswith("package://") or self.package_paths else \
            "; give the folder holding the package with --package-path DIR"
        where = ", ".join(str(p) for p in dict.fromkeys(looked))
        raise self.err(el, f"{what} not found (looked for {where}){hint}")

    def geometry(self, parent: _El) -> UrdfGeometry:
        g = parent.find("geometry")
        if g is None or not g.children:
            raise self.err(parent, "has no <geometry> (box, cylinder, sphere or mesh)")
        shape = g.children[0]
        if shape.tag == "box":
            return UrdfGeometry("box", size=self.floats(shape, "size", 3, positive=True), line=shape.line)
        if shape.tag == "cylinder":
            return UrdfGeometry("cylinder", radius=self.floats(shape, "radius", 1, positive=True)[0],
                                length=self.floats(shape, "length", 1, positive=True)[0], line=shape.line)
        if shape.tag == "sphere":
            return UrdfGeometry("sphere", radius=self.floats(shape, "radius", 1, positive=True)[0], line=shape.line)
        if shape.tag == "mesh":
            fn = shape.attrs.get("filename")
            if not fn:
                raise self.err(shape, "needs a 'filename' attribute")
            suffix = Path(fn).suffix.lower()
            if suffix not in MESH_EXTENSIONS:
                raise self.err(shape, f"mesh type {suffix or '(none)'} is not read (known: "
                                      f"{' '.join(MESH_EXTENSIONS)}); convert it, e.g. COLLADA .dae to .glb")
            path = self.resolve_mesh(shape, fn)
            scale = self.floats(shape, "scale", 3, (1.0, 1.0, 1.0))
            if not all(s != 0 for s in scale):
                raise self.err(shape, f"scale {shape.attrs.get('scale')!r} has a zero factor")
            return UrdfGeometry("mesh", filename=fn, path=path, scale=scale, line=shape.line)
        raise self.err(shape, "unknown geometry (known: box, cylinder, sphere, mesh)")

    def material(self, el: _El | None, named: dict):
        """(rgba or None, texture or None) of a <material> element, looking up named materials."""
        if el is None:
            return None, None
        color = texture = None
        c = el.find("color")
        if c is not None:
            color = self.floats(c, "rgba", 4)
            if not all(0.0 <= v <= 1.0 for v in color):
                raise self.err(c, f"rgba={c.attrs.get('rgba')!r} must be 4 numbers in 0..1")
        t = el.find("texture")
        if t is not None and t.attrs.get("filename"):
            texture = self.resolve_mesh(t, t.attrs["filename"], "texture file")
        if color is None and texture is None:
            name = el.attrs.get("name")
            if name in named:
                return named[name]
            if name:
                raise self.err(el, f"material {name!r} is not defined (robot materials: "
                                   f"{', '.join(named) or 'none'})")
        return color, texture

    def visual(self, el: _El, named: dict) -> UrdfVisual:
        color, texture = self.material(el.find("material"), named)
        return UrdfVisual(name=el.attrs.get("name"), origin=self.origin(el), geometry=self.geometry(el),
                          color=color, texture=texture, line=el.line)


def read_urdf(path: PathLike, *, package_paths: Sequence[PathLike] = ()) -> UrdfRobot:
    """
    Read and check a URDF file.

    Parameters
    ----------
    path : path
      The ``.urdf`` file.
    package_paths : sequence of path
      Folders in which ``package://PKG/...`` mesh names are looked up (``DIR/PKG/...``, or
      ``DIR/...`` when DIR is named PKG); the folders above the URDF named PKG are searched too.

    Returns
    -------
    robot : UrdfRobot

    Raises
    ------
    InputError
      One line naming the file, the line, the element and what is wrong: not XML, no
      ``<robot>``, an unknown or missing parent/child link, a link that is the child of two
      joints, a cycle, more or fewer than one root, limits with lower > upper, a mimic of an
      unknown joint, a mesh that is missing or of a type that is not read.
    """
    source = str(path)
    data = read_input_bytes(path, "URDF")
    root = _parse_xml(data, source)
    r = _Reader(source, package_paths)
    if root.tag != "robot":
        raise InputError(source, root.line, f"the root element is <{root.tag}>, not <robot>")
    named: dict = {}
    for m in root.findall("material"):
        if not m.attrs.get("name"):
            raise r.err(m, "a robot-level material needs a name")
        named[m.attrs["name"]] = (None, None)
        named[m.attrs["name"]] = r.material(m, {})
    links: list[UrdfLink] = []
    seen: dict[str, _El] = {}
    for el in root.findall("link"):
        name = el.attrs.get("name")
        if not name:
            raise r.err(el, "a link needs a name")
        if name in seen:
            raise r.err(el, f"link name {name!r} is used twice (also line {seen[name].line})")
        seen[name] = el
        links.append(UrdfLink(name, tuple(r.visual(v, named) for v in el.findall("visual")),
                              tuple(r.visual(v, named) for v in el.findall("collision")), line=el.line))
    if not links:
        raise InputError(source, root.line, "<robot>: has no <link>")
    joints: list[UrdfJoint] = []
    jseen: dict[str, _El] = {}
    child_of: dict[str, str] = {}
    for el in root.findall("joint"):
        name = el.attrs.get("name")
        if not name:
            raise r.err(el, "a joint needs a name")
        if name in jseen:
            raise r.err(el, f"joint name {name!r} is used twice (also line {jseen[name].line})")
        jseen[name] = el
        typ = el.attrs.get("type")
        if typ not in JOINT_TYPES:
            raise r.err(el, f"type {typ!r} is not a joint type ({', '.join(JOINT_TYPES)})")
        ends = {}
        for end in ("parent", "child"):
            e = el.find(end)
            if e is None or not e.attrs.get("link"):
                raise r.err(el, f"has no <{end} link=\"...\">")
            if e.attrs["link"] not in seen:
                raise r.err(el, f"{end} link {e.attrs['link']!r} is not a link of the robot (links: "
                                f"{_shortlist(seen)})")
            ends[end] = e.attrs["link"]
        if ends["child"] in child_of:
            raise r.err(el, f"link {ends['child']!r} is already the child of joint {child_of[ends['child']]!r}; "
                            "a link has one parent joint")
        if ends["child"] == ends["parent"]:
            raise r.err(el, f"link {ends['child']!r} is its own parent")
        child_of[ends["child"]] = name
        axis = (1.0, 0.0, 0.0)
        a = el.find("axis")
        if a is not None and typ in ("revolute", "continuous", "prismatic"):
            axis = r.floats(a, "xyz", 3, (1.0, 0.0, 0.0))
            n = math.sqrt(sum(v * v for v in axis))
            if not n > 0:
                raise r.err(a, "the joint axis is zero")
            axis = tuple(v / n for v in axis)
        lower = upper = None
        lim = el.find("limit")
        if lim is not None and typ in ("revolute", "prismatic"):
            lower = r.floats(lim, "lower", 1, (0.0,))[0]
            upper = r.floats(lim, "upper", 1, (0.0,))[0]
            if lower > upper:
                raise r.err(lim, f"lower limit {lower:g} > upper limit {upper:g} (joint {name!r})")
        mimic = None
        mi = el.find("mimic")
        if mi is not None:
            if not mi.attrs.get("joint"):
                raise r.err(mi, "needs a 'joint' attribute")
            mimic = (mi.attrs["joint"], r.floats(mi, "multiplier", 1, (1.0,))[0], r.floats(mi, "offset", 1, (0.0,))[0])
        joints.append(UrdfJoint(name, typ, ends["parent"], ends["child"], r.origin(el), axis, lower, upper, mimic,
                                line=el.line))
    for j in joints:
        if j.mimic is not None:
            if j.mimic[0] not in jseen:
                raise r.err(jseen[j.name].find("mimic"), f"joint {j.name!r} mimics unknown joint {j.mimic[0]!r}")
            if j.type not in ("revolute", "continuous", "prismatic"):
                raise r.err(jseen[j.name], f"a {j.type} joint cannot mimic another joint")
    roots = [lk.name for lk in links if lk.name not in child_of]
    # cycles: a link whose parent chain comes back to it (then there may be no root at all)
    parent_of = {j.child: j.parent for j in joints}
    for lk in links:
        chain, cur = [lk.name], parent_of.get(lk.name)
        while cur is not None:
            if cur in chain:
                loop = chain[chain.index(cur):] + [cur]
                j = jseen[child_of[lk.name]]
                raise r.err(j, f"the joints make a cycle: {' -> '.join(reversed(loop))}")
            chain.append(cur)
            cur = parent_of.get(cur)
    if len(roots) != 1:
        raise InputError(source, root.line, f"<robot name=\"{root.attrs.get('name', '')}\">: needs exactly one root "
                                            f"link (one that is no joint's child), found {len(roots)}: "
                                            f"{', '.join(roots)}")
    for j in joints:  # mimic chains must end at an independent joint
        seen_m = [j.name]
        cur = j.mimic
        while cur is not None:
            if cur[0] in seen_m:
                raise r.err(jseen[j.name], f"mimic joints form a cycle: {' -> '.join(seen_m + [cur[0]])}")
            seen_m.append(cur[0])
            cur = next(k for k in joints if k.name == cur[0]).mimic
    known = {"link", "joint", "material"}
    ignored = tuple(sorted({c.tag for c in root.children if c.tag not in known}))
    return UrdfRobot(name=root.attrs.get("name") or Path(source).stem, links=tuple(links), joints=tuple(joints),
                     root=roots[0], source=source, ignored=ignored)


def _shortlist(names, n: int = 8) -> str:
    names = list(names)
    return ", ".join(names[:n]) + (f", ... ({len(names)} in all)" if len(names) > n else "")
