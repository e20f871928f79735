"""Random URDF robots for the tests and the benchmark (generated, nothing downloaded)."""
from __future__ import annotations

import itertools
import math

import numpy as np


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def random_urdf(rng: np.random.Generator, n_links: int, *, tree: bool = False, off_axis: bool = True,
                prismatic: bool = True, mimic: bool = True, rpy_all: bool = True, visuals: bool = True,
                mesh: str | None = None, name: str = "robot") -> tuple[str, list[str]]:
    """
    URDF text of a robot with `n_links` links, and its link names.

    Joints cycle through revolute, continuous and prismatic (when allowed) with axes that are
    +X/+Y/+Z, negative, or (with `off_axis`) random unit vectors; origins cycle through all 8
    combinations of zero / non-zero roll, pitch, yaw (with `rpy_all`); with `tree`, each link's
    parent is a random earlier link (else a chain); with `mimic`, every fifth moving joint mimics
    an earlier independent one (multiplier, offset).
    """
    links = [f"link{i}" for i in range(n_links)]
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">',
           '  <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>']
    for i, lk in enumerate(links):
        out.append(f'  <link name="{lk}">')
        if visuals:
            kind = i % 4
            xyz = rng.uniform(-0.05, 0.05, 3)
            rpy = rng.uniform(-1, 1, 3)
            org = f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'
            if kind == 0:
                geo = f'<box size="{_fmt(rng.uniform(0.05, 0.2, 3))}"/>'
            elif kind == 1:
                geo = f'<cylinder radius="{rng.uniform(0.02, 0.05)!r}" length="{rng.uniform(0.1, 0.3)!r}"/>'
            elif kind == 2:
                geo = f'<sphere radius="{rng.uniform(0.02, 0.06)!r}"/>'
            else:
                geo = (f'<mesh filename="{mesh}" scale="0.1 0.1 0.1"/>' if mesh else
                       f'<box size="{_fmt(rng.uniform(0.05, 0.2, 3))}"/>')
            out.append(f'    <visual>{org}<geometry>{geo}</geometry><material name="grey"/></visual>')
            out.append('    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.05"/></geometry></collision>')
        out.append('  </link>')
    combos = list(itertools.product([0, 1], repeat=3))
    independent: list[str] = []
    moving = 0
    for i in range(1, n_links):
        parent = links[int(rng.integers(0, i))] if tree else links[i - 1]
        typ = ("revolute", "continuous", "prismatic", "fixed")[i % (4 if prismatic else 2)] if prismatic else \
            ("revolute", "continuous")[i % 2]
        if i % 7 == 0:
            typ = "fixed"
        xyz = rng.uniform(-0.3, 0.3, 3)
        mask = np.array(combos[i % 8] if rpy_all else (1, 1, 1), dtype=float)
        rpy = rng.uniform(-math.pi, math.pi, 3) * mask
        body = [f'    <parent link="{parent}"/>', f'    <child link="{links[i]}"/>',
                f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>']
        if typ != "fixed":
            choice = i % 3 if off_axis else i % 2
            k = int(rng.integers(0, 3))
            if choice == 0:
                axis = np.eye(3)[k]
            elif choice == 1:
                axis = -np.eye(3)[k]
            else:
                a = rng.normal(size=3)
                axis = a / np.linalg.norm(a)
            body.append(f'    <axis xyz="{_fmt(axis)}"/>')
            if typ == "revolute":
                lo = float(rng.uniform(-2.5, -0.5))
                body.append(f'    <limit lower="{lo!r}" upper="{float(rng.uniform(0.5, 2.5))!r}" effort="1" velocity="1"/>')
            elif typ == "prismatic":
                body.append(f'    <limit lower="{float(rng.uniform(-0.3, -0.01))!r}" upper="{float(rng.uniform(0.01, 0.3))!r}" effort="1" velocity="1"/>')
            moving += 1
            if mimic and moving % 5 == 0 and independent:
                src = independent[int(rng.integers(0, len(independent)))]
                body.append(f'    <mimic joint="{src}" multiplier="{float(rng.uniform(-2, 2))!r}" offset="{float(rng.uniform(-0.2, 0.2))!r}"/>')
            else:
                independent.append(f"j{i}")
        out.append(f'  <joint name="j{i}" type="{typ}">')
        out += body
        out.append('  </joint>')
    out.append('</robot>')
    return "\n".join(out) + "\n", links
