"""
Build every sample model of the notes (samples/models/*.json) into USD stages.

    python samples/build_samples.py --out out/samples

writes OUT/<name>.usda for robot_arm, humanoid, solar_system, car, tray, hotel, plus
OUT/hotel_copies.usda (the hotel with every room an independent copy) and prints a
table of file sizes. Importable: ``build_samples(out_dir) -> dict``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

MODELS = Path(__file__).resolve().parent / "models"
SAMPLES = ("robot_arm", "humanoid", "solar_system", "car", "tray", "hotel")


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
      Sample name (and ``hotel_copies``) -> written stage.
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
