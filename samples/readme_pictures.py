"""
Make the pictures of the README (docs/*.png, docs/*.gif) from the samples: `make pictures`.

Every picture is a `hierusd` command on a bundled sample, printed before it runs.
"""
from __future__ import annotations

import argparse
import shlex
import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _run(argv: list[str]) -> None:
    from hierusd.cli.main import main

    print("$ hierusd " + " ".join(shlex.quote(str(a)) for a in argv), flush=True)
    code = main([str(a) for a in argv])
    if code != 0:
        raise SystemExit(f"pictures: step failed with exit code {code}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs"), help="output folder (default: docs/)")
    args = ap.parse_args(argv)
    docs = Path(args.out)
    docs.mkdir(parents=True, exist_ok=True)
    sys.path.insert(0, str(HERE))
    from build_samples import build_samples

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        models = build_samples(tmp / "models", copies=False)
        tables = HERE / "tables"
        _run(["convert", tables / "gallery.csv", "--symbols", tables / "gallery_symbols.csv", "-o", tmp / "gallery.usda"])
        _run(["render", tmp / "gallery.usda", "-o", docs / "primitives.png", "--size", "640x400", "--aa", "3",
              "--elevation", "30"])
        _run(["convert", tables / "tray.csv", "--symbols", tables / "symbols.csv", "-o", tmp / "tray.usda"])
        _run(["render", tmp / "tray.usda", "-o", docs / "tray.png", "--size", "480x320", "--aa", "3"])
        _run(["pose", models["robot_arm"], "--set", "theta=30", "--set", "phi=-40", "--set", "psi=60",
              "-o", tmp / "arm.usda"])
        _run(["render", tmp / "arm.usda", "-o", docs / "robot_arm.png", "--size", "320x320", "--aa", "3"])
        _run(["pose", models["humanoid"], "--set", "leftUpperArm=-165", "--set", "rightUpperArm=150",
              "--set", "leftLowerArm=-30", "--set", "rightUpperLeg=160", "--set", "rightLowerLeg=30",
              "--set", "head2=30", "-o", tmp / "humanoid.usda"])
        _run(["turntable", tmp / "humanoid.usda", "-o", tmp / "tt", "--frames", "24", "--size", "160x160",
              "--aa", "2", "--gif", "--sheet", "-q"])
        shutil.copy(tmp / "tt" / "humanoid" / "humanoid.gif", docs / "humanoid_turntable.gif")
        shutil.copy(tmp / "tt" / "humanoid" / "humanoid.sheet.png", docs / "humanoid_sheet.png")
        _run(["render", models["hotel"], "-o", docs / "hotel.png", "--size", "480x320", "--aa", "2",
              "--elevation", "50", "--azimuth", "30"])
        _run(["render", models["solar_system"], "-o", docs / "solar_system.png", "--size", "480x320", "--aa", "2",
              "--time", "10", "--elevation", "40"])
        _run(["render", models["car"], "-o", docs / "car.png", "--size", "480x320", "--aa", "3", "--time", "24"])
        _run(["render", models["tray"], "-o", docs / "tray_model.png", "--size", "480x320", "--aa", "3"])
        _run(["pose", models["sample_arm"], "--set", "turntable=30", "--set", "shoulder_pitch=35", "--set", "elbow=70",
              "--set", "wrist_twist=60", "--set", "finger_left_joint=0.03", "-o", tmp / "sample_arm.usda"])
        _run(["render", tmp / "sample_arm.usda", "-o", docs / "urdf_arm.png", "--size", "320x320", "--aa", "3"])
        from textured_sample import write_textured_sample

        textured = write_textured_sample(tmp / "textured")
        _run(["render", textured, "-o", docs / "textured.png", "--size", "480x320", "--aa", "3",
              "--elevation", "25", "--azimuth", "20"])
    print("\nWritten:")
    for p in sorted(docs.iterdir()):
        print(f"  {p.relative_to(Path.cwd()) if p.is_relative_to(Path.cwd()) else p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
