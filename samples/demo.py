"""
`make demo`: build the sample models, convert a table, render stills and a turntable,
then print where every file went.

Each step is the `hierusd` command printed before it runs, so any of them can be
repeated by hand (from the repository root, in the `.venv` that `make demo` made).
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _run(argv: list[str]) -> None:
    from hierusd.cli.main import main

    print("$ hierusd " + " ".join(shlex.quote(a) for a in argv), flush=True)
    t0 = time.perf_counter()
    code = main(argv)
    if code != 0:
        raise SystemExit(f"demo: step failed with exit code {code}: hierusd {' '.join(argv)}")
    print(f"  ({time.perf_counter() - t0:.1f} s)", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    ap.add_argument("--frames", type=int, default=24, help="turntable frames (default: 24)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    models = out / "models"
    rel = lambda p: str(Path(p).resolve().relative_to(Path.cwd())) if Path(p).resolve().is_relative_to(Path.cwd()) else str(p)  # noqa: E731
    samples = rel(HERE)

    # 1. the sample models of the notes
    sys.path.insert(0, str(HERE))
    from build_samples import build_samples

    print(f"$ python {samples}/build_samples.py --out {models}")
    built = build_samples(models)
    for name, path in built.items():
        print(f"  {name:14s} {path.stat().st_size:>9,d} bytes")

    # 2. a symbol/instance table to a stage, and back
    _run(["convert", f"{samples}/tables/tray.csv", "--symbols", f"{samples}/tables/symbols.csv",
          "-o", str(out / "tray.usda")])
    _run(["table", str(out / "tray.usda"), "-o", str(out / "tray_roundtrip.csv")])
    _run(["check", str(out / "tray.usda")])

    # 3. pose the robot arm and see how its world transforms compose
    _run(["pose", str(models / "robot_arm.usda"), "--set", "theta=30", "--set", "phi=-40", "--set", "psi=60",
          "-o", str(out / "robot_arm_posed.usda")])
    _run(["xforms", str(out / "robot_arm_posed.usda"), "--explain", "/Arm/Lower/Upper"])

    # 3b. a URDF robot (written by build_samples.py: an off-axis wrist, a mimic finger, mesh visuals)
    _run(["build", str(models / "urdf" / "sample_arm" / "sample_arm.urdf"), "-o", str(out / "sample_arm.usda")])
    _run(["pose", str(out / "sample_arm.usda"), "--set", "turntable=30", "--set", "shoulder_pitch=35",
          "--set", "elbow=70", "--set", "wrist_twist=60", "--set", "finger_left_joint=0.03",
          "-o", str(out / "sample_arm_posed.usda")])

    # 4. stills and a turntable with the bundled rasteriser
    _run(["render", str(out / "tray.usda"), "-o", str(out / "tray.png"), "--size", "640x480", "--aa", "2"])
    _run(["render", str(out / "robot_arm_posed.usda"), "-o", str(out / "robot_arm.png"), "--size", "640x480",
          "--aa", "2"])
    _run(["render", str(out / "sample_arm_posed.usda"), "-o", str(out / "sample_arm.png"), "--size", "480x480",
          "--aa", "2"])
    _run(["pose", str(models / "humanoid.usda"), "--set", "leftUpperArm=-165", "--set", "rightUpperArm=150",
          "--set", "leftLowerArm=-30", "--set", "rightUpperLeg=160", "--set", "rightLowerLeg=30", "--set", "head2=30",
          "-o", str(out / "humanoid.usda")])
    _run(["turntable", str(out / "humanoid.usda"), "-o", str(out / "turntable"), "--frames", str(args.frames),
          "--size", "256x256", "--aa", "2", "--gif", "--webp", "--sheet"])

    print("\nWritten:")
    for p in sorted(out.rglob("*")):
        if p.is_file() and p.suffix in (".usda", ".csv", ".png", ".gif", ".webp", ".json", ".xml"):
            if p.parent.name == "turntable" or "humanoid" in p.parts and p.suffix == ".png" and ".sheet" not in p.name:
                continue
            print(f"  {p}")
    tt = out / "turntable" / "humanoid"
    print(f"  {tt}/humanoid.####.png ({args.frames} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
