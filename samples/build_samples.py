"""
Build every sample model of the notes (samples/models/*.json) into USD stages.

    python samples/build_samples.py --out out/samples

writes OUT/<name>.usda for robot_arm, humanoid, solar_system, car, tray, hotel, plus
OUT/hotel_copies.usda (the hotel with every room an independent copy), and the URDF sample
robot: OUT/urdf/sample_arm.urdf with its meshes (written here, from numpy: nothing is
downloaded) built into OUT/sample_arm.usda; it prints a table of file sizes.
Importable: ``build_samples(out_dir) -> dict``, ``write_sample_urdf(folder) -> Path``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

MODELS = Path(__file__).resolve().parent / "models"
SAMPLES = ("robot_arm", "humanoid", "solar_system", "car", "tray", "hotel")
URDF_SAMPLES = ("sample_arm",)

SAMPLE_ARM = """\
<?xml version="1.0"?>
<!-- A small arm for hierusd's URDF import: a turntable, a shoulder and an elbow, a wrist that
     turns about an off-axis joint (axis 0 0.6 0.8), and two fingers, the second one a mimic of
     the first (multiplier -1). Mesh visuals: meshes/shoulder.stl and meshes/finger.obj (+ .mtl). -->
<robot name="sample_arm">
  <material name="steel"><color rgba="0.62 0.64 0.68 1"/></material>
  <material name="orange"><color rgba="0.95 0.45 0.1 1"/></material>
  <link name="base">
    <visual><origin xyz="0 0 0.03"/><geometry><cylinder radius="0.16" length="0.06"/></geometry>
      <material name="steel"/></visual>
    <collision><origin xyz="0 0 0.03"/><geometry><cylinder radius="0.16" length="0.06"/></geometry></collision>
  </link>
  <link name="shoulder">
    <visual><geometry><mesh filename="package://sample_arm/meshes/shoulder.stl"/></geometry>
      <material name="orange"/></visual>
    <collision><origin xyz="0 0 0.08"/><geometry><box size="0.14 0.14 0.16"/></geometry></collision>
  </link>
  <link name="upper_arm">
    <visual><origin xyz="0 0 0.18"/><geometry><box size="0.06 0.06 0.36"/></geometry>
      <material name="steel"/></visual>
  </link>
  <link name="forearm">
    <visual><origin xyz="0 0 0.14" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.28"/></geometry>
      <material name="orange"/></visual>
  </link>
  <link name="wrist">
    <visual><geometry><sphere radius="0.045"/></geometry><material name="steel"/></visual>
  </link>
  <link name="hand">
    <visual><origin xyz="0 0 0.02"/><geometry><box size="0.05 0.14 0.03"/></geometry>
      <material name="steel"/></visual>
  </link>
  <link name="finger_left">
    <visual><geometry><mesh filename="meshes/finger.obj"/></geometry></visual>
  </link>
  <link name="finger_right">
    <visual><origin rpy="0 0 3.141592653589793"/><geometry><mesh filename="meshes/finger.obj"/></geometry></visual>
  </link>
  <joint name="turntable" type="continuous">
    <parent link="base"/><child link="shoulder"/><origin xyz="0 0 0.06"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder"/><child link="upper_arm"/><origin xyz="0 0 0.14"/><axis xyz="0 1 0"/>
    <limit lower="-1.9" upper="1.9" effort="50" velocity="2"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/><origin xyz="0 0 0.36"/><axis xyz="0 -1 0"/>
    <limit lower="-2.4" upper="2.4" effort="30" velocity="2"/>
  </joint>
  <joint name="wrist_twist" type="revolute">
    <parent link="forearm"/><child link="wrist"/><origin xyz="0 0 0.3"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-3.1" upper="3.1" effort="10" velocity="3"/>
  </joint>
  <joint name="wrist_mount" type="fixed">
    <parent link="wrist"/><child link="hand"/><origin xyz="0 0 0.04"/>
  </joint>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="hand"/><child link="finger_left"/><origin xyz="0 0.02 0.035"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.045" effort="5" velocity="0.1"/>
  </joint>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="hand"/><child link="finger_right"/><origin xyz="0 -0.02 0.035"/><axis xyz="0 1 0"/>
    <limit lower="-0.045" upper="0" effort="5" velocity="0.1"/>
    <mimic joint="finger_left_joint" multiplier="-1" offset="0"/>
  </joint>
</robot>
"""


def write_sample_urdf(folder) -> Path:
    """
    Write the sample robot ``sample_arm.urdf`` with its meshes into `folder` (created).

    The URDF names one mesh as ``package://sample_arm/...``: `folder` is named after the
    package, so the import finds it by the URDF's own folder (ROS's package layout).
    """
    import numpy as np
    import trimesh

    folder = Path(folder)
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    (folder / "sample_arm.urdf").write_text(SAMPLE_ARM)
    # the shoulder housing: a rounded block on the turntable (its base at z = 0)
    housing = trimesh.creation.capsule(height=0.1, radius=0.07, count=[24, 24])
    housing.apply_translation((0, 0, 0.07))
    housing.vertex_normals  # noqa: B018  (written as smooth normals)
    housing.export(folder / "meshes" / "shoulder.stl")
    # a finger: a tapered block along +z, with its own colour in an MTL file
    v = np.array([[-0.012, 0.0, 0.0], [0.012, 0.0, 0.0], [0.012, 0.016, 0.0], [-0.012, 0.016, 0.0],
                  [-0.008, 0.0, 0.07], [0.008, 0.0, 0.07], [0.008, 0.008, 0.07], [-0.008, 0.008, 0.07]])
    quads = [(1, 4, 3, 2), (5, 6, 7, 8), (1, 2, 6, 5), (2, 3, 7, 6), (3, 4, 8, 7), (4, 1, 5, 8)]
    obj = ["mtllib finger.mtl", "o finger"] + [f"v {x:g} {y:g} {z:g}" for x, y, z in v] + ["usemtl rubber"]
    obj += ["f " + " ".join(map(str, q)) for q in quads]
    (folder / "meshes" / "finger.obj").write_text("\n".join(obj) + "\n")
    (folder / "meshes" / "finger.mtl").write_text("newmtl rubber\nKd 0.12 0.13 0.15\nNs 20\n")
    return folder / "sample_arm.urdf"


def build_samples(out_dir, names=SAMPLES, *, copies: bool = True) -> dict[str, Path]:
    """
    Build the sample models into `out_dir`.

    Parameters
    ----------
    out_dir : path
      Created if missing.
    names : sequence of str
      Which samples (default: all).
    copies : bool
      Also write ``hotel_copies.usda`` (no instancing) next to ``hotel.usda``.

    Returns
    -------
    paths : dict of str to Path
      Sample name (and ``hotel_copies``, and the URDF robot ``sample_arm`` when every sample
      is built) -> written stage.
    """
    from hierusd import build_model

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    for name in names:
        target = out / f"{name}.usda"
        build_model(MODELS / f"{name}.json", target)
        paths[name] = target
        if name == "hotel" and copies:
            target = out / "hotel_copies.usda"
            build_model(MODELS / "hotel.json", target, instancing=False)
            paths["hotel_copies"] = target
    if tuple(names) == SAMPLES:  # the whole set: the URDF robot too
        for name in URDF_SAMPLES:
            urdf = write_sample_urdf(out / "urdf" / name)
            target = out / f"{name}.usda"
            build_model(urdf, target)
            paths[name] = target
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Build the sample models of the notes into USD stages.")
    ap.add_argument("--out", default="out/samples", help="output folder (default: out/samples)")
    args = ap.parse_args(argv)
    paths = build_samples(args.out)
    for name, path in paths.items():
        print(f"{name:14s} {path.stat().st_size:>10,d} bytes  {path}")
    if "hotel" in paths and "hotel_copies" in paths:
        a, b = paths["hotel"].stat().st_size, paths["hotel_copies"].stat().st_size
        print(f"hotel: instanced {a:,d} bytes vs all copies {b:,d} bytes ({b / a:.1f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
